"""The four legs of the R4 at one plate state (:func:`point`) and at N states (:func:`batch`, and
:data:`BATCH`, one compiled kernel a level): the legs evaluated one after the other by
:func:`~r4pin.robot.leg_kernel.leg` and its stages, the first failing leg's status returned (kernels never
raise). In compiled code a constant level picks its kernel when the caller is typed, so a caller compiles that
level's kernel only.
"""

from __future__ import annotations

from numba import njit, types
from numba.extending import overload

from .leg_constants import IK, JACOBIAN, OK, RATES, TREE, TREE_ACCEL, TREE_TRIG, VELOCITY
from .leg_kernel import _leg_ik, _leg_jacobian, _leg_rates, _leg_tree_trig, leg

__all__ = ["point", "batch", "BATCH"]


# Every level's kernel is the four legs in a loop, evaluated one after the other with no early exit, the first
# failing leg's status kept (leg): the leg's stages are compiled once by numba and inlined by LLVM
# (forceinline: LLVM's alwaysinline), which unrolls the loop into one block whose four legs' independent
# arithmetic overlaps, the level a constant (docs/performance.md, "By module", has what each costs).
# None allocates or returns an array: compiled without numba's reference counting
# (r4pin.simulation.sampled_loop._samples).
@njit(cache=True, error_model="numpy", _nrt=False)
def _at_level(table, x0, x1, x2, v0, v1, v2, level, out):
    """Levels TREE and TREE_ACCEL (not hot: the public functions of r4pin.models.tree), the level read at run
    time."""
    first, leg_index = OK, -1
    for i in range(4):
        s = leg(table, i, x0, x1, x2, v0, v1, v2, level, out)
        if s != OK and first == OK:
            first, leg_index = s, i
    return first, leg_index


@njit(cache=True, error_model="numpy", _nrt=False)
def _at_ik(table, x0, x1, x2, out):
    first, leg_index = OK, -1
    for i in range(4):
        s = _leg_ik(table, i, x0, x1, x2, out)
        if s != OK and first == OK:
            first, leg_index = s, i
    return first, leg_index


@njit(cache=True, error_model="numpy", _nrt=False)
def _at_jacobian(table, x0, x1, x2, out):
    first, leg_index = OK, -1
    for i in range(4):
        s = _leg_jacobian(table, i, x0, x1, x2, out)
        if s != OK and first == OK:
            first, leg_index = s, i
    return first, leg_index


@njit(cache=True, error_model="numpy", _nrt=False)
def _at_tree_trig(table, x0, x1, x2, v0, v1, v2, out):
    first, leg_index = OK, -1
    for i in range(4):
        s = _leg_tree_trig(table, i, x0, x1, x2, v0, v1, v2, out)
        if s != OK and first == OK:
            first, leg_index = s, i
    return first, leg_index


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _four_rates(table, x0, x1, x2, v0, v1, v2, angle, out):
    first, leg_index = OK, -1
    for i in range(4):
        s = _leg_rates(table, i, x0, x1, x2, v0, v1, v2, angle, out)
        if s != OK and first == OK:
            first, leg_index = s, i
    return first, leg_index


@njit(cache=True, error_model="numpy", _nrt=False)
def _at_rates(table, x0, x1, x2, v0, v1, v2, out):
    return _four_rates(table, x0, x1, x2, v0, v1, v2, False, out)


@njit(cache=True, error_model="numpy", _nrt=False)
def _at_velocity(table, x0, x1, x2, v0, v1, v2, out):
    return _four_rates(table, x0, x1, x2, v0, v1, v2, True, out)


