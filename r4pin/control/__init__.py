"""Controllers of the R4: one protocol, one module per family (docs/model.md §3).

- :class:`Controller` (base): ``reset()``, ``compute(t, q_measured, reference) -> Γ``.
- :class:`DualSpace` (paper eq. 6) and :class:`CartesianPID` (eq. 6 without feedforward).
- :class:`JointPID`: a PID per motor, the scheme the paper's Fig. 4 warns against.
- :class:`ComputedTorque`: Cartesian computed torque on any task-space model.

Torque saturation at ±Γmax is the simulator's job, not the controllers'.
"""

from .base import Controller, JointReference, PlateEstimate, check_gain
from .computed_torque import ComputedTorque
from .dual_space import CartesianPID, DualSpace
from .joint_pid import JointPID, joint_gain_factors

__all__ = [
    "Controller",
    "PlateEstimate",
    "JointReference",
    "check_gain",
    "CartesianPID",
    "DualSpace",
    "JointPID",
    "joint_gain_factors",
    "ComputedTorque",
]
