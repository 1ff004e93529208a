"""The sampled closed loop: any controller on any plant (docs/model.md §3).

At each sample t_k = k·Ts the plant's four encoders are read,
q_m,k = IK_plant(x(t_k)) (with the *plant's* parameters, so a plant with leg
errors gives readings a nominal controller finds inconsistent), optionally
corrupted by noise and quantisation; the controller returns Γ_k; the
simulator saturates it at ±Γmax motor by motor and holds it (zero-order
hold) while RK4 integrates the plate state (x, ẋ) through
``plant.forward_dynamics`` over [t_k, t_k + Ts) (or over the next interval
with the one-sample delay option).
"""

from __future__ import annotations

import dataclasses
import math
import secrets
from collections.abc import Callable

import numpy as np

from . import legs
from . import sampled_loop as sl
from .errors import InvalidInputError, SimulationDivergedError, SingularityError, UnreachableError
from .kinematics import _parallel_measures
from .legs import INVERSE_LIMIT, Legs
from .params import N_LEGS, R4Params
from .plant import stepper_for
from .results import ActuatorFailure, SimulationMetadata, SimulationOptions, SimulationResult
from .trajectories import TrajectorySample

__all__ = ["simulate", "check_trajectory"]

_PROGRESS_EVERY = 2000  # samples between two progress reports


