"""The controller protocol every r4pin controller satisfies (R4-SPEC.md §3).

A controller runs once a sample, at t_k = k·Ts. It sees only the four
measured joint positions q_m and the reference sample (x_d, ẋ_d, ẍ_d) at
t_k, and returns the four motor torques Γ_k [N·m]; the simulator holds Γ_k
over [t_k, t_k + Ts) and saturates it at ±Γmax, motor by motor, so a
controller never clips its own output. State such as an integral lives in
the controller and :meth:`Controller.reset` clears it.

Before a run the simulator calls the optional hook
:meth:`Controller.prepare` with every sample instant and the whole
reference, so that a controller can precompute what depends on the
reference only (the built-in ones: q_d = IK(x_d) and q̈_d, vectorised); the
torques must be the same with or without it (to round-off).

A user-defined variant subclasses :class:`Controller` and writes
:meth:`~Controller.compute`; :meth:`~Controller.measure`,
:meth:`~Controller.joint_reference` and :meth:`~Controller.distribute` give
it the plate estimate, the joint reference and the torque distribution of
the built-in controllers (see examples/custom_controller.py).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from .._fastkin import PointKinematics, inv_sym3, null_vector
from ..errors import InvalidParameterError
from ..params import R4Params
from ..trajectories import TrajectorySample

__all__ = ["Controller", "PlateEstimate", "JointReference", "check_gain"]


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
    """A gain as a float, refusing anything negative, infinite or NaN."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InvalidParameterError(f"gain {name} must be a number, got {value!r}", name)
    v = float(value)
    if not (math.isfinite(v) and v >= 0):
        raise InvalidParameterError(f"gain {name} must be a finite number >= 0, got {value!r}", name)
    return v


