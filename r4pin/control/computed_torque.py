"""Cartesian computed torque on a user-supplied dynamic model."""

from __future__ import annotations

import sys

import numpy as np

from .. import _kernels
from .._fastkin import SimplifiedPointDynamics, inv_sym3, normal_matrix, sym_mul
from ..params import N_LEGS
from ..simplified import SimplifiedModel
from ..trajectories import TrajectorySample
from .base import FK_ITERATIONS, FK_TOLERANCE, INVERSE_LIMIT, Controller, _floats, check_gain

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
        self._rows = np.zeros((N_LEGS, 3))  # Jm(x_m), written by the kernel each sample
        self.reset()

    @property
    def integral(self) -> np.ndarray:
        """(3,) ∫e dt [m·s] so far."""
        return self._state[7:10].copy()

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
        f0, f1, f2 = self._force(x, xdot, _floats(np.asarray(acceleration, dtype=float)))
        return _kernels.distribute(np.array(rows), inv_sym3(normal_matrix(rows)), f0, f1, f2, self.preload)

    def compute(self, t: float, q_measured, reference: TrajectorySample) -> np.ndarray:
        qm = _floats(q_measured)
        q0, q1, q2, q3 = qm
        xd0, xd1, xd2 = _floats(reference.position)
        a0, a1, a2 = _floats(reference.acceleration)
        gains = (self.kp, self.ki, self.kd, self.sample_time, self.preload)
        fast = self._fast
        if fast is not None:  # the whole sample compiled (r4pin._kernels)
            status, tau = _kernels.computed_torque_simplified(
                self._kin.hot, gains, self._state, xd0, xd1, xd2, a0, a1, a2, q0, q1, q2, q3, FK_TOLERANCE,
                FK_ITERATIONS, INVERSE_LIMIT, fast.mtot, fast.itot)
            if status != _kernels.OK:
                self._raise_estimate(qm)
            return tau
        rows = self._rows
        status, x, v, acc, ninv = _kernels.computed_torque_acceleration(
            self._kin.hot, gains, self._state, xd0, xd1, xd2, a0, a1, a2, q0, q1, q2, q3, FK_TOLERANCE,
            FK_ITERATIONS, INVERSE_LIMIT, rows)
        if status != _kernels.OK:
            self._raise_estimate(qm)
        f0, f1, f2 = self._force(x, v, acc)
        return _kernels.distribute(rows, ninv, f0, f1, f2, self.preload)


def _is_closed_loop_model(model) -> bool:
    """``model`` is a plain :class:`r4pin.ClosedLoopModel` (not a subclass, which may
    override ``task_space_terms``). Checked without importing Pinocchio: a ClosedLoopModel
    can exist only if its module is loaded."""
    module = sys.modules.get("r4pin.closed_loop")
    return module is not None and type(model) is module.ClosedLoopModel
