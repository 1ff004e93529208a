"""Measure the generated kernel: first-use compile time (cold numba cache), warm-cache load
time, cost per call from numba and from Python, agreement with ClosedLoopModel. Each for the function r4pin
runs (r4pin.models.tree_terms.reduced_terms: the generated source compiled by LLVM directly,
r4pin.models._straight_line) and for the generated function typed and compiled by numba.

    .venv/bin/python tools/codegen/measure.py [--states 1000]

Wall times on a shared machine are indicative only; run it on an idle one to quote them.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

FIRST_USE = """
import sys
import time
t0 = time.perf_counter()
import numpy as np
from r4pin.models.tree_terms import N_PARAMETERS, reduced_terms
if sys.argv[1] == "numba":
    from r4pin._generated.r4_tree_terms import reduced_terms
t1 = time.perf_counter()
reduced_terms(np.zeros(N_PARAMETERS), np.zeros(15), np.zeros((15, 2)), np.zeros(15), np.zeros((15, 3)), np.zeros(15),
              np.empty(9))
t2 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f}")
"""


VARIANTS = {"llvm": "r4pin's (the source compiled by LLVM)", "numba": "typed by numba"}


def first_use(cache_dir: str, variant: str) -> tuple[float, float]:
    """(import time, first-call time) [s] of a VARIANTS key in a fresh interpreter whose numba cache is
    cache_dir."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", FIRST_USE, variant], env=env, check=True, capture_output=True,
                         text=True)
    imported, called = out.stdout.split()
    return float(imported), float(called)


def per_call(variant: str, repeats: int = 200_000) -> tuple[float, float]:
    """(µs per call from an njit loop, µs per call from Python) of a VARIANTS key at one assembled state."""
    from numba import njit

    import r4pin
    from r4pin._generated import r4_tree_terms
    from r4pin.models import tree_terms
    from r4pin.models.tree_terms import model_parameters

    reduced_terms = tree_terms.reduced_terms if variant == "llvm" else r4_tree_terms.reduced_terms

    @njit
    def loop(p, q, cs, v, s, a0, out, n):
        acc = 0.0
        for _ in range(n):
            reduced_terms(p, q, cs, v, s, a0, out)
            acc += out[0]
        return acc

    plant = r4pin.ClosedLoopModel(r4pin.R4Params())
    p = model_parameters(plant.model)
    tree = plant.assemble(np.array([0.05, -0.1, -0.55]), np.array([1.0, -2.0, 0.5]))
    s, a0 = np.ascontiguousarray(np.random.default_rng(0).normal(size=(15, 3))), np.zeros(15)
    out, cs = np.empty(9), np.ascontiguousarray(np.stack([np.cos(tree.q), np.sin(tree.q)], axis=1))
    loop(p, tree.q, cs, tree.v, s, a0, out, 10)
    best_numba = best_python = np.inf
    for _ in range(5):
        t = time.perf_counter()
        loop(p, tree.q, cs, tree.v, s, a0, out, repeats)
        best_numba = min(best_numba, (time.perf_counter() - t) / repeats)
        t = time.perf_counter()
        for _ in range(repeats // 10):
            reduced_terms(p, tree.q, cs, tree.v, s, a0, out)
        best_python = min(best_python, (time.perf_counter() - t) / (repeats // 10))
    return best_numba * 1e6, best_python * 1e6


def agreement(states: int) -> dict[str, float]:
    """Largest relative differences from ClosedLoopModel.task_space_terms over seeded workspace
    states (the tests' construction of S and a₀), per plant variant: ‖ΔM‖/‖M‖ and ‖Δh‖/‖h‖ (max norms)."""
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tests"))
    import test_generated_terms as t

    import r4pin

    rng = np.random.default_rng(20261213)
    variants = {"rod": (r4pin.R4Params(), "rod", True), "rod, no gravity": (r4pin.R4Params(), "rod", False),
                "dumbbell": (r4pin.R4Params(), "dumbbell", True), "leg errors": (t.LEG_ERRORS, "rod", True)}
    result = {}
    for name, (params, forearm, gravity) in variants.items():
        plant = r4pin.ClosedLoopModel(params, gravity=gravity, forearm=forearm)
        p = t.model_parameters(plant.model)
        worst_m = worst_h = 0.0
        for x, xd in zip(*t.plate_states(rng, states), strict=True):
            tree = plant.assemble(x, xd)
            s, a0 = t.basis_and_drift(plant, tree)
            m, h = t.generated(p, tree.q, tree.v, s, a0)
            ref = plant.task_space_terms(x, xd)
            href = ref.bias + ref.gravity
            worst_m = max(worst_m, np.abs(m - ref.mass).max() / np.abs(ref.mass).max())
            worst_h = max(worst_h, np.abs(h - href).max() / np.abs(href).max())
        result[f"{name}: M"], result[f"{name}: h"] = worst_m, worst_h
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=1000, help="states per plant variant for the agreement")
    args = parser.parse_args()
    for variant, name in VARIANTS.items():
        with tempfile.TemporaryDirectory() as cache:
            imported, compiled = first_use(cache, variant)
            print(f"{name}: cold cache: import {imported:.2f} s, first call (compile) {compiled:.1f} s")
            imported, loaded = first_use(cache, variant)
            print(f"{name}: warm cache: import {imported:.2f} s, first call (load) {loaded:.2f} s")
        numba_us, python_us = per_call(variant)
        print(f"{name}: per call: {numba_us:.2f} µs from numba, {python_us:.2f} µs from Python")
    for name, value in agreement(args.states).items():
        print(f"agreement {name}: {value:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
