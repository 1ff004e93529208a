"""Cartesian computed torque on a user-supplied dynamic model."""

from __future__ import annotations

import sys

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
            with ``params`` (the nominal robot): a :class:`SimplifiedModel`,
            a :class:`r4pin.ClosedLoopModel`, or your own. A plain
            ``SimplifiedModel`` or ``ClosedLoopModel`` is evaluated through its
            float fast path (same quantities, to round-off).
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
        self._point_terms = model.point_terms if _is_closed_loop_model(model) else None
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
            mass, bias = self._fast.mass_bias(x, v)
        elif self._point_terms is not None:  # ClosedLoopModel: M and c + g as floats
            mass, bias = self._point_terms(x, v)
        else:
            terms = self.model.task_space_terms(np.array(x), np.array(v))
            return (terms.mass @ np.array(acc) + terms.bias + terms.gravity).tolist()
        m0, m1, m2 = sym_mul(mass, *acc)
        b0, b1, b2 = bias
        return [m0 + b0, m1 + b1, m2 + b2]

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
        x0, x1, x2 = x
        prev_x, self._x_prev = self._x_prev, x
        v = (0.0, 0.0, 0.0) if prev_x is None else ((x0 - prev_x[0]) / ts, (x1 - prev_x[1]) / ts,
                                                    (x2 - prev_x[2]) / ts)
        xd0, xd1, xd2 = reference.position.tolist()
        e = [xd0 - x0, xd1 - x1, xd2 - x2]
        e0, e1, e2 = e
        i0, i1, i2 = self._integral
        self._integral = i0, i1, i2 = i0 + ts * e0, i1 + ts * e1, i2 + ts * e2
        prev_e, self._error = self._error, e
        kp, ki = self.kp, self.ki
        a0, a1, a2 = reference.acceleration.tolist()
        acc = (a0 + kp * e0 + ki * i0, a1 + kp * e1 + ki * i1, a2 + kp * e2 + ki * i2)
        if prev_e is not None:
            kd = self.kd / ts
            acc = (acc[0] + kd * (e0 - prev_e[0]), acc[1] + kd * (e1 - prev_e[1]), acc[2] + kd * (e2 - prev_e[2]))
        f = self._force(x, v, acc)
        if self.preload:
            return np.array(self._distribute(f, rows, ninv))
        a, b, c, d, e_, g = ninv  # Hᵀ·f = Jm·(JmᵀJm)⁻¹·f, as _distribute
        f0, f1, f2 = f
        w0, w1, w2 = a * f0 + b * f1 + c * f2, b * f0 + d * f1 + e_ * f2, c * f0 + e_ * f1 + g * f2
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22), (r30, r31, r32) = rows
        return np.array([r00 * w0 + r01 * w1 + r02 * w2, r10 * w0 + r11 * w1 + r12 * w2,
                         r20 * w0 + r21 * w1 + r22 * w2, r30 * w0 + r31 * w1 + r32 * w2])


def _is_closed_loop_model(model) -> bool:
    """``model`` is a plain :class:`r4pin.ClosedLoopModel` (not a subclass, which may
    override ``task_space_terms``). Checked without importing Pinocchio: a ClosedLoopModel
    can exist only if its module is loaded."""
    module = sys.modules.get("r4pin.closed_loop")
    return module is not None and type(model) is module.ClosedLoopModel
