"""Torque distribution: which of the motor torques that produce a plate force f to use
(GitHub issue 15).

With four motors and three plate DoF, Jmᵀ·τ = f has the one-parameter family of
solutions

    τ(λ) = τ₀ + λ·n,    τ₀ = Hᵀ·f (minimum 2-norm, paper eq. 5),  Jmᵀ·n = 0, |n| = 1

(n: leg 0's component ≥ 0, as :func:`r4pin.null_space`). λ [N·m] is the internal,
antagonistic load: it moves nothing. The strategies choose λ:

- ``MIN_2_NORM``: λ = 0 (today's controllers, the paper's default).
- ``MIN_INF_NORM``: λ minimising max_i |τ_i|/b_i (the largest torque relative to its
  bound): a convex piecewise-linear function of one variable, minimised EXACTLY at a
  breakpoint (the crossing of an increasing and a decreasing branch ±τ_i(λ)/b_i).
  It produces f within the bounds whenever any split can (f inside the zonotope of
  :mod:`r4pin.capability`).
- ``PRELOAD``: anti-backlash: λ keeping τmin_i ≤ |τ_i| ≤ b_i for every motor. Given the
  previous sample's λ (a controller's only state), the λ nearest the nominal preload
  λ_ref among those that keep every torque on the side it had (one interval): no
  backlash crossing, continuous torques, and a drift back to λ_ref when the load
  allows. If no λ keeps the sides (or at the first sample), the feasible λ nearest the
  previous λ (or λ_ref): the feasible set is a union of at most five closed intervals
  whose ends are breakpoints, searched exactly. When it is empty the result says so
  (:class:`DistributionStatus`) and holds the best effort: the λ in the bounds' window
  that violates τmin least, or, when f is out of reach, the minimum ∞-norm split.

A failed motor has bound b_k = 0: every strategy then takes the only member of the
family with τ_k = 0 (the three working motors' unique solution).

The per-sample work is in compiled kernels on (4,) / (4, 3) float arrays
(:func:`split_kernel`, :func:`distribute_kernel`: no Python objects, no allocation
beyond the output; a status code instead of an exception), for a 10 kHz controller;
:func:`distribute` is the validated Python wrapper.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ._validate import as_points
from .errors import InvalidInputError, InvalidParameterError, R4Error
from .params import N_LEGS

__all__ = [
    "DistributionKind",
    "DistributionStatus",
    "Strategy",
    "TorqueDistribution",
    "InfeasibleDistributionError",
    "distribute",
    "distribute_kernel",
    "split_kernel",
    "null_vector",
]

#: |n_i| below this (n is a unit vector) counts as 0: motor i's torque does not depend on λ
NULL_TOLERANCE = 1e-12
#: bounds are checked to this relative tolerance (round-off of τ₀ + λ·n at a breakpoint)
BOUND_TOLERANCE = 1e-12


class DistributionKind(enum.IntEnum):
    """How λ is chosen (the kernels' ``kind`` code)."""

    MIN_2_NORM = 0
    MIN_INF_NORM = 1
    PRELOAD = 2


class DistributionStatus(enum.IntEnum):
    """What the kernels return first."""

    OK = 0  #: τ produces f within the bounds (and the preload for PRELOAD)
    OUT_OF_LIMITS = 1  #: some |τ_i| > b_i: for MIN_INF_NORM and PRELOAD, no split could do it (f ∉ Z)
    PRELOAD_INFEASIBLE = 2  #: f is reachable, but no λ keeps every |τ_i| ≥ τmin_i
    SINGULAR = 3  #: Jm has rank < 3, or a failed motor's torque cannot be cancelled


class InfeasibleDistributionError(R4Error, ValueError):
    """No torque split meets the strategy's bounds (``distribute(..., strict=True)``).

    ``result`` is the best-effort :class:`TorqueDistribution`.
    """

    def __init__(self, message: str, result):
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class Strategy:
    """A torque distribution strategy, as a controller takes it.

    Attributes:
        kind: :class:`DistributionKind`.
        preload_min: τmin [N·m], one number or four (PRELOAD only; 0 elsewhere).
        preload_reference: the nominal preload λ_ref [N·m] (PRELOAD: the λ chosen is the
            feasible one nearest to it, on the previous sample's side).
    """

    kind: DistributionKind = DistributionKind.MIN_2_NORM
    preload_min: float | tuple[float, ...] = 0.0
    preload_reference: float = 0.0

    def __post_init__(self):
        try:
            kind = DistributionKind(self.kind)
        except ValueError as exc:
            raise InvalidParameterError(f"kind must be one of {[k.name for k in DistributionKind]}, "
                                        f"got {self.kind!r}", "kind") from exc
        object.__setattr__(self, "kind", kind)
        lower = _per_motor(self.preload_min, "preload_min")
        if kind != DistributionKind.PRELOAD and np.any(lower):
            raise InvalidParameterError("preload_min applies to the PRELOAD strategy only", "preload_min")
        object.__setattr__(self, "preload_min", tuple(lower.tolist()) if np.ndim(self.preload_min) else
                           float(self.preload_min))
        ref = self.preload_reference
        if isinstance(ref, bool) or not isinstance(ref, (int, float)) or not math.isfinite(ref):
            raise InvalidParameterError(f"preload_reference must be a finite number [N·m], got {ref!r}",
                                        "preload_reference")
        object.__setattr__(self, "preload_reference", float(ref))

    @classmethod
    def min_2_norm(cls) -> Strategy:
        """τ = Hᵀ·f (the paper's; the default)."""
        return cls(DistributionKind.MIN_2_NORM)

    @classmethod
    def min_inf_norm(cls) -> Strategy:
        """The split with the smallest largest torque relative to its bound."""
        return cls(DistributionKind.MIN_INF_NORM)

    @classmethod
    def preload(cls, minimum, reference: float = 0.0) -> Strategy:
        """Every |τ_i| ≥ ``minimum`` [N·m] (anti-backlash), λ nearest the nominal ``reference`` [N·m]."""
        return cls(DistributionKind.PRELOAD, minimum, reference)

    @property
    def lower(self) -> np.ndarray:
        """(4,) τmin [N·m]."""
        return _per_motor(self.preload_min, "preload_min")


@dataclass(frozen=True)
class TorqueDistribution:
    """One split of a plate force f.

    Attributes:
        tau: (4,) motor torques [N·m] (Jmᵀ·τ = f to round-off unless SINGULAR).
        preload: λ [N·m], the part of τ along n (τ = Hᵀ·f + λ·n).
        null_vector: (4,) n.
        status: :class:`DistributionStatus`.
        peak_ratio: max_i |τ_i|/b_i over the working motors.
    """

    tau: np.ndarray
    preload: float
    null_vector: np.ndarray
    status: DistributionStatus
    peak_ratio: float

    @property
    def feasible(self) -> bool:
        return self.status == DistributionStatus.OK


# ---------------------------------------------------------------------------------------------- kernels
@njit(cache=True)
def _det3(a, b, c):
    return (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))


