"""A classic PID per motor in joint space, for contrast (paper §1.3 and Fig. 4)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import legs
from .._validate import array, describe
from ..errors import InvalidParameterError
from ..kinematics import inverse_jacobian, pseudo_inverse
from ..params import N_LEGS, R4Params
from ..trajectories import TrajectorySample
from . import state as S
from .base import (
    FAILED,
    JOINT_PID,
    OWN,
    REF_LEGS,
    REFERENCE,
    TAU,
    Controller,
    bad_input,
    check_gain,
    checked_end,
    checked_kernel,
    failed,
    save_state,
)

__all__ = ["JointPID", "joint_gain_factors"]


def joint_gain_factors(params: R4Params) -> np.ndarray:
    """diag(Hᵀ·H) at home [m²/rad²], shape (4,): Cartesian gain → joint gain.

    The Cartesian PID applies f = K·e with e = H·Δq and Γ = Hᵀ·f, i.e. the
    joint-space gain matrix Hᵀ·K·H. A per-motor PID keeps its diagonal
    K·diag(Hᵀ·H) and drops the coupling. With the paper's robot all four
    factors are 0.043648 m²/rad².
    """
    h = pseudo_inverse(inverse_jacobian(params.home, params))
    return np.einsum("ji,ji->i", h, h)


class JointPID(Controller):
    """One PID per motor on Δq = q_d − q_m, q_d = IK(x_d)::

        Γ_i = Kp_i·Δq_i + Ki_i·∫Δq_i dt + Kd_i·Δq̇_i + Kffa·q̈_d,i

    Discretised like eq. (6) (docs/model.md §3): Δq̇_k = (Δq_k − Δq_{k−1})/Ts, zero at
    k = 0; ∫Δq ≈ Ts·Σ_{j≤k} Δq_j, no anti-windup.

    This is the scheme the paper warns against: with four encoders that do
    not agree (geometric errors of the real robot), Δq can never vanish; its
    component along the null space of Jmᵀ integrates without bound, and the
    four integral terms load the legs against each other (Fig. 4).

    Default gains: the Table 3 Cartesian gains mapped through the robot at
    home, K_joint = K_cart·diag(Hᵀ·H)(x0) (see :func:`joint_gain_factors`):
    Kp = 349.2 N·m/rad, Ki = 26.19 N·m/(rad·s), Kd = 1.746 N·m·s/rad with
    the paper's robot. Its Cartesian stiffness at home, Kp·JmᵀJm, is then
    4330 N/m in X–Y and 26 360 N/m in Z (the Cartesian PID: 8000 N/m).

    Args:
        params: the nominal robot.
        kp [N·m/rad], ki [N·m/(rad·s)], kd [N·m·s/rad]: a number for all
            motors or four numbers, one per motor.
        kffa: joint acceleration feedforward [kg·m²]; 0 (a plain PID) by default.
        sample_time: Ts [s].
    """

    def __init__(self, params: R4Params | None = None, *, kp=None, ki=None, kd=None, kffa: float = 0.0,
                 sample_time: float | None = None):
        super().__init__(params, sample_time=sample_time)
        factors = joint_gain_factors(self.params)
        p = self.params
        self.kp = _per_motor(p.kp * factors if kp is None else kp, "kp")
        self.ki = _per_motor(p.ki * factors if ki is None else ki, "ki")
        self.kd = _per_motor(p.kd * factors if kd is None else kd, "kd")
        self.kffa = check_gain(kffa, "kffa")
        self.reset()

    @property
    def integral(self) -> np.ndarray:
        """(4,) ∫Δq dt ≈ Ts·Σ Δq_j [rad·s] so far."""
        return self.state[S.INTEGRAL:S.INTEGRAL + N_LEGS].copy()

    def gains(self) -> dict[str, float]:
        out = {}
        for name in ("kp", "ki", "kd"):
            out.update({f"{name}{i}": v for i, v in enumerate(getattr(self, name))})
        out["kffa"] = self.kffa
        return out

    def law_gains(self) -> tuple:
        """(Kp (4), Ki (4), Kd (4), Kffa, Ts) as :func:`law` takes them."""
        return (*self.kp, *self.ki, *self.kd, self.kffa, self.sample_time)

    def kernel(self):
        return self._kernel(JointPID, JOINT_PID)

    def compute(self, t: float, q_measured, reference: TrajectorySample) -> np.ndarray:
        t, q, xd, vd, ad = self._arguments(t, q_measured, reference)
        status = self._call(checked_law, (self._legs.table, self.law_array(), self.state, t, q, xd, vd, ad, self._lw))
        tau = self._tau.copy()
        self._check_status(status, q, xd, vd, ad, tau)
        return tau


@njit(cache=True, _nrt=False)
def law(table, gains, st, t, q, xd, vd, ad, lw, ready):
    """One sample of the joint PID at t [s]: (status, leg), Γ in ``lw`` (row TAU of slab OWN); ``gains`` as
    :meth:`JointPID.law_gains`, ``lw`` the work array (base.new_law_work), ``ready`` as
    r4pin.control.dual_space.law's."""
    kffa, ts = gains[12], gains[13]
    tau = lw[OWN, TAU, :4]
    tau[:] = 0.0
    ref = lw[REF_LEGS]
    status, i = (legs.OK, -1) if ready else legs.point(table, xd[0], xd[1], xd[2], vd[0], vd[1], vd[2],
                                                       legs.VELOCITY if kffa != 0.0 else legs.IK, ref)
    if status != legs.OK:
        return status, i
    derivative = st[S.HAS_PREV_ERROR] != 0.0
    for i in range(4):
        e = ref[i, legs.Q] - q[i]
        integral = st[S.INTEGRAL + i] + ts * e
        st[S.INTEGRAL + i] = integral
        u = gains[i] * e + gains[4 + i] * integral
        if derivative:
            u = u + gains[8 + i] * (e - st[S.PREV_ERROR + i]) / ts
        st[S.PREV_ERROR + i] = e
        if kffa != 0.0:
            u = u + kffa * (ref[i, legs.JX] * ad[0] + ref[i, legs.JY] * ad[1] + ref[i, legs.JZ] * ad[2]
                            + ref[i, legs.JD])
        tau[i] = u
    st[S.HAS_PREV_ERROR] = 1.0
    return legs.OK, -1


@checked_kernel()
def checked_law(table, gains, st, t, q, xd, vd, ad, lw):
    """:func:`law` as compute() runs it (see r4pin.control.dual_space.checked_law); a leg fails at the
    reference (x_d), the only configuration this law evaluates."""
    bad = bad_input(q, xd, vd, ad)
    if bad >= 0:
        return failed(lw[OWN, FAILED], legs.NONFINITE, bad, REFERENCE, 0.0, 0.0, 0.0)
    save_state(st, lw)
    status, i = law(table, gains, st, t, q, xd, vd, ad, lw, False)
    return checked_end(status, i, REFERENCE, 0.0, 0.0, 0.0, st, lw)


def _per_motor(value, name: str) -> tuple[float, ...]:
    arr = array(value, f"gain {name}", error=InvalidParameterError)
    if arr.shape not in ((), (N_LEGS,)):
        raise InvalidParameterError(f"gain {name} must be a number or {N_LEGS} numbers, got {describe(value)}", name)
    return tuple(check_gain(float(v), name) for v in np.broadcast_to(arr, (N_LEGS,)))
