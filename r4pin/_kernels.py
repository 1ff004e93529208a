"""Compiled kernels of the 10 kHz hot path (private; numba).

Each kernel is the fused, single-point version of a plain float function
of :mod:`r4pin._fastkin` (the readable reference) or of the controllers'
per-sample arithmetic, compiled with ``numba.njit`` (no fast-math: the
same IEEE operations in the same order, so results are bit for bit those
of the Python code they replace; ``tests/test_fastpaths.py`` checks it).
Compiled code is cached on disk (numba's ``cache=True``) so a process
pays the compilation once per machine; ``NUMBA_DISABLE_JIT=1`` runs the
same functions as plain Python.

Kernels never raise for a bad state: they return a status (``OK``,
``UNREACHABLE``, ``SERIAL``, ``PARALLEL``) first, and the Python caller
re-evaluates the point through the validated functions, which raise the
typed error with its full message.

``hot`` is the (4, 13) float array of the legs' constants, row i =
(ux, uy, tx, ty, ox, oy, oz, li, Li, li·li, Li·Li, 2·li, tol·Li·li) of leg i
(see :class:`r4pin._fastkin.PointKinematics`): u, t the arm-plane unit
vectors, o the plate anchor minus the shoulder, li, Li the arm and forearm
lengths, tol the serial-singularity tolerance.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

OK, UNREACHABLE, SERIAL, PARALLEL = 0, 1, 2, 3

_PI = math.pi
_TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------- kinematics
@njit(cache=True)
def ik(hot, x0, x1, x2):
    """(status, q0, q1, q2, q3): PointKinematics.ik, elbow out, wrapped to [−π, π)."""
    q0 = q1 = q2 = q3 = 0.0
    for i in range(4):
        ux, uy, tx, ty, ox, oy, oz, li, Li, lili, LiLi, two_li, tol = hot[i]
        px, py, c = x0 + ox, x1 + oy, x2 + oz
        a = px * ux + py * uy
        b = px * tx + py * ty
        r2 = a * a + c * c
        k = (r2 + b * b + lili - LiLi) / two_li
        ratio = k / math.sqrt(r2) if r2 > 0.0 else 2.0
        if not -1.0 <= ratio <= 1.0:
            return UNREACHABLE, q0, q1, q2, q3
        q = -math.atan2(c, a) - math.acos(ratio)
        q = (q + _PI) % _TWO_PI - _PI
        if i == 0:
            q0 = q
        elif i == 1:
            q1 = q
        elif i == 2:
            q2 = q
        else:
            q3 = q
    return OK, q0, q1, q2, q3


@njit(cache=True)
def _leg(hot, i, x0, x1, x2):
    """Leg i at IK(x), from the IK triangle (PointKinematics._leg_terms): (status, d = C − B,
    s = ∂B/∂q, the arm's x, y (B − A = (ax, ay, −ls)), li·sin q = ls, d·s)."""
    ux, uy, tx, ty, ox, oy, oz, li, Li, lili, LiLi, two_li, tol = hot[i]
    px, py, cz = x0 + ox, x1 + oy, x2 + oz
    pa = px * ux + py * uy
    pb = px * tx + py * ty
    r2 = pa * pa + cz * cz
    k = (r2 + pb * pb + lili - LiLi) / two_li
    r = math.sqrt(r2)
    cos_psi = k / r if r2 > 0.0 else 2.0
    if not -1.0 <= cos_psi <= 1.0:
        return UNREACHABLE, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    sin_psi = math.sqrt(1.0 - cos_psi * cos_psi)
    cos_phi, sin_phi = pa / r, cz / r
    lc = li * (cos_phi * cos_psi - sin_phi * sin_psi)
    ls = -li * (sin_phi * cos_psi + cos_phi * sin_psi)
    ax, ay = lc * ux, lc * uy
    dx, dy, dz = px - ax, py - ay, cz + ls
    sx, sy, sz = -ls * ux, -ls * uy, -lc
    ds = dx * sx + dy * sy + dz * sz
    if abs(ds) < tol:
        return SERIAL, dx, dy, dz, sx, sy, sz, ax, ay, ls, ds
    return OK, dx, dy, dz, sx, sy, sz, ax, ay, ls, ds


@njit(cache=True)
def _rows_and_normal(hot, x0, x1, x2, rows):
    """Rows of Jm(x) into ``rows`` (4, 3) and JmᵀJm as 6 numbers: PointKinematics.rows_and_normal."""
    a = b = c = d = e = f = 0.0
    for i in range(4):
        status, dx, dy, dz, _, _, _, _, _, _, ds = _leg(hot, i, x0, x1, x2)
        if status != OK:
            return status, (a, b, c, d, e, f)
        j0, j1, j2 = dx / ds, dy / ds, dz / ds
        rows[i, 0] = j0
        rows[i, 1] = j1
        rows[i, 2] = j2
        a += j0 * j0
        b += j0 * j1
        c += j0 * j2
        d += j1 * j1
        e += j1 * j2
        f += j2 * j2
    return OK, (a, b, c, d, e, f)


@njit(cache=True)
def rows_and_normal(hot, x0, x1, x2):
    """(status, rows (4, 3), JmᵀJm as 6 numbers)."""
    rows = np.zeros((4, 3))
    status, normal = _rows_and_normal(hot, x0, x1, x2, rows)
    return status, rows, normal


@njit(cache=True)
def _inv_sym3(m, limit):
    """(ok, m⁻¹) of a symmetric 3×3 (6 numbers), adjugate over determinant: _fastkin.inv_sym3."""
    a, b, c, d, e, f = m
    A11 = d * f - e * e
    A12 = c * e - b * f
    A13 = b * e - c * d
    det = a * A11 + b * A12 + c * A13
    scale = (a + d + f) / 3.0
    if not det > limit * scale**3:
        return False, m
    r = 1.0 / det
    return True, (A11 * r, A12 * r, A13 * r, (a * f - c * c) * r, (b * c - a * e) * r, (a * d - b * b) * r)


@njit(cache=True)
def _fk(hot, q0, q1, q2, q3, guess, has_guess, tol, max_iterations, limit):
    """(status, x0, x1, x2): PointKinematics.fk (Gauss–Newton), ``limit`` = tolerance² of inv_sym3."""
    cen = np.empty((4, 4))
    for i in range(4):
        ux, uy = hot[i, 0], hot[i, 1]
        ox, oy, oz, li, Li = hot[i, 4], hot[i, 5], hot[i, 6], hot[i, 7], hot[i, 8]
        qi = q0 if i == 0 else (q1 if i == 1 else (q2 if i == 2 else q3))
        cq = li * math.cos(qi)
        cen[i, 0] = cq * ux - ox
        cen[i, 1] = cq * uy - oy
        cen[i, 2] = -li * math.sin(qi) - oz
        cen[i, 3] = Li
    if has_guess:
        x0, x1, x2 = guess
    else:  # the public function's starting point, summed as Python's sum() does (from 0)
        mx = 0.0
        my = 0.0
        for i in range(4):
            mx += cen[i, 0]
        for i in range(4):
            my += cen[i, 1]
        mx /= 4
        my /= 4
        rho2 = 0.0
        for i in range(4):
            rho2 += (cen[i, 0] - mx) ** 2 + (cen[i, 1] - my) ** 2
        rho2 /= 4
        l2 = 0.0
        for i in range(4):
            l2 += cen[i, 3] ** 2
        l2 /= 4
        zc = 0.0
        for i in range(4):
            zc += cen[i, 2]
        x0, x1 = mx, my
        x2 = zc / 4 - math.sqrt(max(l2 - rho2, 0.25 * l2))
    for _ in range(max_iterations):
        a = b = c = d = e = f = g0 = g1 = g2 = 0.0
        for i in range(4):
            jx, jy, jz = x0 - cen[i, 0], x1 - cen[i, 1], x2 - cen[i, 2]
            dist = math.sqrt(jx * jx + jy * jy + jz * jz)
            r = dist - cen[i, 3]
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
        A11 = d * f - e * e
        A12 = c * e - b * f
        A13 = b * e - c * d
        det = a * A11 + b * A12 + c * A13
        scale = (a + d + f) / 3.0
        if not det > limit * scale**3:
            return PARALLEL, x0, x1, x2
        rdet = 1.0 / det
        i0, i1, i2 = A11 * rdet, A12 * rdet, A13 * rdet
        i3, i4, i5 = (a * f - c * c) * rdet, (b * c - a * e) * rdet, (a * d - b * b) * rdet
        s0 = i0 * g0 + i1 * g1 + i2 * g2
        s1 = i1 * g0 + i3 * g1 + i4 * g2
        s2 = i2 * g0 + i4 * g1 + i5 * g2
        x0, x1, x2 = x0 - s0, x1 - s1, x2 - s2
        if abs(s0) < tol and abs(s1) < tol and abs(s2) < tol:
            break
    return OK, x0, x1, x2


@njit(cache=True)
def _null_vector(rows):
    """Unit n with Jmᵀ·n = 0 (leg 0 component ≥ 0): _fastkin.null_vector."""
    n = np.empty(4)
    for i in range(4):
        # the three rows other than i, in increasing order
        s0 = 0 if i != 0 else 1
        s1 = s0 + 1 if s0 + 1 != i else s0 + 2
        s2 = s1 + 1 if s1 + 1 != i else s1 + 2
        r, s, t = rows[s0], rows[s1], rows[s2]
        det = (r[0] * (s[1] * t[2] - s[2] * t[1]) - r[1] * (s[0] * t[2] - s[2] * t[0])
               + r[2] * (s[0] * t[1] - s[1] * t[0]))
        n[i] = det if i % 2 == 0 else -det
    norm = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + n[3] * n[3])
    if n[0] < 0:
        norm = -norm
    return n[0] / norm, n[1] / norm, n[2] / norm, n[3] / norm


