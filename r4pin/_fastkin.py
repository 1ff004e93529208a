"""Single-point kinematics and simplified dynamics on plain floats (private).

The public functions of :mod:`r4pin.kinematics` and :mod:`r4pin.simplified`
validate their arguments and work on batches; for one point their NumPy
overhead is 70–400 µs a call, which would dominate a 200 000-sample run at
10 kHz. These are the same formulas (docs/model.md §1–2) for one point, on
tuples of Python floats, without argument checks. ``tests/test_control.py``
checks every one of them against its public counterpart.

Some functions come twice: a plain one (the reference, easy to read) and a
fused one for the hot path that does exactly the same floating-point
operations in the same order, compiled (:mod:`r4pin._kernels`):
:meth:`PointKinematics.ik` (reference :meth:`PointKinematics.ik_reference`),
:meth:`PointKinematics.rows_and_normal` (``jacobian_rows`` + ``normal_matrix``),
:meth:`SimplifiedPointDynamics.mass_bias` and ``acceleration`` and ``rk4``
(``terms``); ``tests/test_fastpaths.py`` checks that they agree bit for bit. :func:`joint_state_table` and
:func:`ik_table` are the vectorised (NumPy, elementwise) twins of
:meth:`PointKinematics.joint_state` and :meth:`PointKinematics.ik` for a
whole reference at once; they agree with them to round-off.
"""

from __future__ import annotations

import math

import numpy as np

from . import _kernels
from .errors import SingularityError, UnreachableError
from .kinematics import (
    PARALLEL_SINGULARITY_TOLERANCE,
    SERIAL_SINGULARITY_TOLERANCE,
    inverse_jacobian,
    inverse_kinematics,
    leg_geometry,
)
from .params import N_LEGS, R4Params

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_atan2, _acos, _sqrt, _cos, _sin = math.atan2, math.acos, math.sqrt, math.cos, math.sin

#: det threshold of inv_sym3, relative to (trace/3)³
INVERSE_LIMIT = PARALLEL_SINGULARITY_TOLERANCE**2

Vec3 = tuple[float, float, float]
Sym3 = tuple[float, float, float, float, float, float]  # (a, b, c, d, e, f) of [[a b c] [b d e] [c e f]]


def inv_sym3(m: Sym3) -> Sym3:
    """Inverse of a symmetric positive 3×3 matrix (adjugate over determinant).

    Raises SingularityError when det / (trace/3)³ < PARALLEL_SINGULARITY_TOLERANCE²
    (for a normal matrix JmᵀJm this is close to σ_min/σ_max below the tolerance).
    """
    a, b, c, d, e, f = m
    A11 = d * f - e * e
    A12 = c * e - b * f
    A13 = b * e - c * d
    det = a * A11 + b * A12 + c * A13
    scale = (a + d + f) / 3.0
    if not det > PARALLEL_SINGULARITY_TOLERANCE**2 * scale**3:
        raise SingularityError(
            f"inverse Jacobian lost rank (parallel singularity): det(JmᵀJm) = {det:.3e}",
            kind="parallel",
            measure=float(det / scale**3) if scale > 0 else 0.0,
        )
    r = 1.0 / det
    return (A11 * r, A12 * r, A13 * r, (a * f - c * c) * r, (b * c - a * e) * r, (a * d - b * b) * r)


def sym_mul(m: Sym3, v0: float, v1: float, v2: float) -> Vec3:
    """m·v for a symmetric 3×3 ``m`` stored as 6 numbers."""
    a, b, c, d, e, f = m
    return (a * v0 + b * v1 + c * v2, b * v0 + d * v1 + e * v2, c * v0 + e * v1 + f * v2)


def normal_matrix(rows) -> Sym3:
    """JmᵀJm (symmetric, 6 numbers) of four 3-vectors ``rows``."""
    a = b = c = d = e = f = 0.0
    for r0, r1, r2 in rows:
        a += r0 * r0
        b += r0 * r1
        c += r0 * r2
        d += r1 * r1
        e += r1 * r2
        f += r2 * r2
    return (a, b, c, d, e, f)


