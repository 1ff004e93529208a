"""What a simulation returns: the sampled run and how it was produced.

:class:`SimulationResult` holds the arrays, :class:`SimulationMetadata`
everything needed to reproduce them (parameters, gains, plant, controller,
options, seed, r4pin version). Results are saved as one ``.npz`` file (the
metadata as JSON inside it), written atomically.
"""

from __future__ import annotations

import contextvars
import dataclasses
import json
import math
import os
import struct
import tokenize
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._reading import check_npz, open_bounded
from .._validate import array, choice, describe, flag, real, whole
from .._validate import path as as_path
from ..atomic import atomic_writer
from ..errors import InvalidParameterError, ModelFileError, R4Error
from ..paths import output_target
from ..robot.params import N_LEGS, R4Params
from .result_stream import COLUMNS, FORMAT, array_blocks, write_npz

__all__ = ["ActuatorFailure", "SimulationOptions", "SimulationMetadata", "SimulationResult", "FAILURE_MODES"]

#: How a failed motor behaves: it gives no torque (its arm swings free, its inertia stays), or it stays stuck at
#: the torque it gave when it failed.
FAILURE_MODES = ("free", "stuck")

_FORMAT = FORMAT  # the file's format and columns: r4pin.simulation.result_stream, which writes it
_ARRAYS = COLUMNS
#: set while SimulationResult._adopting builds a result: its arrays are taken as they are, not copied
_ADOPTING = contextvars.ContextVar("r4pin_adopting", default=False)

#: Most samples a run may have (10⁹: 28 h at 10 kHz; far beyond any memory) and most RK4 substeps per sample
MAX_SAMPLES = 1e9
MAX_SUBSTEPS = 10_000


@dataclass(frozen=True)
class ActuatorFailure:
    """Motor ``motor`` (0–3) fails at ``time`` [s]: from the first sample instant t_k ≥ time on, whatever
    the controller commands, it gives zero torque (``mode="free"``: free-swinging, its rotor and arm still
    move) or the torque it was giving when it failed (``"stuck"``). Its encoder keeps reading."""

    motor: int
    time: float
    mode: str = "free"

    def __post_init__(self) -> None:
        motor = whole(self.motor, "motor", low=0, high=N_LEGS - 1, error=InvalidParameterError)
        t = real(self.time, "time", low=0.0, unit="s", error=InvalidParameterError)
        choice(self.mode, "mode", FAILURE_MODES, error=InvalidParameterError)
        object.__setattr__(self, "motor", motor)
        object.__setattr__(self, "time", t)

    def first_sample(self, sample_time: float) -> int:
        """The first sample k whose interval [t_k, t_k+1) the failure affects: t_k ≥ time."""
        return int(math.ceil(self.time / sample_time - 1e-9))


