"""Validation reports: r4pin beside the paper (installed as ``r4pin.validation``)."""