def null_vector(rows) -> tuple[float, float, float, float]:
    """Unit n with Jmᵀ·n = 0 for a 4×3 Jm given by its rows (leg 0 component ≥ 0).

    n_i = (−1)^i·det(Jm without row i), the generalised cross product of the
    three columns; same direction and sign convention as
    :func:`r4pin.kinematics.null_space`.
    """
    def det3(r, s, t):
        return (r[0] * (s[1] * t[2] - s[2] * t[1]) - r[1] * (s[0] * t[2] - s[2] * t[0])
                + r[2] * (s[0] * t[1] - s[1] * t[0]))

    j0, j1, j2, j3 = rows
    n = (det3(j1, j2, j3), -det3(j0, j2, j3), det3(j0, j1, j3), -det3(j0, j1, j2))
    norm = _sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + n[3] * n[3])
    if n[0] < 0:
        norm = -norm
    return (n[0] / norm, n[1] / norm, n[2] / norm, n[3] / norm)


class PointKinematics:
    """IK, Jm, J̇m·ẋ and least-squares FK of one robot at one point, on floats.

    Same formulas and conventions as :mod:`r4pin.kinematics`; the robot is
    ``params`` (with its leg errors, if any).
    """

    __slots__ = ("params", "_legs", "_hot", "hot")

    def __init__(self, params: R4Params):
        self.params = params
        g = leg_geometry(params)
        legs = []
        for i in range(N_LEGS):
            ux, uy, _ = (float(v) for v in g.u[i])  # u_i and t_i lie in the base plane
            tx, ty, _ = (float(v) for v in g.t[i])
            ox, oy, oz = (float(v) for v in g.plate_offsets[i] - g.shoulders[i])  # p = x + o
            li, Li = float(g.arm_lengths[i]), float(g.forearm_lengths[i])
            legs.append((ux, uy, tx, ty, ox, oy, oz, li, Li))
        self._legs = tuple(legs)
        # the same per leg plus the constant subexpressions of the hot paths, evaluated as
        # they are written there (li·li, Li·Li, 2·li, tol·Li·li), so results are unchanged
        self._hot = tuple(leg + (leg[7] * leg[7], leg[8] * leg[8], 2.0 * leg[7],
                                 SERIAL_SINGULARITY_TOLERANCE * leg[8] * leg[7]) for leg in legs)
        #: the same as a (4, 13) array, for the compiled kernels (r4pin._kernels)
        self.hot = np.array(self._hot, dtype=float)

    # ------------------------------------------------------------------
    def ik(self, x) -> list[float]:
        """q = IK(x) [rad], elbow out (see :func:`r4pin.inverse_kinematics`); compiled
        (:func:`r4pin._kernels.ik`), the same operations as :meth:`ik_reference`."""
        status, q0, q1, q2, q3 = _kernels.ik(self.hot, *x)
        if status != _kernels.OK:
            self._unreachable(x)
        return [q0, q1, q2, q3]

    def ik_reference(self, x) -> list[float]:
        """:meth:`ik` in plain Python (the reference the tests hold the kernel to)."""
        x0, x1, x2 = x
        out = []
        sqrt, atan2, acos, pi, two_pi = _sqrt, _atan2, _acos, _PI, _TWO_PI
        for ux, uy, tx, ty, ox, oy, oz, _, _, lili, LiLi, two_li, _ in self._hot:
            px, py, c = x0 + ox, x1 + oy, x2 + oz
            a = px * ux + py * uy
            b = px * tx + py * ty
            r2 = a * a + c * c
            k = (r2 + b * b + lili - LiLi) / two_li
            ratio = k / sqrt(r2) if r2 > 0.0 else 2.0
            if not -1.0 <= ratio <= 1.0:
                self._unreachable(x)
            q = -atan2(c, a) - acos(ratio)
            out.append((q + pi) % two_pi - pi)
        return out

    def _unreachable(self, x):
        """Raise the public function's UnreachableError (its message names the leg)."""
        inverse_kinematics(list(x), self.params)
        raise UnreachableError(f"x = {tuple(x)} m is out of reach", leg=0, shortfall=float("nan"))

    def _leg_terms(self, x) -> list[tuple]:
        """Per leg at IK(x): forearm d = C − B, elbow direction s = ∂B/∂q, arm B − A, d·s.

        cos q and sin q come from the IK triangle itself: with φ = atan2(c, a)
        and ψ = acos(K/R), q = −φ − ψ, so cos q = cos φ·cos ψ − sin φ·sin ψ and
        sin q = −(sin φ·cos ψ + cos φ·sin ψ).
        """
        x0, x1, x2 = x
        tol = SERIAL_SINGULARITY_TOLERANCE
        out = []
        for ux, uy, tx, ty, ox, oy, oz, li, Li in self._legs:
            px, py, c = x0 + ox, x1 + oy, x2 + oz
            a = px * ux + py * uy
            b = px * tx + py * ty
            r2 = a * a + c * c
            k = (r2 + b * b + li * li - Li * Li) / (2.0 * li)
            if not (r2 > 0.0 and -1.0 <= k / _sqrt(r2) <= 1.0):
                self._unreachable(x)
            r = _sqrt(r2)
            cos_psi = k / r
            sin_psi = _sqrt(1.0 - cos_psi * cos_psi)
            cos_phi, sin_phi = a / r, c / r
            lc = li * (cos_phi * cos_psi - sin_phi * sin_psi)  # li·cos q
            ls = -li * (sin_phi * cos_psi + cos_phi * sin_psi)  # li·sin q
            ax, ay = lc * ux, lc * uy
            dx, dy, dz = px - ax, py - ay, c + ls
            sx, sy, sz = -ls * ux, -ls * uy, -lc
            ds = dx * sx + dy * sy + dz * sz
            if abs(ds) < tol * Li * li:
                inverse_jacobian(list(x), self.params)  # raises with the public message
            out.append((dx, dy, dz, sx, sy, sz, ax, ay, -ls, ds))
        return out

    def jacobian_rows(self, x) -> list[Vec3]:
        """The four rows of Jm(x) [rad/m]."""
        return [(dx / ds, dy / ds, dz / ds) for dx, dy, dz, *_, ds in self._leg_terms(x)]

    def joint_state(self, x, v) -> tuple[list[float], list[Vec3], list[float]]:
        """q = IK(x) [rad], the rows of Jm(x) and J̇m·ẋ [rad/s²] at velocity ``v``, in one pass."""
        v0, v1, v2 = v
        q, rows, jd = [], [], []
        for dx, dy, dz, sx, sy, sz, ax, ay, az, ds in self._leg_terms(x):
            qd = (dx * v0 + dy * v1 + dz * v2) / ds
            ex, ey, ez = v0 - sx * qd, v1 - sy * qd, v2 - sz * qd
            q.append(_atan2(-az, -sz))  # atan2(li·sin q, li·cos q)
            rows.append((dx / ds, dy / ds, dz / ds))
            jd.append((ex * ex + ey * ey + ez * ez + qd * qd * (dx * ax + dy * ay + dz * az)) / ds)
        return q, rows, jd

    def rows_and_normal(self, x) -> tuple[list[Vec3], Sym3]:
        """The rows of Jm(x) and JmᵀJm (6 numbers) in one pass: exactly
        ``jacobian_rows(x)`` and ``normal_matrix(jacobian_rows(x))``, fused and
        compiled (:func:`r4pin._kernels.rows_and_normal`)."""
        x0, x1, x2 = x
        status, rows, normal = _kernels.rows_and_normal(self.hot, x0, x1, x2)
        if status != _kernels.OK:
            self._leg_terms(x)  # raises the public error
        return [tuple(r) for r in rows.tolist()], normal

    def fk(self, q, guess=None, tol: float = 1e-10, max_iterations: int = 50) -> Vec3:
        """Least-squares plate position from four joint readings (Gauss–Newton).

        Same problem and branch as :func:`r4pin.solve_forward_kinematics`;
        ``guess`` (e.g. extrapolated from the previous samples) warm-starts
        it, None uses the public function's starting point. It stops after a
        step shorter than ``tol`` [m]: Gauss–Newton converges quadratically
        for consistent readings (and with a rate of about |residual|/Li
        otherwise), so the error left is then far below 1e-14 m.

        The normal equations are solved with the adjugate of
        :func:`inv_sym3`, inlined (same operations, same singularity test).
        """
        centres = []
        for (ux, uy, _, _, ox, oy, oz, li, Li), qi in zip(self._legs, q, strict=True):
            cq = li * _cos(qi)
            centres.append((cq * ux - ox, cq * uy - oy, -li * _sin(qi) - oz, Li))
        if guess is None:
            mx = sum(c[0] for c in centres) / N_LEGS
            my = sum(c[1] for c in centres) / N_LEGS
            rho2 = sum((c[0] - mx) ** 2 + (c[1] - my) ** 2 for c in centres) / N_LEGS
            l2 = sum(c[3] ** 2 for c in centres) / N_LEGS
            x0, x1 = mx, my
            x2 = sum(c[2] for c in centres) / N_LEGS - _sqrt(max(l2 - rho2, 0.25 * l2))
        else:
            x0, x1, x2 = guess
        sqrt = _sqrt
        limit = PARALLEL_SINGULARITY_TOLERANCE**2
        for _ in range(max_iterations):
            a = b = c = d = e = f = g0 = g1 = g2 = 0.0
            for cx, cy, cz, Li in centres:
                jx, jy, jz = x0 - cx, x1 - cy, x2 - cz
                dist = sqrt(jx * jx + jy * jy + jz * jz)
                r = dist - Li
                jx, jy, jz = jx / dist, jy / dist, jz / dist
                a += jx * jx
                b += jx * jy
                c += jx * jz
                d += jy * jy
                e += jy * jz
                f += jz * jz
                g0 += jx * r
                g1 += jy * r
                g2 += jz * r
            # inv_sym3((a, b, c, d, e, f)) and sym_mul, inlined
            A11 = d * f - e * e
            A12 = c * e - b * f
            A13 = b * e - c * d
            det = a * A11 + b * A12 + c * A13
            scale = (a + d + f) / 3.0
            if not det > limit * scale**3:
                inv_sym3((a, b, c, d, e, f))  # raises SingularityError
            rdet = 1.0 / det
            i0, i1, i2 = A11 * rdet, A12 * rdet, A13 * rdet
            i3, i4, i5 = (a * f - c * c) * rdet, (b * c - a * e) * rdet, (a * d - b * b) * rdet
            s0 = i0 * g0 + i1 * g1 + i2 * g2
            s1 = i1 * g0 + i3 * g1 + i4 * g2
            s2 = i2 * g0 + i4 * g1 + i5 * g2
            x0, x1, x2 = x0 - s0, x1 - s1, x2 - s2
            if abs(s0) < tol and abs(s1) < tol and abs(s2) < tol:
                break
        return (x0, x1, x2)


