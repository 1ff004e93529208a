"""The controller protocol every r4pin controller satisfies (docs/model.md §3).

A controller runs once a sample, at t_k = k·Ts. It sees only the four
measured joint positions q_m and the reference sample (x_d, ẋ_d, ẍ_d) at
t_k, and returns the four motor torques Γ_k [N·m]; the simulator holds Γ_k
over [t_k, t_k + Ts) and saturates it at ±Γmax, motor by motor, so a
controller never clips its own output. State such as an integral lives in
the controller (:attr:`Controller.state`, laid out in
:mod:`r4pin.control.state`) and :meth:`Controller.reset` clears it.

Before a run the simulator calls the optional hook :meth:`Controller.prepare`
with every sample instant and the whole reference; the built-in controllers
need nothing from it.

A user-defined variant subclasses :class:`Controller` and writes
:meth:`~Controller.compute`; :meth:`~Controller.measure`,
:meth:`~Controller.joint_reference` and :meth:`~Controller.distribute` give
it the plate estimate, the joint reference and the torque distribution of
the built-in controllers (see examples/custom_controller.py).
"""

from __future__ import annotations

import math
import sys
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numba import njit
from numba import types as nbt

from .. import _sym3, distribution_kernels, legs
from .._validate import array, describe, finite_result, real, robot, vector, whole
from ..errors import InvalidInputError, InvalidParameterError, SingularityError
from ..legs import INVERSE_LIMIT, Legs
from ..params import N_LEGS, R4Params
from ..plant import PlantKernel, no_friction
from ..trajectories import TrajectorySample
from ..trajectories.base import as_reference, reference_vectors
from . import state as S

__all__ = ["Controller", "PlateEstimate", "JointReference", "ControllerKernel", "check_gain", "FK_TOLERANCE",
           "FK_ITERATIONS"]

#: FK of the plate estimate: step length [m] at which Gauss–Newton stops, and its iteration cap
FK_TOLERANCE = 1e-10
FK_ITERATIONS = 50

#: Where a compiled law failed: at the measured configuration or at the reference
MEASURED, REFERENCE = 0, 1

#: Kinds of compiled law (r4pin.sampled_loop)
DUAL_SPACE, JOINT_PID, CT_SIMPLIFIED, CT_TREE = 1, 2, 3, 4

# ---------------------------------------------------------------- a law's work array
#: Slabs of a law's work array (:func:`new_law_work`, (LAW_SLABS, 4, legs.OUT_COLUMNS), allocated once a
#: run or a controller, so that a sample allocates nothing): the legs at the reference (legs.point's out),
#: at the estimate x_m, and of a computed torque's model at x_m; the forward kinematics' work (legs.forward,
#: its first legs.FORWARD_COLUMNS columns); and slab OWN: Γ in row TAU's first 4 entries, the state a
#: checked law saves in row SAVED's first state.SIZE, a checked law's failure record in row FAILED's first
#: FAILURE_SIZE (see :func:`failed`).
REF_LEGS, EST_LEGS, MODEL_LEGS, FK, OWN = 0, 1, 2, 3, 4
LAW_SLABS = 5
TAU, SAVED, FAILED = 0, 1, 2
#: A checked law's failure record: leg (or argument index), side (MEASURED, REFERENCE), x_m (3)
FAILURE_SIZE = 5
assert S.SIZE <= legs.OUT_COLUMNS and legs.FORWARD_COLUMNS <= legs.OUT_COLUMNS and FAILURE_SIZE <= legs.OUT_COLUMNS


@njit(cache=True)
def new_law_work():
    """A law's work array (layout above); compiled, so that a compiled run allocates its own."""
    return np.zeros((LAW_SLABS, 4, legs.OUT_COLUMNS))


#: numba types of a C-contiguous float64 vector and of a leg table (r4pin.legs: read-only), as the
#: checked laws' signatures name them
VECTOR, TABLE = nbt.float64[::1], nbt.Array(nbt.float64, 2, "C", readonly=True)
#: and of a law's work array (new_law_work)
LAW_WORK = nbt.float64[:, :, ::1]


