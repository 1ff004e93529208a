"""Examples of r4pin in use, installed as ``r4pin.examples`` (run one with ``python -m r4pin.examples.NAME``)."""