@dataclass(frozen=True)
class SimulationOptions:
    """How a run was simulated (validated on construction).

    Attributes:
        duration: simulated time [s]; samples at t_k = k·Ts, 0 ≤ t_k ≤ duration.
        sample_time: Ts [s], the controller's sample period.
        substeps: RK4 steps per sample (the torque is held over all of them).
        quantization: encoder counts per revolution (None: ideal encoders).
        noise_std: standard deviation of the Gaussian noise added to each
            joint reading [rad] (0: none).
        delay: one-sample computation delay: Γ_k acts over [t_k+1, t_k+2),
            zero torque over the first sample.
        seed: seed of the noise generator (numpy ``default_rng``); drawn and
            recorded by the simulator when noise is on and none is given.
        failure: an :class:`ActuatorFailure` of the plant's motors, or None.
        record_every: the record keeps every this many-th sample (k = 0, N, 2N, ...;
            the controller and the plant still run every sample). 1 (every sample)
            is left out of :meth:`to_dict`, so a file written without the option has no such field.
        payload: changes of the mass the plate carries, ((time [s], mass [kg]), ...) in increasing time: from
            the first sample at or after ``time`` the plate carries ``mass`` on top of the plant's own (0 before
            the first change; a pick and a release are two changes). The controller is not told. Left out of
            :meth:`to_dict` when empty.
    """

    duration: float
    sample_time: float
    substeps: int = 1
    quantization: int | None = None
    noise_std: float = 0.0
    delay: bool = False
    seed: int | None = None
    failure: ActuatorFailure | None = None
    record_every: int = 1
    payload: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        def store(name, value):
            object.__setattr__(self, name, value)

        err = InvalidParameterError
        store("duration", real(self.duration, "duration", low=0.0, low_open=True, unit="s", error=err))
        store("sample_time", real(self.sample_time, "sample_time", low=0.0, low_open=True, unit="s", error=err))
        if self.duration < self.sample_time:
            raise err(f"duration must be at least one sample time ({self.sample_time} s), got {self.duration!r}",
                      "duration")
        if self.duration / self.sample_time > MAX_SAMPLES:
            raise err(f"duration must hold at most {MAX_SAMPLES:.0e} samples of {self.sample_time:g} s, got "
                      f"{self.duration!r} s", "duration")
        store("substeps", whole(self.substeps, "substeps", low=1, high=MAX_SUBSTEPS, error=err))
        if self.quantization is not None:
            store("quantization", whole(self.quantization, "quantization", low=1, high=2**62, error=err))
        store("noise_std", real(self.noise_std, "noise_std", low=0.0, unit="rad", error=err))
        store("delay", flag(self.delay, "delay", error=err))
        if self.seed is not None:
            store("seed", whole(self.seed, "seed", low=0, high=2**64 - 1, error=err))
        if isinstance(self.failure, dict):  # as to_dict wrote it
            try:
                store("failure", ActuatorFailure(**self.failure))
            except TypeError as exc:
                raise err(f"failure must hold motor, time and mode, got {describe(self.failure)}", "failure") from exc
        if self.failure is not None and not isinstance(self.failure, ActuatorFailure):
            raise err(f"failure must be an ActuatorFailure or None, got {describe(self.failure)}", "failure")
        store("record_every", whole(self.record_every, "record_every", low=1, high=int(MAX_SAMPLES), error=err))
        store("payload", payload_changes(self.payload))

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        if out["record_every"] == 1:  # the format of files without decimation is unchanged
            del out["record_every"]
        if not out["payload"]:
            del out["payload"]
        else:
            out["payload"] = [list(c) for c in self.payload]
        return out


#: the largest payload a schedule may put on the plate [kg] (the plate is 0.2 kg, the robot's Mtot 0.33 kg)
MAX_PAYLOAD = 100.0
#: the most changes a payload schedule may hold
MAX_PAYLOAD_CHANGES = 100_000


def payload_changes(value) -> tuple[tuple[float, float], ...]:
    """A payload schedule ((time [s], mass [kg]), ...) checked: times finite, ≥ 0 and increasing, masses in
    [0, MAX_PAYLOAD]; InvalidParameterError naming the change otherwise."""
    err = InvalidParameterError
    if value is None:
        return ()
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise err(f"payload must be a sequence of (time [s], mass [kg]) pairs, got {describe(value)}", "payload")
    if len(value) > MAX_PAYLOAD_CHANGES:
        raise err(f"payload holds {len(value)} changes; at most {MAX_PAYLOAD_CHANGES}", "payload")
    out, last = [], -math.inf
    for i, change in enumerate(value):
        if isinstance(change, (str, bytes)) or not hasattr(change, "__len__") or len(change) != 2:
            raise err(f"payload[{i}] must be a (time [s], mass [kg]) pair, got {describe(change)}", "payload")
        t = real(change[0], f"payload[{i}] time", low=0.0, unit="s", error=err)
        m = real(change[1], f"payload[{i}] mass", low=0.0, high=MAX_PAYLOAD, unit="kg", error=err)
        if t <= last:
            raise err(f"payload[{i}] time {t:g} s must come after the previous change's {last:g} s", "payload")
        out.append((t, m))
        last = t
    return tuple(out)