# ---------------------------------------------------------------- controllers
# Controller state (float array, updated in place by the kernels):
#   [0:3] newest FK estimate, [3:6] the one before, [6] how many are held (0, 1, 2),
#   [7:10] the integral ∫e dt, [10:13] the previous error e_{k−1}, [13] 1 if there is one,
#   [14:17] the previous plate estimate (computed torque's velocity), [17] 1 if there is one.
STATE_SIZE = 18


@njit(cache=True)
def _estimate(hot, st, q0, q1, q2, q3, fk_tol, fk_iterations, limit, rows):
    """Controller._estimate: (status, x, JmᵀJm⁻¹) with the rows of Jm(x) into ``rows``;
    the FK is warm-started from the last estimates (held in ``st``), which it updates."""
    held = st[6]
    if held == 2.0:
        guess = (2.0 * st[0] - st[3], 2.0 * st[1] - st[4], 2.0 * st[2] - st[5])
    else:
        guess = (st[0], st[1], st[2])
    status, x0, x1, x2 = _fk(hot, q0, q1, q2, q3, guess, held > 0.0, fk_tol, fk_iterations, limit)
    x = (x0, x1, x2)
    if status != OK:
        return status, x, x + x
    status, normal = _rows_and_normal(hot, x0, x1, x2, rows)
    if status != OK:
        return status, x, x + x
    ok, ninv = _inv_sym3(normal, limit)
    if not ok:
        return PARALLEL, x, x + x
    if held > 0.0:
        st[3], st[4], st[5] = st[0], st[1], st[2]
    st[0], st[1], st[2] = x0, x1, x2
    st[6] = min(held + 1.0, 2.0)
    return OK, x, ninv