class SimplifiedPointDynamics:
    """Eq. (1)/(7) of a :class:`r4pin.SimplifiedModel` at one point, on floats."""

    __slots__ = ("kin", "itot", "mtot")

    def __init__(self, model):
        self.kin = PointKinematics(model.params)
        self.itot = float(model.itot)
        self.mtot = float(model.mtot)

    def terms(self, x, v, tau=(0.0, 0.0, 0.0, 0.0)) -> tuple[Sym3, Vec3, list[Vec3], Vec3]:
        """M = Mtot·I + Itot·JmᵀJm, c = Itot·Jmᵀ·J̇m·ẋ, the rows of Jm and Jmᵀ·Γ at (x, v)."""
        v0, v1, v2 = v
        itot, m = self.itot, self.mtot
        a = b = c = d = e = f = c0 = c1 = c2 = f0 = f1 = f2 = 0.0
        rows = []
        for (dx, dy, dz, sx, sy, sz, ax, ay, az, ds), t in zip(self.kin._leg_terms(x), tau, strict=True):
            r0, r1, r2 = dx / ds, dy / ds, dz / ds
            qd = r0 * v0 + r1 * v1 + r2 * v2
            ex, ey, ez = v0 - sx * qd, v1 - sy * qd, v2 - sz * qd
            jd = (ex * ex + ey * ey + ez * ez + qd * qd * (dx * ax + dy * ay + dz * az)) / ds  # (J̇m·ẋ)_i
            rows.append((r0, r1, r2))
            a += r0 * r0
            b += r0 * r1
            c += r0 * r2
            d += r1 * r1
            e += r1 * r2
            f += r2 * r2
            c0 += r0 * jd
            c1 += r1 * jd
            c2 += r2 * jd
            f0 += r0 * t
            f1 += r1 * t
            f2 += r2 * t
        mass = (m + itot * a, itot * b, itot * c, m + itot * d, itot * e, m + itot * f)
        return mass, (itot * c0, itot * c1, itot * c2), rows, (f0, f1, f2)

    def mass_bias(self, x, v) -> tuple[Sym3, Vec3]:
        """M and c of :meth:`terms` (exactly: same operations), fused into one pass over
        the legs and compiled (:func:`r4pin._kernels.mass_bias`)."""
        status, mass, bias = _kernels.mass_bias(self.kin.hot, self.mtot, self.itot, *x, *v)
        if status != _kernels.OK:
            self.kin._leg_terms(x)  # raises the public error
        return mass, bias

    def acceleration(self, x, v, tau) -> Vec3:
        """ẍ [m/s²] = M⁻¹·(Jmᵀ·Γ − c), eq. (7): the plant's hot path.

        Exactly ``sym_mul(inv_sym3(M), Jmᵀ·Γ − c)`` with M, c, Jmᵀ·Γ from
        :meth:`terms` (same operations in the same order), fused into one
        pass over the legs and compiled
        (:func:`r4pin._kernels.simplified_acceleration`).
        """
        status, a0, a1, a2 = _kernels.simplified_acceleration(self.kin.hot, self.mtot, self.itot, tuple(x),
                                                              tuple(v), tuple(tau), INVERSE_LIMIT)
        if status != _kernels.OK:
            self._raise(x, v, tau)
        return a0, a1, a2

    def rk4(self, x, v, tau, h: float, steps: int = 1) -> tuple[Vec3, Vec3]:
        """``steps`` RK4 steps of h [s] with τ held: exactly ``rk4_floats(self.acceleration, …)``
        repeated, compiled in one call (:func:`r4pin._kernels.simplified_rk4`)."""
        status, x1, v1 = _kernels.simplified_rk4(self.kin.hot, self.mtot, self.itot, tuple(x), tuple(v), tuple(tau),
                                                 h, steps, INVERSE_LIMIT)
        if status != _kernels.OK:
            for _ in range(steps):  # the plain path, to the stage that fails: raises the typed error
                x, v = rk4_floats(self._reference_acceleration, x, v, tau, h)
            self._raise(x1, v1, tau)  # pragma: no cover (the plain path has raised)
        return x1, v1

    def _reference_acceleration(self, x, v, tau) -> Vec3:
        mass, bias, _, force = self.terms(x, v, tau)
        return sym_mul(inv_sym3(mass), force[0] - bias[0], force[1] - bias[1], force[2] - bias[2])

    def _raise(self, x, v, tau):
        self._reference_acceleration(x, v, tau)  # raises the typed error
        raise SingularityError(f"the simplified model cannot be evaluated at x = {tuple(x)}",  # pragma: no cover
                               kind="parallel", measure=0.0)