def checked_kernel(*model):
    """Decorator of a checked law: compiled (or loaded from numba's cache) for :func:`checked_signature`
    ``(*model)`` at its first call, not at import (a signature given to ``njit`` compiles at once, and
    the tree's law takes a third of a second to load: most programs never call compute() from Python).
    The first call replaces the module's name by the compiled dispatcher, so later calls go straight to
    it."""

    def wrap(py_func):
        compiled = []

        def first_call(*args):
            if not compiled:  # (a caller holding this function, not the module's name, comes here again)
                compiled.append(njit(checked_signature(*model), cache=True)(py_func))
                setattr(sys.modules[py_func.__module__], py_func.__name__, compiled[0])
            return compiled[0](*args)

        first_call.__doc__, first_call.__name__, first_call.py_func = py_func.__doc__, py_func.__name__, py_func
        return first_call

    return wrap


def checked_signature(*model) -> nbt.Type:
    """The numba signature of a checked law (what :meth:`Controller.compute` calls): status (int) of
    table, gains, state, t, q, x_d, ẋ_d, ẍ_d, then ``model``'s argument types, then the law's work array
    (:func:`new_law_work`: Γ and the failure record come back in it); float64 C-contiguous arrays. Explicit,
    so that numba refuses anything else (TypeError) instead of compiling for it: the arguments a caller gave
    are converted only then (:meth:`Controller._call`), and a checked call costs no per-array test in Python
    (every array argument costs the dispatcher about 0.05 µs: hence one work array for Γ and the record)."""
    return nbt.int64(TABLE, VECTOR, VECTOR, nbt.float64, VECTOR, VECTOR, VECTOR, VECTOR, *model, LAW_WORK)


class ControllerKernel(NamedTuple):
    """What a compiled run needs of a controller, all numbers (see r4pin.sampled_loop).

    Attributes:
        kind: DUAL_SPACE (also the Cartesian PID), JOINT_PID, CT_SIMPLIFIED, CT_TREE.
        table: (4, legs.TABLE_COLUMNS) the controller's robot.
        gains: the law's gains as its ``law_gains()`` gives them, as an array.
        state: the controller's own :attr:`Controller.state` (updated in place by the run).
        model: a computed torque's model (r4pin.plant.PlantKernel); an unused one otherwise.
    """

    kind: int
    table: np.ndarray
    gains: np.ndarray
    state: np.ndarray
    model: PlantKernel


class PlateEstimate(NamedTuple):
    """What the controller knows of the plate at one sample (nominal geometry).

    Attributes:
        x: (3,) x_m = FK(q_m) [m], least squares over the four encoders.
        jm: (4, 3) inverse Jacobian Jm(x_m) [rad/m].
        h: (3, 4) H = Jm⁺ at x_m [m/rad] (eq. 3).
    """

    x: np.ndarray
    jm: np.ndarray
    h: np.ndarray


class JointReference(NamedTuple):
    """The reference mapped to joint space at one sample (nominal geometry).

    Attributes:
        q: (4,) q_d = IK(x_d) [rad].
        qdot: (4,) q̇_d = Jm(x_d)·ẋ_d [rad/s].
        qddot: (4,) q̈_d = Jm(x_d)·ẍ_d + J̇m(x_d)·ẋ_d [rad/s²], exact at t_k.
        jm: (4, 3) Jm(x_d) [rad/m].
    """

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    jm: np.ndarray


def check_gain(value, name: str) -> float:
    """A gain as a float: any real number >= 0 and finite (r4pin._validate's rules), else InvalidParameterError."""
    return real(value, f"gain {name}", low=0.0, error=InvalidParameterError)


#: the arguments of compute() in the order the checked kernels name them (the ``leg`` of a NONFINITE status)
ARGUMENTS = ("q_measured", "reference.position", "reference.velocity", "reference.acceleration")
#: and their lengths
ARGUMENT_LENGTHS = (N_LEGS, 3, 3, 3)

#: the ``leg`` of a NONFINITE status when the inputs were finite but the torque is not (it overflowed)
OUTPUT = -1