@njit(cache=True)
def estimate(hot, st, q0, q1, q2, q3, fk_tol, fk_iterations, limit):
    """(status, x_m, rows of Jm(x_m) (4, 3), (JmᵀJm)⁻¹ as 6 numbers); updates the FK history in ``st``."""
    rows = np.zeros((4, 3))
    status, x, ninv = _estimate(hot, st, q0, q1, q2, q3, fk_tol, fk_iterations, limit, rows)
    return status, x, rows, ninv


@njit(cache=True)
def _distribute(rows, ninv, f0, f1, f2, preload):
    """Hᵀ·f = Jm·(JmᵀJm)⁻¹·f (eq. 5), plus preload·n along null(Jmᵀ) (leg 0 component ≥ 0)."""
    a, b, c, d, e, g = ninv
    w0, w1, w2 = a * f0 + b * f1 + c * f2, b * f0 + d * f1 + e * f2, c * f0 + e * f1 + g * f2
    tau = np.empty(4)
    for i in range(4):
        tau[i] = rows[i, 0] * w0 + rows[i, 1] * w1 + rows[i, 2] * w2
    if preload != 0.0:
        n0, n1, n2, n3 = _null_vector(rows)
        tau[0] = tau[0] + preload * n0
        tau[1] = tau[1] + preload * n1
        tau[2] = tau[2] + preload * n2
        tau[3] = tau[3] + preload * n3
    return tau


