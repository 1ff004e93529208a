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

from . import _kernels
from ._fastkin import INVERSE_LIMIT, PointKinematics, SimplifiedPointDynamics, inv_sym3, normal_matrix, rk4_floats
from .errors import InvalidInputError, SimulationDivergedError, SingularityError, UnreachableError
from .kinematics import inverse_jacobian, inverse_kinematics
from .params import N_LEGS, R4Params
from .results import SimulationMetadata, SimulationOptions, SimulationResult
from .simplified import SimplifiedModel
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
        plant: a dynamic model with ``forward_dynamics(x, xdot, tau)`` and
            ``params`` (:class:`r4pin.SimplifiedModel`, or the closed-loop
            model). A plain ``SimplifiedModel`` is integrated through an
            equivalent float fast path.
        duration: simulated time [s] (default: the trajectory's); past its end
            the trajectory rests at its last point.
        substeps: RK4 steps per sample.
        quantization: encoder counts per revolution; readings are rounded to
            the nearest count (after the noise is added). None: ideal.
        noise: standard deviation [rad] of Gaussian noise on every reading.
        delay: one-sample computation delay (zero torque over the first sample).
        seed: seed of the noise generator; with noise on and no seed, one is
            drawn and recorded in the result's metadata.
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
        quantization=quantization, noise_std=noise, delay=delay, seed=seed)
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
    step = 2.0 * math.pi / options.quantization if options.quantization else 0.0
    readings = np.empty((n + 1, N_LEGS))  # q_m,k: what the controller is given, recorded as it is
    kin = PointKinematics(plant.params)
    advance = _plant_stepper(plant, ts / options.substeps, options.substeps)
    limit = float(plant.params.torque_limit)
    isfinite = math.isfinite
    times_list = times.tolist()

    x = tuple(ref_pos[0].tolist())
    v = (0.0, 0.0, 0.0)
    held = [0.0] * N_LEGS
    pos, vel, taus = [], [], []
    saturated = 0
    controller.reset()
    prepare = getattr(controller, "prepare", None)
    if callable(prepare):  # the optional hook: reference-side precomputation, vectorised
        prepare(times, TrajectorySample(ref_pos, ref_vel, ref_acc))
    done = 0
    try:
        ndarray, shape4, low = np.ndarray, (N_LEGS,), -limit
        hot, read, ok = kin.hot, _kernels.read_encoders, _kernels.OK
        for k, t_k, ref_x, ref_v, ref_a in zip(range(n + 1), times_list, ref_pos, ref_vel, ref_acc, strict=True):
            # readings[k] = IK_plant(x) (+ noise, quantised), compiled
            if read(hot, x, noise_rows, step, readings, k) != ok:
                kin.ik(x)  # raises UnreachableError
            out = controller(t_k, readings[k], TrajectorySample(ref_x, ref_v, ref_a))
            tau = out.tolist() if type(out) is ndarray and out.shape == shape4 else _torque_list(out)
            t0, t1, t2, t3 = tau
            if not (low <= t0 <= limit and low <= t1 <= limit and low <= t2 <= limit and low <= t3 <= limit):
                if not (isfinite(t0) and isfinite(t1) and isfinite(t2) and isfinite(t3)):
                    raise _Stop(f"the controller returned a non-finite torque {tau}")
                for i, u in enumerate(tau):  # saturation motor by motor, after any feedforward
                    if u > limit:
                        tau[i] = limit
                        saturated += 1
                    elif u < -limit:
                        tau[i] = -limit
                        saturated += 1
            pos += x  # flat lists (a float each): cheaper to append and to turn into arrays
            vel += v
            taus += tau
            if k == n:
                break
            applied, held = (held, tau) if options.delay else (tau, tau)
            x, v = advance(x, v, applied)
            if not isfinite(x[0] + x[1] + x[2] + v[0] + v[1] + v[2]):
                raise _Stop(f"the plate state became non-finite: x = {x}, ẋ = {v}")
            if progress is not None and k - done >= _PROGRESS_EVERY:
                progress(k - done)
                done = k
    except (_Stop, UnreachableError, SingularityError) as exc:
        m = len(pos) // 3
        partial = _result(times[:m], ref_pos[:m], pos, vel, readings[:m], taus, saturated, metadata,
                          status=f"diverged at sample {m} (t = {m * ts:.6g} s): {exc}")
        raise SimulationDivergedError(
            f"simulation diverged at sample {m} (t = {m * ts:.6g} s): {exc}", partial, m, m * ts) from exc
    if progress is not None:
        progress(n + 1 - done)
    return _result(times, ref_pos, pos, vel, readings, taus, saturated, metadata)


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
    positions = np.asarray(positions, dtype=float)
    try:
        q = inverse_kinematics(positions, params)
        if jacobian:
            inverse_jacobian(positions, params, q=q)
    except (UnreachableError, SingularityError):
        kin = PointKinematics(params)
        for k, x in enumerate(positions.tolist()):
            try:
                kin.ik(x)
                if jacobian:
                    inv_sym3(normal_matrix(kin.jacobian_rows(x)))
            except UnreachableError as exc:
                raise UnreachableError(f"the trajectory leaves the workspace {who} at sample {k} "
                                       f"(t = {times[k]:.6g} s): {exc}", exc.leg, exc.shortfall) from None
            except SingularityError as exc:
                raise SingularityError(f"the trajectory meets a singularity {who} at sample {k} "
                                       f"(t = {times[k]:.6g} s): {exc}", exc.kind, exc.measure) from None
        raise


