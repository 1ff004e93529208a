"""What a controller hands out, as named tuples: :class:`ControllerKernel` (its compiled law, parameters, own
state and blocks' context, as a compiled run takes them), :class:`PlateEstimate` (x_m, Jm, H and ẋ_m at one
sample, from :meth:`~r4pin.control.base.Controller.measure`) and :class:`JointReference` (q_d, q̇_d, q̈_d and Jm
at x_d, from :meth:`~r4pin.control.base.Controller.joint_reference`). :mod:`.base` exports them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import laws as L

__all__ = ["ControllerKernel", "PlateEstimate", "JointReference"]


class ControllerKernel(NamedTuple):
    """What a compiled run needs of a controller (see r4pin.simulation.sampled_loop).

    Attributes:
        law: the compiled law (r4pin.control.laws.compile_law).
        gains: (n,) its parameters (``law_gains()``).
        memory: (m,) its own state, updated in place by the run (the controller's :attr:`Controller.memory`).
        context: the blocks' context (r4pin.control.laws.LawContext; its state is the controller's
            :attr:`Controller.state`, updated in place).
        reads_joint_reference: the run may hand the law the pre-run check's joint reference.
        name: the law's ``module:qualname``.
    """

    law: object
    gains: np.ndarray
    memory: np.ndarray
    context: L.LawContext
    reads_joint_reference: bool
    name: str


class PlateEstimate(NamedTuple):
    """What the controller knows of the plate at one sample (nominal geometry).

    Attributes:
        x: (3,) x_m = FK(q_m) [m], least squares over the four encoders.
        jm: (4, 3) inverse Jacobian Jm(x_m) [rad/m].
        h: (3, 4) H = Jm⁺ at x_m [m/rad] (eq. 3).
        xdot: (3,) ẋ_m = (x_m,k − x_m,k−1)/Ts [m/s], the backward difference (zero at the first sample).
    """

    x: np.ndarray
    jm: np.ndarray
    h: np.ndarray
    xdot: np.ndarray


class JointReference(NamedTuple):
    """The reference mapped to joint space at one sample (nominal geometry).

    Attributes:
        q: (4,) q_d = IK(x_d) [rad].
        qdot: (4,) q̇_d = Jm(x_d)·ẋ_d [rad/s].
        qddot: (4,) q̈_d = Jm(x_d)·ẍ_d + J̇m(x_d)·ẋ_d [rad/s²], exact at t_k.
        jm: (4, 3) Jm(x_d) [rad/m].
    """

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    jm: np.ndarray
