"""The kernels that run a controller's compiled blocks from Python: the checked call of
:meth:`~r4pin.control.base.Controller.compute` (one sample of the law, its arguments and its torque checked
finite, the state restored on any failure; compiled for its one signature, other argument types refused by
numba's dispatcher), the estimate of :meth:`~r4pin.control.base.Controller.measure` and the split of
:meth:`~r4pin.control.base.Controller.distribute`. Where a sample failed is told by the status and the
constants below (:data:`ARGUMENTS`, :data:`OUTPUT`, :data:`ARGUMENT`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import config, njit
from numba import types as nbt

from ..robot import legs
from ..robot.params import N_LEGS, R4Params
from . import blocks
from . import laws as L
from . import state as S
from .blocks import MEASURED

__all__ = ["bad_input", "all_finite", "ARGUMENTS", "ARGUMENT_LENGTHS", "OUTPUT", "ARGUMENT"]


#: the arguments of compute() in the order the checked call names them (the ``leg`` of a NONFINITE status)
ARGUMENTS = ("q_measured", "reference.position", "reference.velocity", "reference.acceleration")
#: and their lengths
ARGUMENT_LENGTHS = (N_LEGS, 3, 3, 3)
#: the ``leg`` of a NONFINITE status when the inputs were finite but the torque is not (it overflowed)
OUTPUT = -1
#: the ``side`` of a NONFINITE status for an argument of compute() (its index in ARGUMENTS is the ``leg``)
ARGUMENT = 2


def _refused_types(exc: Exception) -> bool:
    """Whether numba's dispatcher refused the argument types (not an exception raised inside the law)."""
    text = str(exc)
    return text.startswith(("No matching definition", "cannot determine Numba type", "Cannot determine Numba type"))


@njit(cache=True)
def bad_input(q, xd, vd, ad):
    """The index (in :data:`ARGUMENTS`) of the first of compute()'s arrays of the wrong length (4 for q,
    3 for the others) or holding NaN or ±inf, or −1."""
    if len(q) != 4:
        return 0
    if len(xd) != 3:
        return 1
    if len(vd) != 3:
        return 2
    if len(ad) != 3:
        return 3
    for i in range(4):
        if not math.isfinite(q[i]):
            return 0
    for i in range(3):
        if not math.isfinite(xd[i]):
            return 1
    for i in range(3):
        if not math.isfinite(vd[i]):
            return 2
    for i in range(3):
        if not math.isfinite(ad[i]):
            return 3
    return -1


@njit(cache=True, _nrt=False)
def all_finite(tau):
    """True if every entry of ``tau`` is finite."""
    for i in range(tau.shape[0]):
        if not math.isfinite(tau[i]):
            return False
    return True


@njit(cache=True, _nrt=False)
def _checked(c_address, jit_address, t, q, xd, vd, ad, gains, memory, tau, backup, robot, table, parameters, index,
             friction, state, work, t0, t1, t2, t3, t4, t5, distribution, scalars):
    """One sample of ``law`` as compute() runs it (the context given as laws.flat_context's arrays): the status;
    Γ in ``tau`` and where it failed in the context (blocks.fail). A non-finite argument gives status NONFINITE
    and its index in ARGUMENTS as the leg (side ARGUMENT); a non-finite Γ gives NONFINITE, leg OUTPUT; on any
    status other than OK the state and the memory are as they were before the sample (restored from
    ``backup``). The law is the one at ``c_address``, ``jit_address`` (r4pin.control.laws.CompiledLaw)."""
    law = L.law_function(c_address, jit_address)
    ctx = L.context_of(robot, table, parameters, index, friction, state, work, t0, t1, t2, t3, t4, t5, distribution,
                       scalars)
    bad = bad_input(q, xd, vd, ad)
    if bad >= 0:
        return blocks.fail(ctx, legs.NONFINITE, bad, ARGUMENT, 0.0, 0.0, 0.0)
    n = state.shape[0]
    for i in range(n):
        backup[i] = state[i]
    for i in range(memory.shape[0]):
        backup[n + i] = memory[i]
    L.begin_sample(ctx, tau, _NO_JOINTS_ARRAY, 0)
    status = law(t, q, xd, vd, ad, gains, memory, ctx, tau)
    if status == legs.OK and not all_finite(tau):
        notes = ctx.work[L.OWN, L.NOTES]
        status = blocks.fail(ctx, legs.NONFINITE, OUTPUT, MEASURED, notes[L.NOTE_X], notes[L.NOTE_X + 1],
                             notes[L.NOTE_X + 2])
    if status != legs.OK:
        for i in range(n):
            state[i] = backup[i]
        for i in range(memory.shape[0]):
            memory[i] = backup[n + i]
    return status


_NO_JOINTS_ARRAY = np.zeros((0, N_LEGS, legs.JOINT_COLUMNS))
_CHECKED: list = []


def _compile_checked():
    """:func:`_checked` compiled for its one signature (at its first call in a process; numba's cache keeps it)
    and closed to any other: arguments of other types (a list, a 2-D array) are refused by numba's dispatcher in
    C (TypeError), then converted or refused with a typed error by compute()."""
    if not config.DISABLE_JIT:
        from numba import typeof

        from ..robot.legs import leg_table

        ctx = L.new_context(leg_table(R4Params()), None, np.zeros(S.SIZE), np.zeros(L.DISTRIBUTION_SIZE), 1e-4, 0.0)
        v, i64 = nbt.float64[::1], nbt.int64
        _checked.compile((i64, i64, nbt.float64, v, v, v, v, v, v, v, v,
                          *(typeof(a) for a in L.flat_context(ctx))))
        _checked.disable_compile()
    _CHECKED.append(_checked)
    return _checked


@njit(cache=True)
def _measure(q, robot, state, work, ts, out):
    """blocks.estimate for Controller.measure (a sample of its own): the status; x_m (3), Jm (4, 3) row by row,
    H (3, 4) row by row and ẋ_m (3) into ``out`` (30,). NONFINITE (leg −1) for a reading that is not finite."""
    for i in range(4):
        if not math.isfinite(q[i]):
            return blocks._failed(work, legs.NONFINITE, 0, ARGUMENT, 0.0, 0.0, 0.0)
    work[L.OWN, L.NOTES, L.ESTIMATED] = 0.0
    status, x, v = blocks.estimate_in(robot, state, work, ts, q)
    rows, notes, k = work[L.EST_LEGS], work[L.OWN, L.NOTES], L.NOTE_NINV
    n = ((notes[k], notes[k + 1], notes[k + 2]), (notes[k + 1], notes[k + 3], notes[k + 4]),
         (notes[k + 2], notes[k + 4], notes[k + 5]))
    for j in range(3):
        out[j], out[27 + j] = x[j], v[j]
    for i in range(4):
        for j in range(3):
            out[3 + 3 * i + j] = rows[i, legs.JX + j]
    for r in range(3):
        for i in range(4):
            out[15 + 4 * r + i] = n[r][0] * rows[i, legs.JX] + n[r][1] * rows[i, legs.JY] + n[r][2] * rows[i, legs.JZ]
    return status


@njit(cache=True)
def _distribute(t, f, tau, backup, work, state, distribution, preload):
    """blocks.distribute for Controller.distribute: False (the state as it was) if Γ is not finite."""
    n = state.shape[0]
    for i in range(n):
        backup[i] = state[i]
    blocks.distribute_in(work, state, distribution, preload, t, f, tau)
    if all_finite(tau):
        return True
    for i in range(n):
        state[i] = backup[i]
    return False