class Controller(ABC):
    """Base class of the controllers: a sample time, a state, one law.

    Args:
        params: the robot as the controller believes it to be (nominal
            geometry: any leg errors in ``params`` are taken as known).
            Default: the paper's robot.
        sample_time: Ts [s]; default ``params.sample_time`` (0.1 ms).
        preload: constant internal preload [N·m] added along the null space
            of Jmᵀ(x_m) by :meth:`distribute` (0: minimum-norm torques Hᵀ·f).
    """

    def __init__(self, params: R4Params | None = None, *, sample_time: float | None = None, preload: float = 0.0):
        self.params = params if params is not None else R4Params()
        ts = self.params.sample_time if sample_time is None else sample_time
        if isinstance(ts, bool) or not isinstance(ts, (int, float)) or not (math.isfinite(ts) and 0 < ts <= 0.01):
            raise InvalidParameterError(f"sample_time must be a number in (0, 0.01] s, got {ts!r}", "sample_time")
        if isinstance(preload, bool) or not isinstance(preload, (int, float)) or not math.isfinite(preload):
            raise InvalidParameterError(f"preload must be a finite number [N·m], got {preload!r}", "preload")
        self.sample_time = float(ts)
        self.preload = float(preload)
        self._kin = PointKinematics(self.params)
        self._x_hist = ()
        self._table = None

    def reset(self) -> None:
        """Forget the state of the previous run (integrals, previous errors, a prepared reference).

        Subclasses that keep state extend this and call ``super().reset()``.
        """
        self._x_hist = ()  # the last two FK estimates, newest first
        self._table = None  # a _ReferenceTable from prepare()

    def prepare(self, times: np.ndarray, reference: TrajectorySample) -> None:
        """Optional hook, called by :func:`r4pin.simulate` after :meth:`reset` and before the
        first sample, with every sample instant and the reference there.

        A controller may precompute whatever depends on the reference only
        (vectorised, once) and use it when ``compute(times[k], ·, reference
        sample k)`` comes, in order; any other call must still be evaluated
        the per-sample way. The torques must not depend on whether this was
        called (beyond round-off). The default prepares nothing.

        Args:
            times: (N,) sample instants t_k [s], increasing.
            reference: x_d, ẋ_d, ẍ_d at those instants, each (N, 3).
        """
        self._table = None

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
        return {"preload": self.preload}

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v:g}" for k, v in self.gains().items())
        return f"{type(self).__name__}({inner}, sample_time={self.sample_time:g})"

    # ------------------------------------------------------------------
    # helpers for controllers (NumPy in, NumPy out; the built-in
    # controllers use the float versions below to stay fast)
    def measure(self, q_measured) -> PlateEstimate:
        """x_m = FK(q_m) (warm-started from the previous samples), Jm and H at x_m."""
        x, rows, ninv = self._estimate(_floats(q_measured))
        jm = np.array(rows)
        n = np.array([[ninv[0], ninv[1], ninv[2]], [ninv[1], ninv[3], ninv[4]], [ninv[2], ninv[4], ninv[5]]])
        return PlateEstimate(np.array(x), jm, n @ jm.T)

    def joint_reference(self, reference: TrajectorySample) -> JointReference:
        """q_d = IK(x_d), q̇_d and q̈_d = Jm·ẍ_d + J̇m·ẋ_d at x_d (exact, analytic)."""
        xd = reference.position.tolist()
        vd = reference.velocity.tolist()
        q, rows, jd = self._kin.joint_state(xd, vd)
        jm = np.array(rows)
        return JointReference(np.array(q), jm @ reference.velocity, jm @ reference.acceleration + np.array(jd), jm)

    def distribute(self, force, estimate: PlateEstimate) -> np.ndarray:
        """Γ = Hᵀ·f (minimum norm, eq. 5) + preload·n, n spanning null(Jmᵀ) at x_m."""
        tau = estimate.h.T @ np.asarray(force, dtype=float)
        if self.preload:
            tau = tau + self.preload * np.array(null_vector(estimate.jm.tolist()))
        return tau

    # float versions ---------------------------------------------------
    def _estimate(self, qm):
        """(x_m, rows of Jm(x_m), (JmᵀJm)⁻¹ as 6 numbers) from the readings ``qm``.

        FK is warm-started from the last estimate extrapolated linearly.
        """
        kin, hist = self._kin, self._x_hist
        if len(hist) == 2:
            (a0, a1, a2), (b0, b1, b2) = hist
            guess = (2.0 * a0 - b0, 2.0 * a1 - b1, 2.0 * a2 - b2)
        else:
            guess = hist[0] if hist else None
        x = kin.fk(qm, guess)
        self._x_hist = (x, hist[0]) if hist else (x,)
        rows, normal = kin.rows_and_normal(x)
        return x, rows, inv_sym3(normal)

    def _distribute(self, f, rows, ninv) -> list[float]:
        """Hᵀ·f = Jm·(JmᵀJm)⁻¹·f, plus the preload, as a list of 4 floats."""
        a, b, c, d, e, g = ninv
        f0, f1, f2 = f
        w0, w1, w2 = a * f0 + b * f1 + c * f2, b * f0 + d * f1 + e * f2, c * f0 + e * f1 + g * f2  # sym_mul
        tau = [r0 * w0 + r1 * w1 + r2 * w2 for r0, r1, r2 in rows]
        if self.preload:
            tau = [t + self.preload * n for t, n in zip(tau, null_vector(rows), strict=True)]
        return tau


def _floats(values) -> list[float]:
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


class _ReferenceTable:
    """Per-sample rows precomputed by :meth:`Controller.prepare`, handed out in order.

    ``data`` is (N, 1 + m): column 0 the sample instant, then m precomputed
    numbers. :meth:`row` gives row k as a list of floats when called with
    t = times[k] for the next k and a reference sample taken from the arrays
    that were prepared (a view of the same position array); otherwise None,
    and the caller computes the sample itself. Rows are converted to Python
    floats a block at a time (fast, and little memory on long runs).
    """

    __slots__ = ("data", "owner", "tag", "next", "block", "start", "n")
    _BLOCK = 1024

    def __init__(self, data: np.ndarray, position: np.ndarray, tag=None):
        self.data = data
        self.owner = position if position.base is None else position.base
        self.tag = tag  # what the rows were computed for (e.g. the feedforward switch)
        self.next = 0
        self.start = 0
        self.block = data[: self._BLOCK].tolist()
        self.n = len(data)

    def row(self, t: float, reference) -> list[float] | None:
        k = self.next
        block = self.block
        i = k - self.start
        if i >= len(block):
            if k >= self.n:
                return None
            self.start, i = k, 0
            self.block = block = self.data[k:k + self._BLOCK].tolist()
        row = block[i]
        try:
            if row[0] != t or reference.position.base is not self.owner:
                return None
        except AttributeError:  # not an array: not a sample of the prepared reference
            return None
        self.next = k + 1
        return row
