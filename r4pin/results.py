"""What a simulation returns: the sampled run and how it was produced.

:class:`SimulationResult` holds the arrays, :class:`SimulationMetadata`
everything needed to reproduce them (parameters, gains, plant, controller,
options, seed, r4pin version). Results are saved as one ``.npz`` file (the
metadata as JSON inside it), written atomically.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_writer
from .errors import InvalidParameterError, ModelFileError, R4Error
from .params import R4Params
from .result_stream import COLUMNS, FORMAT, array_blocks, write_npz

__all__ = ["ActuatorFailure", "SimulationOptions", "SimulationMetadata", "SimulationResult", "FAILURE_MODES"]

#: How a failed motor behaves: it gives no torque (its arm swings free, its inertia stays), or it stays stuck at
#: the torque it gave when it failed.
FAILURE_MODES = ("free", "stuck")

_FORMAT = FORMAT  # the file's format and columns: r4pin.result_stream, which writes it
_ARRAYS = COLUMNS


@dataclass(frozen=True)
class ActuatorFailure:
    """Motor ``motor`` (0–3) fails at ``time`` [s]: from the first sample instant t_k ≥ time on, whatever
    the controller commands, it gives zero torque (``mode="free"``: free-swinging, its rotor and arm still
    move) or the torque it was giving when it failed (``"stuck"``). Its encoder keeps reading."""

    motor: int
    time: float
    mode: str = "free"

    def __post_init__(self) -> None:
        if isinstance(self.motor, bool) or not _is_int(self.motor) or not 0 <= self.motor <= 3:
            raise InvalidParameterError(f"failure motor must be 0, 1, 2 or 3, got {self.motor!r}", "motor")
        t = self.time
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (math.isfinite(t) and t >= 0):
            raise InvalidParameterError(f"failure time must be a finite number >= 0 [s], got {t!r}", "time")
        if self.mode not in FAILURE_MODES:
            raise InvalidParameterError(f"failure mode must be one of {FAILURE_MODES}, got {self.mode!r}", "mode")
        object.__setattr__(self, "motor", int(self.motor))
        object.__setattr__(self, "time", float(t))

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
            is left out of :meth:`to_dict`, so such files read as before.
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

    def __post_init__(self) -> None:
        def bad(name, message):
            raise InvalidParameterError(f"{name} {message}, got {getattr(self, name)!r}", name)

        for name in ("duration", "sample_time"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                bad(name, "must be a finite number > 0 [s]")
        if self.duration < self.sample_time:
            bad("duration", f"must be at least one sample time ({self.sample_time} s)")
        if not _is_int(self.substeps) or self.substeps < 1:
            bad("substeps", "must be a whole number >= 1")
        if self.quantization is not None and (not _is_int(self.quantization) or self.quantization < 1):
            bad("quantization", "must be a whole number of counts per revolution >= 1, or None")
        v = self.noise_std
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
            bad("noise_std", "must be a finite number >= 0 [rad]")
        if not isinstance(self.delay, bool):
            bad("delay", "must be True or False")
        if self.seed is not None and (not _is_int(self.seed) or self.seed < 0):
            bad("seed", "must be a whole number >= 0, or None")
        if isinstance(self.failure, dict):  # as to_dict wrote it
            object.__setattr__(self, "failure", ActuatorFailure(**self.failure))
        if self.failure is not None and not isinstance(self.failure, ActuatorFailure):
            bad("failure", "must be an ActuatorFailure or None")
        if not _is_int(self.record_every) or self.record_every < 1:
            bad("record_every", "must be a whole number >= 1")
        object.__setattr__(self, "record_every", int(self.record_every))

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        if out["record_every"] == 1:  # the format of files without decimation is unchanged
            del out["record_every"]
        return out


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

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["gains"] = {str(k): float(v) for k, v in self.gains.items()}
        out["plant_params"] = self.plant_params.to_dict()
        out["controller_params"] = None if self.controller_params is None else self.controller_params.to_dict()
        out["options"] = self.options.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict) -> SimulationMetadata:
        data = dict(data)
        data["plant_params"] = R4Params.from_dict(data["plant_params"], "plant_params")
        if data["controller_params"] is not None:
            data["controller_params"] = R4Params.from_dict(data["controller_params"], "controller_params")
        data["options"] = SimulationOptions(**data["options"])
        return cls(**data)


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
        for name, width in _ARRAYS.items():
            arr = np.array(getattr(self, name), dtype=float)
            shape = (arr.shape[0],) if arr.ndim >= 1 else ()
            expected = shape if width is None else shape + (width,)
            if arr.ndim == 0 or arr.shape != expected or (n is not None and arr.shape[0] != n):
                raise InvalidParameterError(
                    f"{name} must have shape {('N',) if width is None else ('N', width)} with the same N "
                    f"as t, got {arr.shape}", name)
            n = arr.shape[0]
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not _is_int(self.saturation_count) or self.saturation_count < 0:
            raise InvalidParameterError(f"saturation_count must be a whole number >= 0, got "
                                        f"{self.saturation_count!r}", "saturation_count")
        object.__setattr__(self, "saturation_count", int(self.saturation_count))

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
        """Write the result to ``path`` (``.npz``, metadata as JSON inside; r4pin.result_stream), atomically:
        an interrupted save leaves the previous file, or none, never a half one (a killed one leaves a
        temporary that the next write into that folder removes).

        Written straight into the file, block by block (no copy of the arrays in memory).
        ``progress``: called with the bytes of each block written; if it has a ``stage(name, total)``
        method, that is called first with ("save", total bytes).
        """
        path = Path(path)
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
        """Read a result written by :meth:`save`; a bad file raises ModelFileError."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                if "format" not in data.files or str(data["format"]) != _FORMAT:
                    raise ModelFileError(f"{path}: not an r4pin simulation result (expected format {_FORMAT})")
                missing = [n for n in (*_ARRAYS, "metadata", "saturation_count") if n not in data.files]
                if missing:
                    raise ModelFileError(f"{path}: missing {missing}")
                arrays = {n: data[n] for n in _ARRAYS}
                count = int(data["saturation_count"])
                meta = json.loads(str(data["metadata"]))
        except FileNotFoundError as exc:
            raise ModelFileError(f"{path}: no such result file") from exc
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise ModelFileError(f"{path}: not a readable result file: {exc}") from exc
        try:
            return cls(saturation_count=count, metadata=SimulationMetadata.from_dict(meta), **arrays)
        except (R4Error, TypeError, KeyError) as exc:
            raise ModelFileError(f"{path}: malformed result: {exc}") from exc


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _version() -> str:
    from . import __version__

    return __version__
