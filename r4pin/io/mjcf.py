"""MJCF (MuJoCo) export of the R4: the same mechanism as ClosedLoopModel. The description written as plain
XML from :class:`r4pin.R4Params`, with the choices a rigid-body model does not have to make (thin-rod axial
inertia, soft closures, integrator), is :mod:`.mjcf_writer` (:func:`mjcf_string`, :func:`write_mjcf`); the R4
loaded into MuJoCo with the closed-loop model's states mapped by joint name is :mod:`.mujoco_r4`
(:class:`MujocoR4`). This module exports both.
"""

from __future__ import annotations

from .mjcf_writer import (
    AXIAL_INERTIA_RATIO,
    CLOSURE_IMPEDANCE,
    INTEGRATORS,
    mjcf_string,
    mujoco_joint_names,
    write_mjcf,
)
from .mujoco_r4 import (
    INSTALL_HINT,
    MIN_MUJOCO_VERSION,
    MujocoR4,
    MujocoUnavailableError,
    full_mass_matrix,
    joint_index_map,
    require_mujoco,
    tree_state_to_mujoco,
)

__all__ = [
    "INSTALL_HINT",
    "MIN_MUJOCO_VERSION",
    "MujocoUnavailableError",
    "AXIAL_INERTIA_RATIO",
    "CLOSURE_IMPEDANCE",
    "INTEGRATORS",
    "mjcf_string",
    "write_mjcf",
    "mujoco_joint_names",
    "require_mujoco",
    "joint_index_map",
    "tree_state_to_mujoco",
    "full_mass_matrix",
    "MujocoR4",
]
