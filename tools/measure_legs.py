"""The four legs' kernels level by level: the seconds each level's first call took (its compilation with an empty
numba cache, its load from the cache otherwise) and the nanoseconds a call from compiled code, at states spread
around home.

    XDG_CACHE_HOME=$(mktemp -d) python tools/measure_legs.py     # compilation from nothing
    python tools/measure_legs.py --states 200000 --repeats 7      # the calls, kernels cached

The calls are timed in a compiled loop over the states (r4pin.robot.leg_batch.point at a constant level, as the
plants and laws call it), the best of ``--repeats``; the sum printed beside is the same for every version of the
kernels that computes the same numbers.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from r4pin.robot import legs
from r4pin.robot.leg_batch import point
from r4pin.robot.leg_constants import IK, JACOBIAN, OUT_COLUMNS, RATES, TREE_TRIG, VELOCITY
from r4pin.robot.params import R4Params

LEVELS = {"IK": IK, "JACOBIAN": JACOBIAN, "VELOCITY": VELOCITY, "RATES": RATES, "TREE_TRIG": TREE_TRIG}


def _timer(level):
    @njit
    def run(table, xs, out):
        total = 0.0
        for n in range(xs.shape[0]):
            s, _ = point(table, xs[n, 0], xs[n, 1], xs[n, 2], 0.1 * xs[n, 0], 0.1 * xs[n, 1], 0.1 * xs[n, 2], level,
                         out)
            total += out[0, 0] + out[1, 3] + out[2, 5] + out[3, 7] + s
        return total

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--states", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    p = R4Params()
    table = legs.Legs(p).table
    xs = np.array(p.home) + np.random.default_rng(1).uniform(-0.05, 0.05, (args.states, 3))
    out = np.zeros((4, OUT_COLUMNS))
    for name, level in LEVELS.items():
        start = time.perf_counter()
        run = _timer(level)
        run(table, xs[:2], out)
        first = time.perf_counter() - start
        best = min(_timed(run, table, xs, out) for _ in range(args.repeats))
        print(f"{name:10s} first call {first:5.2f} s   {best / len(xs) * 1e9:6.1f} ns a call   "
              f"(sum {run(table, xs, out)!r})")


def _timed(run, *args) -> float:
    start = time.perf_counter()
    run(*args)
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