@njit(cache=True)
def dual_space(hot, gains, st, refs, k, q0, q1, q2, q3, fk_tol, fk_iterations, limit):
    """One sample of DualSpace (paper eq. 6): (status, Γ (4,)).

    ``gains`` = (kp, ki, kd, kffc, kffa, Ts, preload); ``refs[k]`` = (t, q_d (4), ẍ_d (3),
    q̈_d (4)) at this sample. On a status other than OK the state is unchanged.
    """
    ref = refs[k, 1:]
    kp, ki, kd, kffc, kffa, ts, preload = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5], gains[6]
    rows = np.empty((4, 3))
    status, _, ninv = _estimate(hot, st, q0, q1, q2, q3, fk_tol, fk_iterations, limit, rows)
    if status != OK:
        return status, np.zeros(4)
    # Jmᵀ·(q_d − q_m), accumulated leg by leg from 0.0; e = (JmᵀJm)⁻¹·that = H·(q_d − q_m)
    dq0, dq1, dq2, dq3 = ref[0] - q0, ref[1] - q1, ref[2] - q2, ref[3] - q3
    g0 = 0.0 + rows[0, 0] * dq0 + rows[1, 0] * dq1 + rows[2, 0] * dq2 + rows[3, 0] * dq3
    g1 = 0.0 + rows[0, 1] * dq0 + rows[1, 1] * dq1 + rows[2, 1] * dq2 + rows[3, 1] * dq3
    g2 = 0.0 + rows[0, 2] * dq0 + rows[1, 2] * dq1 + rows[2, 2] * dq2 + rows[3, 2] * dq3
    a, b, c, d, e_, f_ = ninv
    e0, e1, e2 = a * g0 + b * g1 + c * g2, b * g0 + d * g1 + e_ * g2, c * g0 + e_ * g1 + f_ * g2
    i0, i1, i2 = st[7] + ts * e0, st[8] + ts * e1, st[9] + ts * e2
    st[7], st[8], st[9] = i0, i1, i2
    f0 = kp * e0 + ki * i0 + kffc * ref[4]
    f1 = kp * e1 + ki * i1 + kffc * ref[5]
    f2 = kp * e2 + ki * i2 + kffc * ref[6]
    if st[13] != 0.0:
        kdt = kd / ts
        f0, f1, f2 = f0 + kdt * (e0 - st[10]), f1 + kdt * (e1 - st[11]), f2 + kdt * (e2 - st[12])
    st[10], st[11], st[12], st[13] = e0, e1, e2, 1.0
    tau = _distribute(rows, ninv, f0, f1, f2, preload)
    if kffa != 0.0:
        for i in range(4):
            tau[i] = tau[i] + kffa * ref[7 + i]
    return OK, tau


@njit(cache=True)
def _simplified_sums(hot, x0, x1, x2, v0, v1, v2, t0, t1, t2, t3):
    """One pass over the legs at (x, v) with torques τ: (status, JmᵀJm (6), Jmᵀ·J̇m·ẋ (3), Jmᵀ·τ (3)),
    the sums of SimplifiedPointDynamics.terms in its order."""
    a = b = c = d = e = f = c0 = c1 = c2 = f0 = f1 = f2 = 0.0
    for i in range(4):
        t = t0 if i == 0 else (t1 if i == 1 else (t2 if i == 2 else t3))
        status, dx, dy, dz, sx, sy, sz, ax, ay, ls, ds = _leg(hot, i, x0, x1, x2)
        if status != OK:
            return status, (a, b, c, d, e, f), (c0, c1, c2), (f0, f1, f2)
        j0, j1, j2 = dx / ds, dy / ds, dz / ds
        qd = j0 * v0 + j1 * v1 + j2 * v2
        ex, ey, ez = v0 - sx * qd, v1 - sy * qd, v2 - sz * qd
        jd = (ex * ex + ey * ey + ez * ez + qd * qd * (dx * ax + dy * ay + dz * -ls)) / ds  # (J̇m·ẋ)_i
        a += j0 * j0
        b += j0 * j1
        c += j0 * j2
        d += j1 * j1
        e += j1 * j2
        f += j2 * j2
        c0 += j0 * jd
        c1 += j1 * jd
        c2 += j2 * jd
        f0 += j0 * t
        f1 += j1 * t
        f2 += j2 * t
    return OK, (a, b, c, d, e, f), (c0, c1, c2), (f0, f1, f2)


