"""The controller protocol every r4pin controller satisfies (docs/model.md §3, docs/controllers.md).

A controller runs once a sample, at t_k = k·Ts. It sees only the four
measured joint positions q_m and the reference sample (x_d, ẋ_d, ẍ_d) at
t_k, and returns the four motor torques Γ_k [N·m]; the simulator holds Γ_k
over [t_k, t_k + Ts) and saturates it at ±Γmax, motor by motor, so a
controller never clips its own output.

A controller is one of two kinds:

- **compiled**: its class names a per-sample ``law`` (r4pin.control.laws: a
  numba function of the one law signature, composed from
  r4pin.control.blocks) and its parameters (``law_gains()``), and its own
  state's size (``memory_size()``). :func:`r4pin.simulate` runs it inside
  the compiled whole-run loop; :meth:`Controller.compute` runs the same law
  from Python. The built-in controllers are of this kind.
- **Python**: its class writes :meth:`~Controller.compute` (and no law);
  :meth:`~Controller.measure`, :meth:`~Controller.joint_reference` and
  :meth:`~Controller.distribute` give it the blocks' results from Python.
  :func:`r4pin.simulate` then runs its Python loop.

The blocks' state lives in :attr:`Controller.state` (laid out in
:mod:`r4pin.control.state`), a law's own in :attr:`Controller.memory`;
:meth:`Controller.reset` clears both. Before a run the simulator calls the
optional hook :meth:`Controller.prepare` with every sample instant and the
whole reference.

What a controller hands out (:class:`ControllerKernel`, :class:`PlateEstimate`, :class:`JointReference`) is
declared in :mod:`.records`, the checks of its arguments in :mod:`.arguments`, the kernels that run its
blocks from Python (compute()'s checked call, measure(), distribute()) in :mod:`.checked`; this module
exports their names.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .. import _sym3
from .._validate import array, describe, finite_result, real, vector, whole
from ..errors import InvalidInputError, InvalidParameterError, LawError, R4Error, SingularityError
from ..robot import legs
from ..robot.legs import INVERSE_LIMIT, Legs
from ..robot.params import N_LEGS, R4Params, robot
from ..trajectories import TrajectorySample
from ..trajectories.base import as_reference, reference_vectors
from . import laws as L
from . import state as S
from .arguments import _NOT_PLAIN, MODEL_NAMES, _plain, _resolve_model, check_gain
from .blocks import FK_ITERATIONS, FK_TOLERANCE, MEASURED, NO_MODEL, REFERENCE

# (computed_torque and others read compute()'s checks here: base.bad_input, base.OUTPUT, ...)
from .checked import (  # noqa: F401
    _CHECKED,
    ARGUMENT,
    ARGUMENT_LENGTHS,
    ARGUMENTS,
    OUTPUT,
    _compile_checked,
    _distribute,
    _measure,
    _refused_types,
    all_finite,
    bad_input,
)
from .records import ControllerKernel, JointReference, PlateEstimate

__all__ = ["Controller", "PlateEstimate", "JointReference", "ControllerKernel", "check_gain", "FK_TOLERANCE",
           "FK_ITERATIONS", "MEASURED", "REFERENCE"]


class _Prepared(NamedTuple):
    """A controller's context and what compute() passes or reads of it (built once, again after an assignment)."""

    context: L.LawContext
    flat: tuple
    tau: np.ndarray
    failure: np.ndarray
    backup: np.ndarray
    law: object  # the class's law, if it runs compiled (else None)
    rest: tuple  # the checked call's arguments after the reference: gains, memory, tau, backup, the context


