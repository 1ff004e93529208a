"""Small dense algebra of the hot path (private): symmetric 3×3 matrices and the null vector of Jmᵀ.

A symmetric 3×3 matrix is 6 numbers (a, b, c, d, e, f) of [[a b c] [b d e] [c e f]].
Compiled with numba (no fast-math); the same functions run as Python from
Python callers and under ``NUMBA_DISABLE_JIT=1``.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def inv_sym3(a, b, c, d, e, f, limit):
    """(ok, inverse as 6 numbers, det/(trace/3)³) of a symmetric 3×3 matrix, by its adjugate.

    ``ok`` is False (and the inverse zeros) when det/(trace/3)³ is not above ``limit``.
    """
    A11 = d * f - e * e
    A12 = c * e - b * f
    A13 = b * e - c * d
    det = a * A11 + b * A12 + c * A13
    scale = (a + d + f) / 3.0
    measure = det / scale**3 if scale > 0.0 else 0.0
    if not det > limit * scale**3:
        return False, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), measure
    r = 1.0 / det
    return True, (A11 * r, A12 * r, A13 * r, (a * f - c * c) * r, (b * c - a * e) * r, (a * d - b * b) * r), measure


@njit(cache=True)
def sym_mul(m, v0, v1, v2):
    """m·v for a symmetric 3×3 ``m`` given as 6 numbers."""
    a, b, c, d, e, f = m
    return a * v0 + b * v1 + c * v2, b * v0 + d * v1 + e * v2, c * v0 + e * v1 + f * v2


@njit(cache=True, _nrt=False)
def normal_matrix(rows):
    """JmᵀJm (6 numbers) of a (4, 3) array of rows."""
    a = b = c = d = e = f = 0.0
    for i in range(rows.shape[0]):
        r0, r1, r2 = rows[i, 0], rows[i, 1], rows[i, 2]
        a += r0 * r0
        b += r0 * r1
        c += r0 * r2
        d += r1 * r1
        e += r1 * r2
        f += r2 * r2
    return a, b, c, d, e, f


@njit(cache=True, _nrt=False)
def null_vector(rows):
    """Unit n with Jmᵀ·n = 0 for a (4, 3) Jm (component of leg 0 ≥ 0).

    n_i = (−1)^i·det(Jm without row i), the generalised cross product of the
    three columns, normalised. Zero vector if Jm has lost rank.
    """
    n0 = n1 = n2 = n3 = 0.0
    for i in range(4):
        s0 = 0 if i != 0 else 1  # the three rows other than i, in increasing order
        s1 = s0 + 1 if s0 + 1 != i else s0 + 2
        s2 = s1 + 1 if s1 + 1 != i else s1 + 2
        det = (rows[s0, 0] * (rows[s1, 1] * rows[s2, 2] - rows[s1, 2] * rows[s2, 1])
               - rows[s0, 1] * (rows[s1, 0] * rows[s2, 2] - rows[s1, 2] * rows[s2, 0])
               + rows[s0, 2] * (rows[s1, 0] * rows[s2, 1] - rows[s1, 1] * rows[s2, 0]))
        if i == 0:
            n0 = det
        elif i == 1:
            n1 = -det
        elif i == 2:
            n2 = det
        else:
            n3 = -det
    norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    if not norm > 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if n0 < 0.0:
        norm = -norm
    return n0 / norm, n1 / norm, n2 / norm, n3 / norm