def simulate(
    trajectory,
    controller,
    plant,
    *,
    duration: float | None = None,
    substeps: int = 1,
    quantization: int | None = None,
    noise: float = 0.0,
    delay: bool = False,
    seed: int | None = None,
    failure: ActuatorFailure | None = None,
    progress: Callable[[int], None] | None = None,
) -> SimulationResult:
    """Run ``controller`` on ``plant`` along ``trajectory``, sampled at the controller's Ts.

    The plate starts at rest on the trajectory's first point. Before the run
    the reference is checked at every sample instant (vectorised): reachable
    for the plant and for the controller's robot, and not singular for the
    latter.

    Args:
        trajectory: a :class:`r4pin.Trajectory` (``sample(t)`` and ``duration``).
        controller: a :class:`r4pin.control.Controller` (or anything with
            ``sample_time``, ``reset()`` and ``__call__(t, q_m, reference)``).
            Its optional ``prepare(times, reference)`` hook is called once,
            after ``reset()``, with all sample instants and the whole
            reference ((N,) and (N, 3) arrays; see ``Controller.prepare``).
            The readings q_m,k it is given are a row of the run's record of
            readings: read them, do not modify them in place.
        plant: a :class:`r4pin.plant.Plant`: ``params`` and
            ``forward_dynamics(x, xdot, tau)`` (:class:`r4pin.SimplifiedModel`,
            :class:`r4pin.ClosedLoopModel`, ... or your own); its
            ``fast_stepper`` is used when it has one.
        duration: simulated time [s] (default: the trajectory's); past its end
            the trajectory rests at its last point.
        substeps: RK4 steps per sample.
        quantization: encoder counts per revolution; readings are rounded to
            the nearest count (after the noise is added). None: ideal.
        noise: standard deviation [rad] of Gaussian noise on every reading.
        delay: one-sample computation delay (zero torque over the first sample).
        seed: seed of the noise generator; with noise on and no seed, one is
            drawn and recorded in the result's metadata.
        failure: an :class:`r4pin.ActuatorFailure`: a plant motor that stops
            giving torque (or sticks) from a given time on. The record's
            ``tau`` stays what the controller commanded (saturated).
        progress: called with the number of samples done since its last call.

    Returns:
        The :class:`SimulationResult` (N = duration/Ts + 1 samples).

    Raises:
        UnreachableError, SingularityError: the reference leaves the workspace
            (names the sample, its time and the leg) — before the run starts.
        SimulationDivergedError: the run stopped early (non-finite state or
            torque, plate out of the workspace or singular); it carries the
            partial result.
        InvalidParameterError, InvalidInputError: bad options or arguments.

    Raises before the run if the reference is out of reach; a controller's
    own exceptions other than the workspace/singularity errors propagate.
    """
    if not (callable(controller) and hasattr(controller, "sample_time")
            and callable(getattr(controller, "reset", None))):
        raise InvalidInputError(f"controller must be a Controller (callable, with sample_time and reset()), "
                                f"got {type(controller).__name__}")
    if not callable(getattr(plant, "forward_dynamics", None)) or not isinstance(getattr(plant, "params", None),
                                                                               R4Params):
        raise InvalidInputError(f"plant must have forward_dynamics(x, xdot, tau) and R4Params params, "
                                f"got {type(plant).__name__}")
    if not callable(getattr(trajectory, "sample", None)) or not hasattr(trajectory, "duration"):
        raise InvalidInputError(f"trajectory must have sample(t) and duration, got {type(trajectory).__name__}")
    if isinstance(noise, (int, float)) and not isinstance(noise, bool) and noise > 0 and seed is None:
        seed = secrets.randbits(63)
    ts = controller.sample_time
    options = SimulationOptions(
        duration=float(trajectory.duration) if duration is None else duration, sample_time=ts, substeps=substeps,
        quantization=quantization, noise_std=noise, delay=delay, seed=seed, failure=failure)
    n = int(round(options.duration / ts))
    times = np.arange(n + 1) * ts
    ref = trajectory.sample(times)
    ref_pos, ref_vel, ref_acc = (np.ascontiguousarray(a, dtype=float) for a in ref)
    controller_params = getattr(controller, "params", None)
    controller_params = controller_params if isinstance(controller_params, R4Params) else None
    if controller_params is not None and controller_params == plant.params:  # one robot: check it once
        check_trajectory(ref_pos, times, plant.params, "for the plant and the controller's robot (the same)")
    else:
        check_trajectory(ref_pos, times, plant.params, "for the plant", jacobian=False)
        if controller_params is not None:
            check_trajectory(ref_pos, times, controller_params, "for the controller's robot")
    metadata = SimulationMetadata(
        trajectory=_describe(trajectory), controller=_describe(controller),
        gains=dict(controller.gains()) if callable(getattr(controller, "gains", None)) else {},
        plant=_describe(plant), plant_params=plant.params, controller_params=controller_params, options=options)

    noise_rows = np.empty((0, N_LEGS))
    if options.noise_std > 0:
        noise_rows = np.random.default_rng(options.seed).normal(0.0, options.noise_std, (n + 1, N_LEGS))
    run = _Run(n, ref_pos, noise_rows, options, float(plant.params.torque_limit), Legs(plant.params))
    run.carry[sl.X:sl.X + 3] = ref_pos[0]  # the plate starts at rest on the reference
    if options.failure is not None:
        f = options.failure
        run.carry[[sl.FAILED_MOTOR, sl.FAILED_FROM, sl.FAILED_MODE]] = (
            f.motor, f.first_sample(ts), sl.FREE if f.mode == "free" else sl.STUCK_MODE)
    controller.reset()
    prepare = getattr(controller, "prepare", None)
    if callable(prepare):  # the optional hook: reference-side precomputation, vectorised
        prepare(times, TrajectorySample(ref_pos, ref_vel, ref_acc))
    h = ts / options.substeps
    make_ck, make_pk = getattr(controller, "kernel", None), getattr(plant, "kernel", None)
    ck = make_ck() if callable(make_ck) else None
    pk = make_pk() if ck is not None and callable(make_pk) else None
    try:
        if pk is not None:  # the whole run compiled (r4pin.sampled_loop.run), in chunks for progress
            run.compiled(ck, pk, times, ref_pos, ref_vel, ref_acc, h, progress, controller)
        else:
            run.python(controller, stepper_for(plant, h, options.substeps), times, ref_pos, ref_vel, ref_acc,
                       progress)
    except (_Stop, UnreachableError, SingularityError) as exc:
        m = run.done
        partial = run.result(times, ref_pos, metadata, m, status=f"diverged at sample {m} (t = {m * ts:.6g} s): {exc}")
        raise SimulationDivergedError(
            f"simulation diverged at sample {m} (t = {m * ts:.6g} s): {exc}", partial, m, m * ts) from exc
    return run.result(times, ref_pos, metadata, n + 1)


