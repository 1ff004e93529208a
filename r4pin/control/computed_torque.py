"""Cartesian computed torque on a task-space model (r4pin.plant.TaskSpaceModel)."""

from __future__ import annotations

import numpy as np
from numba import njit
from numba import types as nbt

from .. import _sym3, legs, simplified, tree_dynamics
from .._validate import describe, finite_result, real, vector
from ..errors import InvalidParameterError
from ..legs import INVERSE_LIMIT
from ..params import R4Params
from ..plant import SIMPLIFIED, TREE
from ..simplified import SimplifiedModel
from ..trajectories import TrajectorySample
from . import state as S
from .base import (
    CT_SIMPLIFIED,
    CT_TREE,
    EST_LEGS,
    FAILED,
    FK,
    FK_ITERATIONS,
    FK_TOLERANCE,
    MEASURED,
    MODEL_LEGS,
    OUTPUT,
    OWN,
    TABLE,
    TAU,
    VECTOR,
    Controller,
    bad_input,
    check_gain,
    checked_end,
    checked_kernel,
    distribute,
    estimate,
    failed,
    pid,
    save_state,
)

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
        model: a task-space model (:class:`r4pin.plant.TaskSpaceModel`: ``params``
            and ``task_space_terms(x, xdot)``): a :class:`SimplifiedModel`, a
            :class:`r4pin.ClosedLoopModel`, or your own. A model's
            ``fast_terms()`` is used when it has one (same quantities).
        kp [1/s²], ki [1/s³], kd [1/s]: acceleration-level gains. Default:
            the Table 3 gains divided by Mtot (``model.mtot`` if the model
            has one, else ``params.mtot``): Kp' = 24 242 s⁻², Ki' = 1818 s⁻³,
            Kd' = 121 s⁻¹ for the paper's robot, the error dynamics the
            Table 3 PID would give a bare plate of mass Mtot
            (ω_n = 156 rad/s, ζ = 0.39).
        sample_time, preload, distribution, limits, failed_motor,
            detection_time: see :class:`Controller`.
    """

    def __init__(self, model, *, kp: float | None = None, ki: float | None = None, kd: float | None = None,
                 sample_time: float | None = None, preload: float = 0.0, **distribution):
        params = getattr(model, "params", None)
        if not isinstance(params, R4Params) or not callable(getattr(model, "task_space_terms", None)):
            raise InvalidParameterError(f"model must be a task-space model (R4Params params and task_space_terms(x, "
                                        f"xdot)), got {describe(model)}", "model")
        super().__init__(params, sample_time=sample_time, preload=preload, **distribution)
        self.model = model
        p = self.params
        mtot = real(getattr(model, "mtot", p.mtot), "model.mtot", low=0.0, low_open=True, unit="kg",
                    error=InvalidParameterError)
        self.kp = check_gain(p.kp / mtot if kp is None else kp, "kp")
        self.ki = check_gain(p.ki / mtot if ki is None else ki, "ki")
        self.kd = check_gain(p.kd / mtot if kd is None else kd, "kd")
        fast_terms, kernel = getattr(model, "fast_terms", None), getattr(model, "kernel", None)
        self._terms = fast_terms() if callable(fast_terms) else None
        self._model_kernel = kernel() if callable(kernel) and self._terms is not None else None
        # the whole sample in one compiled call when the model is the simplified one (and not overridden)
        self._simplified = isinstance(model, SimplifiedModel) and self._terms is not None
        self.reset()

    @property
    def integral(self) -> np.ndarray:
        """(3,) ∫e dt [m·s] so far."""
        return self.state[S.INTEGRAL:S.INTEGRAL + 3].copy()

    def gains(self) -> dict[str, float]:
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "preload": self.preload,
                **self._distribution_description()}

    def __repr__(self) -> str:
        return f"{super().__repr__()[:-1]}, model={self.model!r})"

    def law_gains(self) -> tuple:
        """(kp, ki, kd, Ts, preload, FK tolerance, FK iterations, inverse limit), then the distribution block
        (Controller.distribution_gains), as the kernels take them."""
        return (self.kp, self.ki, self.kd, self.sample_time, self.preload, FK_TOLERANCE, float(FK_ITERATIONS),
                INVERSE_LIMIT, *self.distribution_gains())

    def _force(self, x, v, acc) -> tuple[float, float, float]:
        """M(x)·acc + c(x, v) + g(x) [N]."""
        if self._terms is not None:
            (a, b, c, d, e, f), (b0, b1, b2) = self._terms(x, v)
            return (a * acc[0] + b * acc[1] + c * acc[2] + b0, b * acc[0] + d * acc[1] + e * acc[2] + b1,
                    c * acc[0] + e * acc[1] + f * acc[2] + b2)
        terms = self.model.task_space_terms(np.array(x), np.array(v))
        return tuple((terms.mass @ np.asarray(acc) + terms.bias + terms.gravity).tolist())

    def kernel(self):
        mk = self._model_kernel
        if mk is None:
            return None
        return self._kernel(ComputedTorque, CT_SIMPLIFIED if mk.kind == SIMPLIFIED else CT_TREE, mk)

    def command(self, x, xdot, acceleration, t: float = 0.0) -> np.ndarray:
        """Γ = H(x)ᵀ·(M(x)·ẍ + c(x, ẋ) + g(x)) [N·m], (4,) (split by the controller's distribution, at
        time t [s]): the torques that give the plate the acceleration ``acceleration`` (3,) at the state
        (x, ẋ) (3,) each, if the model is right."""
        x, v, acc = vector(x, 3, "x"), vector(xdot, 3, "xdot"), vector(acceleration, 3, "acceleration")
        t = real(t, "t", unit="s")
        est = self._legs.evaluate(x, level=legs.JACOBIAN)
        jm = est[:, legs.JX:legs.JZ + 1]
        f = self._force(tuple(x.tolist()), tuple(v.tolist()), tuple(acc.tolist()))
        ok, ninv, measure = _sym3.inv_sym3(*_sym3.normal_matrix(np.ascontiguousarray(jm)), INVERSE_LIMIT)
        if not ok:
            legs.raise_parallel(measure)
        tau = np.empty(4)
        saved = self.state.copy()
        distribute(est, ninv, *f, self.preload, np.array(self.law_gains()), _DISTRIBUTION, t, self.state, tau)
        if not np.isfinite(tau).all():
            self.state[:] = saved
            finite_result(tau, "the torque Γ", xdot=v, acceleration=acc)
        return tau

    def compute(self, t: float, q_measured, reference: TrajectorySample) -> np.ndarray:
        t, q, xd, vd, ad = self._arguments(t, q_measured, reference)
        table, gains = self._legs.table, self.law_array()
        mk = self._model_kernel
        if mk is not None and mk.kind == TREE:  # the whole sample compiled, on the generated terms
            status = self._call(checked_law_tree, (table, gains, self.state, t, q, xd, vd, ad, mk.table,
                                                   mk.parameters, mk.index, mk.friction, self._lw))
            tau = self._tau.copy()
        elif self._simplified:
            m = self.model
            status = self._call(checked_law_simplified, (table, gains, self.state, t, q, xd, vd, ad, m._legs.table,
                                                         m.mtot, m.itot, self._lw))
            tau = self._tau.copy()
        else:
            tau = np.empty(4)
            status = self._generic(t, *self._converted(q, xd, vd, ad), gains, tau)
        self._check_status(status, q, xd, vd, ad, tau)
        return tau

    def _generic(self, t, q, xd, vd, ad, gains, tau):
        """One sample on a model without compiled terms (its task_space_terms in Python), as the checked
        laws run it: the status, Γ in ``tau``, where it failed in ``_failure``."""
        failure = self._failure
        bad = bad_input(q, xd, vd, ad)
        if bad >= 0:
            return failed(failure, legs.NONFINITE, bad, MEASURED, 0.0, 0.0, 0.0)
        saved = self.state.copy()
        work = self._lw[EST_LEGS]
        status, leg, x0, x1, x2, v, acc, ninv = command_acceleration(self._legs.table, gains, self.state, q, xd, ad,
                                                                     self._lw)
        if status != legs.OK:
            return failed(failure, status, leg, MEASURED, x0, x1, x2)
        try:
            f0, f1, f2 = (float(f) for f in self._force((x0, x1, x2), v, acc))
        except BaseException:
            self.state[:] = saved
            raise
        distribute(work, ninv, f0, f1, f2, gains[4], np.array(gains), _DISTRIBUTION, t, self.state, tau)
        if not np.isfinite(tau).all():
            self.state[:] = saved
            return failed(failure, legs.NONFINITE, OUTPUT, MEASURED, x0, x1, x2)
        return legs.OK


#: where the distribution block starts in ComputedTorque.law_gains
_DISTRIBUTION = 8


@njit(cache=True, _nrt=False)
def command_acceleration(table, gains, st, q, xd, ad, lw):
    """The feedback part of one sample: (status, leg, x_m (3 numbers), ẋ_m (3), commanded ẍ (3), (JmᵀJm)⁻¹).

    ẋ_m is the backward difference of the estimates (base.backward_velocity: zero at the first sample);
    Jm(x_m) goes into ``lw[EST_LEGS]`` (``lw``: base.new_law_work), evaluated at ẋ_m (J̇m·ẋ_m there too:
    base.estimate).
    """
    kp, ki, kd, ts, tol, iterations, limit = gains[0], gains[1], gains[2], gains[3], gains[5], gains[6], gains[7]
    status, i, x0, x1, x2, v, ninv = estimate(table, st, q[0], q[1], q[2], q[3], tol, int(iterations), limit,
                                              lw[EST_LEGS], lw[FK], ts)
    zero = (0.0, 0.0, 0.0)
    if status != legs.OK:
        return status, i, x0, x1, x2, zero, zero, ninv
    p = S.PREV_X
    st[p], st[p + 1], st[p + 2], st[S.HAS_PREV_X] = x0, x1, x2, 1.0
    acc = pid(st, xd[0] - x0, xd[1] - x1, xd[2] - x2, kp, ki, kd, ts, ad[0], ad[1], ad[2])
    return legs.OK, -1, x0, x1, x2, v, acc, ninv


@njit(cache=True, _nrt=False)
def law_simplified(table, gains, st, t, q, xd, ad, model_table, mtot, itot, lw):
    """One sample on the simplified model (M, c of eq. 1/7 at x_m): (status, leg, side, x_m (3)), Γ in ``lw``
    (the work array, base.new_law_work: row TAU of slab OWN). The model is the controller's robot
    (``model_table`` is ``table``: ComputedTorque takes its params from its model), so the legs the estimate
    evaluates at (x_m, ẋ_m) are the model's terms' too: evaluated once."""
    tau = lw[OWN, TAU, :4]
    tau[:] = 0.0
    work = lw[EST_LEGS]
    status, i, x0, x1, x2, v, acc, ninv = command_acceleration(table, gains, st, q, xd, ad, lw)
    if status != legs.OK:
        return status, i, MEASURED, x0, x1, x2
    status, i, (a, b, c, d, e, f), (b0, b1, b2) = simplified.terms(model_table, mtot, itot, x0, x1, x2, v[0], v[1],
                                                                   v[2], work, True)
    if status != legs.OK:
        return status, i, MEASURED, x0, x1, x2
    m0 = a * acc[0] + b * acc[1] + c * acc[2] + b0
    m1 = b * acc[0] + d * acc[1] + e * acc[2] + b1
    m2 = c * acc[0] + e * acc[1] + f * acc[2] + b2
    distribute(work, ninv, m0, m1, m2, gains[4], gains, _DISTRIBUTION, t, st, tau)
    return legs.OK, -1, MEASURED, x0, x1, x2


@njit(cache=True, _nrt=False)
def law_tree(table, gains, st, t, q, xd, ad, model_table, p, index, friction, tw, lw):
    """One sample on the closed-loop model's generated terms (M, c + g at x_m, friction excluded as in
    task_space_terms; r4pin.tree_dynamics, ``tw`` its work): (status, leg, side, x_m (3)), Γ in ``lw`` (the
    work array, base.new_law_work: row TAU of slab OWN)."""
    tau = lw[OWN, TAU, :4]
    tau[:] = 0.0
    work = lw[EST_LEGS]
    status, i, x0, x1, x2, v, acc, ninv = command_acceleration(table, gains, st, q, xd, ad, lw)
    if status != legs.OK:
        return status, i, MEASURED, x0, x1, x2
    model_work = lw[MODEL_LEGS]
    status, i = tree_dynamics.terms(model_table, p, index, x0, x1, x2, v[0], v[1], v[2], model_work, tw)
    out = tw[5]
    if status != legs.OK:
        return status, i, MEASURED, x0, x1, x2
    a, b, c, d, e, f = out[0], out[1], out[2], out[3], out[4], out[5]
    m0 = a * acc[0] + b * acc[1] + c * acc[2] + out[6]
    m1 = b * acc[0] + d * acc[1] + e * acc[2] + out[7]
    m2 = c * acc[0] + e * acc[1] + f * acc[2] + out[8]
    distribute(work, ninv, m0, m1, m2, gains[4], gains, _DISTRIBUTION, t, st, tau)
    return legs.OK, -1, MEASURED, x0, x1, x2


@checked_kernel(TABLE, nbt.float64, nbt.float64)
def checked_law_simplified(table, gains, st, t, q, xd, vd, ad, model_table, mtot, itot, lw):
    """:func:`law_simplified` as compute() runs it (see r4pin.control.dual_space.checked_law)."""
    bad = bad_input(q, xd, vd, ad)
    if bad >= 0:
        return failed(lw[OWN, FAILED], legs.NONFINITE, bad, MEASURED, 0.0, 0.0, 0.0)
    save_state(st, lw)
    status, i, side, x0, x1, x2 = law_simplified(table, gains, st, t, q, xd, ad, model_table, mtot, itot, lw)
    return checked_end(status, i, side, x0, x1, x2, st, lw)


@checked_kernel(TABLE, VECTOR, nbt.int64[:, ::1], VECTOR)
def checked_law_tree(table, gains, st, t, q, xd, vd, ad, model_table, p, index, friction, lw):
    """:func:`law_tree` as compute() runs it (see r4pin.control.dual_space.checked_law)."""
    bad = bad_input(q, xd, vd, ad)
    if bad >= 0:
        return failed(lw[OWN, FAILED], legs.NONFINITE, bad, MEASURED, 0.0, 0.0, 0.0)
    save_state(st, lw)
    status, i, side, x0, x1, x2 = law_tree(table, gains, st, t, q, xd, ad, model_table, p, index, friction,
                                                tree_dynamics.new_work(index.shape[0]), lw)
    return checked_end(status, i, side, x0, x1, x2, st, lw)