def _leg_arrays(kin: PointKinematics):
    """The legs' constants of ``kin`` as nine (4,) arrays (ux, uy, tx, ty, ox, oy, oz, li, Li)."""
    return [np.array(col) for col in zip(*kin._legs, strict=True)]


def _triangle_table(kin: PointKinematics, x: np.ndarray):
    """The IK triangle of every leg at (N, 3) points, elementwise: (the legs' constants,
    p_x, p_y, p_z, a = p·u, R² = a² + p_z², K/R), each (N, 4) (as in :meth:`PointKinematics.ik`),
    or None if a point is out of reach."""
    legs = _leg_arrays(kin)
    ux, uy, tx, ty, ox, oy, oz, li, Li = legs
    px, py, c = x[:, 0:1] + ox, x[:, 1:2] + oy, x[:, 2:3] + oz
    a = px * ux + py * uy
    b = px * tx + py * ty
    r2 = a * a + c * c
    k = (r2 + b * b + li * li - Li * Li) / (2.0 * li)
    with np.errstate(all="ignore"):
        ratio = k / np.sqrt(r2)
        if not np.all((r2 > 0.0) & (ratio >= -1.0) & (ratio <= 1.0)):
            return None
    return legs, px, py, c, a, r2, ratio


def _leg_terms_table(kin: PointKinematics, x: np.ndarray):
    """:meth:`PointKinematics._leg_terms` for (N, 3) points, elementwise: (N, 4) arrays, or None
    if a point is out of reach or serially singular (the per-point path then raises)."""
    triangle = _triangle_table(kin, x)
    if triangle is None:
        return None
    (ux, uy, _, _, _, _, _, li, Li), px, py, c, a, r2, cos_psi = triangle
    r = np.sqrt(r2)
    sin_psi = np.sqrt(1.0 - cos_psi * cos_psi)
    cos_phi, sin_phi = a / r, c / r
    lc = li * (cos_phi * cos_psi - sin_phi * sin_psi)
    ls = -li * (sin_phi * cos_psi + cos_phi * sin_psi)
    ax, ay = lc * ux, lc * uy
    dx, dy, dz = px - ax, py - ay, c + ls
    sx, sy, sz = -ls * ux, -ls * uy, -lc
    ds = dx * sx + dy * sy + dz * sz
    if not np.all(np.abs(ds) >= SERIAL_SINGULARITY_TOLERANCE * Li * li):
        return None
    return dx, dy, dz, sx, sy, sz, ax, ay, -ls, ds


