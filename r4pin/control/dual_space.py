"""The Cartesian PID family: the dual-space controller (paper eq. 6) and its
feedforward-free baseline, the Cartesian PID (R4-SPEC.md §3)."""

from __future__ import annotations

import numpy as np

from ..params import R4Params
from ..trajectories import TrajectorySample
from .base import Controller, _floats, check_gain

__all__ = ["DualSpace", "CartesianPID"]


class DualSpace(Controller):
    """Dual-space feedforward controller, paper eq. (6)::

        e = H(x_m)·(q_d − q_m)          (eq. 4),  q_d = IK(x_d),  x_m = FK(q_m)
        f = Kp·e + Ki·∫e dt + Kd·ė + Kffc·ẍ_d
        Γ = H(x_m)ᵀ·f + Kffa·q̈_d,      q̈_d = Jm(x_d)·ẍ_d + J̇m(x_d)·ẋ_d

    The PID acts in Cartesian space, so the four inconsistent encoders of a
    real robot cannot make it fight itself: H removes the part of q_d − q_m
    along the null space of Jmᵀ. Discretisation (spec §3 defaults):
    ė_k = (e_k − e_{k−1})/Ts with ė_0 = 0; ∫e ≈ Ts·Σ_{j≤k} e_j, the current
    sample included, no anti-windup; q̈_d and ẍ_d exact at t_k. x_m is the
    least-squares FK of the four readings. With ``preload`` a constant
    internal torque is added along null(Jmᵀ(x_m)).

    Args:
        params: the nominal robot; its Table 3 gains are the defaults.
        kp [N/m], ki [N/(m·s)], kd [N·s/m]: Cartesian PID gains.
        kffc: Cartesian acceleration feedforward gain [kg] (Mtot).
        kffa: joint acceleration feedforward gain [kg·m²] (Itot).
        sample_time: Ts [s]; preload [N·m]: see :class:`Controller`.
    """

    def __init__(self, params: R4Params | None = None, *, kp: float | None = None, ki: float | None = None,
                 kd: float | None = None, kffc: float | None = None, kffa: float | None = None,
                 sample_time: float | None = None, preload: float = 0.0):
        super().__init__(params, sample_time=sample_time, preload=preload)
        p = self.params
        self.kp = check_gain(p.kp if kp is None else kp, "kp")
        self.ki = check_gain(p.ki if ki is None else ki, "ki")
        self.kd = check_gain(p.kd if kd is None else kd, "kd")
        self.kffc = check_gain(p.kffc if kffc is None else kffc, "kffc")
        self.kffa = check_gain(p.kffa if kffa is None else kffa, "kffa")
        self.reset()

    @classmethod
    def from_model(cls, model, **kwargs) -> DualSpace:
        """Feedforward gains from a dynamic model: Kffc = model.mtot, Kffa = model.itot.

        E.g. ``DualSpace.from_model(SimplifiedModel(p, itot=p.itot_table2))``
        (eq. 12: the feedforward is then the model's inverse dynamics at x_d,
        up to H being evaluated at x_m). The robot is ``model.params``.
        """
        kwargs.setdefault("params", model.params)
        return cls(kffc=model.mtot, kffa=model.itot, **kwargs)

    def reset(self) -> None:
        super().reset()
        self._integral = (0.0, 0.0, 0.0)
        self._error = None

    @property
    def integral(self) -> np.ndarray:
        """(3,) ∫e dt ≈ Ts·Σ e_j [m·s] so far."""
        return np.array(self._integral)

    @property
    def error(self) -> np.ndarray | None:
        """(3,) the last Cartesian error e_k = H·(q_d − q_m) [m] (None before the first sample)."""
        return None if self._error is None else np.array(self._error)

    def gains(self) -> dict[str, float]:
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "kffc": self.kffc, "kffa": self.kffa,
                "preload": self.preload}

    def compute(self, t: float, q_measured, reference: TrajectorySample) -> np.ndarray:
        kin, ts = self._kin, self.sample_time
        qm = _floats(q_measured)
        _, rows, ninv = self._estimate(qm)
        xd = reference.position.tolist()
        ad = reference.acceleration.tolist()
        if self.kffa:  # q_d, Jm(x_d) and J̇m(x_d)·ẋ_d from one evaluation of the legs
            qd, rows_d, jd = kin.joint_state(xd, reference.velocity.tolist())
        else:
            qd = kin.ik(xd)
        g0 = g1 = g2 = 0.0  # Jmᵀ·(q_d − q_m); e = (JmᵀJm)⁻¹·that = H·(q_d − q_m)
        for (r0, r1, r2), a, b in zip(rows, qd, qm, strict=True):
            dq = a - b
            g0 += r0 * dq
            g1 += r1 * dq
            g2 += r2 * dq
        a, b, c, d, e_, f_ = ninv
        e = (a * g0 + b * g1 + c * g2, b * g0 + d * g1 + e_ * g2, c * g0 + e_ * g1 + f_ * g2)
        i0, i1, i2 = self._integral
        i0, i1, i2 = i0 + ts * e[0], i1 + ts * e[1], i2 + ts * e[2]
        self._integral = (i0, i1, i2)
        prev = self._error
        self._error = e
        kp, ki, kffc = self.kp, self.ki, self.kffc
        f = [kp * e[0] + ki * i0 + kffc * ad[0], kp * e[1] + ki * i1 + kffc * ad[1], kp * e[2] + ki * i2 + kffc * ad[2]]
        if prev is not None:
            kd = self.kd / ts
            f = [f[0] + kd * (e[0] - prev[0]), f[1] + kd * (e[1] - prev[1]), f[2] + kd * (e[2] - prev[2])]
        tau = self._distribute(f, rows, ninv)
        if self.kffa:
            kffa = self.kffa
            tau = [ti + kffa * (r0 * ad[0] + r1 * ad[1] + r2 * ad[2] + j)
                   for ti, (r0, r1, r2), j in zip(tau, rows_d, jd, strict=True)]
        return np.array(tau)


class CartesianPID(DualSpace):
    """The paper's baseline: eq. (6) with Kffc = Kffa = 0 (a PID in Cartesian space).

    Args:
        params: the nominal robot; its Table 3 Kp, Ki, Kd are the defaults.
        kp, ki, kd, sample_time, preload: as for :class:`DualSpace`.
    """

    def __init__(self, params: R4Params | None = None, *, kp: float | None = None, ki: float | None = None,
                 kd: float | None = None, sample_time: float | None = None, preload: float = 0.0):
        super().__init__(params, kp=kp, ki=ki, kd=kd, kffc=0.0, kffa=0.0, sample_time=sample_time, preload=preload)

    @classmethod
    def from_model(cls, model, **kwargs):
        raise TypeError("CartesianPID has no feedforward to take from a model; use DualSpace.from_model")

    def gains(self) -> dict[str, float]:
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "preload": self.preload}