@njit(cache=True)
def _mass_bias(hot, mtot, itot, x0, x1, x2, v0, v1, v2):
    """(status, M (6 numbers), c (3)): SimplifiedPointDynamics.mass_bias."""
    status, (a, b, c, d, e, f), (c0, c1, c2), _ = _simplified_sums(hot, x0, x1, x2, v0, v1, v2, 0.0, 0.0, 0.0, 0.0)
    return status, (mtot + itot * a, itot * b, itot * c, mtot + itot * d, itot * e, mtot + itot * f), \
        (itot * c0, itot * c1, itot * c2)


@njit(cache=True)
def mass_bias(hot, mtot, itot, x0, x1, x2, v0, v1, v2):
    """(status, M (6 numbers), c (3)) of the simplified model, eq. (1)/(7)."""
    return _mass_bias(hot, mtot, itot, x0, x1, x2, v0, v1, v2)


@njit(cache=True)
def computed_torque_acceleration(hot, gains, st, xd0, xd1, xd2, ad0, ad1, ad2, q0, q1, q2, q3,
                                 fk_tol, fk_iterations, limit, rows):
    """The feedback part of one ComputedTorque sample: (status, x_m, ẋ_m, commanded ẍ, JmᵀJm⁻¹).

    ``gains`` = (kp, ki, kd, Ts, preload); the rows of Jm(x_m) go into ``rows``.
    """
    kp, ki, kd, ts = gains[0], gains[1], gains[2], gains[3]
    status, x, ninv = _estimate(hot, st, q0, q1, q2, q3, fk_tol, fk_iterations, limit, rows)
    if status != OK:
        return status, x, x, x, ninv
    x0, x1, x2 = x
    if st[17] != 0.0:
        v = ((x0 - st[14]) / ts, (x1 - st[15]) / ts, (x2 - st[16]) / ts)
    else:
        v = (0.0, 0.0, 0.0)
    st[14], st[15], st[16], st[17] = x0, x1, x2, 1.0
    e0, e1, e2 = xd0 - x0, xd1 - x1, xd2 - x2
    i0, i1, i2 = st[7] + ts * e0, st[8] + ts * e1, st[9] + ts * e2
    st[7], st[8], st[9] = i0, i1, i2
    acc = (ad0 + kp * e0 + ki * i0, ad1 + kp * e1 + ki * i1, ad2 + kp * e2 + ki * i2)
    if st[13] != 0.0:
        kdt = kd / ts
        acc = (acc[0] + kdt * (e0 - st[10]), acc[1] + kdt * (e1 - st[11]), acc[2] + kdt * (e2 - st[12]))
    st[10], st[11], st[12], st[13] = e0, e1, e2, 1.0
    return OK, x, v, acc, ninv


@njit(cache=True)
def computed_torque_simplified(hot, gains, st, xd0, xd1, xd2, ad0, ad1, ad2, q0, q1, q2, q3,
                               fk_tol, fk_iterations, limit, mtot, itot):
    """One ComputedTorque sample on the simplified model: (status, Γ (4,)).

    ``gains`` = (kp, ki, kd, Ts, preload). On a status other than OK the
    state may hold this sample's estimate; the caller raises.
    """
    rows = np.empty((4, 3))
    status, x, v, acc, ninv = computed_torque_acceleration(hot, gains, st, xd0, xd1, xd2, ad0, ad1, ad2,
                                                           q0, q1, q2, q3, fk_tol, fk_iterations, limit, rows)
    if status != OK:
        return status, np.zeros(4)
    status, mass, bias = _mass_bias(hot, mtot, itot, x[0], x[1], x[2], v[0], v[1], v[2])
    if status != OK:
        return status, np.zeros(4)
    a, b, c, d, e, f = mass
    m0 = a * acc[0] + b * acc[1] + c * acc[2]
    m1 = b * acc[0] + d * acc[1] + e * acc[2]
    m2 = c * acc[0] + e * acc[1] + f * acc[2]
    return OK, _distribute(rows, ninv, m0 + bias[0], m1 + bias[1], m2 + bias[2], gains[4])