class Controller(ABC):
    """Base class of the controllers: a sample time, a state, one law.

    Args:
        params: the robot as the controller believes it to be (nominal
            geometry: any leg errors in ``params`` are taken as known).
            Default: the paper's robot.
        sample_time: Ts [s]; default ``params.sample_time`` (0.1 ms).
        preload: constant internal preload [N·m] added along the null space
            of Jmᵀ(x_m) by :meth:`distribute` (0: minimum-norm torques Hᵀ·f).
        distribution: how the Cartesian laws split their plate force over the
            four motors (an :class:`r4pin.distribution.Strategy`); default the
            paper's minimum 2-norm split τ = Hᵀ·f (+ ``preload``).
        limits: the torque bounds [N·m] the strategy works within, one number
            or four (default ``params.torque_limit``); the simulator still
            saturates at ±Γmax.
        failed_motor, detection_time: the law reconfigured for the three other
            motors: from ``detection_time`` [s] on, motor ``failed_motor`` (0–3)
            gets zero torque and the others produce the plate force alone.
    """

    def __init__(self, params: R4Params | None = None, *, sample_time: float | None = None, preload: float = 0.0,
                 distribution=None, limits=None, failed_motor: int | None = None, detection_time: float = 0.0):
        from ..distribution import DistributionKind, Strategy, per_motor

        self.params = R4Params() if params is None else robot(params, error=InvalidParameterError)
        ts = self.params.sample_time if sample_time is None else sample_time
        ts = real(ts, "sample_time", low=0.0, high=0.01, low_open=True, unit="s", error=InvalidParameterError)
        preload = real(preload, "preload", unit="N·m", error=InvalidParameterError)
        strategy = Strategy.min_2_norm() if distribution is None else distribution
        if not isinstance(strategy, Strategy):
            raise InvalidParameterError(f"distribution must be an r4pin.distribution.Strategy or None, got "
                                        f"{describe(distribution)}", "distribution")
        if preload and strategy.kind != DistributionKind.MIN_2_NORM:
            raise InvalidParameterError(f"preload applies to the minimum 2-norm split; the {strategy.kind.name} "
                                        "strategy takes its own (Strategy.preload(..., reference))", "preload")
        bounds = per_motor(self.params.torque_limit if limits is None else limits, "limits")
        if np.any(strategy.lower > bounds):
            raise InvalidParameterError(f"the strategy's preload_min {strategy.lower.tolist()} exceeds the limits "
                                        f"{bounds.tolist()} N·m", "limits")
        if failed_motor is not None:
            failed_motor = whole(failed_motor, "failed_motor", low=0, high=3, error=InvalidParameterError)
        detection_time = real(detection_time, "detection_time", unit="s", error=InvalidParameterError)
        self.sample_time = float(ts)
        self.preload = float(preload)
        self.distribution = strategy
        self.limits = bounds
        self.failed_motor = failed_motor
        self.detection_time = float(detection_time)
        self._legs = Legs(self.params)
        #: the per-run state (r4pin.control.state), updated in place by the compiled laws
        self.state = np.zeros(S.SIZE)
        self.state[S.LAMBDA] = math.nan
        #: the checked laws' work array (new_law_work), and views of it: Γ as the last one left it (compute()
        #: returns a copy), and where one that failed left its leg, side and x_m (see :func:`failed`)
        self._lw = new_law_work()
        self._tau = self._lw[OWN, TAU, :N_LEGS]
        self._failure = self._lw[OWN, FAILED, :FAILURE_SIZE]

    def __setattr__(self, name: str, value) -> None:
        # Any assignment (a gain, the strategy, the limits) drops the cached law gains (see law_array); the
        # limits are kept as a read-only copy, so that they change by assignment only.
        if name == "limits" and isinstance(value, np.ndarray):
            value = np.array(value, dtype=float)
            value.flags.writeable = False
        object.__setattr__(self, name, value)
        self.__dict__.pop("_law_array", None)

    def law_array(self) -> np.ndarray:
        """``law_gains()`` as the float64 array the compiled laws take, built once and again after any
        attribute of the controller is assigned (the hot path of :meth:`compute` then passes no tuple)."""
        cached = self.__dict__.get("_law_array")
        if cached is None:
            cached = np.array(self.law_gains(), dtype=float)
            object.__setattr__(self, "_law_array", cached)
        return cached

    def reset(self) -> None:
        """Forget the state of the previous run (estimates, integrals, previous errors).

        Subclasses that keep state of their own extend this and call ``super().reset()``.
        """
        self.state[:] = 0.0
        self.state[S.LAMBDA] = math.nan

    def prepare(self, times: np.ndarray, reference: TrajectorySample) -> None:
        """Optional hook, called by :func:`r4pin.simulate` after :meth:`reset` and before the
        first sample, with every sample instant and the reference there.

        A controller may precompute whatever depends on the reference only;
        the torques must not depend on whether this was called (beyond
        round-off). The default does nothing.

        Args:
            times: (N,) sample instants t_k [s], increasing.
            reference: x_d, ẋ_d, ẍ_d at those instants, each (N, 3).
        """
        return None

    @abstractmethod
    def compute(self, t: float, q_measured: np.ndarray, reference: TrajectorySample) -> np.ndarray:
        """Motor torques Γ_k [N·m], shape (4,), at sample time t = t_k [s].

        Args:
            t: sample instant t_k [s].
            q_measured: (4,) measured joint positions q_m,k [rad].
            reference: x_d, ẋ_d, ẍ_d at t_k, each of shape (3,).
        """

    def __call__(self, t: float, q_measured: np.ndarray, reference: TrajectorySample) -> np.ndarray:
        return self.compute(t, q_measured, reference)

    def gains(self) -> dict[str, float]:
        """The controller's gains by name, in SI units (for result metadata)."""
        return {"preload": self.preload, **self._distribution_description()}

    def _distribution_description(self) -> dict[str, float]:
        """The distribution settings that differ from the paper's, by name (for gains())."""
        out = {}
        s = self.distribution
        if s.kind != 0:
            out["distribution"] = float(int(s.kind))
            out["preload_reference"] = s.preload_reference
            out.update({f"preload_min{i}": v for i, v in enumerate(s.lower.tolist()) if v})
        if np.any(self.limits != self.params.torque_limit):
            out.update({f"limit{i}": v for i, v in enumerate(self.limits.tolist())})
        if self.failed_motor is not None:
            out["failed_motor"] = float(self.failed_motor)
            out["detection_time"] = self.detection_time
        return out

    def distribution_gains(self) -> tuple:
        """The distribution block the compiled laws read (after their own gains): strategy kind, λ_ref,
        bounds (4), τmin (4), failed motor (−1: none), detection time [s]."""
        s = self.distribution
        lower = s.preload_min if isinstance(s.preload_min, tuple) else (s.preload_min,) * len(self.limits)
        return (float(int(s.kind)), s.preload_reference, *self.limits.tolist(), *lower,
                -1.0 if self.failed_motor is None else float(self.failed_motor), self.detection_time)

    def kernel(self) -> ControllerKernel | None:
        """The law as a compiled run takes it, or None (the default: simulate calls :meth:`compute`).

        The built-in controllers return one unless a subclass overrides ``compute``.
        """
        return None

    def _kernel(self, reference: type, kind: int, model: PlantKernel | None = None) -> ControllerKernel | None:
        """A ControllerKernel of this law, if ``compute`` is ``reference``'s own."""
        if type(self).compute is not reference.compute:
            return None
        if model is None:
            model = PlantKernel(0, self._legs.table, 0.0, 0.0, np.empty(0), np.empty((0, 1), dtype=np.int64),
                                no_friction())
        return ControllerKernel(kind, self._legs.table, self.law_array().copy(), self.state, model)

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v:g}" for k, v in self.gains().items())
        return f"{type(self).__name__}({inner}, sample_time={self.sample_time:g})"

    # ------------------------------------------------------------------
    # helpers for controllers of one's own (NumPy in, NumPy out; the same compiled code as the built-ins)
    def measure(self, q_measured) -> PlateEstimate:
        """x_m = FK(q_m) (warm-started from the previous samples), Jm and H at x_m; q_measured (4,) [rad]."""
        q = vector(q_measured, 4, "q_measured")
        status, leg, x0, x1, x2, rows, ninv = measure(self._legs.table, self.state, q[0], q[1], q[2], q[3],
                                                      FK_TOLERANCE, FK_ITERATIONS, INVERSE_LIMIT)
        if status != legs.OK:
            self._raise(status, leg, MEASURED, (x0, x1, x2), None)
        n = np.array([[ninv[0], ninv[1], ninv[2]], [ninv[1], ninv[3], ninv[4]], [ninv[2], ninv[4], ninv[5]]])
        return PlateEstimate(np.array([x0, x1, x2]), rows, n @ rows.T)

    def joint_reference(self, reference: TrajectorySample) -> JointReference:
        """q_d = IK(x_d), q̇_d and q̈_d = Jm·ẍ_d + J̇m·ẋ_d at x_d (exact, analytic); each vector of
        ``reference`` (3,)."""
        xd, vd, ad = reference_vectors(reference)
        out = self._legs.evaluate(xd, vd, level=legs.VELOCITY)
        jm = out[:, legs.JX:legs.JZ + 1].copy()
        qddot = jm @ ad + out[:, legs.JD]
        finite_result((out[:, legs.QD], qddot), "the joint reference", velocity=vd, acceleration=ad)
        return JointReference(out[:, legs.Q].copy(), out[:, legs.QD].copy(), qddot, jm)

    def distribute(self, force, estimate: PlateEstimate, t: float = 0.0) -> np.ndarray:
        """The motor torques that produce the plate force ``force`` (3,) [N] at x_m, by the controller's
        distribution (default Γ = Hᵀ·f, eq. 5, + preload·n, n spanning null(Jmᵀ)); the compiled laws'
        own split (:func:`distribute`), so the previous sample's λ is kept in :attr:`state`. ``estimate``:
        a :class:`PlateEstimate` (its ``jm`` (4, 3) is used); t [s]."""
        f = vector(force, 3, "force")
        jm = getattr(estimate, "jm", None)
        if jm is None:
            raise InvalidInputError(f"estimate must be a PlateEstimate (from measure()), got {describe(estimate)}")
        jm = np.ascontiguousarray(array(jm, "estimate.jm", (N_LEGS, 3)))
        t = real(t, "t", unit="s")
        a, b, c, d, e, g = _sym3.normal_matrix(jm)
        ok, ninv, measure = _sym3.inv_sym3(a, b, c, d, e, g, INVERSE_LIMIT)
        if not ok:
            legs.raise_parallel(measure)
        work = np.zeros((4, legs.OUT_COLUMNS))
        work[:, legs.JX:legs.JZ + 1] = jm
        tau = np.empty(4)
        saved = self.state.copy()
        distribute(work, ninv, f[0], f[1], f[2], self.preload, np.array(self.distribution_gains()), 0, t,
                   self.state, tau)
        if not np.isfinite(tau).all():
            self.state[:] = saved
            finite_result(tau, "the distributed torque", force=f, jm=jm)
        return tau

    def _arguments(self, t, q_measured, reference):
        """compute()'s arguments as the checked kernels take them: (t, q, x_d, ẋ_d, ẍ_d): t a finite float
        here; the four arrays as given (checked by the kernel's signature, then :meth:`_call`, and by
        :func:`bad_input`)."""
        if type(t) is not float or t - t != 0.0:  # t − t is 0 for a finite float only
            t = real(t, "t", unit="s")
        if type(reference) is not TrajectorySample:
            reference = as_reference(reference)
        xd, vd, ad = reference
        return t, q_measured, xd, vd, ad

    @staticmethod
    def _converted(q, xd, vd, ad) -> tuple:
        """compute()'s four arrays as (4,) and (3,) C-contiguous float64 arrays (a read-only one copied: numba
        types it apart), or the typed error."""
        out = []
        for value, n, name in zip((q, xd, vd, ad), ARGUMENT_LENGTHS, ARGUMENTS, strict=True):
            a = vector(value, n, name, finite=False)
            out.append(a if a.flags.writeable else a.copy())
        return tuple(out)

    def _call(self, kernel, args: tuple):
        """``kernel(*args)``, a checked law (:func:`checked_signature`; q, x_d, ẋ_d, ẍ_d at args[4:8]): if
        numba refuses their types, they are converted (or refused with a typed error) and the call made
        again."""
        try:
            return kernel(*args)
        except (TypeError, ValueError):  # not float64 C-contiguous arrays: a list, a 2-D array, ... (numba's
            # dispatcher raises TypeError for no matching signature, ValueError for what it cannot type)
            return kernel(*args[:4], *self._converted(*args[4:8]), *args[8:])

    def _check_status(self, status: int, q, xd, vd, ad, tau) -> None:
        """Raise the typed error of a checked law's status (nothing for OK), from what it left in
        ``_failure``."""
        if status != legs.OK:
            f = self._failure
            self._fail(status, int(f[0]), int(f[1]), (float(f[2]), float(f[3]), float(f[4])), q, xd, vd, ad, tau)

    def _fail(self, status: int, leg: int, side: int, x, q, xd, vd, ad, tau=None):
        """The typed error of a failed checked kernel: a non-finite argument, an overflow, or :meth:`_raise`'s."""
        if status == legs.NONFINITE:
            if leg >= 0:  # the argument of the wrong length, or not finite
                vector((q, xd, vd, ad)[leg], ARGUMENT_LENGTHS[leg], ARGUMENTS[leg])
            finite_result(tau, "the torque Γ", q_measured=q, reference_velocity=vd, reference_acceleration=ad,
                          **self.gains())
        self._raise(status, leg, side, x, TrajectorySample(xd, vd, ad))

    def _raise(self, status: int, leg: int, side: int, x, reference):
        """The typed error of a failed compiled law (at x_m, or at the reference x_d)."""
        if side == REFERENCE:
            self._legs.raise_for(status, np.asarray(reference.position, dtype=float), leg)
        if status == legs.PARALLEL:
            raise SingularityError(f"the plate estimate is singular at x_m = {tuple(round(v, 6) for v in x)}: "
                                   "the four forearms do not fix the plate (parallel singularity)",
                                   kind="parallel", measure=0.0)
        self._legs.raise_for(status, x, leg)


