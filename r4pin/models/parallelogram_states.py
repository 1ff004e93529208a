"""The parallelogram model's states and results: the plate's 6-D state (:class:`PlateState`, with the
rotation-vector kinematics φ̇ = J_l(φ)⁻¹·ω of :func:`left_jacobian_inverse`), a tree state of the 26-DoF tree
with its closure residuals (:class:`ParallelogramTreeState`) and everything one constraint-dynamics solve
produced (:class:`ParallelogramSolution`). :mod:`.parallelogram` exports them.

Coordinates. The plate state is (p, φ, ṗ, ω) (:class:`PlateState`): the
position of the plate centre p, the rotation vector φ (R = exp(φ̂)), and the
linear and angular velocity ṗ, ω, all in the base frame. Pinocchio's free
flyer wants (p, quaternion) and the LOCAL twist (Rᵀ·ṗ, Rᵀ·ω), and returns
the LOCAL spatial acceleration (a_l, α_l): p̈ = R·(a_l + ω_l × v_l), ω̇ = R·α_l.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._validate import as_points
from ..errors import InvalidInputError

__all__ = ["PlateState", "ParallelogramTreeState", "ParallelogramSolution", "left_jacobian_inverse"]


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def left_jacobian_inverse(phi) -> np.ndarray:
    """J_l(φ)⁻¹ (3, 3): φ̇ = J_l(φ)⁻¹·ω for R = exp(φ̂) turning at ω (base frame).

    J_l⁻¹ = I − ½φ̂ + (1/θ² − (1 + cos θ)/(2θ·sin θ))·φ̂², θ = |φ| < π
    (series 1/12 + θ²/720 for small θ).
    """
    phi = np.asarray(phi, dtype=float)
    theta = float(np.linalg.norm(phi))
    k = _hat(phi)
    if theta < 1e-4:
        c = 1.0 / 12.0 + theta * theta / 720.0
    else:
        c = 1.0 / theta**2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    return np.eye(3) - 0.5 * k + c * (k @ k)


@dataclass(frozen=True)
class PlateState:
    """The plate's 6-D state, base frame.

    Attributes:
        position: (3,) p, the plate centre [m].
        rotation: (3,) rotation vector φ [rad], R = exp(φ̂) (|φ| < π).
        velocity: (3,) ṗ [m/s].
        angular_velocity: (3,) ω [rad/s], base-frame components.
    """

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray

    def __post_init__(self):
        for name in ("position", "rotation", "velocity", "angular_velocity"):
            value = as_points(getattr(self, name), 3, name)
            if value.shape != (3,):
                raise InvalidInputError(f"{name} must have shape (3,), got {value.shape}")
            object.__setattr__(self, name, value.copy())
        if np.linalg.norm(self.rotation) >= math.pi:
            raise InvalidInputError(f"rotation vector must be shorter than π, got |φ| = {np.linalg.norm(self.rotation)}"
                                    " rad")

    @classmethod
    def translation(cls, x, xdot=None) -> PlateState:
        """An unrotated, non-turning plate at x [m] moving at ẋ [m/s]."""
        xdot = np.zeros(3) if xdot is None else xdot
        return cls(np.asarray(x, dtype=float), np.zeros(3), np.asarray(xdot, dtype=float), np.zeros(3))

    @classmethod
    def from_vector(cls, y) -> PlateState:
        """From the (12,) stack (p, φ, ṗ, ω)."""
        y = as_points(y, 12, "y")
        return cls(y[:3], y[3:6], y[6:9], y[9:12])

    def as_vector(self) -> np.ndarray:
        """(12,) stack (p, φ, ṗ, ω)."""
        return np.concatenate([self.position, self.rotation, self.velocity, self.angular_velocity])

    @property
    def rotation_matrix(self) -> np.ndarray:
        """R = exp(φ̂) (3, 3), plate frame to base frame."""
        return pin.exp3(self.rotation)

    @property
    def rotation_angle(self) -> float:
        """|φ| [rad]."""
        return float(np.linalg.norm(self.rotation))

    @property
    def is_translation(self) -> bool:
        """True if φ = 0 and ω = 0 exactly (the closed-form assembly applies)."""
        return not (self.rotation.any() or self.angular_velocity.any())


@dataclass(frozen=True)
class ParallelogramTreeState:
    """A tree state of the parallelogram model, Pinocchio's order.

    Attributes:
        q: (27,) joint positions (20 angles [rad], plate position [m] and
            quaternion xyzw); v: (26,) joint velocities (plate: LOCAL twist).
        position_residual: max |tip − anchor| over the eight loops [m].
        velocity_residual: ‖J·v‖ [m/s] (zero for a consistent plate state).
        iterations: Gauss–Newton iterations (0: closed form).
    """

    q: np.ndarray
    v: np.ndarray
    position_residual: float
    velocity_residual: float
    iterations: int


@dataclass(frozen=True)
class ParallelogramSolution:
    """Everything one constraint-dynamics solve produced (base frame).

    Attributes:
        xddot: (3,) p̈, acceleration of the plate centre [m/s²].
        rotation: (3,) the plate's rotation vector φ [rad].
        rotation_matrix: (3, 3) R = exp(φ̂).
        angular_velocity: (3,) ω [rad/s].
        angular_acceleration: (3,) ω̇ [rad/s²] (zero for a working parallelogram).
        tree: the tree state the solve ran at.
        tree_acceleration: (26,) joint accelerations (plate: LOCAL spatial acceleration).
        constraint_forces: (8, 3) force of each closure on its rod tip [N]
            (the plate feels the opposite); its internal, redundant part is
            the solver's choice, not physics.
        constraint_residual: ‖J·a + γ‖ [m/s²], the acceleration-level closure error.
        solver_iterations: proximal iterations Pinocchio ran.
    """

    xddot: np.ndarray
    rotation: np.ndarray
    rotation_matrix: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray
    tree: ParallelogramTreeState
    tree_acceleration: np.ndarray
    constraint_forces: np.ndarray
    constraint_residual: float
    solver_iterations: int