class _Run:
    """The arrays of one run and its two loops: the same four steps per sample (r4pin.sampled_loop),
    compiled as one call or in Python around a controller's compute and a plant's stepper."""

    def __init__(self, n: int, ref_pos, noise, options: SimulationOptions, limit: float, encoders: Legs):
        self.n, self.noise, self.limit, self.encoders = n, noise, limit, encoders
        self.step = 2.0 * math.pi / options.quantization if options.quantization else 0.0
        self.delay, self.substeps = bool(options.delay), int(options.substeps)
        self.x, self.v = np.empty((n + 1, 3)), np.empty((n + 1, 3))
        self.tau, self.q = np.empty((n + 1, N_LEGS)), np.empty((n + 1, N_LEGS))
        self.carry = np.zeros(sl.CARRY_SIZE)
        self.carry[sl.FAILED_MOTOR] = -1.0
        self.done = 0  # samples recorded

    def compiled(self, ck, pk, times, ref_pos, ref_vel, ref_acc, h: float, progress, controller) -> None:
        fail = np.zeros(sl.FAIL_SIZE)
        k = 0
        while k <= self.n:
            stop = min(k + _PROGRESS_EVERY, self.n + 1)
            nxt = sl.run(ck, pk, times, ref_pos, ref_vel, ref_acc, self.noise, self.step, self.limit, self.delay, h,
                         self.substeps, k, stop, self.n, self.carry, self.x, self.v, self.tau, self.q, fail)
            self.done = nxt
            if progress is not None:
                progress(nxt - k)
            if fail[0]:
                self._raise(fail, nxt, controller, ref_pos, ref_vel, ref_acc)
            k = nxt

    def _raise(self, fail, nxt: int, controller, ref_pos, ref_vel, ref_acc):
        stage, status, leg, side, x = int(fail[0]), int(fail[1]), int(fail[2]), int(fail[3]), fail[4:7]
        if stage == sl.READ_FAILED:
            self.encoders.raise_for(status, x, leg)
        if stage == sl.CONTROL_FAILED:
            controller._raise(status, leg, side, tuple(x), TrajectorySample(ref_pos[nxt], ref_vel[nxt],
                                                                             ref_acc[nxt]))
        if stage == sl.TORQUE_NONFINITE:
            raise _Stop(f"the controller returned a non-finite torque {self.tau[nxt].tolist()}")
        if stage == sl.STEP_FAILED:
            if status in (legs.PARALLEL, legs.NONFINITE):
                raise _Stop(f"the plant's dynamics became singular or non-finite at x = {tuple(x.tolist())}")
            self.encoders.raise_for(status, x, leg)
        c = self.carry.tolist()
        raise _Stop(f"the plate state became non-finite: x = {tuple(c[sl.X:sl.X + 3])}, ẋ = {tuple(c[sl.V:sl.V + 3])}")

    def python(self, controller, advance, times, ref_pos, ref_vel, ref_acc, progress) -> None:
        carry, n, x, v, tau, q = self.carry, self.n, self.x, self.v, self.tau, self.q
        table, read, apply, ok = self.encoders.table, sl.read_encoders, sl.apply, legs.OK
        noise, step, limit, delay = self.noise, self.step, self.limit, self.delay
        work = np.empty((N_LEGS, legs.OUT_COLUMNS))
        isfinite, done = math.isfinite, 0
        for k, t_k in enumerate(times.tolist()):
            status, leg = read(table, carry[sl.X], carry[sl.X + 1], carry[sl.X + 2], noise, step, q, k, work)
            if status != ok:
                self.encoders.raise_for(status, carry[sl.X:sl.X + 3], leg)
            out = _torques(controller(t_k, q[k], TrajectorySample(ref_pos[k], ref_vel[k], ref_acc[k])))
            if not apply(k, out, limit, delay, carry, x, v, tau):
                raise _Stop(f"the controller returned a non-finite torque {out.tolist()}")
            self.done = k + 1
            if k == n:
                break
            c = carry.tolist()
            x1, v1 = advance(c[sl.X:sl.X + 3], c[sl.V:sl.V + 3], c[sl.APPLIED:sl.APPLIED + 4])
            carry[sl.X:sl.X + 3], carry[sl.V:sl.V + 3] = x1, v1
            if not isfinite(x1[0] + x1[1] + x1[2] + v1[0] + v1[1] + v1[2]):
                raise _Stop(f"the plate state became non-finite: x = {tuple(x1)}, ẋ = {tuple(v1)}")
            if progress is not None and k + 1 - done >= _PROGRESS_EVERY:
                progress(k + 1 - done)
                done = k + 1
        if progress is not None:
            progress(n + 1 - done)

    def result(self, times, ref_pos, metadata, m: int, status: str = "completed") -> SimulationResult:
        if status != "completed":
            metadata = dataclasses.replace(metadata, status=status)
        return SimulationResult(t=times[:m], x_desired=ref_pos[:m], x=self.x[:m], xdot=self.v[:m],
                                q_measured=self.q[:m], tau=self.tau[:m], saturation_count=int(self.carry[sl.SATURATED]),
                                metadata=metadata)


