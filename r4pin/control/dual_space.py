"""The Cartesian PID family: the dual-space controller (paper eq. 6) and its
feedforward-free baseline, the Cartesian PID (R4-SPEC.md §3)."""

from __future__ import annotations

import numpy as np

from .._fastkin import ik_table, joint_state_table
from ..params import R4Params
from ..trajectories import TrajectorySample
from .base import Controller, _floats, _ReferenceTable, check_gain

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

    def prepare(self, times: np.ndarray, reference: TrajectorySample) -> None:
        """Precompute the reference side for the whole run, vectorised: q_d = IK(x_d), ẍ_d
        and, with feedforward, q̈_d = Jm(x_d)·ẍ_d + J̇m(x_d)·ẋ_d (same operations as the
        per-sample path; see :meth:`Controller.prepare`)."""
        self._table = None
        times = np.asarray(times, dtype=float)
        pos, vel, acc = (np.asarray(a, dtype=float) for a in reference)
        feedforward = bool(self.kffa)
        if feedforward:
            state = joint_state_table(self._kin, pos, vel)
            if state is None:  # out of reach or singular: the per-sample path raises at the right sample
                return
            qd, jm, jd = state
            qdd = jm[..., 0] * acc[:, 0:1] + jm[..., 1] * acc[:, 1:2] + jm[..., 2] * acc[:, 2:3] + jd
        else:
            qd = ik_table(self._kin, pos)
            if qd is None:
                return
            qdd = np.zeros_like(qd)
        self._table = _ReferenceTable(np.column_stack([times, qd, acc, qdd]), reference.position, feedforward)

    def compute(self, t: float, q_measured, reference: TrajectorySample) -> np.ndarray:
        kin, ts = self._kin, self.sample_time
        qm = _floats(q_measured)
        _, rows, ninv = self._estimate(qm)
        table = self._table
        row = table.row(t, reference) if table is not None and table.tag == bool(self.kffa) else None
        if row is not None:
            qd, ad, qdd = row[1:5], row[5:8], row[8:12]
        else:
            xd = reference.position.tolist()
            ad = reference.acceleration.tolist()
            if self.kffa:  # q_d, Jm(x_d) and J̇m(x_d)·ẋ_d from one evaluation of the legs
                qd, rows_d, jd = kin.joint_state(xd, reference.velocity.tolist())
                qdd = [r0 * ad[0] + r1 * ad[1] + r2 * ad[2] + j for (r0, r1, r2), j in zip(rows_d, jd, strict=True)]
            else:
                qd = kin.ik(xd)
        # Jmᵀ·(q_d − q_m), accumulated leg by leg from 0.0; e = (JmᵀJm)⁻¹·that = H·(q_d − q_m)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22), (r30, r31, r32) = rows
        qd0, qd1, qd2, qd3 = qd
        qm0, qm1, qm2, qm3 = qm
        dq0, dq1, dq2, dq3 = qd0 - qm0, qd1 - qm1, qd2 - qm2, qd3 - qm3
        g0 = 0.0 + r00 * dq0 + r10 * dq1 + r20 * dq2 + r30 * dq3
        g1 = 0.0 + r01 * dq0 + r11 * dq1 + r21 * dq2 + r31 * dq3
        g2 = 0.0 + r02 * dq0 + r12 * dq1 + r22 * dq2 + r32 * dq3
        a, b, c, d, e_, f_ = ninv
        e0, e1, e2 = a * g0 + b * g1 + c * g2, b * g0 + d * g1 + e_ * g2, c * g0 + e_ * g1 + f_ * g2
        i0, i1, i2 = self._integral
        i0, i1, i2 = i0 + ts * e0, i1 + ts * e1, i2 + ts * e2
        self._integral = (i0, i1, i2)
        prev = self._error
        self._error = (e0, e1, e2)
        kp, ki, kffc = self.kp, self.ki, self.kffc
        ad0, ad1, ad2 = ad
        f0, f1, f2 = kp * e0 + ki * i0 + kffc * ad0, kp * e1 + ki * i1 + kffc * ad1, kp * e2 + ki * i2 + kffc * ad2
        if prev is not None:
            kd = self.kd / ts
            p0, p1, p2 = prev
            f0, f1, f2 = f0 + kd * (e0 - p0), f1 + kd * (e1 - p1), f2 + kd * (e2 - p2)
        if self.preload:
            tau = self._distribute((f0, f1, f2), rows, ninv)
        else:  # Hᵀ·f = Jm·(JmᵀJm)⁻¹·f, as _distribute
            w0, w1, w2 = a * f0 + b * f1 + c * f2, b * f0 + d * f1 + e_ * f2, c * f0 + e_ * f1 + f_ * f2
            tau = [r00 * w0 + r01 * w1 + r02 * w2, r10 * w0 + r11 * w1 + r12 * w2,
                   r20 * w0 + r21 * w1 + r22 * w2, r30 * w0 + r31 * w1 + r32 * w2]
        if self.kffa:
            kffa = self.kffa
            d0, d1, d2, d3 = qdd
            tau = [tau[0] + kffa * d0, tau[1] + kffa * d1, tau[2] + kffa * d2, tau[3] + kffa * d3]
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
