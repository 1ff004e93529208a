"""The legs' numbers: the singularity tolerances, the kernels' statuses and evaluation levels, the column
layouts of the constant table and of what a kernel writes, and the per-leg geometry with its constant table
(:func:`leg_table`, one row a leg, built once per :class:`~r4pin.robot.params.R4Params`). Every leg kernel
(:mod:`.leg_kernel`, :mod:`.leg_batch`, :mod:`.leg_forward`) and every reader of their output indexes by these
names; :mod:`.legs` exports them all.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # (annotations only: the parameters module imports the legs)
    from .params import R4Params

__all__ = ["LegGeometry", "leg_geometry", "leg_table", "N_LEGS", "SERIAL_SINGULARITY_TOLERANCE",
           "PARALLEL_SINGULARITY_TOLERANCE", "INVERSE_LIMIT", "OK", "UNREACHABLE", "SERIAL", "PARALLEL", "MIRRORED",
           "NONFINITE", "IK", "JACOBIAN", "VELOCITY", "TREE", "TREE_ACCEL", "TREE_TRIG", "RATES"]

#: Number of legs (actuators) n; the plate has m = 3 translational DoF.
N_LEGS = 4

#: A leg is serially singular when |sin| of the angle between its forearm and
#: its elbow's direction of motion falls below this: its joint rate per unit
#: plate velocity then exceeds 1/(tolerance·li) = 5000 rad/m.
SERIAL_SINGULARITY_TOLERANCE = 1e-3

#: Jm is parallel-singular (the plate loses stiffness in some direction) when
#: det(JmᵀJm)/(trace(JmᵀJm)/3)³ — about (σ_min/σ_max)² for a well-spread
#: spectrum — falls below this squared. The same test guards every 3×3
#: normal-equation solve (forward kinematics, H = Jm⁺).
PARALLEL_SINGULARITY_TOLERANCE = 1e-6

#: det/(trace/3)³ threshold of the 3×3 inverses (r4pin._sym3.inv_sym3)
INVERSE_LIMIT = PARALLEL_SINGULARITY_TOLERANCE**2

# ---------------------------------------------------------------- statuses (kernels never raise)
OK = 0  # success
UNREACHABLE = 1  # a leg cannot reach
SERIAL = 2  # a serial singularity
PARALLEL = 3  # a parallel singularity
MIRRORED = 4  # the mirrored assembly only
NONFINITE = 5  # a non-finite number

# ---------------------------------------------------------------- evaluation levels
IK = 0
JACOBIAN = 1
VELOCITY = 2
TREE = 3
TREE_ACCEL = 4
#: VELOCITY's quantities without the joint angle q (Q not written): what the simplified dynamics need
RATES = 5
#: TREE_ACCEL's quantities without the angles q, θ1, θ2 (Q, SWING, TILT not written; their cosines and sines are)
TREE_TRIG = 6

# ---------------------------------------------------------------- the constant table, one row a leg
# u, t (their x, y: both lie in the base plane), o = rtp·u − A (so p = x + o), li, Li, li², Li², 1/(2·li),
# the serial threshold tol·Li·li, the shoulder A, 1/Li, 1/(li·Li)
UX, UY, TX, TY, OX, OY, OZ, ARM, FOREARM, ARM2, FOREARM2, HALF_INV_ARM, SERIAL_LIMIT, AX, AY, AZ = range(16)
INV_FOREARM, INV_ARM_FOREARM = 16, 17
TABLE_COLUMNS = 18

# ---------------------------------------------------------------- what leg() writes, one row a leg
# q, the row of Jm, q̇, J̇m·ẋ, swing and tilt angles, their rates, their accelerations at ẍ = 0,
# and their rows of the velocity basis (∂θ/∂x); then two diagnostics, written before the checks that use
# them: the forearm's z component d·ẑ [m] (MIRRORED when ≥ 0) and |d·s|/(li·Li) (SERIAL when small);
# then (cos, sin) of q, of the swing and of the tilt (level TREE on)
Q, JX, JY, JZ, QD, JD, SWING, TILT, SWING_D, TILT_D, SWING_A0, TILT_A0 = range(12)
SWING_S, TILT_S = 12, 15  # three numbers each
HEIGHT, TRANSMISSION = 18, 19
Q_CS, SWING_CS, TILT_CS = 20, 22, 24  # two numbers each: cosine, sine
OUT_COLUMNS = 26
#: the first columns, level VELOCITY's quantities (q, the row of Jm, q̇, J̇m·ẋ): a law's joint reference at x_d
JOINT_COLUMNS = JD + 1

# ---------------------------------------------------------------- forward()'s work, one row a leg
# the sphere centre D_i and radius Li, then the residual r_i at the result
RESIDUAL = 4
FORWARD_COLUMNS = 5


@dataclass(frozen=True)
class LegGeometry:
    """Per-leg geometric quantities, stacked over the four legs (base frame).

    Attributes:
        u: (4, 3) radial unit vectors u_i.
        t: (4, 3) actuator axes t_i = ẑ × u_i.
        shoulders: (4, 3) shoulder points A_i [m].
        arm_lengths: (4,) li [m].
        forearm_lengths: (4,) Li [m].
        plate_offsets: (4, 3) rtp·u_i, attachment points relative to x [m].
    """

    u: np.ndarray
    t: np.ndarray
    shoulders: np.ndarray
    arm_lengths: np.ndarray
    forearm_lengths: np.ndarray
    plate_offsets: np.ndarray


@lru_cache(maxsize=64)
def leg_geometry(params: R4Params) -> LegGeometry:
    """The per-leg arrays of ``params`` (cached; arrays are read-only)."""
    alpha = np.array(params.leg_azimuths)
    u = np.stack([np.cos(alpha), np.sin(alpha), np.zeros(N_LEGS)], axis=1)
    t = np.cross([0.0, 0.0, 1.0], u)
    shoulders = params.base_radius * u + np.array(params.leg_shoulder_errors, dtype=float)
    arms = params.arm_length + np.array(params.leg_arm_length_errors, dtype=float)
    forearms = np.full(N_LEGS, params.forearm_length)
    plate = params.plate_radius * u
    geo = LegGeometry(u, t, shoulders, arms, forearms, plate)
    for a in (u, t, shoulders, arms, forearms, plate):
        a.setflags(write=False)
    return geo


@lru_cache(maxsize=64)
def leg_table(params: R4Params) -> np.ndarray:
    """The (4, TABLE_COLUMNS) constant table of :func:`leg` for ``params`` (cached, read-only)."""
    g = leg_geometry(params)
    table = np.empty((N_LEGS, TABLE_COLUMNS))
    for i in range(N_LEGS):
        li, Li = float(g.arm_lengths[i]), float(g.forearm_lengths[i])
        o = g.plate_offsets[i] - g.shoulders[i]
        table[i] = (g.u[i, 0], g.u[i, 1], g.t[i, 0], g.t[i, 1], o[0], o[1], o[2], li, Li, li * li, Li * Li,
                    1.0 / (2.0 * li), SERIAL_SINGULARITY_TOLERANCE * Li * li, *g.shoulders[i], 1.0 / Li,
                    1.0 / (li * Li))
    table.setflags(write=False)
    return table
