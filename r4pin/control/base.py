"""The controller protocol every r4pin controller satisfies (docs/model.md §3).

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

from .. import _kernels
from .._fastkin import INVERSE_LIMIT, PointKinematics, inv_sym3, normal_matrix, null_vector
from ..errors import InvalidParameterError, SingularityError
from ..params import R4Params
from ..trajectories import TrajectorySample

__all__ = ["Controller", "PlateEstimate", "JointReference", "check_gain"]

#: FK of the plate estimate: step length [m] at which Gauss–Newton stops, and its iteration cap
FK_TOLERANCE = 1e-10
FK_ITERATIONS = 50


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
        self._state = np.zeros(_kernels.STATE_SIZE)
        self._table = None

    def reset(self) -> None:
        """Forget the state of the previous run (integrals, previous errors, a prepared reference).

        Subclasses that keep state extend this and call ``super().reset()``.
        """
        # the per-run state the compiled kernels update in place (r4pin._kernels.STATE_SIZE):
        # the last two FK estimates, the integral, the previous error, the previous estimate
        self._state = np.zeros(_kernels.STATE_SIZE)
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
    # controllers run their whole sample in one compiled kernel, r4pin._kernels)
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

    # float versions (the estimate through the compiled kernel) -------------
    def _estimate(self, qm):
        """(x_m, rows of Jm(x_m), (JmᵀJm)⁻¹ as 6 numbers) from the readings ``qm`` (4 floats).

        FK is warm-started from the last estimate extrapolated linearly
        (compiled: :func:`r4pin._kernels.estimate`).
        """
        q0, q1, q2, q3 = qm
        status, x, rows, ninv = _kernels.estimate(self._kin.hot, self._state, q0, q1, q2, q3, FK_TOLERANCE,
                                                  FK_ITERATIONS, INVERSE_LIMIT)
        if status != _kernels.OK:
            self._raise_estimate(qm)
        return x, [tuple(r) for r in rows.tolist()], ninv

    def _raise_estimate(self, qm):
        """Evaluate the estimate the kernels refused in plain Python, which raises the typed error."""
        st = self._state
        held = st[6]
        guess = None if held == 0 else ((2.0 * st[0] - st[3], 2.0 * st[1] - st[4], 2.0 * st[2] - st[5])
                                        if held == 2 else (st[0], st[1], st[2]))
        x = self._kin.fk(qm, guess, FK_TOLERANCE, FK_ITERATIONS)
        inv_sym3(normal_matrix(self._kin.jacobian_rows(x)))
        raise SingularityError(f"the plate estimate failed at q_m = {tuple(qm)}",  # pragma: no cover
                               kind="parallel", measure=0.0)


def _floats(values) -> list[float]:
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


class _ReferenceTable:
    """Per-sample rows precomputed by :meth:`Controller.prepare`, handed out in order.

    ``data`` is (N, 1 + m): column 0 the sample instant, then m precomputed
    numbers. :meth:`index` gives k when called with t = times[k] for the
    next k and a reference sample taken from the arrays that were prepared
    (a view of the same position array); otherwise −1, and the caller
    computes the sample itself.
    """

    __slots__ = ("data", "owner", "tag", "next", "times", "n")

    def __init__(self, data: np.ndarray, position: np.ndarray, tag=None):
        self.data = np.ascontiguousarray(data, dtype=float)
        self.owner = position if position.base is None else position.base
        self.tag = tag  # what the rows were computed for (e.g. the feedforward switch)
        self.next = 0
        self.times = self.data[:, 0].tolist()
        self.n = len(data)

    def index(self, t: float, reference) -> int:
        k = self.next
        if k >= self.n:
            return -1
        try:
            if self.times[k] != t or reference.position.base is not self.owner:
                return -1
        except AttributeError:  # not an array: not a sample of the prepared reference
            return -1
        self.next = k + 1
        return k