# ---------------------------------------------------------------- kernels


@njit(cache=True, inline="always")
def failed(failure, status, leg, side, x0, x1, x2):
    """Record where a checked law failed in ``failure`` (FAILURE_SIZE) and return its ``status``: the
    checked laws return a status only, and write Γ into an array the caller owns (measured: boxing a
    returned tuple holding a new array costs about 1 µs a call from Python, a quarter of a DualSpace call)."""
    failure[0], failure[1], failure[2], failure[3], failure[4] = leg, side, x0, x1, x2
    return status


@njit(cache=True, inline="always")
def save_state(st, lw):
    """The start of a checked law: the state ``st`` saved in the work array ``lw`` (:func:`new_law_work`)."""
    saved = lw[OWN, SAVED, :st.shape[0]]
    saved[:] = st


@njit(cache=True, inline="always")
def checked_end(status, i, side, x0, x1, x2, st, lw):
    """The end of a checked law (see r4pin.control.dual_space.checked_law): Γ (the law's, in the work array
    ``lw``) left there, a non-finite Γ refused (status NONFINITE, leg OUTPUT) with the state
    restored to the one :func:`save_state` saved, the status returned and where it failed recorded in ``lw``."""
    if status == legs.OK and not all_finite(lw[OWN, TAU, :4]):
        st[:] = lw[OWN, SAVED, :st.shape[0]]
        status, i = legs.NONFINITE, OUTPUT
    return failed(lw[OWN, FAILED], status, i, side, x0, x1, x2)