@njit(cache=True)
def distribute(rows, ninv, f0, f1, f2, preload):
    """Γ = Hᵀ·f + preload·n as a (4,) array."""
    return _distribute(rows, ninv, f0, f1, f2, preload)


# ---------------------------------------------------------------- plants
@njit(cache=True)
def _simplified_acceleration(hot, mtot, itot, x0, x1, x2, v0, v1, v2, t0, t1, t2, t3, limit):
    """(status, ẍ) of eq. (7): SimplifiedPointDynamics.acceleration."""
    status, (a, b, c, d, e, f), (c0, c1, c2), (f0, f1, f2) = _simplified_sums(hot, x0, x1, x2, v0, v1, v2,
                                                                              t0, t1, t2, t3)
    if status != OK:
        return status, 0.0, 0.0, 0.0
    ok, m = _inv_sym3((mtot + itot * a, itot * b, itot * c, mtot + itot * d, itot * e, mtot + itot * f), limit)
    if not ok:
        return PARALLEL, 0.0, 0.0, 0.0
    ma, mb, mc, md, me, mf = m
    w0, w1, w2 = f0 - itot * c0, f1 - itot * c1, f2 - itot * c2
    return OK, ma * w0 + mb * w1 + mc * w2, mb * w0 + md * w1 + me * w2, mc * w0 + me * w1 + mf * w2


@njit(cache=True)
def simplified_acceleration(hot, mtot, itot, x, v, tau, limit):
    """(status, ẍ0, ẍ1, ẍ2) of eq. (7) at one state (x, v, τ given as 3-, 3-, 4-tuples)."""
    return _simplified_acceleration(hot, mtot, itot, x[0], x[1], x[2], v[0], v[1], v[2],
                                    tau[0], tau[1], tau[2], tau[3], limit)


@njit(cache=True)
def simplified_rk4(hot, mtot, itot, x, v, tau, h, steps, limit):
    """(status, x, v) after ``steps`` RK4 steps of h [s] of eq. (7), τ held:
    _fastkin.rk4_floats(SimplifiedPointDynamics.acceleration, ...) repeated."""
    x0, x1, x2 = x
    v0, v1, v2 = v
    t0, t1, t2, t3 = tau
    hh = 0.5 * h
    h6 = h / 6.0
    for _ in range(steps):
        s, a0, a1, a2 = _simplified_acceleration(hot, mtot, itot, x0, x1, x2, v0, v1, v2, t0, t1, t2, t3, limit)
        if s != OK:
            return s, (x0, x1, x2), (v0, v1, v2)
        bv0, bv1, bv2 = v0 + hh * a0, v1 + hh * a1, v2 + hh * a2
        s, b0, b1, b2 = _simplified_acceleration(hot, mtot, itot, x0 + hh * v0, x1 + hh * v1, x2 + hh * v2,
                                                 bv0, bv1, bv2, t0, t1, t2, t3, limit)
        if s != OK:
            return s, (x0, x1, x2), (v0, v1, v2)
        cv0, cv1, cv2 = v0 + hh * b0, v1 + hh * b1, v2 + hh * b2
        s, c0, c1, c2 = _simplified_acceleration(hot, mtot, itot, x0 + hh * bv0, x1 + hh * bv1, x2 + hh * bv2,
                                                 cv0, cv1, cv2, t0, t1, t2, t3, limit)
        if s != OK:
            return s, (x0, x1, x2), (v0, v1, v2)
        dv0, dv1, dv2 = v0 + h * c0, v1 + h * c1, v2 + h * c2
        s, d0, d1, d2 = _simplified_acceleration(hot, mtot, itot, x0 + h * cv0, x1 + h * cv1, x2 + h * cv2,
                                                 dv0, dv1, dv2, t0, t1, t2, t3, limit)
        if s != OK:
            return s, (x0, x1, x2), (v0, v1, v2)
        x0, x1, x2, v0, v1, v2 = (
            x0 + h6 * (v0 + 2.0 * (bv0 + cv0) + dv0), x1 + h6 * (v1 + 2.0 * (bv1 + cv1) + dv1),
            x2 + h6 * (v2 + 2.0 * (bv2 + cv2) + dv2),
            v0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), v1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
            v2 + h6 * (a2 + 2.0 * (b2 + c2) + d2))
    return OK, (x0, x1, x2), (v0, v1, v2)


