"""The paper's simplified (mass-split) dynamic model (docs/model.md §2).

Forearm inertia neglected, half of each forearm's mass at its elbow and half
on the plate, no gravity, no friction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import as_points, same_batch
from .errors import InvalidParameterError
from .kinematics import (
    inverse_jacobian,
    inverse_jacobian_derivative_times_velocity,
    inverse_kinematics,
    pseudo_inverse,
)
from .params import N_LEGS, PAPER_ITOT, R4Params

__all__ = ["SimplifiedModel", "TaskSpaceTerms"]


@dataclass(frozen=True)
class TaskSpaceTerms:
    """The reduced task-space equation M(x)·ẍ + c(x, ẋ) + g(x) = Jmᵀ·τ.

    Attributes:
        mass: (..., 3, 3) Cartesian mass matrix M [kg].
        bias: (..., 3) velocity-product force c [N].
        gravity: (..., 3) gravity force g [N] (zero in the simplified model).
        jm: (..., 4, 3) inverse Jacobian Jm at x [rad/m].
    """

    mass: np.ndarray
    bias: np.ndarray
    gravity: np.ndarray
    jm: np.ndarray


class SimplifiedModel:
    """Simplified direct and inverse dynamics of the R4.

    Direct dynamics, paper eq. (1) = eq. (7) (eq. 1 as printed drops a
    transpose)::

        ẍ = (Mtot·I₃ + Jmᵀ·Itot·Jm)⁻¹ · Jmᵀ · (Γ − Itot·J̇m·ẋ)

    Inverse dynamics, eq. (12), one particular solution of the redundant
    system (n = 4 > m = 3)::

        Γ = Hᵀ·Mtot·ẍ + Itot·q̈,    q̈ = Jm·ẍ + J̇m·ẋ

    Args:
        params: the robot.
        itot: equivalent actuator-side inertia Itot [kg·m²]. Default: the
            paper's 0.012 (:data:`r4pin.PAPER_ITOT`); Table 2 implies
            ``params.itot_table2`` = 0.0093.
        mtot: equivalent plate mass Mtot [kg]; default ``params.mtot`` (0.33).
    """

    def __init__(self, params: R4Params | None = None, itot: float = PAPER_ITOT, mtot: float | None = None):
        self.params = params if params is not None else R4Params()
        self.itot = _positive(itot, "itot")
        self.mtot = _positive(self.params.mtot if mtot is None else mtot, "mtot")

    def __repr__(self) -> str:
        return f"SimplifiedModel(itot={self.itot:g}, mtot={self.mtot:g})"

    def mass_matrix(self, x) -> np.ndarray:
        """Cartesian mass matrix Mtot·I₃ + Jmᵀ·Itot·Jm [kg], shape (..., 3, 3)."""
        jm = inverse_jacobian(x, self.params)
        return self._mass(jm)

    def _mass(self, jm: np.ndarray) -> np.ndarray:
        return self.mtot * np.eye(3) + self.itot * np.swapaxes(jm, -1, -2) @ jm

    def task_space_terms(self, x, xdot) -> TaskSpaceTerms:
        """M, c = Jmᵀ·Itot·J̇m·ẋ and g = 0 of M·ẍ + c + g = Jmᵀ·Γ."""
        x, xdot = _state(x, xdot)
        q = inverse_kinematics(x, self.params)
        jm = inverse_jacobian(x, self.params, q=q)
        jdxd = inverse_jacobian_derivative_times_velocity(x, xdot, self.params, q=q)
        bias = self.itot * np.einsum("...ij,...i->...j", jm, jdxd)
        return TaskSpaceTerms(self._mass(jm), bias, np.zeros_like(bias), jm)

    def forward_dynamics(self, x, xdot, tau) -> np.ndarray:
        """Plate acceleration ẍ [m/s²], shape (..., 3), eq. (1)/(7).

        Args:
            x: (..., 3) plate position [m]; xdot: (..., 3) velocity [m/s];
            tau: (..., 4) motor torques Γ [N·m].
        """
        x, xdot = _state(x, xdot)
        tau = as_points(tau, N_LEGS, "tau")
        terms = self.task_space_terms(x, xdot)
        rhs = np.einsum("...ij,...i->...j", terms.jm, tau) - terms.bias
        return np.linalg.solve(terms.mass, rhs[..., None])[..., 0]

    def inverse_dynamics(self, x, xdot, xddot) -> np.ndarray:
        """Motor torques Γ [N·m], shape (..., 4), eq. (12)."""
        x, xdot = _state(x, xdot)
        xddot = as_points(xddot, 3, "xddot")
        same_batch(x, xddot, "x and xddot")
        q = inverse_kinematics(x, self.params)
        jm = inverse_jacobian(x, self.params, q=q)
        qddot = np.einsum("...ij,...j->...i", jm, xddot) + inverse_jacobian_derivative_times_velocity(
            x, xdot, self.params, q=q
        )
        h = pseudo_inverse(jm)
        return self.mtot * np.einsum("...ji,...j->...i", h, xddot) + self.itot * qddot


def _state(x, xdot):
    x = as_points(x, 3, "x")
    xdot = as_points(xdot, 3, "xdot")
    same_batch(x, xdot, "x and xdot")
    return x, xdot


def _positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"{name} must be a number, got {value!r}", name) from exc
    if not np.isfinite(v) or v <= 0:
        raise InvalidParameterError(f"{name} must be a finite number > 0, got {value!r}", name)
    return v
