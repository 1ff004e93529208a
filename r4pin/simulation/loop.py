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
import os
import secrets
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import _validate, resources
from ..control.base import Controller
from ..errors import (
    InvalidInputError,
    InvalidParameterError,
    SimulationDivergedError,
    SingularityError,
    UnreachableError,
)
from ..paths import check_output_path
from ..robot import legs
from ..robot.kinematics import first_unreachable
from ..robot.legs import INVERSE_LIMIT, Legs
from ..robot.params import N_LEGS, R4Params
from ..trajectories import TrajectorySample
from . import sampled_loop as sl
from .recording import CHUNK, MemoryRecord, Stages, StreamRecord, fitting_options, run_cost
from .results import ActuatorFailure, SimulationMetadata, SimulationOptions, SimulationResult
from .run import _NO_JOINTS, _Run, _Stop

__all__ = ["simulate", "check_trajectory"]

#: a run kept in memory of at most this many samples (50 s at 10 kHz) computes its reference once, whole
#: (recording.WHOLE_REFERENCE_BYTES a sample, with the joint reference the check keeps for a compiled law),
#: for the pre-run check and the run; a longer or streamed run computes it chunk by chunk, for each
#: (constant memory)
WHOLE_REFERENCE_SAMPLES = 500_000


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
    payload=(),
    record_every: int = 1,
    out: str | os.PathLike | None = None,
    check_memory: bool = True,
    progress: Callable[[int], None] | None = None,
) -> SimulationResult | Path:
    """Run ``controller`` on ``plant`` along ``trajectory``, sampled at the controller's Ts.

    The plate starts at rest on the trajectory's first point. Before the run
    the reference is checked at every sample instant (vectorised, chunk by
    chunk): reachable for the plant and for the controller's robot, and not
    singular for the latter; and the memory (and, streaming, the disk) the run
    needs is compared with what the machine has.

    Args:
        trajectory: a :class:`r4pin.Trajectory` (``sample(t)`` and ``duration``).
        controller: a :class:`r4pin.control.Controller` (or anything with
            ``sample_time``, ``reset()`` and ``__call__(t, q_m, reference)``).
            Its optional ``prepare(times, reference)`` hook is called once,
            after ``reset()``, with all sample instants and the whole
            reference ((N,) and (N, 3) arrays; see ``Controller.prepare``;
            a controller that overrides it makes the run keep the whole
            reference in memory, 80 B a sample).
            The readings q_m,k it is given are a row of the run's record of
            readings: read them, do not modify them in place.
        plant: a :class:`r4pin.models.plant.Plant`: ``params`` and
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
        payload: changes of the mass the plate carries, ((time [s], mass
            [kg]), ...) in increasing time (SimulationOptions.payload): from
            the first sample at or after each time the plant's plate carries
            that mass on top of its own (a point mass: exact for both
            built-in plants, whose plate only translates); the controller is
            not told. Needs a plant with a compiled kernel.
        record_every: keep every this many-th sample in the record (k = 0, N,
            2N, ... ≤ the last; the last sample only if it falls on one). The
            controller and the plant still run every sample; what the record
            and so :func:`r4pin.metrics` see is the kept samples: errors and
            torques between them are not seen (peaks may be missed), the
            saturation count still covers every sample.
        out: a ``.npz`` path: stream the record to disk as the run goes
            (constant memory, about 30 MB whatever the length; on disk the raw
            record, 144 B a kept sample, then the result file beside it) and
            return the path of the result file (a normal result file:
            ``SimulationResult.load(path)``). None: keep it in memory (144 B a
            kept sample; a run that stops early copies it into its partial result).
        check_memory: refuse, before anything runs, a run that needs more
            memory (or, streaming, disk) than is available.
        progress: called with the number of samples done since its last call.
            If it also has a method ``stage(name, total)``, it is first told
            each stage: "check" (``total`` samples of the reference checked),
            "run" (samples simulated), "save" (bytes written, with ``out``),
            and called with increments of that stage.

    Returns:
        The :class:`SimulationResult` (N = duration/Ts + 1 samples, or
        N // record_every + 1 rows), or with ``out`` the path of its file.

    Raises:
        UnreachableError: the reference leaves the workspace (names the sample, its time and the
            leg) — before the run starts; SingularityError: the same at a singularity.
        ResourceLimitError: not enough memory or disk for the run, and what
            would fit (a shorter run, ``record_every``, ``out``) — before it starts.
        SimulationDivergedError: the run stopped early (non-finite state or
            torque, plate out of the workspace or singular); it carries the
            partial result (with ``out``: written there, ``path``).
        InvalidParameterError, InvalidInputError: bad options or arguments.

    A controller's own exceptions other than the workspace/singularity errors
    propagate (and with ``out``, nothing is written).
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
    _validate.callback(progress, "progress")
    if _validate.noise_needs_seed(noise, seed):  # any real noise level > 0, NumPy's included: reproducible
        seed = secrets.randbits(63)
    ts = controller.sample_time
    options = SimulationOptions(  # checks every option by the shared rules (a bad duration included)
        duration=trajectory.duration if duration is None else duration, sample_time=ts, substeps=substeps,
        quantization=quantization, noise_std=noise, delay=delay, seed=seed, failure=failure,
        record_every=record_every, payload=payload)
    if out is not None:
        out = check_output_path(out, "out")
    n = int(round(options.duration / ts))
    stages = Stages(progress)
    prepare = getattr(controller, "prepare", None)
    if not callable(prepare) or getattr(type(controller), "prepare", None) is Controller.prepare:
        prepare = None  # the built-in hook does nothing
    whole = prepare is not None or _keep_whole(n + 1, options.record_every, out, check_memory)
    if check_memory:
        _check_resources(n + 1, ts, options.record_every, out, whole_reference=whole)
    reference = _Reference(trajectory, ts, n, whole=whole)
    controller_params = getattr(controller, "params", None)
    controller_params = controller_params if isinstance(controller_params, R4Params) else None
    make_ck, make_pk = getattr(controller, "kernel", None), getattr(plant, "kernel", None)
    # the law compiled (or loaded from numba's cache) before anything runs: a law that does not compile is
    # refused here (LawError)
    first = make_ck() if callable(make_ck) else None
    compiled = first is not None and callable(make_pk) and make_pk() is not None
    # the check evaluates the controller's legs at x_d: kept for a compiled law that would evaluate them again
    joints = None
    if whole and controller_params is not None and compiled and first.reads_joint_reference:
        joints = np.empty((n + 1, N_LEGS, legs.JOINT_COLUMNS))
    stages.stage("check", n + 1)
    for a, b in reference.chunks():
        times, ref_pos, ref_vel = reference.get(a, b)[:3]
        keep = {} if joints is None else {"velocities": ref_vel, "joints": joints[a:b]}
        if controller_params is not None and controller_params == plant.params:  # one robot: check it once
            check_trajectory(ref_pos, times, plant.params, "for the plant and the controller's robot (the same)",
                             first_sample=a, **keep)
        else:
            check_trajectory(ref_pos, times, plant.params, "for the plant", jacobian=False, first_sample=a)
            if controller_params is not None:
                check_trajectory(ref_pos, times, controller_params, "for the controller's robot", first_sample=a,
                                 **keep)
        stages(b - a)
    metadata = SimulationMetadata(
        trajectory=_describe(trajectory), controller=_describe(controller),
        gains=dict(controller.gains()) if callable(getattr(controller, "gains", None)) else {},
        plant=_describe(plant), plant_params=plant.params, controller_params=controller_params, options=options,
        controller_spec=controller.spec() if callable(getattr(controller, "spec", None)) else None)

    record = MemoryRecord((n // options.record_every) + 1) if out is None else StreamRecord(out)
    run = _Run(n, reference, options, float(plant.params.torque_limit), Legs(plant.params), record, stages, joints)
    run.carry[sl.X:sl.X + 3] = reference.get(0, 1)[1][0]  # the plate starts at rest on the reference
    if options.failure is not None:
        f = options.failure
        run.carry[[sl.FAILED_MOTOR, sl.FAILED_FROM, sl.FAILED_MODE]] = (
            f.motor, f.first_sample(ts), sl.FREE if f.mode == "free" else sl.STUCK_MODE)
    if options.payload:
        make = getattr(plant, "kernel", None)
        if not callable(make) or make() is None:
            raise InvalidParameterError("payload: a payload schedule needs a plant with a compiled kernel (a "
                                        "SimplifiedModel or a ClosedLoopModel on its generated terms)", "payload")
        run.changes = np.array([(math.ceil(t / ts - 1e-9), m) for t, m in options.payload], dtype=float)
    controller.reset()
    if prepare is not None:  # the optional hook: reference-side precomputation, vectorised
        prepare(reference.times, TrajectorySample(*reference.whole))
    h = ts / options.substeps
    ck = make_ck() if compiled else None
    pk = make_pk() if compiled else None
    stages.stage("run", n + 1)
    try:
        if pk is not None:  # the whole run compiled (r4pin.simulation.sampled_loop.run), in chunks for progress
            run.compiled(ck, pk, h, controller)
        else:
            run.python(controller, plant, h)
    except (_Stop, UnreachableError, SingularityError) as exc:
        m = run.done
        status = f"diverged at sample {m} (t = {m * ts:.6g} s): {exc}"
        partial = run.finish(dataclasses.replace(metadata, status=status))
        in_memory = isinstance(partial, SimulationResult)
        raise SimulationDivergedError(
            f"simulation diverged at sample {m} (t = {m * ts:.6g} s): {exc}", partial if in_memory else None, m,
            m * ts, path=None if in_memory else partial) from exc
    except BaseException:
        record.discard()
        raise
    return run.finish(metadata)


def _keep_whole(samples: int, every: int, out: Path | None, check_memory: bool) -> bool:
    """Whether to compute the reference once, whole, for the pre-run check and the run, rather than twice
    chunk by chunk: for a run in memory of at most WHOLE_REFERENCE_SAMPLES samples, when the memory allows."""
    if out is not None or samples > WHOLE_REFERENCE_SAMPLES:
        return False
    available = resources.available_memory() if check_memory else None
    return available is None or run_cost(samples, every, False, True).memory <= available


def _check_resources(samples: int, ts: float, every: int, out: Path | None, whole_reference: bool) -> None:
    cost = run_cost(samples, every, out is not None, whole_reference)
    what = f"a run of {samples} samples ({(samples - 1) * ts:.6g} s" + (
        f", every {every}-th recorded)" if every > 1 else ")")
    available = resources.available_memory()
    resources.require(cost.memory, available, "memory", what,
                      fitting_options(samples, ts, every, out is not None, whole_reference, available or 0))
    if out is not None:
        resources.require(cost.disk, resources.available_disk(out), "disk", f"{what} streamed to {out}",
                          ["a shorter run (duration=)", "a larger record_every", "another folder (out=)"])


class _Reference:
    """The reference at the sample instants, chunk by chunk (computed again for each use), or kept whole."""

    def __init__(self, trajectory, ts: float, n: int, whole: bool):
        self.trajectory, self.ts, self.n = trajectory, ts, n
        self.times = self.whole = None
        self.chunk = CHUNK  # samples a chunk (the run's buffers hold one chunk)
        if whole:  # sampled chunk by chunk all the same: the same numbers, and the temporaries stay small
            self.times = np.arange(n + 1) * ts
            self.whole = tuple(np.empty((n + 1, 3)) for _ in range(3))
            for a, b in self.chunks():
                for kept, part in zip(self.whole, trajectory.sample(np.arange(a, b) * ts), strict=True):
                    kept[a:b] = part

    def chunks(self):
        for a in range(0, self.n + 1, self.chunk):
            yield a, min(a + self.chunk, self.n + 1)

    def get(self, a: int, b: int):
        """(times (m,), positions, velocities, accelerations (m, 3)) of samples a … b − 1."""
        if self.whole is not None:
            return (self.times[a:b], *(r[a:b] for r in self.whole))
        times = np.arange(a, b) * self.ts
        return (times, *(np.ascontiguousarray(r, dtype=float) for r in self.trajectory.sample(times)))


def check_trajectory(positions, times, params: R4Params, who: str = "", jacobian: bool = True,
                     first_sample: int = 0, velocities=None, joints=None) -> None:
    """Refuse a reference that ``params``' robot cannot follow, naming the first bad sample.

    Vectorised IK (and, with ``jacobian``, the inverse Jacobian with its
    singularity checks) over all samples; on failure the first failing
    sample is located and the error names it, its time and the leg.

    Args:
        positions: (N, 3) reference positions [m]; times: (N,) their instants [s].
        params: the robot; who: a few words saying whose robot it is.
        first_sample: the run's sample number of ``positions[0]`` (for the message).
        velocities, joints: (N, 3) ẋ_d [m/s] and (N, 4, legs.JOINT_COLUMNS) float64 C-contiguous: keep each
            sample's joint reference there (``jacobian`` only; r4pin.robot.kinematics.first_unreachable).

    Raises:
        UnreachableError: a position is out of reach.
        SingularityError: a position is singular.
    """
    positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 3)
    robot = Legs(params)
    if joints is None:
        velocities, joints = positions, _NO_JOINTS
    status, k, leg, measure = first_unreachable(robot.table, positions, jacobian, INVERSE_LIMIT, velocities, joints)
    if status == legs.OK:
        return
    try:
        if status == legs.PARALLEL:
            legs.raise_parallel(measure, f" at x = {tuple(round(v, 6) for v in positions[k].tolist())} m")
        robot.raise_for(status, positions[k], leg)
    except UnreachableError as exc:
        raise UnreachableError(f"the trajectory leaves the workspace {who} at sample {first_sample + k} "
                               f"(t = {times[k]:.6g} s): {exc}", exc.leg, exc.shortfall) from None
    except SingularityError as exc:
        raise SingularityError(f"the trajectory meets a singularity {who} at sample {first_sample + k} "
                               f"(t = {times[k]:.6g} s): {exc}", exc.kind, exc.measure) from None


def _describe(obj) -> str:
    """repr(obj), or its type's name when the repr is the default one (it holds a memory address)."""
    text = repr(obj)
    if " object at 0x" in text:
        text = f"{type(obj).__module__}.{type(obj).__qualname__}"
    return text
