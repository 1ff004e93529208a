"""Memory and wall time of a long simplified-plant run (issue 19): DualSpace on SimplifiedModel along the paper's
pick-and-place cycle repeated (0.28 s a cycle), sampled at 10 kHz.

    python tools/long_run.py --duration 600                      # in memory (any r4pin version)
    python tools/long_run.py --duration 600 --out /tmp/run.npz   # streamed to disk (r4pin with simulate(out=))
    python tools/long_run.py --duration 600 --record-every 10    # decimated record

Prints one JSON line: the samples, the wall time of simulate (and of the save), the peak resident memory of
the process (getrusage ru_maxrss) and what it was after the warm-up run (imports, numba caches loaded).
Run it under ``/usr/bin/time -v`` for the kernel's own peak-RSS figure.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import time


def _rss_now() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument("--out", help="simulate(out=PATH): stream the record to this file")
    parser.add_argument("--record-every", type=int, default=1)
    parser.add_argument("--save", help="save the in-memory result to this file afterwards")
    args = parser.parse_args()

    import r4pin

    params = r4pin.R4Params()
    plant = r4pin.SimplifiedModel(params)
    controller = r4pin.DualSpace(params)
    base = r4pin.PickAndPlace.paper()
    cycles = math.ceil(args.duration / (base.duration / base.cycles))
    trajectory = r4pin.PickAndPlace(base.points, base.move_time, base.lift, base.height, cycles=cycles)
    extra = {}
    if args.out:
        extra["out"] = args.out
    if args.record_every != 1:
        extra["record_every"] = args.record_every
    r4pin.simulate(trajectory, controller, plant, duration=0.05)  # warm-up: numba caches compiled or loaded
    baseline = _rss_now()
    out = {"r4pin": getattr(r4pin, "__version__", "?"), "duration_s": args.duration, **extra,
           "cpu": os.cpu_count()}
    t0 = time.perf_counter()
    try:
        result = r4pin.simulate(trajectory, controller, plant, duration=args.duration, **extra)
    except MemoryError as exc:
        out.update(error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0)
        result = None
    else:
        out["wall_s"] = time.perf_counter() - t0
    if result is not None and not args.out:
        out["samples_recorded"] = len(result)
        if args.save:
            t1 = time.perf_counter()
            result.save(args.save)
            out["save_s"] = time.perf_counter() - t1
            out["file_bytes"] = os.path.getsize(args.save)
    elif result is not None:
        out["file_bytes"] = os.path.getsize(result)
    out["baseline_rss_bytes"] = baseline
    out["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps(out))


if __name__ == "__main__":
    main()