def point(table, x0, x1, x2, v0, v1, v2, level, out):
    """All four legs at one plate state into ``out`` (4, OUT_COLUMNS): (status, first failing leg).

    Levels IK, JACOBIAN, VELOCITY, RATES and TREE_TRIG run kernels of their own, TREE and TREE_ACCEL one kernel
    taking the level. In compiled code a level that is a constant (``legs.RATES``) picks its kernel when the
    caller compiles (:func:`_point_typed`): the caller compiles and calls that kernel only; a level known at run
    time only dispatches among all of them. The kernels are called, not inlined into their callers (four legs
    inlined at each of the hot path's calls would multiply the first-use compilation: docs/performance.md)."""
    if level == RATES:
        return _at_rates(table, x0, x1, x2, v0, v1, v2, out)
    if level == VELOCITY:
        return _at_velocity(table, x0, x1, x2, v0, v1, v2, out)
    if level == IK:
        return _at_ik(table, x0, x1, x2, out)
    if level == TREE_TRIG:
        return _at_tree_trig(table, x0, x1, x2, v0, v1, v2, out)
    if level == JACOBIAN:
        return _at_jacobian(table, x0, x1, x2, out)
    return _at_level(table, x0, x1, x2, v0, v1, v2, level, out)


@overload(point, prefer_literal=True, inline="always")
def _point_typed(table, x0, x1, x2, v0, v1, v2, level, out):
    """:func:`point` in compiled code: a constant level's kernel chosen when the caller is typed."""
    kernels = {RATES: _at_rates, VELOCITY: _at_velocity, TREE_TRIG: _at_tree_trig}
    if isinstance(level, types.IntegerLiteral):
        found = level.literal_value
        if found in kernels:
            kernel = kernels[found]
            return lambda table, x0, x1, x2, v0, v1, v2, level, out: kernel(table, x0, x1, x2, v0, v1, v2, out)
        if found == IK:
            return lambda table, x0, x1, x2, v0, v1, v2, level, out: _at_ik(table, x0, x1, x2, out)
        if found == JACOBIAN:
            return lambda table, x0, x1, x2, v0, v1, v2, level, out: _at_jacobian(table, x0, x1, x2, out)
        return lambda table, x0, x1, x2, v0, v1, v2, level, out: _at_level(table, x0, x1, x2, v0, v1, v2, found,
                                                                              out)
    return point


@njit(cache=True, inline="always")
def batch(table, x, v, level, out):
    """:func:`point` at N plate states x, v (N, 3) into ``out`` (N, 4, OUT_COLUMNS) (v unread below
    level VELOCITY and may then be x): (status, first failing sample, its failing leg). Inlined into one
    kernel per level (:data:`BATCH`), so that a level's call compiles that level's kernel only."""
    for n in range(x.shape[0]):
        status, i = point(table, x[n, 0], x[n, 1], x[n, 2], v[n, 0], v[n, 1], v[n, 2], level, out[n])
        if status != OK:
            return status, n, i
    return OK, -1, -1


@njit(cache=True)
def _batch_ik(table, x, v, out):
    return batch(table, x, v, IK, out)


@njit(cache=True)
def _batch_jacobian(table, x, v, out):
    return batch(table, x, v, JACOBIAN, out)


@njit(cache=True)
def _batch_velocity(table, x, v, out):
    return batch(table, x, v, VELOCITY, out)


@njit(cache=True)
def _batch_rates(table, x, v, out):
    return batch(table, x, v, RATES, out)


@njit(cache=True)
def _batch_tree(table, x, v, out):
    return batch(table, x, v, TREE, out)


@njit(cache=True)
def _batch_tree_accel(table, x, v, out):
    return batch(table, x, v, TREE_ACCEL, out)


@njit(cache=True)
def _batch_tree_trig(table, x, v, out):
    return batch(table, x, v, TREE_TRIG, out)


#: :func:`batch` of each level, a kernel apiece: (table, x, v, out) -> (status, failing sample, its leg)
BATCH = {IK: _batch_ik, JACOBIAN: _batch_jacobian, VELOCITY: _batch_velocity, RATES: _batch_rates, TREE: _batch_tree,
         TREE_ACCEL: _batch_tree_accel, TREE_TRIG: _batch_tree_trig}