@njit(cache=True)
def null_vector(jm, out):
    """Unit n (written to ``out`` (4,)) with Jmᵀ·n = 0 for ``jm`` (4, 3): n_i = (−1)^i·det(Jm
    without row i), leg 0's component ≥ 0. Returns |n| before normalisation (0: rank < 3)."""
    out[0] = _det3(jm[1], jm[2], jm[3])
    out[1] = -_det3(jm[0], jm[2], jm[3])
    out[2] = _det3(jm[0], jm[1], jm[3])
    out[3] = -_det3(jm[0], jm[1], jm[2])
    norm = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
    if norm == 0.0:
        return 0.0
    s = 1.0 / norm if out[0] >= 0.0 else -1.0 / norm
    for i in range(4):
        out[i] *= s
    return norm


@njit(cache=True)
def _window(tau0, n, upper, scale, tolerance):
    """(lo, hi): the λ with |τ0_i + λ·n_i| ≤ scale·upper_i for every motor (lo > hi: none),
    each bound widened by ``tolerance`` relative (round-off slack)."""
    lo, hi = -math.inf, math.inf
    for i in range(4):
        bound = scale * upper[i]
        slack = tolerance * max(bound, abs(tau0[i]))
        if abs(n[i]) > NULL_TOLERANCE:
            a = (-bound - slack - tau0[i]) / n[i]
            b = (bound + slack - tau0[i]) / n[i]
            lo = max(lo, min(a, b))
            hi = min(hi, max(a, b))
        elif abs(tau0[i]) > bound + slack:
            return math.inf, -math.inf
    return lo, hi