@dataclass(frozen=True)
class SimulationMetadata:
    """How a result was produced.

    Attributes:
        trajectory: description (repr) of the reference trajectory.
        controller: description (repr) of the controller, gains included.
        gains: the controller's gains by name [SI units].
        plant: description (repr) of the plant model.
        plant_params: the plant's robot (with its leg errors, if any).
        controller_params: the robot the controller believes in (None if it has none).
        options: the simulation options, with the seed actually used.
        status: "completed", or why and where the run stopped early.
        version: the r4pin version that produced the run.
        controller_spec: how to build the controller again (``{"class": "module:QualName", "parameters":
            {...}}``, r4pin.control.Controller.spec; r4pin.control.rebuild), or None.
    """

    trajectory: str
    controller: str
    gains: dict[str, float]
    plant: str
    plant_params: R4Params
    controller_params: R4Params | None
    options: SimulationOptions
    status: str = "completed"
    version: str = field(default_factory=lambda: _version())
    controller_spec: dict | None = None

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["gains"] = {str(k): float(v) for k, v in self.gains.items()}
        out["plant_params"] = self.plant_params.to_dict()
        out["controller_params"] = None if self.controller_params is None else self.controller_params.to_dict()
        out["options"] = self.options.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict) -> SimulationMetadata:
        """The metadata as :meth:`to_dict` wrote them; ModelFileError names the first bad entry."""
        if not isinstance(data, dict):
            raise ModelFileError(f"metadata must be a JSON object, got {describe(data)}")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(str(k) for k in set(data) - set(names))
        missing = [n for n in names[:7] if n not in data]
        if unknown or missing:
            raise ModelFileError(f"metadata: unknown entries {unknown}, missing entries {missing}")
        out = dict(data)
        for name in ("trajectory", "controller", "plant", "status", "version"):
            if name in out and not isinstance(out[name], str):
                raise ModelFileError(f"metadata: {name} must be a string, got {describe(out[name])}")
        gains = out["gains"]
        if not isinstance(gains, dict):
            raise ModelFileError(f"metadata: gains must be an object of numbers, got {describe(gains)}")
        try:
            out["gains"] = {str(k): real(v, f"gain {k}", error=InvalidParameterError) for k, v in gains.items()}
        except InvalidParameterError as exc:
            raise ModelFileError(f"metadata: {exc}") from exc
        out["plant_params"] = R4Params.from_dict(out["plant_params"], "plant_params")
        if out["controller_params"] is not None:
            out["controller_params"] = R4Params.from_dict(out["controller_params"], "controller_params")
        options = out["options"]
        if not isinstance(options, dict):
            raise ModelFileError(f"metadata: options must be an object, got {describe(options)}")
        try:
            out["options"] = SimulationOptions(**options)
        except TypeError as exc:  # unknown or missing options
            raise ModelFileError(f"metadata: options: {exc}") from exc
        except InvalidParameterError as exc:
            raise ModelFileError(f"metadata: options: {exc}") from exc
        spec = out.get("controller_spec")
        if spec is not None and not (isinstance(spec, dict) and set(spec) == {"class", "parameters"}
                                     and isinstance(spec["class"], str) and isinstance(spec["parameters"], dict)):
            raise ModelFileError(f"metadata: controller_spec must be null or an object of a class name and its "
                                 f"parameters, got {describe(spec)}")
        return cls(**out)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A sampled closed-loop run; row i is the sample instant t_k = k·Ts, k = i·record_every
    (``metadata.options.record_every``; 1 unless the run was recorded decimated).

    Attributes:
        t: (N,) sample instants [s].
        x_desired: (N, 3) reference plate position x_d(t_k) [m].
        x: (N, 3) true plate position [m].
        xdot: (N, 3) true plate velocity [m/s].
        q_measured: (N, 4) joint readings the controller saw [rad]
            (plant IK, then noise and quantisation if enabled).
        tau: (N, 4) torque commanded at t_k after saturation [N·m]; it acts
            over [t_k, t_k+1), or [t_k+1, t_k+2) with the delay option.
        saturation_count: number of (sample, motor) pairs the simulator
            clipped at ±Γmax.
        metadata: how the run was produced.

    Arrays are copied and read-only. Two results are equal when every array
    is identical (shape, dtype and values) and the metadata are equal.
    """

    t: np.ndarray
    x_desired: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    q_measured: np.ndarray
    tau: np.ndarray
    saturation_count: int
    metadata: SimulationMetadata

    def __post_init__(self) -> None:
        n = None
        copy = not _ADOPTING.get()
        for name, width in _ARRAYS.items():
            arr = array(getattr(self, name), name, finite=False, error=InvalidParameterError)
            arr = np.array(arr) if copy else arr  # array() gives float64 already
            shape = (arr.shape[0],) if arr.ndim >= 1 else ()
            expected = shape if width is None else shape + (width,)
            if arr.ndim == 0 or arr.shape != expected or (n is not None and arr.shape[0] != n):
                raise InvalidParameterError(
                    f"{name} must have shape {('N',) if width is None else ('N', width)} with the same N "
                    f"as t, got {arr.shape}", name)
            n = arr.shape[0]
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "saturation_count",
                           whole(self.saturation_count, "saturation_count", low=0, error=InvalidParameterError))
        if isinstance(self.metadata, SimulationMetadata):
            _check_time_axis(self.t, self.metadata.options)

    @classmethod
    def _adopting(cls, **fields) -> SimulationResult:
        """The result of arrays nothing else will write to (a run's own record, r4pin.simulation.recording), taken as
        they are and made read-only, not copied: the record is not held twice at the end of a run."""
        token = _ADOPTING.set(True)
        try:
            return cls(**fields)
        finally:
            _ADOPTING.reset(token)

    @property
    def error(self) -> np.ndarray:
        """(N, 3) tracking error e = x_d − x [m] at the sample instants (docs/model.md §3)."""
        return self.x_desired - self.x

    @property
    def completed(self) -> bool:
        """False for the partial result of a run that stopped early."""
        return self.metadata.status == "completed"

    def __len__(self) -> int:
        return len(self.t)

    def __eq__(self, other) -> bool:
        if not isinstance(other, SimulationResult):
            return NotImplemented
        return (all(_identical(getattr(self, n), getattr(other, n)) for n in _ARRAYS)
                and self.saturation_count == other.saturation_count and self.metadata == other.metadata)

    __hash__ = None

    # ------------------------------------------------------------------
    def save(self, path: str | os.PathLike, progress=None) -> Path:
        """Write the result to ``path`` (``.npz``, metadata as JSON inside; r4pin.simulation.result_stream), atomically:
        an interrupted save leaves the previous file, or none, never a half one (a killed one leaves a
        temporary that the next write into that folder removes).

        Written straight into the file, block by block (no copy of the arrays in memory).
        ``progress``: called with the bytes of each block written; if it has a ``stage(name, total)``
        method, that is called first with ("save", total bytes).
        """
        path = output_target(path, "path")  # before any work: a FIFO, a device, a folder there is refused
        meta = json.dumps(self.metadata.to_dict(), ensure_ascii=False)
        columns = {n: (len(self), array_blocks(getattr(self, n))) for n in _ARRAYS}
        stage = getattr(progress, "stage", None)
        if callable(stage):
            stage("save", sum(getattr(self, n).nbytes for n in _ARRAYS))
        with atomic_writer(path) as fh:
            write_npz(fh, meta, self.saturation_count, columns, progress)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Read a result written by :meth:`save`. Anything else (a missing, unreadable, truncated or corrupted
        file, wrong arrays or metadata) raises ModelFileError saying what is wrong."""
        path = as_path(path, "the path of a result file", error=ModelFileError)
        fh, _ = open_bounded(path, "result file", limit=None)  # a regular file (never a FIFO or a device)
        try:
            with fh:
                check_npz(fh, path)  # the declared sizes, before anything is allocated
                with np.load(fh, allow_pickle=False) as data:
                    if "format" not in data.files or _text(data["format"], path) != _FORMAT:
                        raise ModelFileError(f"{path}: not an r4pin simulation result (expected format {_FORMAT})")
                    missing = [n for n in (*_ARRAYS, "metadata", "saturation_count") if n not in data.files]
                    if missing:
                        raise ModelFileError(f"{path}: missing {missing}")
                    arrays = {n: _real_array(data[n], n, path) for n in _ARRAYS}
                    count = data["saturation_count"]
                    if count.shape != () or count.dtype.kind not in "iu":
                        raise ModelFileError(f"{path}: saturation_count must be one whole number, got "
                                             f"{describe(count)}")
                    meta = json.loads(_text(data["metadata"], path))
        except FileNotFoundError as exc:
            raise ModelFileError(f"{path}: no such result file") from exc
        except IsADirectoryError as exc:
            raise ModelFileError(f"{path}: is a folder, not a result file") from exc
        except MemoryError as exc:  # a corrupted header declaring an enormous array
            raise ModelFileError(f"{path}: not a readable result file: it declares an array too large to read") \
                from exc
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, KeyError, NotImplementedError,
                RuntimeError, RecursionError, struct.error, OverflowError, SyntaxError, tokenize.TokenError) as exc:
            # (SyntaxError, TokenError: NumPy parses a corrupted .npy header as Python literals)
            raise ModelFileError(f"{path}: not a readable result file (truncated or corrupted?): "
                                 f"{type(exc).__name__}: {exc}") from exc
        try:
            metadata = SimulationMetadata.from_dict(meta)
            return cls(saturation_count=int(count), metadata=metadata, **arrays)
        except ModelFileError as exc:
            raise ModelFileError(f"{path}: malformed result: {exc}") from exc
        except (R4Error, TypeError, KeyError) as exc:
            raise ModelFileError(f"{path}: malformed result: {exc}") from exc