class _Stop(Exception):
    """Internal: the run cannot go on (becomes a SimulationDivergedError)."""


def _torque_list(out) -> list[float]:
    if type(out) is np.ndarray and out.shape == (N_LEGS,):
        return out.tolist()
    try:
        arr = np.asarray(out, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"the controller must return 4 torques, got {out!r}") from exc
    if arr.shape != (N_LEGS,):
        raise InvalidInputError(f"the controller must return 4 torques (shape (4,)), got shape {arr.shape}")
    return arr.tolist()


def _plant_stepper(plant, h: float, substeps: int):
    """(x, v, τ) ↦ the plate state after ``substeps`` RK4 steps of h [s] with τ held (float
    sequences in, tuples out): one compiled call for a plain SimplifiedModel, else RK4 in Python
    around the plant's float hot path or its forward_dynamics."""
    if type(plant) is SimplifiedModel:
        dyn = SimplifiedPointDynamics(plant)
        kernel, hot, mtot, itot, ok, limit = (_kernels.simplified_rk4, dyn.kin.hot, dyn.mtot, dyn.itot, _kernels.OK,
                                              INVERSE_LIMIT)

        def advance(x, v, tau):  # SimplifiedPointDynamics.rk4, without its conversions
            status, x1, v1 = kernel(hot, mtot, itot, x, v, tuple(tau), h, substeps, limit)
            if status != ok:
                dyn.rk4(x, v, tau, h, substeps)  # raises the typed error
            return x1, v1

        return advance
    if callable(getattr(plant, "step_floats", None)):  # a model's own fused RK4 (ClosedLoopModel)
        step_floats = plant.step_floats

        def advance(x, v, tau):
            return step_floats(x, v, tau, h, substeps)

        return advance
    accel = _point_dynamics(plant)
    if substeps == 1:
        def advance(x, v, tau):
            return rk4_floats(accel, x, v, tau, h)
    else:
        def advance(x, v, tau):
            for _ in range(substeps):
                x, v = rk4_floats(accel, x, v, tau, h)
            return x, v
    return advance


def _point_dynamics(plant):
    """ẍ = f(x, ẋ, Γ) on float sequences: a float fast path when the plant has one, else its forward_dynamics."""
    if type(plant) is SimplifiedModel:
        return SimplifiedPointDynamics(plant).acceleration
    if callable(getattr(plant, "acceleration", None)):
        return plant.acceleration  # a model's own float hot path (ClosedLoopModel)
    fd = plant.forward_dynamics

    def accel(x, v, tau):
        return fd(np.array(x), np.array(v), np.array(tau)).tolist()

    return accel


def _result(times, ref_pos, pos, vel, readings, taus, saturated, metadata, status="completed") -> SimulationResult:
    if status != "completed":
        metadata = dataclasses.replace(metadata, status=status)

    def arr(flat, width):
        return np.array(flat, dtype=float).reshape(len(flat) // width, width)

    return SimulationResult(t=times, x_desired=ref_pos, x=arr(pos, 3), xdot=arr(vel, 3), q_measured=readings.copy(),
                            tau=arr(taus, N_LEGS), saturation_count=saturated, metadata=metadata)


def _describe(obj) -> str:
    """repr(obj), or its type's name when the repr is the default one (it holds a memory address)."""
    text = repr(obj)
    if " object at 0x" in text:
        text = f"{type(obj).__module__}.{type(obj).__qualname__}"
    return text