@njit(cache=True)
def bad_input(q, xd, vd, ad):
    """The index (in :data:`ARGUMENTS`) of the first of compute()'s arrays of the wrong length (4 for q,
    3 for the others) or holding NaN or ±inf, or −1."""
    if len(q) != 4:
        return 0
    if len(xd) != 3:
        return 1
    if len(vd) != 3:
        return 2
    if len(ad) != 3:
        return 3
    for i in range(4):
        if not math.isfinite(q[i]):
            return 0
    for i in range(3):
        if not math.isfinite(xd[i]):
            return 1
    for i in range(3):
        if not math.isfinite(vd[i]):
            return 2
    for i in range(3):
        if not math.isfinite(ad[i]):
            return 3
    return -1


@njit(cache=True)
def all_finite(tau):
    """True if every entry of ``tau`` is finite."""
    for i in range(tau.shape[0]):
        if not math.isfinite(tau[i]):
            return False
    return True


@njit(cache=True, _nrt=False)
def estimate(table, st, q0, q1, q2, q3, tol, iterations, limit, work, fk, ts_rates):
    """The plate estimate of one sample: (status, leg, x_m (3 numbers), ẋ_m (3), (JmᵀJm)⁻¹ (6)).

    x_m = FK(q_m) by Gauss–Newton warm-started from the last two estimates in
    ``st`` (extrapolated linearly; ``fk``: legs.forward's work), Jm(x_m) into the rows of ``work`` (legs
    level RATES: Jm rows, no angle), evaluated at ẋ_m = 0, or with ``ts_rates`` > 0 at the velocity estimate
    :func:`backward_velocity` (ts_rates its Ts): J̇m·ẋ_m is then in ``work`` too, for a model's terms at
    (x_m, ẋ_m) (Jm does not depend on ẋ: the same numbers either way). ``st``'s estimate history is updated
    on success only (not state.PREV_X, which the caller keeps).
    """
    held = st[S.HELD]
    e = S.EST
    p = S.EST_PREV
    if held == 2.0:
        g0, g1, g2 = 2.0 * st[e] - st[p], 2.0 * st[e + 1] - st[p + 1], 2.0 * st[e + 2] - st[p + 2]
    else:
        g0, g1, g2 = st[e], st[e + 1], st[e + 2]
    zero, v = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    status, x0, x1, x2, _ = legs.forward(table, q0, q1, q2, q3, g0, g1, g2, held > 0.0, tol, iterations, limit, fk)
    if status != legs.OK:
        return status, -1, x0, x1, x2, v, zero
    if ts_rates > 0.0:
        v = backward_velocity(st, x0, x1, x2, ts_rates)
    status, i = legs.point(table, x0, x1, x2, v[0], v[1], v[2], legs.RATES, work)  # Jm rows; q is not needed
    if status != legs.OK:
        return status, i, x0, x1, x2, v, zero
    a, b, c, d, f, h = _sym3.normal_matrix(work[:, legs.JX:legs.JZ + 1])
    ok, ninv, _ = _sym3.inv_sym3(a, b, c, d, f, h, limit)
    if not ok:
        return legs.PARALLEL, -1, x0, x1, x2, v, zero
    if held > 0.0:
        st[p], st[p + 1], st[p + 2] = st[e], st[e + 1], st[e + 2]
    st[e], st[e + 1], st[e + 2] = x0, x1, x2
    st[S.HELD] = min(held + 1.0, 2.0)
    return legs.OK, -1, x0, x1, x2, v, ninv


