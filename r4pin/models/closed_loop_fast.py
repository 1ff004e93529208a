"""The closed-loop model's fast paths (r4pin.models.plant's stepper and terms): on the generated terms one
compiled call a step (:mod:`.tree_dynamics`), otherwise each RK4 stage one compiled call (:func:`rk4_stage`: the
stage's state, the tree assembled there) and one Pinocchio ``constraintDynamics``, and the task-space terms
M = (M⁻¹)⁻¹, c + g = −M·ẍ₀ from the KKT factorisation of one solve; with the typed error of a failed stage.
:class:`~r4pin.models.closed_loop.ClosedLoopModel` delegates its ``fast_stepper`` and ``fast_terms`` here.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numba import njit

from .. import _sym3
from ..errors import SingularityError
from ..robot import legs
from ..robot.params import N_LEGS
from . import integrators, tree, tree_dynamics
from .plant import PlantKernel
from .tree import TreeAssembly

__all__ = ["fast_stepper", "fast_terms", "rk4_stage", "rk4_finish"]


def fast_stepper(owner, h: float, substeps: int):
    """``owner.fast_stepper(h, substeps)`` of a :class:`~r4pin.models.closed_loop.ClosedLoopModel`: a stepper
    of ``substeps`` RK4 steps of h [s] a call, or None in a subclass that overrides the physics."""
    kernel = owner.kernel()
    if kernel is not None:
        return _generated_stepper(kernel, h, substeps, owner._assembly.legs)
    if not owner._fast_path_allowed():
        return None
    model, data, cmodels, cdatas, prox = owner.model, owner.data, owner._cmodels, owner._cdatas, owner.prox
    dynamics, table, asm = pin.constraintDynamics, owner._assembly.table, owner._assembly
    q, v, tau_tree, plate = np.zeros(model.nv), np.zeros(model.nv), np.zeros(model.nv), owner._plate
    rk, work = np.empty(integrators.work_size(6)), np.empty((N_LEGS, legs.OUT_COLUMNS))
    motor, friction = owner._motor, owner.friction

    def advance(x, xdot, tau):
        tau_tree[motor] = tau
        rk[0], rk[1], rk[2] = x
        rk[3], rk[4], rk[5] = xdot
        acc = tau_tree  # unread at stage 0
        for _ in range(substeps):
            for stage in range(4):
                status, leg = rk4_stage(rk, stage, h, acc, plate, table, asm.q_index, asm.v_index, work, q, v)
                if status != legs.OK:
                    _raise_stage(asm, status, rk, leg)
                if friction is not None:
                    tau_tree[motor] = np.asarray(tau, dtype=float) - friction.torque(v[motor])
                acc = dynamics(model, data, q, v, tau_tree, cmodels, cdatas, prox)
            if rk4_finish(rk, h, acc, plate) != legs.OK:
                _check_finite(np.array([math.nan]), rk[24:27])
        return (rk[0], rk[1], rk[2]), (rk[3], rk[4], rk[5])

    return advance


def fast_terms(owner):
    """``owner.fast_terms()`` of a :class:`~r4pin.models.closed_loop.ClosedLoopModel`: (x, v) ↦ (M as 6
    numbers, c + g (3)), or None in a subclass that overrides the physics."""
    kernel = owner.kernel()
    if kernel is not None:
        return _generated_terms(kernel, owner._assembly.legs)
    if not owner._fast_path_allowed():
        return None
    model, data, cmodels, cdatas, prox = owner.model, owner.data, owner._cmodels, owner._cdatas, owner.prox
    q, v, zero, chol, rhs, rows = owner._q, owner._v, owner._zero, owner._chol, owner._plate_rhs, owner._plate_rows
    p0, p1, p2 = owner._plate.tolist()
    r0, r1, r2 = rows
    asm = owner._assembly

    def terms_at(x, xdot):
        asm.into(x, xdot, q, v)
        a = pin.constraintDynamics(model, data, q, v, zero, cmodels, cdatas, prox)
        a0, a1, a2 = a[p0], a[p1], a[p2]
        sol = chol.solve(rhs)
        i0, i1, i2 = sol[r0].tolist()
        i3, i4 = sol[r1, 1], sol[r1, 2]
        i5 = sol[r2, 2]
        ok, m, _ = _sym3.inv_sym3(i0, i1, i2, i3, i4, i5, 0.0)  # M⁻¹ is positive definite
        if not (ok and math.isfinite(a0 + a1 + a2)):
            _check_finite(np.array([math.nan]), x)
        ma, mb, mc, md, me, mf = m
        return m, (-(ma * a0 + mb * a1 + mc * a2), -(mb * a0 + md * a1 + me * a2), -(mc * a0 + me * a1 + mf * a2))

    return terms_at


def _generated_stepper(kernel: PlantKernel, h: float, substeps: int, robot):
    """A Stepper on the generated terms: one compiled call a step (r4pin.models.tree_dynamics.rk4_steps)."""
    table, p, index, friction = kernel.table, kernel.parameters, kernel.index, kernel.friction
    work, rk = np.empty((N_LEGS, legs.OUT_COLUMNS)), np.empty(integrators.work_size(6))
    tw = tree_dynamics.new_work(index.shape[0])
    step = tree_dynamics.rk4_steps

    def advance(x, v, tau):
        status, leg, x1, v1 = step(table, p, index, friction, x[0], x[1], x[2], v[0], v[1], v[2], tau[0], tau[1],
                                   tau[2], tau[3], h, substeps, work, rk, tw)
        if status != legs.OK:
            _raise_at(robot, status, rk[24:27], leg)
        return x1, v1

    return advance


def _generated_terms(kernel: PlantKernel, robot):
    """(x, v) ↦ (M as 6 numbers, c + g (3)) on the generated terms."""
    table, p, index = kernel.table, kernel.parameters, kernel.index
    work, tw = np.empty((N_LEGS, legs.OUT_COLUMNS)), tree_dynamics.new_work(index.shape[0])
    out = tw[5]

    def terms_at(x, xdot):
        status, leg = tree_dynamics.terms(table, p, index, x[0], x[1], x[2], xdot[0], xdot[1], xdot[2], work, tw)
        if status != legs.OK:
            _raise_at(robot, status, x, leg)
        m = out.tolist()
        return tuple(m[:6]), tuple(m[6:])

    return terms_at


def _raise_at(robot, status: int, x, leg: int):
    if status in (legs.NONFINITE, legs.PARALLEL):
        _check_finite(np.array([math.nan]), x)
    robot.raise_for(status, x, leg)


@njit(cache=True)
def rk4_stage(rk, stage, h, acc, plate, table, q_index, v_index, work, q, v):
    """Record the plate acceleration of stage − 1 (read from Pinocchio's ``acc`` at ``plate``) and
    assemble the tree at stage ``stage``'s state into q, v
    (r4pin.models.integrators, r4pin.models.tree); (status, leg)."""
    if stage > 0:
        k = np.empty(6)
        a0, a1, a2 = acc[plate[0]], acc[plate[1]], acc[plate[2]]
        if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
            return legs.NONFINITE, -1
        k[0], k[1], k[2], k[3], k[4], k[5] = rk[27], rk[28], rk[29], a0, a1, a2
        integrators.record(rk, 6, stage - 1, k)
    integrators.stage_state(rk, 6, stage, h)
    return tree.assemble(table, rk[24], rk[25], rk[26], rk[27], rk[28], rk[29], q_index, v_index, work, q, v)


@njit(cache=True)
def rk4_finish(rk, h, acc, plate):
    """Combine the stages with the last stage's plate acceleration: rk[:6] = (x, ẋ) after the step; status."""
    a0, a1, a2 = acc[plate[0]], acc[plate[1]], acc[plate[2]]
    if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
        return legs.NONFINITE
    k = np.empty(6)
    k[0], k[1], k[2], k[3], k[4], k[5] = rk[27], rk[28], rk[29], a0, a1, a2
    integrators.finish(rk, 6, h, k)
    return legs.OK


def _raise_stage(asm: TreeAssembly, status: int, rk: np.ndarray, leg: int):
    _raise_at(asm.legs, status, rk[24:27], leg)


def _check_finite(xddot: np.ndarray, x) -> None:
    if not np.isfinite(xddot).all():
        raise SingularityError(
            f"constraint dynamics returned a non-finite acceleration at x = {np.asarray(x)}: "
            "the KKT system is singular there", kind="parallel", measure=0.0)

