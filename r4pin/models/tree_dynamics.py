"""The closed-loop model's reduced dynamics on generated code: compiled, no Pinocchio call at run time.

With the velocity basis S (v = S·ẋ) and a₀ = Ṡ·ẋ of the tree assembled at the
plate state (closed form, :mod:`r4pin.models.tree`), and M, h from
:func:`r4pin.models.tree_terms.reduced_terms` (Pinocchio's ``crba`` and ``rnea``
traced by tools/codegen, at the model's parameter vector p)::

    M(x)·ẍ + h(x, ẋ) = Jmᵀ·(τ − τ_f(q̇)),   M = SᵀM_tS,  h = Sᵀ·rnea(q, v, a₀)  (gravity included)

the equation :class:`r4pin.ClosedLoopModel` solves with ``constraintDynamics``
(its module docstring), here as one 3×3 solve. τ_f = b·q̇ + τ_c·tanh(q̇/ω_c)
is the motors' friction (``friction`` = (b (4), τ_c (4), ω_c)).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _sym3
from ..robot import legs
from ..robot.legs import INVERSE_LIMIT
from . import integrators, tree
from .compiled_terms import reduced_terms

__all__ = ["terms", "acceleration", "rk4_steps", "new_work", "TERMS_SIZE"]

#: out of :func:`terms`: M (6 numbers of the symmetric 3×3), then h (3)
TERMS_SIZE = 9


@njit(cache=True)
def new_work(n):
    """The work of :func:`terms` for a tree of n joints, allocated once by a caller that evaluates many states:
    (q (n,), cs (n, 2), v (n,), S (n, 3), a₀ (n,), out (TERMS_SIZE,)), the generated terms' inputs and output
    (q and cs zero until written: tree.trig_basis writes only the rows the generated code reads)."""
    return np.zeros(n), np.zeros((n, 2)), np.empty(n), np.empty((n, 3)), np.empty(n), np.empty(TERMS_SIZE)


@njit(cache=True, inline="always")
def terms(table, p, index, x0, x1, x2, v0, v1, v2, work, tw):
    """M (out[0:6]) and h = c + g (out[6:9]) at the plate state (x, ẋ), out = tw[5]; the tree's inputs into the
    other arrays of ``tw`` (:func:`new_work`; Pinocchio's order through ``index``), Jm rows into ``work``.
    Returns (status, leg)."""
    q, cs, v, s, a0, out = tw
    status, i = tree.trig_basis(table, x0, x1, x2, v0, v1, v2, index, work, q, cs, v, s, a0)
    if status != legs.OK:
        return status, i
    reduced_terms(p, q, cs, v, s, a0, out)
    return legs.OK, -1


@njit(cache=True, inline="always")
def acceleration(table, p, index, friction, x0, x1, x2, v0, v1, v2, t0, t1, t2, t3, work, tw):
    """(status, leg, ẍ0, ẍ1, ẍ2): ẍ = M⁻¹·(Jmᵀ·(τ − τ_f(q̇)) − h)."""
    status, i = terms(table, p, index, x0, x1, x2, v0, v1, v2, work, tw)
    if status != legs.OK:
        return status, i, 0.0, 0.0, 0.0
    v, out = tw[2], tw[5]
    f0, f1, f2 = -out[6], -out[7], -out[8]
    w = friction[8]
    for j in range(4):
        t = t0 if j == 0 else (t1 if j == 1 else (t2 if j == 2 else t3))
        if friction[j] != 0.0 or friction[4 + j] != 0.0:  # (no friction: τ_f = 0, and no tanh to pay)
            rate = v[index[j, 0]]
            t = t - friction[j] * rate - friction[4 + j] * math.tanh(rate / w)
        f0 += work[j, legs.JX] * t
        f1 += work[j, legs.JY] * t
        f2 += work[j, legs.JZ] * t
    ok, m, _ = _sym3.inv_sym3(out[0], out[1], out[2], out[3], out[4], out[5], INVERSE_LIMIT)
    if not ok:
        return legs.PARALLEL, -1, 0.0, 0.0, 0.0
    r0, r1, r2 = _sym3.sym_mul(m, f0, f1, f2)
    if not (math.isfinite(r0) and math.isfinite(r1) and math.isfinite(r2)):
        return legs.NONFINITE, -1, 0.0, 0.0, 0.0
    return legs.OK, -1, r0, r1, r2


@njit(cache=True, _nrt=False)
def rk4_steps(table, p, index, friction, x0, x1, x2, v0, v1, v2, t0, t1, t2, t3, h, steps, work, rk, tw):
    """``steps`` RK4 steps of h [s] under a held τ (r4pin.models.integrators, ``rk`` its work of 30; ``tw`` from
    :func:`new_work`): (status, leg, x, v); on failure rk[24:27] holds the position where the evaluation failed."""
    rk[0], rk[1], rk[2], rk[3], rk[4], rk[5] = x0, x1, x2, v0, v1, v2
    k = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # the stage's slope (a tuple: nothing allocated)
    for _ in range(steps):
        for stage in range(4):
            integrators.stage_state(rk, 6, stage, h)
            status, i, a_0, a_1, a_2 = acceleration(table, p, index, friction, rk[24], rk[25], rk[26], rk[27], rk[28],
                                                    rk[29], t0, t1, t2, t3, work, tw)
            if status != legs.OK:
                return status, i, (rk[0], rk[1], rk[2]), (rk[3], rk[4], rk[5])
            k = (rk[27], rk[28], rk[29], a_0, a_1, a_2)
            if stage < 3:
                integrators.record(rk, 6, stage, k)
        integrators.finish(rk, 6, h, k)
    return legs.OK, -1, (rk[0], rk[1], rk[2]), (rk[3], rk[4], rk[5])