@njit(cache=True, inline="always")
def backward_velocity(st, x0, x1, x2, ts):
    """ẋ_m = (x_m,k − x_m,k−1)/Ts from the previous estimate in ``st`` (state.PREV_X; zero at the first sample)."""
    p = S.PREV_X
    if st[S.HAS_PREV_X] != 0.0:
        return (x0 - st[p]) / ts, (x1 - st[p + 1]) / ts, (x2 - st[p + 2]) / ts
    return 0.0, 0.0, 0.0


@njit(cache=True)
def measure(table, st, q0, q1, q2, q3, tol, iterations, limit):
    """:func:`estimate` with Jm returned: (status, leg, x0, x1, x2, Jm (4, 3), (JmᵀJm)⁻¹)."""
    work, fk = np.empty((4, legs.OUT_COLUMNS)), np.empty((4, legs.FORWARD_COLUMNS))
    status, i, x0, x1, x2, _, ninv = estimate(table, st, q0, q1, q2, q3, tol, iterations, limit, work, fk, 0.0)
    return status, i, x0, x1, x2, work[:, legs.JX:legs.JZ + 1].copy(), ninv


@njit(cache=True, _nrt=False)
def min_norm(work, ninv, f0, f1, f2, tau):
    """τ = Hᵀ·f = Jm·(JmᵀJm)⁻¹·f (eq. 5, the minimum 2-norm torques of the plate force f) into ``tau`` (4,),
    Jm the rows of ``work``, (JmᵀJm)⁻¹ = ``ninv``."""
    w0, w1, w2 = _sym3.sym_mul(ninv, f0, f1, f2)
    for i in range(4):
        tau[i] = work[i, legs.JX] * w0 + work[i, legs.JY] * w1 + work[i, legs.JZ] * w2