@njit(cache=True)
def assemble_leg_major(hot, x, v, q_out, v_out):
    """Tree coordinates and rates of the closed-loop model at the plate state (x, v), written into
    ``q_out`` and ``v_out`` (15,) in leg-major order (motor, swing, tilt of legs 0–3, then the
    plate): closed_loop._ScalarLegs.leg_major. Returns the status."""
    x0, x1, x2 = x
    v0, v1, v2 = v
    for i in range(4):
        ux, uy, tx, ty, ox, oy, oz, li, Li, lili, LiLi, two_li, tol = hot[i]
        px, py, pz = x0 + ox, x1 + oy, x2 + oz
        a = px * ux + py * uy
        b = px * tx + py * ty
        rr = a * a + pz * pz
        ratio = (rr + b * b + lili - LiLi) / (two_li * math.sqrt(rr)) if rr > 0 else 2.0
        if not -1.0 <= ratio <= 1.0:
            return UNREACHABLE
        q = -math.atan2(pz, a) - math.acos(ratio)
        cq, sq = math.cos(q), math.sin(q)
        lc, ls = li * cq, li * sq
        dx, dy, dz = px - lc * ux, py - lc * uy, pz + ls
        sx, sy, sz = -ls * ux, -ls * uy, -lc
        ds = dx * sx + dy * sy + dz * sz
        if abs(ds) < tol:
            return SERIAL
        qd = (dx * v0 + dy * v1 + dz * v2) / ds
        du, dt, dzz = (dx * ux + dy * uy) / Li, (dx * tx + dy * ty) / Li, dz / Li
        lx, ly, lz = cq * du - sq * dzz, dt, sq * du + cq * dzz
        t2 = math.asin(ly if -1.0 <= ly <= 1.0 else (-1.0 if ly < -1.0 else 1.0))
        ex, ey, ez = (v0 - sx * qd) / Li, (v1 - sy * qd) / Li, (v2 - sz * qd) / Li
        ddu, ddt, ddz = ex * ux + ey * uy, ex * tx + ey * ty, ez
        lxd = cq * ddu - sq * ddz - qd * lz
        lzd = sq * ddu + cq * ddz + qd * lx
        q_out[3 * i] = q
        q_out[3 * i + 1] = math.atan2(-lx, -lz)
        q_out[3 * i + 2] = t2
        v_out[3 * i] = qd
        v_out[3 * i + 1] = (lz * lxd - lx * lzd) / (lx * lx + lz * lz)
        v_out[3 * i + 2] = ddt / math.cos(t2)
    q_out[12], q_out[13], q_out[14] = x0, x1, x2
    v_out[12], v_out[13], v_out[14] = v0, v1, v2
    return OK


# ---------------------------------------------------------------- closed-loop RK4, stage by stage
# The closed-loop plant's RK4 step interleaves these kernels with Pinocchio's constraintDynamics
# (which cannot be called from compiled code): rk4_begin assembles the tree at the step's start,
# each rk4_stage reads the plate acceleration of the previous stage from Pinocchio's result and
# assembles the tree at the next stage, rk4_end combines the four. One work array (RK4_WORK,)
# carries everything between the calls (few arguments: each costs a call ~0.2 µs); the
# arithmetic is that of _fastkin.rk4_floats, in the same order. Layout:
#   [0:15] tree q and [15:30] tree v (leg-major; views of them are Pinocchio's inputs),
#   [30:33] x, [33:36] v at the step's start, [36:39] a, [39:42] b, [42:45] c (stage
#   accelerations), [45:48] bv, [48:51] cv, [51:54] dv (stage velocities).
# The plate's accelerations are entries 12–14 of Pinocchio's result (leg-major order).
RK4_WORK = 54
NONFINITE = 4