def check_trajectory(positions, times, params: R4Params, who: str = "", jacobian: bool = True) -> None:
    """Refuse a reference that ``params``' robot cannot follow, naming the first bad sample.

    Vectorised IK (and, with ``jacobian``, the inverse Jacobian with its
    singularity checks) over all samples; on failure the first failing
    sample is located and the error names it, its time and the leg.

    Args:
        positions: (N, 3) reference positions [m]; times: (N,) their instants [s].
        params: the robot; who: a few words saying whose robot it is.

    Raises:
        UnreachableError, SingularityError.
    """
    positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 3)
    robot = Legs(params)
    out = np.empty((len(positions), N_LEGS, legs.OUT_COLUMNS))
    status, k, leg = legs.batch(robot.table, positions, positions, legs.JACOBIAN if jacobian else legs.IK, out)
    if status == legs.OK and jacobian:
        k, measure = _parallel_measures(np.ascontiguousarray(out[..., legs.JX:legs.JZ + 1]), INVERSE_LIMIT)
        status = legs.PARALLEL if k >= 0 else legs.OK
    if status == legs.OK:
        return
    try:
        if status == legs.PARALLEL:
            legs.raise_parallel(measure, f" at x = {tuple(round(v, 6) for v in positions[k].tolist())} m")
        robot.raise_for(status, positions[k], leg)
    except UnreachableError as exc:
        raise UnreachableError(f"the trajectory leaves the workspace {who} at sample {k} "
                               f"(t = {times[k]:.6g} s): {exc}", exc.leg, exc.shortfall) from None
    except SingularityError as exc:
        raise SingularityError(f"the trajectory meets a singularity {who} at sample {k} "
                               f"(t = {times[k]:.6g} s): {exc}", exc.kind, exc.measure) from None


class _Stop(Exception):
    """Internal: the run cannot go on (becomes a SimulationDivergedError)."""


def _torques(out) -> np.ndarray:
    """A controller's output as a (4,) float array (InvalidInputError for anything else)."""
    if type(out) is np.ndarray and out.shape == (N_LEGS,) and out.dtype == np.float64:
        return out
    try:
        arr = np.asarray(out, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"the controller must return 4 torques, got {out!r}") from exc
    if arr.shape != (N_LEGS,):
        raise InvalidInputError(f"the controller must return 4 torques (shape (4,)), got shape {arr.shape}")
    return arr


def _describe(obj) -> str:
    """repr(obj), or its type's name when the repr is the default one (it holds a memory address)."""
    text = repr(obj)
    if " object at 0x" in text:
        text = f"{type(obj).__module__}.{type(obj).__qualname__}"
    return text
