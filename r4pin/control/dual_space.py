"""The Cartesian PID family: the dual-space controller (paper eq. 6) and its
feedforward-free baseline, the Cartesian PID (docs/model.md §3)."""

from __future__ import annotations

import numpy as np

from .. import _kernels
from .._fastkin import ik_table, joint_state_table
from ..params import R4Params
from ..trajectories import TrajectorySample
from .base import FK_ITERATIONS, FK_TOLERANCE, INVERSE_LIMIT, Controller, _floats, _ReferenceTable, check_gain

__all__ = ["DualSpace", "CartesianPID"]


class DualSpace(Controller):
    """Dual-space feedforward controller, paper eq. (6)::

        e = H(x_m)·(q_d − q_m)          (eq. 4),  q_d = IK(x_d),  x_m = FK(q_m)
        f = Kp·e + Ki·∫e dt + Kd·ė + Kffc·ẍ_d
        Γ = H(x_m)ᵀ·f + Kffa·q̈_d,      q̈_d = Jm(x_d)·ẍ_d + J̇m(x_d)·ẋ_d

    The PID acts in Cartesian space, so the four inconsistent encoders of a
    real robot cannot make it fight itself: H removes the part of q_d − q_m
    along the null space of Jmᵀ. Discretisation (docs/model.md §3 defaults):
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

    @property
    def integral(self) -> np.ndarray:
        """(3,) ∫e dt ≈ Ts·Σ e_j [m·s] so far."""
        return self._state[7:10].copy()

    @property
    def error(self) -> np.ndarray | None:
        """(3,) the last Cartesian error e_k = H·(q_d − q_m) [m] (None before the first sample)."""
        return self._state[10:13].copy() if self._state[13] else None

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
        qm = _floats(q_measured)
        q0, q1, q2, q3 = qm
        table = self._table
        k = table.index(t, reference) if table is not None and table.tag == bool(self.kffa) else -1
        if k >= 0:
            refs = table.data
        else:
            refs, k = self._reference_row(t, reference), 0
        status, tau = _kernels.dual_space(
            self._kin.hot, (self.kp, self.ki, self.kd, self.kffc, self.kffa, self.sample_time, self.preload),
            self._state, refs, k, q0, q1, q2, q3, FK_TOLERANCE, FK_ITERATIONS, INVERSE_LIMIT)
        if status != _kernels.OK:
            self._raise_estimate(qm)
        return tau

    def _reference_row(self, t: float, reference: TrajectorySample) -> np.ndarray:
        """(1, 12): t, q_d = IK(x_d), ẍ_d and (with feedforward) q̈_d = Jm(x_d)·ẍ_d + J̇m(x_d)·ẋ_d,
        as :meth:`prepare` has them, for one sample."""
        xd = _floats(reference.position)
        ad = _floats(reference.acceleration)
        if self.kffa:  # q_d, Jm(x_d) and J̇m(x_d)·ẋ_d from one evaluation of the legs
            qd, rows_d, jd = self._kin.joint_state(xd, _floats(reference.velocity))
            qdd = [r0 * ad[0] + r1 * ad[1] + r2 * ad[2] + j for (r0, r1, r2), j in zip(rows_d, jd, strict=True)]
        else:
            qd, qdd = self._kin.ik(xd), [0.0] * 4
        return np.array([[t, *qd, *ad, *qdd]])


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
