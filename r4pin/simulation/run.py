"""One run's buffers and its two loops, chunk by chunk (the run that :func:`r4pin.simulate` sets up, over the
reference :mod:`.loop` samples): the compiled loop (r4pin.simulation.sampled_loop.run) and the Python loop
around a controller's ``compute()``, on a compiled plant's kernel or around its stepper, with the same four
steps a sample (:class:`_Run`); each finished chunk handed to the record, and a stopped run's error (the samples
before it recorded).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInputError, InvalidParameterError, LawError, SingularityError, UnreachableError
from ..models.plant import stepper_for
from ..robot import legs
from ..robot.legs import Legs
from ..robot.params import N_LEGS
from ..trajectories import TrajectorySample
from . import sampled_loop as sl
from .recording import Stages
from .results import SimulationOptions

if TYPE_CHECKING:  # (an annotation only: the loop module imports this one)
    from .loop import _Reference

__all__: list[str] = []

_PROGRESS_EVERY = 2000  # samples between two progress reports


class _Run:
    """The buffers of one run and its two loops: the same four steps per sample (r4pin.simulation.sampled_loop),
    compiled or in Python around a controller's compute and a plant's stepper; chunk by chunk, each
    finished chunk handed to the record."""

    def __init__(self, n: int, reference: _Reference, options: SimulationOptions, limit: float, encoders: Legs,
                 record, stages: Stages, joints: np.ndarray | None):
        self.n, self.reference, self.limit, self.encoders, self.record = n, reference, limit, encoders, record
        self.joints = joints  # the joint reference of every sample (the pre-run check's), or None
        self.stages, self.every = stages, options.record_every
        self.step = 2.0 * math.pi / options.quantization if options.quantization else 0.0
        self.delay, self.substeps = bool(options.delay), int(options.substeps)
        self.rng = np.random.default_rng(options.seed) if options.noise_std > 0 else None
        self.noise_std = options.noise_std
        c = min(reference.chunk, n + 1)
        self.x, self.v = np.empty((c, 3)), np.empty((c, 3))
        self.tau, self.q = np.empty((c, N_LEGS)), np.empty((c, N_LEGS))
        self.carry = np.zeros(sl.CARRY_SIZE)
        self.carry[sl.FAILED_MOTOR] = -1.0
        self.changes = _NO_CHANGES  # the payload schedule: first sample, mass [kg]
        self.done = 0  # samples recorded (whether kept or not)

    def _chunk(self, a: int, b: int):
        """The chunk's reference and noise (drawn in sequence: the same numbers as one draw for the whole run)."""
        times, pos, vel, acc = self.reference.get(a, b)
        noise = _NO_NOISE if self.rng is None else self.rng.normal(0.0, self.noise_std, (b - a, N_LEGS))
        return times, pos, vel, acc, noise

    def _keep(self, a: int, end: int, times, pos) -> None:
        """Hand samples a … end − 1 of the chunk that starts at a to the record (every record_every-th)."""
        rows = slice((-a) % self.every, end - a, self.every)
        self.record.add(t=times[rows], x_desired=pos[rows], x=self.x[rows], xdot=self.v[rows],
                        q_measured=self.q[rows], tau=self.tau[rows])

    def finish(self, metadata):
        return self.record.finish(metadata, int(self.carry[sl.SATURATED]), self.stages)

    def _plant_kernel(self, pk):
        """The plant's kernel for this run: with a payload schedule, the closed-loop plant's parameters are the
        run's own copy (the changes write its plate mass; the model, maybe the controller's too, keeps its own)."""
        if self.changes.shape[0] and pk.plate_mass >= 0:
            pk = pk._replace(parameters=pk.parameters.copy())
            self.carry[sl.PLATE_MASS] = pk.parameters[pk.plate_mass]
        return pk

    def compiled(self, ck, pk, h: float, controller) -> None:
        fail = np.zeros(sl.FAIL_SIZE)
        pk = self._plant_kernel(pk)
        work = sl.new_work(pk, ck)
        for a, b in self.reference.chunks():
            times, pos, vel, acc, noise = self._chunk(a, b)
            joints = _NO_JOINTS if self.joints is None else self.joints[a:b]
            k = a
            while k < b:
                stop = min(k + _PROGRESS_EVERY, b)
                try:
                    nxt = sl.run(ck, pk, times, pos, vel, acc, joints, noise, self.step, self.limit, self.delay, h,
                                 self.substeps, k, stop, self.n, a, self.carry, self.x, self.v, self.tau, self.q, fail,
                                 work, self.changes)
                except Exception as exc:
                    if not _raised_by_law(exc):
                        raise
                    # the samples before the law's are recorded
                    self.done = int(fail[sl.LAW_SAMPLE])
                    self._keep(a, self.done, times, pos)
                    raise _Stop(f"the controller's law {ck.name} raised {type(exc).__name__}: {exc}") from exc
                self.done = nxt
                self.stages(nxt - k)
                if fail[sl.FAIL_STAGE]:
                    self._keep(a, nxt, times, pos)
                    self._raise(fail, nxt - a, controller, pos, vel, acc, ck.name)
                k = nxt
            self._keep(a, b, times, pos)

    def _raise(self, fail, r: int, controller, ref_pos, ref_vel, ref_acc, ck_name: str):
        """The error of a compiled run stopped at chunk row r."""
        stage, status, leg, side = (int(fail[i]) for i in (sl.FAIL_STAGE, sl.FAIL_STATUS, sl.FAIL_LEG, sl.FAIL_SIDE))
        x = fail[sl.FAIL_X:sl.FAIL_X + 3]
        if stage == sl.READ_FAILED:
            self.encoders.raise_for(status, x, leg)
        if stage == sl.CONTROL_FAILED:
            try:
                controller._raise(status, leg, side, tuple(x), TrajectorySample(ref_pos[r], ref_vel[r], ref_acc[r]))
            except (LawError, InvalidParameterError) as exc:  # the law's own failure code, or no model for it
                raise _Stop(str(exc)) from exc
        if stage == sl.TORQUE_NONFINITE:
            raise _Stop(f"the controller's law {ck_name} returned a non-finite torque {self.tau[r].tolist()}")
        if stage == sl.STEP_FAILED:
            if status in (legs.PARALLEL, legs.NONFINITE):
                raise _Stop(f"the plant's dynamics became singular or non-finite at x = {tuple(x.tolist())}")
            self.encoders.raise_for(status, x, leg)
        c = self.carry.tolist()
        raise _Stop(f"the plate state became non-finite: x = {tuple(c[sl.X:sl.X + 3])}, ẋ = {tuple(c[sl.V:sl.V + 3])}")

    def python(self, controller, plant, h: float) -> None:
        """The Python loop around the controller's compute(): on a compiled plant (its kernel) the steps after the
        control in one compiled call a sample (sampled_loop.after_control), else around its stepper."""
        make = getattr(plant, "kernel", None)
        pk = make() if callable(make) else None
        if pk is None:
            return self._python_stepper(controller, stepper_for(plant, h, self.substeps))
        pk = self._plant_kernel(pk)
        carry, n, x, v, tau, q = self.carry, self.n, self.x, self.v, self.tau, self.q
        step, limit, delay, substeps = self.step, self.limit, self.delay, self.substeps
        work, rk, tw = sl.new_work(pk, None)
        after, read, fail, reported = sl.after_control, sl.read_encoders, np.zeros(sl.FAIL_SIZE), 0
        for a, b in self.reference.chunks():
            times, pos, vel, acc, noise = self._chunk(a, b)
            rows = b - a
            try:
                status, leg, _ = read(pk.table, carry[sl.X], carry[sl.X + 1], carry[sl.X + 2], 0.0, 0.0, 0.0, False,
                                      noise, step, q, 0, work)
                if status != legs.OK:
                    self.encoders.raise_for(status, carry[sl.X:sl.X + 3], leg)
                for j, t_k in enumerate(times.tolist()):
                    k = a + j
                    out = _torques(controller(t_k, q[j], TrajectorySample(pos[j], vel[j], acc[j])))
                    stage, status, leg, _ = after(k, j, out, limit, delay, carry, x, v, tau, n, pk, h, substeps,
                                                  work, rk, tw, noise, step, q, rows, self.changes)
                    if stage == sl.TORQUE_NONFINITE:
                        raise _Stop(f"the controller returned a non-finite torque {out.tolist()}")
                    self.done = k + 1
                    if stage:
                        fail[:] = 0.0
                        fail[sl.FAIL_STAGE], fail[sl.FAIL_STATUS], fail[sl.FAIL_LEG] = stage, status, leg
                        fail[sl.FAIL_X:sl.FAIL_X + 3] = rk[24:27] if stage == sl.STEP_FAILED else carry[sl.X:sl.X + 3]
                        self._raise(fail, j, controller, pos, vel, acc, "")
                    if k == n:
                        break
                    if k + 1 - reported >= _PROGRESS_EVERY:
                        self.stages(k + 1 - reported)
                        reported = k + 1
            except (_Stop, UnreachableError, SingularityError):
                self._keep(a, self.done, times, pos)
                raise
            self._keep(a, b, times, pos)
        self.stages(n + 1 - reported)

    def _python_stepper(self, controller, advance) -> None:
        carry, n, x, v, tau, q = self.carry, self.n, self.x, self.v, self.tau, self.q
        table, read, apply, ok = self.encoders.table, sl.read_encoders, sl.apply, legs.OK
        step, limit, delay = self.step, self.limit, self.delay
        work = np.empty((N_LEGS, legs.OUT_COLUMNS))
        isfinite, reported = math.isfinite, 0
        for a, b in self.reference.chunks():
            times, pos, vel, acc, noise = self._chunk(a, b)
            try:
                for j, t_k in enumerate(times.tolist()):
                    k = a + j
                    status, leg, _ = read(table, carry[sl.X], carry[sl.X + 1], carry[sl.X + 2], 0.0, 0.0, 0.0, False,
                                          noise, step, q, j, work)
                    if status != ok:
                        self.encoders.raise_for(status, carry[sl.X:sl.X + 3], leg)
                    out = _torques(controller(t_k, q[j], TrajectorySample(pos[j], vel[j], acc[j])))
                    if not apply(k, j, out, limit, delay, carry, x, v, tau):
                        raise _Stop(f"the controller returned a non-finite torque {out.tolist()}")
                    self.done = k + 1
                    if k == n:
                        break
                    c = carry.tolist()
                    x1, v1 = advance(c[sl.X:sl.X + 3], c[sl.V:sl.V + 3], c[sl.APPLIED:sl.APPLIED + 4])
                    carry[sl.X:sl.X + 3], carry[sl.V:sl.V + 3] = x1, v1
                    if not isfinite(x1[0] + x1[1] + x1[2] + v1[0] + v1[1] + v1[2]):
                        raise _Stop(f"the plate state became non-finite: x = {tuple(x1)}, ẋ = {tuple(v1)}")
                    if k + 1 - reported >= _PROGRESS_EVERY:
                        self.stages(k + 1 - reported)
                        reported = k + 1
            except (_Stop, UnreachableError, SingularityError):
                self._keep(a, self.done, times, pos)
                raise
            self._keep(a, b, times, pos)
        self.stages(n + 1 - reported)


_NO_NOISE = np.empty((0, N_LEGS))
_NO_CHANGES = np.empty((0, 2))
_NO_JOINTS = np.empty((0, N_LEGS, legs.JOINT_COLUMNS))


def _raised_by_law(exc: BaseException) -> bool:
    """Whether an exception out of the compiled run came from the law: raised in compiled code (its innermost
    Python frame is r4pin.simulation.sampled_loop.run's call of the loop) or in a law's Python code (NUMBA_DISABLE_JIT),
    not by r4pin's own Python code around it."""
    tb = exc.__traceback__
    while tb.tb_next is not None:
        tb = tb.tb_next
    code = tb.tb_frame.f_code
    if code is sl.run.__code__:
        return True
    here = Path(__file__).resolve().parent
    try:
        inside = Path(code.co_filename).resolve().is_relative_to(here)
    except (OSError, ValueError):
        inside = False
    return not inside or code.co_name.endswith("_law")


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