# allocates (a strategy's three small arrays): compiled with numba's reference counting wherever it is called
@njit(cache=True, _nrt=True)
def split(work, tau, preload, gains, d, t, st):
    """Choose the internal load: τ ← τ + λ·n in place (n spanning null(Jmᵀ), leg 0's component ≥ 0; the plate
    force Jmᵀ·τ is unchanged). λ by the distribution block ``gains[d:d + 12]`` (Controller.distribution_gains)
    at time t [s]: the paper's λ = ``preload``, or r4pin.distribution's strategy (from the previous sample's λ
    in ``st``, which it updates); with a failed motor (from its detection time) that motor's torque is 0 and
    the others produce the force."""
    kind, failed = int(gains[d]), int(gains[d + 10])
    failing = failed >= 0 and t >= gains[d + 11]
    if kind == 0 and not failing:  # the paper's split, plus a constant preload
        if preload != 0.0:
            n0, n1, n2, n3 = _sym3.null_vector(work[:, legs.JX:legs.JZ + 1])
            tau[0] = tau[0] + preload * n0
            tau[1] = tau[1] + preload * n1
            tau[2] = tau[2] + preload * n2
            tau[3] = tau[3] + preload * n3
        return
    n, upper, lower = np.empty(4), np.empty(4), np.empty(4)
    n[0], n[1], n[2], n[3] = _sym3.null_vector(work[:, legs.JX:legs.JZ + 1])
    for i in range(4):
        upper[i] = 0.0 if failing and i == failed else gains[d + 2 + i]
        lower[i] = gains[d + 6 + i]
    _, lam = distribution_kernels.split_kernel(kind, tau, n, upper, lower, gains[d + 1], st[S.LAMBDA])
    for i in range(4):
        tau[i] = 0.0 if upper[i] <= 0.0 else tau[i] + lam * n[i]
    st[S.LAMBDA] = lam


