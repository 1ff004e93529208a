"""The R4's forward kinematics from joint readings, compiled: the elbow of a leg at a joint angle (:func:`arm`)
and the least-squares plate position from four readings (:func:`forward`, Gauss–Newton on the lower branch),
which need not be consistent. Its statuses and its work array's columns are :mod:`.leg_constants`'.
"""

from __future__ import annotations

import math

from numba import njit

from .leg_constants import ARM, FOREARM, OK, OX, OY, OZ, PARALLEL, RESIDUAL, UX, UY

__all__ = ["arm", "forward"]


@njit(cache=True)
def arm(table, i, q):
    """B_i − A_i [m] of leg i at joint angle q [rad]: li·(cos q·u_i − sin q·ẑ)."""
    lc = table[i, ARM] * math.cos(q)
    return lc * table[i, UX], lc * table[i, UY], -table[i, ARM] * math.sin(q)


@njit(cache=True, error_model="numpy", _nrt=False)
def forward(table, q0, q1, q2, q3, g0, g1, g2, has_guess, tol, max_iterations, limit, work):
    """Least-squares plate position from four joint readings (Gauss–Newton, lower branch).

    The spheres |x − D_i| = Li, D_i = B_i − rtp·u_i, need not meet (inconsistent
    encoders): this minimises Σ r_i², r_i = |x − D_i| − Li, starting from
    (g0, g1, g2) if ``has_guess`` else from below the centres, and stops after a
    step shorter than ``tol`` [m] in every coordinate or ``max_iterations``.
    The normal equations are solved by their adjugate; their
    det/(trace/3)³ ≤ ``limit`` means the forearms do not fix the plate.

    Returns (status OK or PARALLEL, x0, x1, x2, iterations); ``work`` (4, FORWARD_COLUMNS) holds
    the spheres (D_i, Li) in its first four columns, and column RESIDUAL receives r_i at the result.
    """
    cen = work
    for i in range(4):
        qi = q0 if i == 0 else (q1 if i == 1 else (q2 if i == 2 else q3))
        bx, by, bz = arm(table, i, qi)
        cen[i, 0] = bx - table[i, OX]
        cen[i, 1] = by - table[i, OY]
        cen[i, 2] = bz - table[i, OZ]
        cen[i, 3] = table[i, FOREARM]
    if has_guess:
        x0, x1, x2 = g0, g1, g2
    else:  # below the centres, at the mean forearm length
        mx = (cen[0, 0] + cen[1, 0] + cen[2, 0] + cen[3, 0]) / 4.0
        my = (cen[0, 1] + cen[1, 1] + cen[2, 1] + cen[3, 1]) / 4.0
        rho2 = 0.0
        l2 = 0.0
        for i in range(4):
            rho2 += (cen[i, 0] - mx) ** 2 + (cen[i, 1] - my) ** 2
            l2 += cen[i, 3] ** 2
        rho2 /= 4.0
        l2 /= 4.0
        x0, x1 = mx, my
        x2 = (cen[0, 2] + cen[1, 2] + cen[2, 2] + cen[3, 2]) / 4.0 - math.sqrt(max(l2 - rho2, 0.25 * l2))
    iterations = 0
    status = OK
    for _ in range(max_iterations):
        iterations += 1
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
            status = PARALLEL
            break
        rdet = 1.0 / det
        i0, i1, i2 = A11 * rdet, A12 * rdet, A13 * rdet
        i3, i4, i5 = (a * f - c * c) * rdet, (b * c - a * e) * rdet, (a * d - b * b) * rdet
        s0 = i0 * g0 + i1 * g1 + i2 * g2
        s1 = i1 * g0 + i3 * g1 + i4 * g2
        s2 = i2 * g0 + i4 * g1 + i5 * g2
        x0, x1, x2 = x0 - s0, x1 - s1, x2 - s2
        if abs(s0) < tol and abs(s1) < tol and abs(s2) < tol:
            break
    for i in range(4):
        jx, jy, jz = x0 - cen[i, 0], x1 - cen[i, 1], x2 - cen[i, 2]
        work[i, RESIDUAL] = math.sqrt(jx * jx + jy * jy + jz * jz) - cen[i, 3]
    if status == OK and not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2)):
        status = PARALLEL
    return status, x0, x1, x2, iterations