@njit(cache=True)
def _peak(tau0, n, upper, lam):
    """max_i |τ0_i + λ·n_i|/upper_i over the motors with upper_i > 0."""
    worst = 0.0
    for i in range(4):
        if upper[i] > 0.0:
            worst = max(worst, abs(tau0[i] + lam * n[i]) / upper[i])
    return worst


@njit(cache=True)
def _min_inf(tau0, n, upper):
    """(λ, value) minimising max_i |τ0_i + λ·n_i|/upper_i exactly: the minimum of this upper
    envelope of 8 lines is where an increasing and a decreasing line cross; every crossing is
    evaluated. A flat bottom (set by a motor whose torque ignores λ) gives the optimal λ
    nearest 0."""
    best_lam, best = 0.0, _peak(tau0, n, upper, 0.0)
    for i in range(4):
        if upper[i] <= 0.0:
            continue
        for j in range(i, 4):
            if upper[j] <= 0.0:
                continue
            for si in (-1.0, 1.0):
                for sj in (-1.0, 1.0):
                    # s_i·τ_i(λ)/b_i = s_j·τ_j(λ)/b_j
                    den = si * n[i] / upper[i] - sj * n[j] / upper[j]
                    if abs(den) * max(upper[i], upper[j]) < NULL_TOLERANCE:
                        continue
                    lam = (sj * tau0[j] / upper[j] - si * tau0[i] / upper[i]) / den
                    value = _peak(tau0, n, upper, lam)
                    if value < best:
                        best_lam, best = lam, value
    lo, hi = _window(tau0, n, upper, best, BOUND_TOLERANCE)
    if lo <= hi:
        lam = min(max(0.0, lo), hi)
        value = _peak(tau0, n, upper, lam)
        if value <= best * (1.0 + 2.0 * BOUND_TOLERANCE):
            return lam, value
    return best_lam, best


@njit(cache=True)
def _preload_ok(tau0, n, upper, lower, lam):
    for i in range(4):
        t = abs(tau0[i] + lam * n[i])
        slack = BOUND_TOLERANCE * max(upper[i], abs(tau0[i]))
        if t > upper[i] + slack or t < lower[i] - slack:
            return False
    return True