class Controller:
    """Base class of the controllers: a sample time, the blocks' state, one law (or a Python ``compute``).

    Args:
        params: the robot as the controller believes it to be (nominal
            geometry: any leg errors in ``params`` are taken as known).
            Default: the model's robot if a model is given, else the paper's.
        model: the controller's dynamic model, for the blocks model_terms and
            model_force: a :class:`r4pin.SimplifiedModel` or
            :class:`r4pin.ClosedLoopModel`, or ``"simplified"`` /
            ``"closed-loop"`` (that model of ``params``); None: none.
        sample_time: Ts [s]; default ``params.sample_time`` (0.1 ms).
        preload: constant internal preload [N·m] added along the null space
            of Jmᵀ(x_m) by the split (0: minimum-norm torques Hᵀ·f).
        distribution: how the Cartesian laws split their plate force over the
            four motors (an :class:`r4pin.control.distribution.Strategy`, or its
            ``to_dict()``); default the paper's minimum 2-norm split τ = Hᵀ·f
            (+ ``preload``).
        limits: the torque bounds [N·m] the strategy works within, one number
            or four (default ``params.torque_limit``); the simulator still
            saturates at ±Γmax.
        failed_motor, detection_time: the law reconfigured for the three other
            motors: from ``detection_time`` [s] on, motor ``failed_motor`` (0–3)
            gets zero torque and the others produce the plate force alone.
    """

    #: the per-sample compiled law (r4pin.control.laws), or None for a controller that writes ``compute``
    law = None
    #: the law reads the joint reference (blocks.joint_position / joint_reference): a compiled run then gives
    #: it the one the pre-run check evaluated at x_d (the same kernel at the same numbers: the same bits)
    reads_joint_reference = False

    def __new__(cls, *args, **kwargs):
        obj = super().__new__(cls)
        object.__setattr__(obj, "_construction", (args, dict(kwargs)))  # for spec(): how it was built
        return obj

    def __init__(self, params: R4Params | None = None, *, model=None, sample_time: float | None = None,
                 preload: float = 0.0, distribution=None, limits=None, failed_motor: int | None = None,
                 detection_time: float = 0.0):
        from .distribution import DistributionKind, Strategy, per_motor

        cls = type(self)
        if _class_law(cls) is None and cls.compute is Controller.compute:
            raise TypeError(f"{cls.__name__} names no law and writes no compute(): a controller does one of them")
        if params is None and model is not None and not isinstance(model, str):
            params = getattr(model, "params", None)
        self.params = R4Params() if params is None else robot(params, error=InvalidParameterError)
        ts = self.params.sample_time if sample_time is None else sample_time
        ts = real(ts, "sample_time", low=0.0, high=0.01, low_open=True, unit="s", error=InvalidParameterError)
        preload = real(preload, "preload", unit="N·m", error=InvalidParameterError)
        strategy = Strategy.min_2_norm() if distribution is None else distribution
        if isinstance(strategy, dict):  # a strategy as plain data (Strategy.to_dict)
            try:
                strategy = Strategy(**strategy)
            except TypeError as exc:
                raise InvalidParameterError(f"distribution: {exc}", "distribution") from None
        if not isinstance(strategy, Strategy):
            raise InvalidParameterError(f"distribution must be an r4pin.control.distribution.Strategy or None, got "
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
        self.model, self._model_kernel = _resolve_model(model, self.params)
        self._legs = Legs(self.params)
        #: the blocks' per-run state (r4pin.control.state), updated in place by the compiled laws
        self.state = np.zeros(S.SIZE)
        self.state[S.LAMBDA] = math.nan
        #: the law's own state (memory_size() numbers), updated in place by the compiled law
        self.memory = np.zeros(0)

    def __setattr__(self, name: str, value) -> None:
        # Any assignment (a gain, the strategy, the limits, the state) drops the cached law gains and context;
        # the limits are kept as a read-only copy, so that they change by assignment only.
        if name == "limits" and isinstance(value, np.ndarray):
            value = np.array(value, dtype=float)
            value.flags.writeable = False
        object.__setattr__(self, name, value)
        self.__dict__.pop("_law_array", None)
        self.__dict__.pop("_prepared", None)

    # ---------------------------------------------------------------- what a compiled controller declares
    def law_gains(self) -> tuple:
        """The law's parameters, in the order it reads them from ``gains`` (default: none)."""
        return ()

    def memory_size(self) -> int:
        """How many numbers of its own state the law keeps in ``memory`` (default 0)."""
        return 0

    def law_array(self) -> np.ndarray:
        """``law_gains()`` as the float64 array the law takes, built once and again after any attribute of the
        controller is assigned."""
        cached = self.__dict__.get("_law_array")
        if cached is None:
            cached = np.ascontiguousarray(np.array(self.law_gains(), dtype=float).reshape(-1))
            object.__setattr__(self, "_law_array", cached)
        return cached

    def context(self) -> L.LawContext:
        """The blocks' context of this controller (r4pin.control.laws.LawContext; its state is :attr:`state`)."""
        return self._prepare().context

    def _prepare(self) -> _Prepared:
        cached = self.__dict__.get("_prepared")
        if cached is None:
            n = int(self.memory_size())
            if self.memory.shape != (n,):
                object.__setattr__(self, "memory", np.zeros(n))
            ctx = L.new_context(self._legs.table, self._model_kernel, self.state, self.distribution_gains(),
                                self.sample_time, self.preload)
            own = ctx.work[L.OWN]
            flat, tau, backup = L.flat_context(ctx), own[L.TAU, :N_LEGS], np.empty(S.SIZE + n)
            law = _class_law(type(self)) if self._runs_compiled() else None
            cached = _Prepared(ctx, flat, tau, own[L.FAILED, :L.FAILURE_SIZE], backup, law,
                               (self.law_array(), self.memory, tau, backup, *flat))
            object.__setattr__(self, "_prepared", cached)
        return cached

    def reset(self) -> None:
        """Forget the state of the previous run (estimates, integrals, previous errors, the law's memory).

        Subclasses that keep state of their own extend this and call ``super().reset()`` (a compiled law
        that needs a memory other than zeros sets it there, after the call).
        """
        self.state[:] = 0.0
        self.state[S.LAMBDA] = math.nan
        self.__dict__.pop("_estimate", None)
        n = int(self.memory_size())
        if self.memory.shape == (n,):
            self.memory[:] = 0.0
        else:
            self.memory = np.zeros(n)

    def prepare(self, times: np.ndarray, reference: TrajectorySample) -> None:
        """Optional hook, called by :func:`r4pin.simulate` after :meth:`reset` and before the
        first sample, with every sample instant and the whole reference.

        A controller may precompute whatever depends on the reference only;
        the torques must not depend on whether this was called (beyond
        round-off). The default does nothing.

        Args:
            times: (N,) sample instants t_k [s], increasing.
            reference: x_d, ẋ_d, ẍ_d at those instants, each (N, 3).
        """
        return None

    def kernel(self) -> ControllerKernel | None:
        """The law as a compiled run takes it, or None (a Python controller: simulate calls :meth:`compute`).

        Compiles the law at its first use in the process (numba's cache makes later processes load it);
        LawError if it does not compile."""
        p = self._prepare()
        if p.law is None:
            return None
        return ControllerKernel(L.law_pointer(p.law), self.law_array(), self.memory, p.context,
                                bool(self.reads_joint_reference), L.law_name(p.law))

    def _runs_compiled(self) -> bool:
        """Whether the class's law, not a Python compute(), is what runs: the most derived of the two wins."""
        mro = type(self).__mro__
        owner = next((c for c in mro if c.__dict__.get("law") is not None), None)
        if owner is None:
            return False
        return mro.index(next(c for c in mro if "compute" in c.__dict__)) >= mro.index(owner)

    def compute(self, t: float, q_measured, reference: TrajectorySample) -> np.ndarray:
        """Motor torques Γ_k [N·m], shape (4,), at sample time t = t_k [s]: the law, run from Python.

        Args:
            t: sample instant t_k [s].
            q_measured: (4,) measured joint positions q_m,k [rad].
            reference: x_d, ẋ_d, ẍ_d at t_k, each of shape (3,).
        """
        p = self._prepare()
        if p.law is None:
            raise NotImplementedError(f"{type(self).__name__} has no law to run")
        pointer = L.law_pointer(p.law)
        if type(t) is not float or t - t != 0.0:  # t − t is 0 for a finite float only
            t = real(t, "t", unit="s")
        if type(reference) is not TrajectorySample:
            reference = as_reference(reference)
        xd, vd, ad = reference
        q = q_measured
        self.__dict__.pop("_estimate", None)  # the law's estimate replaces a measure()'s in the context
        checked = _CHECKED[0] if _CHECKED else _compile_checked()
        try:
            status = checked(pointer.c_address, pointer.jit_address, t, q, xd, vd, ad, *p.rest)
        except R4Error:
            raise
        except Exception as exc:
            if not (isinstance(exc, (TypeError, ValueError)) and _refused_types(exc)):
                raise LawError(f"law {pointer.name} raised {type(exc).__name__}: {exc} (at t = {t:.6g} s)",
                               pointer.name) from exc
            q, xd, vd, ad = self._converted(q, xd, vd, ad)  # not float64 C-contiguous arrays: a list, ...
            status = checked(pointer.c_address, pointer.jit_address, t, q, xd, vd, ad, *p.rest)
        tau = p.tau.copy()
        self._check_status(status, q, xd, vd, ad, tau, p.failure)
        return tau

    def __call__(self, t: float, q_measured: np.ndarray, reference: TrajectorySample) -> np.ndarray:
        return self.compute(t, q_measured, reference)

    # ---------------------------------------------------------------- description
    def gains(self) -> dict[str, float]:
        """The controller's gains by name, in SI units (for result metadata)."""
        return {"preload": self.preload, **self._distribution_description()}

    def spec(self) -> dict | None:
        """How to build this controller again: ``{"class": "module:QualName", "parameters": {...}}`` with the
        keyword arguments it was built with (plain numbers, strings, booleans and lists of them; its robot
        is recorded apart, as the result's ``controller_params``), or None when an argument is not plain data
        (a model object, a strategy: build it from names instead, e.g. ``model="simplified"``)."""
        args, kwargs = self.__dict__.get("_construction", ((), {}))
        if args and not (len(args) == 1 and isinstance(args[0], R4Params)):
            return None
        parameters = {}
        for name, value in kwargs.items():
            if name == "params" and isinstance(value, R4Params):
                continue
            plain = _plain(value)
            if plain is _NOT_PLAIN:
                return None
            parameters[name] = plain
        cls = type(self)
        return {"class": f"{cls.__module__}:{cls.__qualname__}", "parameters": parameters}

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
        """The distribution block of the context (r4pin.control.laws.LawContext.distribution): strategy kind,
        λ_ref, bounds (4), τmin (4), failed motor (−1: none), detection time [s]."""
        s = self.distribution
        lower = s.preload_min if isinstance(s.preload_min, tuple) else (s.preload_min,) * len(self.limits)
        return (float(int(s.kind)), s.preload_reference, *self.limits.tolist(), *lower,
                -1.0 if self.failed_motor is None else float(self.failed_motor), self.detection_time)

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v:g}" for k, v in self.gains().items())
        return f"{type(self).__name__}({inner}, sample_time={self.sample_time:g})"

    # ------------------------------------------------------------------
    # helpers for controllers of one's own in Python (NumPy in, NumPy out; the same blocks as the laws)
    def measure(self, q_measured) -> PlateEstimate:
        """x_m = FK(q_m) (warm-started from the previous samples), Jm and H at x_m, and ẋ_m (the backward
        difference of the estimates; zero at the first sample); q_measured (4,) [rad]. The blocks' estimate
        (r4pin.control.blocks.estimate): its Jm is the one :meth:`distribute` then uses."""
        q = q_measured
        if not (type(q) is np.ndarray and q.shape == (N_LEGS,) and q.dtype == np.float64 and q.flags.c_contiguous):
            q = vector(q, 4, "q_measured")
        p = self._prepare()
        out = np.empty(30)
        status = _measure(q, p.context.robot, self.state, p.context.work, self.sample_time, out)
        if status != legs.OK:
            if status == legs.NONFINITE and int(p.failure[1]) == ARGUMENT:
                vector(q, 4, "q_measured")  # names the value
            f = p.failure
            self._raise(status, int(f[0]), MEASURED, (float(f[2]), float(f[3]), float(f[4])), None)
        out.flags.writeable = False  # distribute() reads the context's copy of the last estimate
        estimate = PlateEstimate(out[0:3], out[3:15].reshape(4, 3), out[15:27].reshape(3, 4), out[27:30])
        object.__setattr__(self, "_estimate", estimate)
        return estimate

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
        distribution (default Γ = Hᵀ·f, eq. 5, + preload·n, n spanning null(Jmᵀ)): the blocks' distribute
        (r4pin.control.blocks), so the previous sample's λ is kept in :attr:`state`. ``estimate``: a
        :class:`PlateEstimate` (its ``jm`` (4, 3) is used); t [s]."""
        f = vector(force, 3, "force")
        if type(t) is not float or t - t != 0.0:
            t = real(t, "t", unit="s")
        p = self._prepare()
        if estimate is not self.__dict__.get("_estimate"):  # not the last measure(): its Jm into the context
            jm = getattr(estimate, "jm", None)
            if jm is None:
                raise InvalidInputError(f"estimate must be a PlateEstimate (from measure()), got "
                                        f"{describe(estimate)}")
            jm = np.ascontiguousarray(array(jm, "estimate.jm", (N_LEGS, 3)))
            ok, ninv, measure = _sym3.inv_sym3(*_sym3.normal_matrix(jm), INVERSE_LIMIT)
            if not ok:
                legs.raise_parallel(measure)
            p.context.work[L.EST_LEGS, :, legs.JX:legs.JZ + 1] = jm
            p.context.work[L.OWN, L.NOTES, L.NOTE_NINV:L.NOTE_NINV + 6] = ninv
            object.__setattr__(self, "_estimate", estimate)
        tau = np.empty(4)
        ctx = p.context
        if not _distribute(t, f, tau, p.backup, ctx.work, self.state, ctx.distribution, self.preload):
            finite_result(tau, "the distributed torque", force=f, jm=p.context.work[L.EST_LEGS, :, 1:4])
        return tau

    # ---------------------------------------------------------------- compute()'s checks
    def _arguments(self, t, q_measured, reference):
        """compute()'s arguments as the checked call takes them: (t, q, x_d, ẋ_d, ẍ_d): t a finite float
        here; the four arrays as given (checked by the checked call's signature, then :meth:`_converted`, and
        by :func:`bad_input`)."""
        if type(t) is not float or t - t != 0.0:  # t − t is 0 for a finite float only
            t = real(t, "t", unit="s")
        if type(reference) is not TrajectorySample:
            reference = as_reference(reference)
        xd, vd, ad = reference
        return t, q_measured, xd, vd, ad

    @staticmethod
    def _converted(q, xd, vd, ad) -> list:
        """compute()'s four arrays as (4,) and (3,) C-contiguous float64 arrays (a read-only one copied: numba
        types it apart), or the typed error."""
        out = []
        for value, n, name in zip((q, xd, vd, ad), ARGUMENT_LENGTHS, ARGUMENTS, strict=True):
            a = vector(value, n, name, finite=False)
            out.append(a if a.flags.writeable else a.copy())
        return out

    def _check_status(self, status: int, q, xd, vd, ad, tau, failure) -> None:
        """Raise the typed error of a checked call's status (nothing for OK), from what it left in ``failure``."""
        if status == legs.OK:
            return
        leg, side, x = int(failure[0]), int(failure[1]), (float(failure[2]), float(failure[3]), float(failure[4]))
        if status == legs.NONFINITE:
            if side == ARGUMENT:  # the argument of the wrong length, or not finite
                vector((q, xd, vd, ad)[leg], ARGUMENT_LENGTHS[leg], ARGUMENTS[leg])
            finite_result(tau, "the torque Γ", q_measured=q, reference_velocity=vd, reference_acceleration=ad,
                          **self.gains())
        self._raise(status, leg, side, x, TrajectorySample(xd, vd, ad))

    def _raise(self, status: int, leg: int, side: int, x, reference):
        """The typed error of a failed law (at x_m, or at the reference x_d)."""
        if status == NO_MODEL:
            raise InvalidParameterError(f"{type(self).__name__}'s law needs a dynamic model: give one as model= "
                                        f"(one of {list(MODEL_NAMES)}, or a model with compiled terms)", "model")
        if status not in (legs.UNREACHABLE, legs.SERIAL, legs.PARALLEL, legs.MIRRORED, legs.NONFINITE):
            law = _class_law(type(self))
            raise LawError(f"law {L.law_name(law)} returned status {status} (its own failure code)",
                           L.law_name(law))
        if side == REFERENCE:
            self._legs.raise_for(status, np.asarray(reference.position, dtype=float), leg)
        if status == legs.PARALLEL:
            raise SingularityError(f"the plate estimate is singular at x_m = {tuple(round(v, 6) for v in x)}: "
                                   "the four forearms do not fix the plate (parallel singularity)",
                                   kind="parallel", measure=0.0)
        self._legs.raise_for(status, x, leg)



def _class_law(cls):
    """The law a controller class names (its most derived ``law``), unwrapped from a staticmethod, or None."""
    for c in cls.__mro__:
        if "law" in c.__dict__:
            value = c.__dict__["law"]
            return value.__func__ if isinstance(value, staticmethod) else value
    return None