@njit(cache=True)
def _assemble_work(hot, x, v, work):
    return assemble_leg_major(hot, x, v, work[0:15], work[15:30])


@njit(cache=True)
def rk4_begin(hot, x, v, work):
    """Store the step's start (x, v) and assemble the tree there; returns the status."""
    work[30], work[31], work[32] = x
    work[33], work[34], work[35] = v
    return _assemble_work(hot, x, v, work)


@njit(cache=True)
def rk4_stage(hot, stage, acc, h, work):
    """Read the plate acceleration of stage ``stage`` − 1 from Pinocchio's ``acc`` and
    assemble the tree at stage ``stage`` (1, 2, 3); returns the status."""
    a0, a1, a2 = acc[12], acc[13], acc[14]
    if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
        return NONFINITE
    hh = 0.5 * h
    x0, x1, x2, v0, v1, v2 = work[30], work[31], work[32], work[33], work[34], work[35]
    if stage == 1:
        work[36], work[37], work[38] = a0, a1, a2
        bv0, bv1, bv2 = v0 + hh * a0, v1 + hh * a1, v2 + hh * a2
        work[45], work[46], work[47] = bv0, bv1, bv2
        return _assemble_work(hot, (x0 + hh * v0, x1 + hh * v1, x2 + hh * v2), (bv0, bv1, bv2), work)
    if stage == 2:
        work[39], work[40], work[41] = a0, a1, a2
        cv0, cv1, cv2 = v0 + hh * a0, v1 + hh * a1, v2 + hh * a2
        work[48], work[49], work[50] = cv0, cv1, cv2
        return _assemble_work(hot, (x0 + hh * work[45], x1 + hh * work[46], x2 + hh * work[47]),
                              (cv0, cv1, cv2), work)
    work[42], work[43], work[44] = a0, a1, a2
    dv0, dv1, dv2 = v0 + h * a0, v1 + h * a1, v2 + h * a2
    work[51], work[52], work[53] = dv0, dv1, dv2
    return _assemble_work(hot, (x0 + h * work[48], x1 + h * work[49], x2 + h * work[50]), (dv0, dv1, dv2), work)


@njit(cache=True)
def rk4_end(acc, h, work):
    """(status, x, v) at the end of the step, from the last stage's acceleration in ``acc``."""
    d0, d1, d2 = acc[12], acc[13], acc[14]
    x0, x1, x2, v0, v1, v2 = work[30], work[31], work[32], work[33], work[34], work[35]
    if not (math.isfinite(d0) and math.isfinite(d1) and math.isfinite(d2)):
        return NONFINITE, (x0, x1, x2), (v0, v1, v2)
    a0, a1, a2, b0, b1, b2 = work[36], work[37], work[38], work[39], work[40], work[41]
    c0, c1, c2, bv0, bv1, bv2 = work[42], work[43], work[44], work[45], work[46], work[47]
    cv0, cv1, cv2, dv0, dv1, dv2 = work[48], work[49], work[50], work[51], work[52], work[53]
    h6 = h / 6.0
    return OK, (x0 + h6 * (v0 + 2.0 * (bv0 + cv0) + dv0), x1 + h6 * (v1 + 2.0 * (bv1 + cv1) + dv1),
                x2 + h6 * (v2 + 2.0 * (bv2 + cv2) + dv2)), \
        (v0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), v1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
         v2 + h6 * (a2 + 2.0 * (b2 + c2) + d2))


# ---------------------------------------------------------------- the simulator's encoders
@njit(cache=True)
def read_encoders(hot, x, noise, step, out, k):
    """Row k of ``out`` (N, 4) = the four readings at plate position x: IK(x) [rad], plus
    ``noise[k]`` if ``noise`` has rows, rounded to multiples of ``step`` [rad] if step > 0
    (the simulator's sequence, same operations). Returns the status."""
    status, q0, q1, q2, q3 = ik(hot, x[0], x[1], x[2])
    if status != OK:
        return status
    q = (q0, q1, q2, q3)
    noisy = noise.shape[0] > 0
    for i in range(4):
        a = q[i]
        if noisy:
            a = a + noise[k, i]
        if step > 0.0:
            a = step * math.floor(a / step + 0.5)
        out[k, i] = a
    return OK
