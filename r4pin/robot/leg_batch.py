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


@njit(cache=True, inline="always")
def _first_failing(s0, s1, s2, s3):
    """(status, leg) of the first of four legs' statuses that is not OK; (OK, −1) if none."""
    if s0 != OK:
        return s0, 0
    if s1 != OK:
        return s1, 1
    if s2 != OK:
        return s2, 2
    if s3 != OK:
        return s3, 3
    return OK, -1


# The four legs evaluated one after the other with no early exit, their statuses looked at after (leg): their
# independent arithmetic overlaps. The hot levels have kernels of their own, the level a constant: one
# branch-free block (docs/performance.md, "By module", has what each costs).
# None allocates or returns an array: compiled without numba's reference counting
# (r4pin.simulation.sampled_loop._samples).
@njit(cache=True, error_model="numpy", _nrt=False)
def _at_level(table, x0, x1, x2, v0, v1, v2, level, out):
    """Levels TREE and TREE_ACCEL (not hot: the public functions of r4pin.models.tree): the legs in a loop, as
    :func:`_at_jacobian`."""
    first, leg_index = OK, -1
    for i in range(4):
        s = leg(table, i, x0, x1, x2, v0, v1, v2, level, out)
        if s != OK and first == OK:
            first, leg_index = s, i
    return first, leg_index


@njit(cache=True, error_model="numpy", _nrt=False)
def _at_ik(table, x0, x1, x2, out):
    s0 = _leg_ik(table, 0, x0, x1, x2, out)
    s1 = _leg_ik(table, 1, x0, x1, x2, out)
    s2 = _leg_ik(table, 2, x0, x1, x2, out)
    s3 = _leg_ik(table, 3, x0, x1, x2, out)
    return _first_failing(s0, s1, s2, s3)


# Not a hot level (the Jacobian of the public functions and of a robot's check): the legs in a loop, the leg's code
# compiled once rather than four times (RATES and VELOCITY keep the four written out; docs/performance.md,
# "By module", has what each costs)
@njit(cache=True, error_model="numpy", _nrt=False)
def _at_jacobian(table, x0, x1, x2, out):
    first, leg_index = OK, -1
    for i in range(4):
        s = _leg_jacobian(table, i, x0, x1, x2, out)
        if s != OK and first == OK:
            first, leg_index = s, i
    return first, leg_index


# The legs in a loop: the leg is long enough that the CPU overlaps the iterations as it would four written-out
# legs, and its code is compiled once rather than four times (docs/performance.md, "By module")
@njit(cache=True, error_model="numpy", _nrt=False)
def _at_tree_trig(table, x0, x1, x2, v0, v1, v2, out):
    first, leg_index = OK, -1
    for i in range(4):
        s = _leg_tree_trig(table, i, x0, x1, x2, v0, v1, v2, out)
        if s != OK and first == OK:
            first, leg_index = s, i
    return first, leg_index


@njit(cache=True, error_model="numpy", inline="always")
def _four_rates(table, x0, x1, x2, v0, v1, v2, angle, out):
    s0 = _leg_rates(table, 0, x0, x1, x2, v0, v1, v2, angle, out)
    s1 = _leg_rates(table, 1, x0, x1, x2, v0, v1, v2, angle, out)
    s2 = _leg_rates(table, 2, x0, x1, x2, v0, v1, v2, angle, out)
    s3 = _leg_rates(table, 3, x0, x1, x2, v0, v1, v2, angle, out)
    return _first_failing(s0, s1, s2, s3)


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
    time only dispatches among all of them. The kernels are not inlined (four inlined legs at each of the hot
    path's calls would multiply the first-use compilation: docs/performance.md)."""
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