@njit(cache=True)
def distribute(work, ninv, f0, f1, f2, preload, gains, d, t, st, tau):
    """:func:`min_norm` then :func:`split`: the motor torques of the plate force f by the controller's
    distribution (into ``tau`` (4,))."""
    min_norm(work, ninv, f0, f1, f2, tau)
    split(work, tau, preload, gains, d, t, st)


@njit(cache=True, _nrt=False)
def pid(st, e0, e1, e2, kp, ki, kd, ts, ff0, ff1, ff2):
    """The Cartesian PID of eq. (6) on the error e, plus a feedforward ff (state in ``st``):
    f = Kp·e + Ki·Ts·Σ_{j≤k} e_j + ff + Kd·(e_k − e_{k−1})/Ts (no derivative term at k = 0;
    docs/model.md §3)."""
    i, pe = S.INTEGRAL, S.PREV_ERROR
    i0, i1, i2 = st[i] + ts * e0, st[i + 1] + ts * e1, st[i + 2] + ts * e2
    st[i], st[i + 1], st[i + 2] = i0, i1, i2
    f0, f1, f2 = kp * e0 + ki * i0 + ff0, kp * e1 + ki * i1 + ff1, kp * e2 + ki * i2 + ff2
    if st[S.HAS_PREV_ERROR] != 0.0:
        kdt = kd / ts
        f0, f1, f2 = f0 + kdt * (e0 - st[pe]), f1 + kdt * (e1 - st[pe + 1]), f2 + kdt * (e2 - st[pe + 2])
    st[pe], st[pe + 1], st[pe + 2], st[S.HAS_PREV_ERROR] = e0, e1, e2, 1.0
    return f0, f1, f2
