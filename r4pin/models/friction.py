"""Friction at the R4's four motor joints, τ_f = b·q̇ + τ_c·tanh(q̇/ω_c): viscous and regularised Coulomb
terms, one value or four of each (:class:`Friction`). The closed-loop model subtracts it from the motor torque;
identification estimates its coefficients. :mod:`.closed_loop` exports it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import array, describe, real
from ..errors import InvalidParameterError
from ..robot.params import N_LEGS

__all__ = ["Friction"]


@dataclass(frozen=True)
class Friction:
    """Friction at the four motor joints: τ_f = b·q̇ + τ_c·tanh(q̇/ω_c).

    Attributes:
        viscous: b [N·m·s/rad], one value or four.
        coulomb: τ_c [N·m], one value or four.
        coulomb_velocity: ω_c [rad/s], the tanh smoothing of the Coulomb
            term (a regularised sign, so the dynamics stay smooth).
    """

    viscous: float | tuple[float, ...] = 0.0
    coulomb: float | tuple[float, ...] = 0.0
    coulomb_velocity: float = 1e-3

    def __post_init__(self):
        for name in ("viscous", "coulomb"):
            v = array(getattr(self, name), f"friction {name}", error=InvalidParameterError)
            if v.shape not in ((), (N_LEGS,)) or np.any(v < 0):
                raise InvalidParameterError(f"friction {name} must be one number or four, >= 0 [SI], got "
                                            f"{describe(getattr(self, name))}", name)
        real(self.coulomb_velocity, "coulomb_velocity", low=0.0, low_open=True, unit="rad/s",
             error=InvalidParameterError)

    def torque(self, qdot: np.ndarray) -> np.ndarray:
        """Friction torque τ_f(q̇) [N·m] opposing the motor, shape like q̇ (..., 4)."""
        b = np.asarray(self.viscous, dtype=float)
        c = np.asarray(self.coulomb, dtype=float)
        return b * qdot + c * np.tanh(qdot / self.coulomb_velocity)
