"""The legs of the R4: the four legs of one robot as a Python object (:class:`Legs`: its constant table, batched
evaluation, and the typed error of a kernel's status) and the parallel-singularity test of Jm. Every formula of a
leg is in :mod:`.leg_kernel` (one leg, level by level), the four legs at a state in :mod:`.leg_batch`, forward
kinematics from joint readings in :mod:`.leg_forward`, the tolerances, statuses, levels and column layouts in
:mod:`.leg_constants`; this module exports them all, and everything public in :mod:`r4pin.robot.kinematics`, the
controllers, the simplified model and the closed-loop tree assembly evaluates legs through them.
:meth:`Legs.raise_for` is the one place that turns a status into the typed error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from .. import _sym3
from ..errors import SingularityError, UnreachableError

# the leg modules' names, read through this one too (legs.point, legs.JX, legs.forward, ...)
from .leg_batch import BATCH, batch, point  # noqa: F401
from .leg_constants import (  # noqa: F401
    ARM,
    ARM2,
    AX,
    AY,
    AZ,
    FOREARM,
    FOREARM2,
    FORWARD_COLUMNS,
    HALF_INV_ARM,
    HEIGHT,
    IK,
    INV_ARM_FOREARM,
    INV_FOREARM,
    INVERSE_LIMIT,
    JACOBIAN,
    JD,
    JOINT_COLUMNS,
    JX,
    JY,
    JZ,
    MIRRORED,
    N_LEGS,
    NONFINITE,
    OK,
    OUT_COLUMNS,
    OX,
    OY,
    OZ,
    PARALLEL,
    PARALLEL_SINGULARITY_TOLERANCE,
    Q_CS,
    QD,
    RATES,
    RESIDUAL,
    SERIAL,
    SERIAL_LIMIT,
    SERIAL_SINGULARITY_TOLERANCE,
    SWING,
    SWING_A0,
    SWING_CS,
    SWING_D,
    SWING_S,
    TABLE_COLUMNS,
    TILT,
    TILT_A0,
    TILT_CS,
    TILT_D,
    TILT_S,
    TRANSMISSION,
    TREE,
    TREE_ACCEL,
    TREE_TRIG,
    TX,
    TY,
    UNREACHABLE,
    UX,
    UY,
    VELOCITY,
    LegGeometry,
    Q,
    leg_geometry,
    leg_table,
)
from .leg_forward import arm, forward  # noqa: F401
from .leg_kernel import leg

if TYPE_CHECKING:  # (annotations only: the parameters module imports this one)
    from .params import R4Params

__all__ = [
    "LegGeometry",
    "leg_geometry",
    "leg_table",
    "Legs",
    "raise_parallel",
    "check_parallel",
    "per_jacobian",
    "N_LEGS",
    "SERIAL_SINGULARITY_TOLERANCE",
    "PARALLEL_SINGULARITY_TOLERANCE",
    "INVERSE_LIMIT",
    "OK",
    "UNREACHABLE",
    "SERIAL",
    "PARALLEL",
    "MIRRORED",
    "NONFINITE",
    "IK",
    "JACOBIAN",
    "VELOCITY",
    "TREE",
    "TREE_ACCEL",
    "TREE_TRIG",
    "RATES",
]


class Legs:
    """The four legs of one robot: its constant table, batched evaluation, and typed errors.

    Args:
        params: the robot (its per-leg geometric errors, if any, included).
    """

    __slots__ = ("params", "table")

    def __init__(self, params: R4Params):
        self.params = params
        self.table = leg_table(params)

    def evaluate(self, x: np.ndarray, v: np.ndarray | None = None, level: int = TREE) -> np.ndarray:
        """Every leg at plate states x (and velocities v), (..., 3) float arrays already validated:
        (..., 4, OUT_COLUMNS). Raises the typed error of the first failing state."""
        flat = np.ascontiguousarray(x, dtype=float).reshape(-1, 3)
        vel = flat if v is None else np.ascontiguousarray(np.broadcast_to(v, x.shape), dtype=float).reshape(-1, 3)
        out = np.empty((flat.shape[0], N_LEGS, OUT_COLUMNS))
        status, sample, i = BATCH[level](self.table, flat, vel, out)
        if status != OK:
            where = f" (sample {tuple(int(k) for k in np.unravel_index(sample, x.shape[:-1]))})" if x.ndim > 1 else ""
            self.raise_for(status, flat[sample], i, where)
        return out.reshape(x.shape[:-1] + (N_LEGS, OUT_COLUMNS))

    def raise_for(self, status: int, x, leg_index: int, where: str = ""):
        """Raise the typed error of a status returned by a kernel at plate position x [m].

        ``leg_index`` is the leg that failed (for UNREACHABLE the leg that misses
        by the most is named instead); ``where`` is said after the position
        (e.g. " (sample (3,))").
        """
        x = np.asarray(x, dtype=float)[:3]
        xs = "(" + ", ".join(f"{v:.4g}" for v in x) + ")"
        g = leg_geometry(self.params)
        p = x + g.plate_offsets - g.shoulders
        a, b, c = np.einsum("ij,ij->i", p, g.u), np.einsum("ij,ij->i", p, g.t), p[:, 2]
        li, Li = g.arm_lengths, g.forearm_lengths
        if status == UNREACHABLE:
            radial = np.hypot(a, c)
            d_min, d_max = np.hypot(b, radial - li), np.hypot(b, radial + li)  # nearest, farthest elbow
            miss = np.maximum(d_min - Li, Li - d_max)
            k = int(np.argmax(miss))
            if d_min[k] > Li[k]:
                short = float(d_min[k] - Li[k])
                msg = (f"leg {k} cannot reach x = {xs} m{where}: the attachment point is {d_min[k]:.4f} m from the "
                       f"nearest elbow position, {short * 1e3:.2f} mm more than the forearm length {Li[k]:.4f} m")
            else:
                short = float(d_max[k] - Li[k])
                msg = (f"leg {k} cannot reach x = {xs} m{where}: the attachment point is at most {d_max[k]:.4f} m "
                       f"from the elbow circle, {-short * 1e3:.2f} mm less than the forearm length {Li[k]:.4f} m "
                       "(too close to the base)")
            raise UnreachableError(msg, leg=k, shortfall=short)
        rows = np.zeros((N_LEGS, OUT_COLUMNS))
        row = rows[leg_index] if 0 <= leg_index < N_LEGS else rows[0]
        if status in (MIRRORED, SERIAL):  # the diagnostics the kernel wrote before refusing
            leg(self.table, leg_index, x[0], x[1], x[2], 0.0, 0.0, 0.0, JACOBIAN, rows)
        if status == MIRRORED:
            height = float(row[HEIGHT])
            raise UnreachableError(
                f"leg {leg_index} cannot reach x = {xs} m{where} in r4pin's assembly: its plate attachment would be "
                f"{height * 1e3:.2f} mm above that leg's elbow (the mirrored assembly, plate above the elbows, "
                "is outside the workspace r4pin models)", leg=leg_index, shortfall=height)
        if status == SERIAL:
            m = float(row[TRANSMISSION])
            raise SingularityError(
                f"leg {leg_index} is serially singular at x = {xs} m{where} (arm and forearm aligned): sin of the "
                f"transmission angle {m:.2e} < {SERIAL_SINGULARITY_TOLERANCE:.0e}", kind="serial", measure=m)
        if status == PARALLEL:
            raise_parallel(0.0, f" at x = {xs} m{where}")
        raise SingularityError(f"the legs cannot be evaluated at x = {xs} m{where} (status {status})",
                               kind="parallel", measure=0.0)


def raise_parallel(measure: float, where: str = ""):
    """Raise the parallel-singularity error: JmᵀJm (or a normal matrix) failed the inverse test."""
    raise SingularityError(
        f"inverse Jacobian lost rank (parallel singularity){where}: det(JmᵀJm)/(trace/3)³ = {measure:.2e} "
        f"< {INVERSE_LIMIT:.0e}", kind="parallel", measure=float(measure))


def check_parallel(jm: np.ndarray) -> None:
    """Raise SingularityError if any Jm (..., 4, 3) has lost rank (the test of :func:`r4pin.pseudo_inverse`)."""
    flat = np.ascontiguousarray(jm).reshape(-1, N_LEGS, 3)
    bad, measure = parallel_measures(flat, INVERSE_LIMIT)
    if bad >= 0:
        raise_parallel(measure)


CHECK, PSEUDO_INVERSE, NULL_VECTOR = 0, 1, 2


@njit(cache=True)
def per_jacobian(jm, limit, what, out):
    """For each Jm (N, 4, 3): check that JmᵀJm passes the inverse test and, by ``what``, write
    H = (JmᵀJm)⁻¹·Jmᵀ (out (N, 3, 4)) or the unit null vector of Jmᵀ (out (N, 1, 4)).
    Returns (first failing index or −1, its det/(trace/3)³)."""
    for n in range(jm.shape[0]):
        a, b, c, d, e, f = _sym3.normal_matrix(jm[n])
        ok, m, measure = _sym3.inv_sym3(a, b, c, d, e, f, limit)
        if not ok:
            return n, measure
        if what == PSEUDO_INVERSE:
            for i in range(4):
                out[n, 0, i], out[n, 1, i], out[n, 2, i] = _sym3.sym_mul(m, jm[n, i, 0], jm[n, i, 1], jm[n, i, 2])
        elif what == NULL_VECTOR:
            out[n, 0, 0], out[n, 0, 1], out[n, 0, 2], out[n, 0, 3] = _sym3.null_vector(jm[n])
    return -1, 1.0


def parallel_measures(jm, limit):
    """(first index whose JmᵀJm fails the inverse test or −1, its measure) for Jm (N, 4, 3)."""
    return per_jacobian(jm, limit, CHECK, np.empty((0, 3, N_LEGS)))