def _check_time_axis(t: np.ndarray, options: SimulationOptions) -> None:
    """Row i at t_i = i·N·Ts (N = record_every, Ts = sample_time; to a few rounding errors: the simulator
    computes k·Ts), the last within half a sample time of the duration (the simulator runs round(duration/Ts)
    samples): InvalidParameterError naming ``t`` (a time axis that goes backwards,
    repeats, or whose spacing contradicts the decimation or the sample time)."""
    step = options.record_every * options.sample_time
    block = 1 << 20
    for a in range(0, len(t), block):  # in blocks: no temporary as large as a long run's record
        k = np.arange(a, min(a + block, len(t)), dtype=np.float64)
        expected = k * options.record_every * options.sample_time
        bad = ~(np.abs(t[a:a + len(k)] - expected) <= 8 * np.finfo(float).eps * np.abs(expected) + 1e-300)
        if bad.any():
            i = a + int(np.argmax(bad))
            raise InvalidParameterError(
                f"t must be the sample instants t_i = i·{options.record_every}·{options.sample_time:g} s "
                f"(record_every·sample_time = {step:g} s apart, from 0), got t[{i}] = {t[i]!r} (expected "
                f"{float(expected[i - a])!r}): a time axis that goes backwards or repeats, or a spacing that "
                "contradicts the decimation", "t")
    # the run has round(duration / Ts) + 1 samples: the last within half a sample time of the duration
    if len(t) and t[-1] > options.duration + 0.5 * options.sample_time * (1 + 1e-9):
        raise InvalidParameterError(f"t must end within half a sample time of the duration ({options.duration:g} "
                                    f"s), got t[-1] = {t[-1]!r}", "t")


def _text(value: np.ndarray, path=None) -> str:
    """The string of a 0-d text array of the file (ModelFileError otherwise)."""
    if value.shape != () or value.dtype.kind != "U":
        raise ModelFileError(f"{path}: expected a text entry, got {describe(value)}")
    return str(value)


def _real_array(value: np.ndarray, name: str, path) -> np.ndarray:
    """A column of the file if it holds float64 numbers, as the format says (an integer, complex, boolean or
    text array is refused, naming the column)."""
    if value.dtype.kind != "f" or value.dtype.itemsize != 8:
        raise ModelFileError(f"{path}: {name} must hold float64 numbers (the format's), got dtype {value.dtype}")
    return value


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def _version() -> str:
    from .._version import __version__

    return __version__