@njit(cache=True)
def _least_violation(tau0, n, lower, lo, hi):
    """The λ in [lo, hi] maximising min_i (|τ_i| − τmin_i) over the motors with τmin_i > 0:
    at an end, or where a rising and a falling branch cross (kinks of |τ_i| are minima)."""
    best_lam, best = lo, -math.inf
    for c in range(2 + 64):
        if c == 0:
            lam = lo
        elif c == 1:
            lam = hi
        else:
            k = c - 2
            i, j = k // 16, (k // 4) % 4
            si, sj = 1.0 - 2.0 * ((k // 2) % 2), 1.0 - 2.0 * (k % 2)
            den = si * n[i] - sj * n[j]
            if abs(den) < NULL_TOLERANCE:
                continue
            lam = (sj * tau0[j] - lower[j] - si * tau0[i] + lower[i]) / den
            if not lo <= lam <= hi:
                continue
        worst = math.inf
        for m in range(4):
            if lower[m] > 0.0:
                worst = min(worst, abs(tau0[m] + lam * n[m]) - lower[m])
        if worst > best:
            best_lam, best = lam, worst
    return best_lam


@njit(cache=True)
def _same_signs(tau0, n, upper, lower, reference, previous):
    """(ok, λ): the λ nearest ``reference`` among those keeping each preloaded motor's torque on the
    side it has at λ = ``previous`` (σ_i·τ_i ≥ τmin_i, |τ_i| ≤ b_i: one interval, exact ends; the
    round-off slack is :func:`_preload_ok`'s); ok False if empty."""
    lo, hi = _window(tau0, n, upper, 1.0, 0.0)
    for i in range(4):
        if lower[i] <= 0.0:
            continue
        s = 1.0 if tau0[i] + previous * n[i] >= 0.0 else -1.0
        if abs(n[i]) <= NULL_TOLERANCE:
            if s * tau0[i] < lower[i] * (1.0 - BOUND_TOLERANCE):
                return False, previous
            continue
        bound = (lower[i] - s * tau0[i]) / (s * n[i])  # s·n_i·λ ≥ τmin_i − s·τ0_i
        if s * n[i] > 0.0:
            lo = max(lo, bound)
        else:
            hi = min(hi, bound)
    if lo > hi:
        return False, previous
    lam = min(max(reference, lo), hi)
    return _preload_ok(tau0, n, upper, lower, lam), lam


@njit(cache=True)
def split_kernel(kind, tau0, n, upper, lower, reference, previous):
    """(status, λ) for τ = τ₀ + λ·n by strategy ``kind`` (a :class:`DistributionKind` code), with
    bounds ``upper`` (4,) [N·m] (0: a failed motor; at most one), ``lower`` (4,) τmin (PRELOAD;
    ≤ upper), the nominal preload λ_ref ``reference`` [N·m] and the previous sample's λ
    ``previous`` [N·m] (NaN: none) (PRELOAD). Inputs are not checked (see :func:`distribute`);
    the status is a :class:`DistributionStatus` code.

    PRELOAD: with a previous λ, the λ nearest λ_ref that keeps every preloaded torque on the
    side it had (no backlash crossing, torques continuous); if that is impossible, or without a
    previous λ, the feasible λ nearest the previous λ (else λ_ref).
    """
    for k in range(4):  # a failed motor fixes λ: the only split with τ_k = 0
        if upper[k] <= 0.0:
            if abs(n[k]) <= NULL_TOLERANCE:
                return 3, 0.0
            lam = -tau0[k] / n[k]
            within = _peak(tau0, n, upper, lam) <= 1.0 + BOUND_TOLERANCE
            if kind == 2 and within and not _preload_ok(tau0, n, upper, lower, lam):
                return 2, lam
            return (0 if within else 1), lam
    if kind == 0:
        return (0 if _peak(tau0, n, upper, 0.0) <= 1.0 + BOUND_TOLERANCE else 1), 0.0
    if kind == 1:
        lam, value = _min_inf(tau0, n, upper)
        return (0 if value <= 1.0 + BOUND_TOLERANCE else 1), lam
    lo, hi = _window(tau0, n, upper, 1.0, BOUND_TOLERANCE)
    if lo > hi:  # f is out of reach: the least saturating split
        lam, _ = _min_inf(tau0, n, upper)
        return 1, lam
    exact_lo, exact_hi = _window(tau0, n, upper, 1.0, 0.0)  # candidates: exact ends (f on Z's boundary: one point)
    lo, hi = (exact_lo, exact_hi) if exact_lo <= exact_hi else (0.5 * (lo + hi), 0.5 * (lo + hi))
    target = reference
    if not math.isnan(previous):
        ok, lam = _same_signs(tau0, n, upper, lower, reference, previous)
        if ok:
            return 0, lam
        target = previous
    # the feasible λ are a union of closed intervals whose ends are lo, hi and the λ where some
    # |τ_i| = τmin_i: the nearest to the target is the target itself or one of those ends
    best_lam, best = 0.0, math.inf
    for c in range(11):
        if c == 0:
            lam = target
        elif c == 1:
            lam = lo
        elif c == 2:
            lam = hi
        else:
            i, s = (c - 3) // 2, 1.0 - 2.0 * ((c - 3) % 2)
            if abs(n[i]) <= NULL_TOLERANCE:
                continue
            lam = (s * lower[i] - tau0[i]) / n[i]
        if lo <= lam <= hi and abs(lam - target) < best and _preload_ok(tau0, n, upper, lower, lam):
            best_lam, best = lam, abs(lam - target)
    if best < math.inf:
        return 0, best_lam
    return 2, _least_violation(tau0, n, lower, lo, hi)


@njit(cache=True)
def distribute_kernel(kind, jm, force, upper, lower, reference, previous, tau_out, n_out):
    """(status, λ) of :func:`split_kernel` from Jm (4, 3) and f (3,) [N]; writes τ to ``tau_out``
    (4,) and n to ``n_out`` (4,). τ₀ = Hᵀ·f = Jm·(JmᵀJm)⁻¹·f by the 3×3 adjugate."""
    if null_vector(jm, n_out) == 0.0:
        return 3, 0.0
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for i in range(4):
        r0, r1, r2 = jm[i, 0], jm[i, 1], jm[i, 2]
        a00 += r0 * r0
        a01 += r0 * r1
        a02 += r0 * r2
        a11 += r1 * r1
        a12 += r1 * r2
        a22 += r2 * r2
    c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
    c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    if not det > 0.0:
        return 3, 0.0
    f0, f1, f2 = force[0], force[1], force[2]
    y0 = (c00 * f0 + c01 * f1 + c02 * f2) / det
    y1 = (c01 * f0 + c11 * f1 + c12 * f2) / det
    y2 = (c02 * f0 + c12 * f1 + c22 * f2) / det
    for i in range(4):
        tau_out[i] = jm[i, 0] * y0 + jm[i, 1] * y1 + jm[i, 2] * y2
    status, lam = split_kernel(kind, tau_out, n_out, upper, lower, reference, previous)
    if status != 3:
        for i in range(4):
            tau_out[i] = 0.0 if upper[i] <= 0.0 else tau_out[i] + lam * n_out[i]  # a failed motor: exactly 0
    return status, lam


# ---------------------------------------------------------------------------------------------- wrapper
def distribute(strategy: Strategy, jm, force, limits, *, previous: float | None = None,
               strict: bool = False) -> TorqueDistribution:
    """Split the plate force ``force`` (3,) [N] over the motors, by ``strategy``.

    Args:
        strategy: a :class:`Strategy`.
        jm: (4, 3) inverse Jacobian at the plate [rad/m].
        force: (3,) plate force f = Jmᵀ·τ to produce [N].
        limits: torque bound(s) b [N·m], one number or four (0: failed motor); at
            least three must be > 0.
        previous: λ [N·m] of the previous sample (PRELOAD; None: the first sample).
        strict: raise :class:`InfeasibleDistributionError` instead of returning a
            result whose status is not OK.

    Raises:
        InvalidInputError: bad shapes or non-finite values; InvalidParameterError: bad
        limits, or τmin above a bound. A singular Jm is not an error: status SINGULAR.
    """
    if not isinstance(strategy, Strategy):
        raise InvalidInputError(f"strategy must be a Strategy, got {type(strategy).__name__}")
    jm = as_points(jm, 3, "jm")
    if jm.shape != (N_LEGS, 3):
        raise InvalidInputError(f"jm must have shape (4, 3), got {jm.shape}")
    force = as_points(force, 3, "force")
    if force.shape != (3,):
        raise InvalidInputError(f"force must have shape (3,), got {force.shape}")
    upper = _per_motor(limits, "limits")
    if np.count_nonzero(upper) < 3:
        raise InvalidParameterError(f"limits: at least 3 motors need a bound > 0, got {upper.tolist()}", "limits")
    lower = strategy.lower
    if np.any(lower > upper):
        raise InvalidParameterError(f"preload_min {lower.tolist()} exceeds the bounds {upper.tolist()} N·m",
                                    "preload_min")
    if previous is None:
        previous = math.nan
    elif isinstance(previous, bool) or not isinstance(previous, (int, float)) or not math.isfinite(previous):
        raise InvalidInputError(f"previous must be a finite number [N·m] or None, got {previous!r}")
    tau, n = np.zeros(N_LEGS), np.zeros(N_LEGS)
    status, lam = distribute_kernel(int(strategy.kind), np.ascontiguousarray(jm), force, upper, lower,
                                    strategy.preload_reference, float(previous), tau, n)
    working = upper > 0
    result = TorqueDistribution(tau, float(lam), n, DistributionStatus(status),
                                float(np.max(np.abs(tau[working]) / upper[working])))
    if strict and status != DistributionStatus.OK:
        raise InfeasibleDistributionError(
            f"{strategy.kind.name}: {DistributionStatus(status).name} for f = {force.tolist()} N within "
            f"bounds {upper.tolist()} N·m (τmin {lower.tolist()})", result)
    return result


def _per_motor(value, name: str) -> np.ndarray:
    try:
        arr = None if isinstance(value, bool) else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape not in ((), (N_LEGS,)) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InvalidParameterError(f"{name} must be a number or {N_LEGS} finite numbers >= 0 [N·m], "
                                    f"got {value!r}", name)
    return np.array(np.broadcast_to(arr, (N_LEGS,)), dtype=float)
