"""Geometric plate paths x(s), s ∈ [0, 1], with exact first and second derivatives.

A path is what TOPP-RA (``toppra``) takes as its geometric path: ``path(s, order)``
returns x, x' = dx/ds or x'' = d²x/ds² [m], shape (n, 3) for an array s (n,) and
(3,) for a scalar, plus ``dof`` (3: the plate's x, y, z are the "joints") and
``path_interval`` ([0, 1]). Three kinds:

- :class:`LiftedMove`: one move of the paper's pick-and-place cycle
  (:class:`r4pin.PickAndPlace`), the curve its quintic reference traces, with the
  move's phase σ = t/t_f as parameter (so x' = x'' = 0 at both stops: the curve has
  infinite curvature there, and no parametrisation with x' ≠ 0 keeps x'' finite).
- :class:`BlendedPolyline`: straight segments with circular-arc corner blends,
  arc-length parametrised (‖x'‖ = length); G¹ (the curvature jumps at the blend ends).
- :class:`SplinePath`: a C² cubic spline through waypoints (scipy's CubicSpline,
  chord-length parameter, natural ends).
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import array, as_points, describe, real, whole
from ..errors import InvalidInputError, InvalidParameterError
from ..trajectories import quintic

__all__ = ["GeometricPath", "LiftedMove", "BlendedPolyline", "SplinePath"]


class GeometricPath:
    """Base of the plate paths: subclasses implement :meth:`_evaluate` on a float array s in [0, 1]."""

    dof = 3
    path_interval = np.array([0.0, 1.0])
    #: parameters inside (0, 1) where x'' jumps (a parametrisation grid should straddle them)
    breakpoints: tuple[float, ...] = ()

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """x(s) (order 0), x'(s) (1) or x''(s) (2) [m]: s.shape + (3,) (e.g. (n, 3) for s of shape (n,), (3,)
        for a scalar); s is clipped to [0, 1]."""
        order = whole(order, "order", low=0, high=2)
        arr = array(s, "s")
        flat = np.clip(arr.reshape(-1), 0.0, 1.0)
        out = self._evaluate(flat, order)
        return out.reshape(arr.shape + (3,))

    def _evaluate(self, s: np.ndarray, order: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def start(self) -> np.ndarray:
        """x(0) [m], (3,)."""
        return self(0.0)

    @property
    def end(self) -> np.ndarray:
        """x(1) [m], (3,)."""
        return self(1.0)

    def length(self, n: int = 2001) -> float:
        """Arc length [m] (trapezoid rule on n points)."""
        s = np.linspace(0.0, 1.0, n)
        return float(np.trapezoid(np.linalg.norm(self(s, 1), axis=1), s))


class LiftedMove(GeometricPath):
    """The curve of one move of :class:`r4pin.PickAndPlace` (eq. 14–15, R4-SPEC.md §5), in its phase σ:

    x_y(σ) = p0 + r(σ)·(p1 − p0),  z(σ) = z0 + lift·r(2σ) (σ ≤ ½), z0 + lift·(1 − r(2σ − 1)) (σ > ½),

    r the quintic of eq. (15). At constant σ̇ = 1/t_f this is the paper's reference.

    Args:
        start, end: (2,) X–Y stop points [m]; lift: height of the lift [m] (≥ 0); height: z0 [m].
    """

    def __init__(self, start, end, lift: float = 0.05, height: float = -0.55):
        self.p0 = _xy(start, "start")
        self.p1 = _xy(end, "end")
        if np.allclose(self.p0, self.p1):
            raise InvalidParameterError("start and end coincide: a move must go somewhere", "end")
        self.lift = real(lift, "lift", low=0.0, unit="m", error=InvalidParameterError)
        self.height = real(height, "height", unit="m", error=InvalidParameterError)

    def __repr__(self) -> str:
        return f"LiftedMove({self.p0.tolist()} -> {self.p1.tolist()}, lift={self.lift}, height={self.height})"

    def _evaluate(self, s, order):
        r = quintic(s)[order]
        up = s <= 0.5
        rz = quintic(np.where(up, 2.0 * s, 2.0 * s - 1.0))[order] * 2.0**order
        delta = self.p1 - self.p0
        if order == 0:
            xy, z = self.p0 + r[:, None] * delta, self.height + self.lift * np.where(up, rz, 1.0 - rz)
        else:
            xy, z = r[:, None] * delta, self.lift * np.where(up, rz, -rz)
        return np.column_stack([xy, z])


class BlendedPolyline(GeometricPath):
    """Straight segments through ``points`` whose inner corners are replaced by circular arcs of
    radius ``blend`` tangent to both segments; s = arc length / total length.

    Args:
        points: (k, 3) corner points [m], k ≥ 2, consecutive points distinct; the path starts at
            the first and ends at the last.
        blend: arc radius [m] (0: sharp corners, where x' jumps). Each arc takes
            blend·tan(θ/2) of both segments at a corner turning by θ; together they must fit.
    """

    def __init__(self, points, blend: float = 0.0):
        pts = as_points(points, 3, "points")
        if pts.ndim != 2 or len(pts) < 2:
            raise InvalidParameterError(f"points must be a (k, 3) array with k >= 2, got shape {pts.shape}", "points")
        seg = np.diff(pts, axis=0)
        lengths = _chords(pts)
        blend = real(blend, "blend", low=0.0, unit="m", error=InvalidParameterError)
        self.points, self.blend = pts.copy(), blend
        units = seg / lengths[:, None]
        cuts = np.zeros(len(pts))  # tangent length taken at each corner
        arcs = {}
        for k in range(1, len(pts) - 1):
            cos = float(np.clip(units[k - 1] @ units[k], -1.0, 1.0))
            theta = math.acos(cos)
            if blend > 0 and theta > 1e-9:
                if theta > math.pi - 1e-6:
                    raise InvalidParameterError(f"the path turns back on itself at point {k}: no arc can blend it",
                                                "points")
                cuts[k] = blend * math.tan(theta / 2)
                arcs[k] = theta
        for k in range(len(seg)):
            if cuts[k] + cuts[k + 1] > lengths[k] + 1e-12:
                raise InvalidParameterError(f"blend {blend} m is too large: the arcs at both ends of segment {k} "
                                            f"({lengths[k]:.4g} m) overlap", "blend")
        pieces = []  # (kind, length, data)
        for k in range(len(seg)):
            a = pts[k] + cuts[k] * units[k]
            straight = lengths[k] - cuts[k] - cuts[k + 1]
            if straight > 1e-12:
                pieces.append(("line", straight, (a, units[k])))
            if k + 1 in arcs:
                theta = arcs[k + 1]
                start = pts[k + 1] - cuts[k + 1] * units[k]
                inward = units[k + 1] - (units[k] @ units[k + 1]) * units[k]
                inward /= np.linalg.norm(inward)
                pieces.append(("arc", blend * theta, (start + blend * inward, -inward, units[k])))
        self._pieces = pieces
        self.total = float(sum(p[1] for p in pieces))
        self._starts = np.concatenate([[0.0], np.cumsum([p[1] for p in pieces])])[:-1]
        self.breakpoints = tuple(float(v) for v in self._starts[1:] / self.total)

    def __repr__(self) -> str:
        return f"BlendedPolyline({self.points.tolist()}, blend={self.blend})"

    def _evaluate(self, s, order):
        ell = s * self.total
        idx = np.clip(np.searchsorted(self._starts, ell, side="right") - 1, 0, len(self._pieces) - 1)
        out = np.empty((len(s), 3))
        for k, (kind, _, data) in enumerate(self._pieces):
            m = idx == k
            if not np.any(m):
                continue
            local = (ell[m] - self._starts[k])[:, None]
            if kind == "line":
                a, u = data
                out[m] = (a + local * u, np.broadcast_to(u, (len(local), 3)), np.zeros((len(local), 3)))[order]
            else:
                c, u, v = data
                phi = local / self.blend
                radial = np.cos(phi) * u + np.sin(phi) * v
                out[m] = (c + self.blend * radial, -np.sin(phi) * u + np.cos(phi) * v, -radial / self.blend)[order]
        return out * self.total**order


class SplinePath(GeometricPath):
    """A C² cubic spline through ``points`` (k, 3) [m], k ≥ 2, parametrised by cumulative chord
    length normalised to [0, 1], natural ends (x'' = 0 there): scipy.interpolate.CubicSpline."""

    def __init__(self, points):
        from scipy.interpolate import CubicSpline

        pts = as_points(points, 3, "points")
        if pts.ndim != 2 or len(pts) < 2:
            raise InvalidParameterError(f"points must be a (k, 3) array with k >= 2, got shape {pts.shape}", "points")
        chords = _chords(pts)
        self.points = pts.copy()
        self.knots = np.concatenate([[0.0], np.cumsum(chords)]) / chords.sum()
        self._spline = CubicSpline(self.knots, pts, bc_type="natural")

    def __repr__(self) -> str:
        return f"SplinePath({self.points.tolist()})"

    def _evaluate(self, s, order):
        return self._spline(s, order)


def _chords(pts: np.ndarray) -> np.ndarray:
    """Distances between consecutive points (k − 1,) [m], each >= 1e-9 and the path shorter than 1e6 m."""
    with np.errstate(over="ignore", invalid="ignore"):
        chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(chords < 1e-9):
        raise InvalidParameterError("two consecutive points coincide", "points")
    if not np.sum(chords) < 1e6:
        raise InvalidParameterError(f"points must span less than 1e6 m, got {describe(pts)}", "points")
    return chords


def _xy(value, name: str) -> np.ndarray:
    arr = as_points(value, 2, name)
    if arr.shape != (2,):
        raise InvalidInputError(f"{name} must be an X–Y point of shape (2,), got {arr.shape}")
    return arr.copy()