def joint_state_table(kin: PointKinematics, x, v):
    """:meth:`PointKinematics.joint_state` for a whole reference, vectorised.

    Args:
        x, v: (N, 3) positions [m] and velocities [m/s].

    Returns:
        (q (N, 4) [rad], Jm (N, 4, 3) [rad/m], J̇m·ẋ (N, 4) [rad/s²]), the same
        elementwise operations as the per-point function (equal to round-off:
        NumPy's arctan2 may differ from libm's in the last bit on some CPUs);
        None if a point is out of reach or serially singular.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    terms = _leg_terms_table(kin, x)
    if terms is None:
        return None
    dx, dy, dz, sx, sy, sz, ax, ay, az, ds = terms
    v0, v1, v2 = v[:, 0:1], v[:, 1:2], v[:, 2:3]
    qd = (dx * v0 + dy * v1 + dz * v2) / ds
    ex, ey, ez = v0 - sx * qd, v1 - sy * qd, v2 - sz * qd
    q = np.arctan2(-az, -sz)
    jm = np.stack([dx / ds, dy / ds, dz / ds], axis=-1)
    jd = (ex * ex + ey * ey + ez * ez + qd * qd * (dx * ax + dy * ay + dz * az)) / ds
    return q, jm, jd


def ik_table(kin: PointKinematics, x):
    """:meth:`PointKinematics.ik` for (N, 3) points [m], vectorised: q (N, 4) [rad] (equal to
    round-off), or None if a point is out of reach."""
    triangle = _triangle_table(kin, np.asarray(x, dtype=float).reshape(-1, 3))
    if triangle is None:
        return None
    _, _, _, c, a, _, ratio = triangle
    q = -np.arctan2(c, a) - np.arccos(ratio)
    return (q + _PI) % _TWO_PI - _PI


def rk4_floats(accel, x, v, tau, h: float):
    """Classical RK4 of (ẋ, ẍ) = (v, accel(x, v, τ)) on 3-float sequences, τ held.

    Same scheme as ``closed_loop.rk4_step`` (numpy arrays), in plain floats: the 10 kHz hot path
    of the simulator and of ``ClosedLoopModel.step``.
    """
    x0, x1, x2 = x
    v0, v1, v2 = v
    hh = 0.5 * h
    a0, a1, a2 = accel(x, v, tau)
    bv0, bv1, bv2 = v0 + hh * a0, v1 + hh * a1, v2 + hh * a2
    b0, b1, b2 = accel((x0 + hh * v0, x1 + hh * v1, x2 + hh * v2), (bv0, bv1, bv2), tau)
    cv0, cv1, cv2 = v0 + hh * b0, v1 + hh * b1, v2 + hh * b2
    c0, c1, c2 = accel((x0 + hh * bv0, x1 + hh * bv1, x2 + hh * bv2), (cv0, cv1, cv2), tau)
    dv0, dv1, dv2 = v0 + h * c0, v1 + h * c1, v2 + h * c2
    d0, d1, d2 = accel((x0 + h * cv0, x1 + h * cv1, x2 + h * cv2), (dv0, dv1, dv2), tau)
    h6 = h / 6.0
    return (
        (x0 + h6 * (v0 + 2.0 * (bv0 + cv0) + dv0), x1 + h6 * (v1 + 2.0 * (bv1 + cv1) + dv1),
         x2 + h6 * (v2 + 2.0 * (bv2 + cv2) + dv2)),
        (v0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), v1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
         v2 + h6 * (a2 + 2.0 * (b2 + c2) + d2)),
    )
