"""Cartesian computed torque on a user-supplied dynamic model."""

from __future__ import annotations

import numpy as np

from .._fastkin import SimplifiedPointDynamics, inv_sym3, normal_matrix, sym_mul
from ..simplified import SimplifiedModel
from ..trajectories import TrajectorySample
from .base import Controller, _floats, check_gain

__all__ = ["ComputedTorque"]


class ComputedTorque(Controller):
    """Cartesian computed torque (inverse dynamics in task space)::

        Γ = H(x_m)ᵀ·( M(x_m)·(ẍ_d + Kp'·e + Ki'·∫e dt + Kd'·ė) + c(x_m, ẋ_m) + g(x_m) )

    with M·ẍ + c + g = Jmᵀ·Γ the model's task-space equation. Only joints are
    measured: x_m = FK(q_m) (least squares), e = x_d − x_m, and the velocity
    the model needs is the backward difference ẋ_m,k = (x_m,k − x_m,k−1)/Ts
    (zero at k = 0: runs start at rest), which lags the true velocity by
    about Ts/2. ė_k = (e_k − e_{k−1})/Ts (zero at k = 0) and
    ∫e ≈ Ts·Σ_{j≤k} e_j, as for eq. (6). If the model is the plant and the
    state were exact, the plate's acceleration would be the commanded
    ẍ_d + Kp'·e + …, see :meth:`command`.

    Args:
        model: any object with ``task_space_terms(x, xdot)`` returning
            ``mass`` (3, 3), ``bias`` (3,) and ``gravity`` (3,) [kg, N] and
            with ``params`` (the nominal robot): a :class:`SimplifiedModel`
            now, the closed-loop model later. A plain ``SimplifiedModel`` is
            evaluated with the float fast path (same equations).
        kp [1/s²], ki [1/s³], kd [1/s]: acceleration-level gains. Default:
            the Table 3 gains divided by Mtot (``model.mtot`` if the model
            has one, else ``params.mtot``): Kp' = 24 242 s⁻², Ki' = 1818 s⁻³,
            Kd' = 121 s⁻¹ for the paper's robot, the error dynamics the
            Table 3 PID would give a bare plate of mass Mtot
            (ω_n = 156 rad/s, ζ = 0.39).
        sample_time, preload: see :class:`Controller`.
    """

    def __init__(self, model, *, kp: float | None = None, ki: float | None = None, kd: float | None = None,
                 sample_time: float | None = None, preload: float = 0.0):
        super().__init__(model.params, sample_time=sample_time, preload=preload)
        self.model = model
        p = self.params
        mtot = float(getattr(model, "mtot", p.mtot))
        self.kp = check_gain(p.kp / mtot if kp is None else kp, "kp")
        self.ki = check_gain(p.ki / mtot if ki is None else ki, "ki")
        self.kd = check_gain(p.kd / mtot if kd is None else kd, "kd")
        self._fast = SimplifiedPointDynamics(model) if type(model) is SimplifiedModel else None
        self.reset()

    def reset(self) -> None:
        super().reset()
        self._integral = (0.0, 0.0, 0.0)
        self._error = None
        self._x_prev = None

    @property
    def integral(self) -> np.ndarray:
        """(3,) ∫e dt [m·s] so far."""
        return np.array(self._integral)

    def gains(self) -> dict[str, float]:
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "preload": self.preload}

    def __repr__(self) -> str:
        return f"{super().__repr__()[:-1]}, model={self.model!r})"

    def _force(self, x, v, acc) -> list[float]:
        """M(x)·acc + c(x, v) + g(x) [N]."""
        if self._fast is not None:
            mass, bias, _, _ = self._fast.terms(x, v)
            return [m + b for m, b in zip(sym_mul(mass, *acc), bias, strict=True)]
        terms = self.model.task_space_terms(np.array(x), np.array(v))
        return (terms.mass @ np.array(acc) + terms.bias + terms.gravity).tolist()

    def command(self, x, xdot, acceleration) -> np.ndarray:
        """Γ = H(x)ᵀ·(M(x)·ẍ + c(x, ẋ) + g(x)) [N·m], (4,): the torques that give the
        plate the acceleration ``acceleration`` at the state (x, ẋ), if the model is right."""
        x, xdot = _floats(np.asarray(x, dtype=float)), _floats(np.asarray(xdot, dtype=float))
        rows = self._kin.jacobian_rows(x)
        f = self._force(x, xdot, _floats(np.asarray(acceleration, dtype=float)))
        return np.array(self._distribute(f, rows, inv_sym3(normal_matrix(rows))))

    def compute(self, t: float, q_measured, reference: TrajectorySample) -> np.ndarray:
        ts = self.sample_time
        x, rows, ninv = self._estimate(_floats(q_measured))
        prev_x, self._x_prev = self._x_prev, x
        v = [0.0, 0.0, 0.0] if prev_x is None else [(a - b) / ts for a, b in zip(x, prev_x, strict=True)]
        e = [a - b for a, b in zip(reference.position.tolist(), x, strict=True)]
        self._integral = integral = tuple(i + ts * ei for i, ei in zip(self._integral, e, strict=True))
        prev_e, self._error = self._error, e
        kp, ki = self.kp, self.ki
        acc = [a + kp * ei + ki * s for a, ei, s in zip(reference.acceleration.tolist(), e, integral, strict=True)]
        if prev_e is not None:
            kd = self.kd / ts
            acc = [a + kd * (ei - ep) for a, ei, ep in zip(acc, e, prev_e, strict=True)]
        return np.array(self._distribute(self._force(x, v, acc), rows, ninv))
