"""The Cartesian PID family: the dual-space controller (paper eq. 6) and its
feedforward-free baseline, the Cartesian PID (docs/model.md §3)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import legs
from ..legs import INVERSE_LIMIT
from ..params import R4Params
from ..trajectories import TrajectorySample
from . import state as S
from .base import (
    DUAL_SPACE,
    EST_LEGS,
    FAILED,
    FK,
    FK_ITERATIONS,
    FK_TOLERANCE,
    MEASURED,
    OWN,
    REF_LEGS,
    REFERENCE,
    TAU,
    Controller,
    bad_input,
    check_gain,
    checked_end,
    checked_kernel,
    estimate,
    failed,
    min_norm,
    pid,
    save_state,
    split,
)

__all__ = ["DualSpace", "CartesianPID"]


class DualSpace(Controller):
    """Dual-space feedforward controller, paper eq. (6)::

        e = H(x_m)·(q_d − q_m)          (eq. 4),  q_d = IK(x_d),  x_m = FK(q_m)
        f = Kp·e + Ki·∫e dt + Kd·ė + Kffc·ẍ_d
        Γ = H(x_m)ᵀ·f + Kffa·q̈_d,      q̈_d = Jm(x_d)·ẍ_d + J̇m(x_d)·ẋ_d

    The PID acts in Cartesian space, so the four inconsistent encoders of a
    real robot cannot make it fight itself: H removes the part of q_d − q_m
    along the null space of Jmᵀ. Discretisation (docs/model.md §3):
    ė_k = (e_k − e_{k−1})/Ts with ė_0 = 0; ∫e ≈ Ts·Σ_{j≤k} e_j, the current
    sample included, no anti-windup; q̈_d and ẍ_d exact at t_k. x_m is the
    least-squares FK of the four readings. With ``preload`` a constant
    internal torque is added along null(Jmᵀ(x_m)); another ``distribution``
    chooses that internal part of the whole torque (feedforward included).
    One sample is one compiled call (:func:`law`).

    Args:
        params: the nominal robot; its Table 3 gains are the defaults.
        kp [N/m], ki [N/(m·s)], kd [N·s/m]: Cartesian PID gains.
        kffc: Cartesian acceleration feedforward gain [kg] (Mtot).
        kffa: joint acceleration feedforward gain [kg·m²] (Itot).
        sample_time: Ts [s]; preload [N·m]; distribution, limits, failed_motor,
            detection_time (how the force is split over the motors): see
            :class:`Controller`.
    """

    def __init__(self, params: R4Params | None = None, *, kp: float | None = None, ki: float | None = None,
                 kd: float | None = None, kffc: float | None = None, kffa: float | None = None,
                 sample_time: float | None = None, preload: float = 0.0, **distribution):
        super().__init__(params, sample_time=sample_time, preload=preload, **distribution)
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
        return self.state[S.INTEGRAL:S.INTEGRAL + 3].copy()

    @property
    def error(self) -> np.ndarray | None:
        """(3,) the last Cartesian error e_k = H·(q_d − q_m) [m] (None before the first sample)."""
        return self.state[S.PREV_ERROR:S.PREV_ERROR + 3].copy() if self.state[S.HAS_PREV_ERROR] else None

    def gains(self) -> dict[str, float]:
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "kffc": self.kffc, "kffa": self.kffa,
                "preload": self.preload, **self._distribution_description()}

    def law_gains(self) -> tuple:
        """The gains as :func:`law` takes them: (kp, ki, kd, kffc, kffa, Ts, preload, FK tolerance,
        FK iterations, inverse limit), then the distribution block (Controller.distribution_gains)."""
        return (self.kp, self.ki, self.kd, self.kffc, self.kffa, self.sample_time, self.preload, FK_TOLERANCE,
                float(FK_ITERATIONS), INVERSE_LIMIT, *self.distribution_gains())

    def kernel(self):
        return self._kernel(DualSpace, DUAL_SPACE)

    def compute(self, t: float, q_measured, reference: TrajectorySample) -> np.ndarray:
        t, q, xd, vd, ad = self._arguments(t, q_measured, reference)
        status = self._call(checked_law, (self._legs.table, self.law_array(), self.state, t, q, xd, vd, ad, self._lw))
        tau = self._tau.copy()
        self._check_status(status, q, xd, vd, ad, tau)
        return tau


class CartesianPID(DualSpace):
    """The paper's baseline: eq. (6) with Kffc = Kffa = 0 (a PID in Cartesian space).

    Args:
        params: the nominal robot; its Table 3 Kp, Ki, Kd are the defaults.
        kp, ki, kd, sample_time, preload: as for :class:`DualSpace`.
    """

    def __init__(self, params: R4Params | None = None, *, kp: float | None = None, ki: float | None = None,
                 kd: float | None = None, sample_time: float | None = None, preload: float = 0.0, **distribution):
        super().__init__(params, kp=kp, ki=ki, kd=kd, kffc=0.0, kffa=0.0, sample_time=sample_time, preload=preload,
                         **distribution)

    @classmethod
    def from_model(cls, model, **kwargs):
        raise TypeError("CartesianPID has no feedforward to take from a model; use DualSpace.from_model")

    def gains(self) -> dict[str, float]:
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "preload": self.preload,
                **self._distribution_description()}


#: where the distribution block starts in DualSpace.law_gains
_DISTRIBUTION = 10


@njit(cache=True, _nrt=False)
def law(table, gains, st, t, q, xd, vd, ad, lw, ready):
    """One sample of eq. (6) at t [s]: (status, leg, where it failed (MEASURED/REFERENCE), x_m (3 numbers)), Γ
    in ``lw`` (row TAU of slab OWN).

    ``gains`` as :meth:`DualSpace.law_gains`; q (4,) the readings; xd, vd, ad
    (3,) the reference sample; ``lw`` the work array (base.new_law_work), ``ready``: its
    REF_LEGS slab holds the joint reference at x_d already (legs.JOINT_COLUMNS of level VELOCITY, all legs
    OK). On a status other than OK the state is unchanged.
    """
    kp, ki, kd, kffc, kffa, ts = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5]
    preload, tol, iterations, limit = gains[6], gains[7], gains[8], gains[9]
    tau = lw[OWN, TAU, :4]
    tau[:] = 0.0
    ref = lw[REF_LEGS]
    status, i = (legs.OK, -1) if ready else legs.point(table, xd[0], xd[1], xd[2], vd[0], vd[1], vd[2],
                                                       legs.VELOCITY if kffa != 0.0 else legs.IK, ref)
    if status != legs.OK:
        return status, i, REFERENCE, 0.0, 0.0, 0.0
    work = lw[EST_LEGS]
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    status, i, x0, x1, x2, _, ninv = estimate(table, st, q0, q1, q2, q3, tol, int(iterations), limit, work,
                                              lw[FK], 0.0)
    if status != legs.OK:
        return status, i, MEASURED, x0, x1, x2
    # Jmᵀ·(q_d − q_m), accumulated leg by leg; e = (JmᵀJm)⁻¹·that = H·(q_d − q_m) (eq. 4)
    dq0, dq1, dq2, dq3 = ref[0, legs.Q] - q0, ref[1, legs.Q] - q1, ref[2, legs.Q] - q2, ref[3, legs.Q] - q3
    jx, jy, jz = legs.JX, legs.JY, legs.JZ
    g0 = 0.0 + work[0, jx] * dq0 + work[1, jx] * dq1 + work[2, jx] * dq2 + work[3, jx] * dq3
    g1 = 0.0 + work[0, jy] * dq0 + work[1, jy] * dq1 + work[2, jy] * dq2 + work[3, jy] * dq3
    g2 = 0.0 + work[0, jz] * dq0 + work[1, jz] * dq1 + work[2, jz] * dq2 + work[3, jz] * dq3
    a, b, c, d, e_, f_ = ninv
    e0, e1, e2 = a * g0 + b * g1 + c * g2, b * g0 + d * g1 + e_ * g2, c * g0 + e_ * g1 + f_ * g2
    f0, f1, f2 = pid(st, e0, e1, e2, kp, ki, kd, ts, kffc * ad[0], kffc * ad[1], kffc * ad[2])
    min_norm(work, ninv, f0, f1, f2, tau)
    if kffa != 0.0:
        for i in range(4):
            qdd = ref[i, jx] * ad[0] + ref[i, jy] * ad[1] + ref[i, jz] * ad[2] + ref[i, legs.JD]
            tau[i] = tau[i] + kffa * qdd
    split(work, tau, preload, gains, _DISTRIBUTION, t, st)  # the strategy acts on the whole torque
    return legs.OK, -1, MEASURED, x0, x1, x2


@checked_kernel()
def checked_law(table, gains, st, t, q, xd, vd, ad, lw):
    """:func:`law` as compute() runs it: the status; Γ and where it failed (base.failed) in the work array
    ``lw`` (base.new_law_work: rows TAU and FAILED of slab OWN). A non-finite argument gives status NONFINITE
    and its index in base.ARGUMENTS as the leg (state untouched); a non-finite Γ gives NONFINITE, leg
    base.OUTPUT, Γ in ``lw`` and the state as it was before the sample."""
    bad = bad_input(q, xd, vd, ad)
    if bad >= 0:
        return failed(lw[OWN, FAILED], legs.NONFINITE, bad, MEASURED, 0.0, 0.0, 0.0)
    save_state(st, lw)
    status, i, side, x0, x1, x2 = law(table, gains, st, t, q, xd, vd, ad, lw, False)
    return checked_end(status, i, side, x0, x1, x2, st, lw)
