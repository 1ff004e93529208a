"""One leg of the R4 at one plate state, compiled: the single source of every formula of a leg's kinematics
(:func:`leg`, level by level, and its stages, inlined where they are used). The four legs together are
:mod:`.leg_batch`; the numbers the kernels index by are :mod:`.leg_constants`.

Frames (docs/model.md §1): base frame at the centre of the actuator circle,
z up, the plate below. Leg i stands at azimuth α_i = i·π/2 with radial unit
vector u_i = (cos α_i, sin α_i, 0) and actuator axis t_i = ẑ × u_i;

- shoulder A_i = rb·u_i (+ the leg's shoulder error), elbow
  B_i = A_i + li·(cos q_i·u_i − sin q_i·ẑ) (q_i > 0 turns the arm down),
- plate attachment C_i = x + rtp·u_i, forearm d_i = C_i − B_i, |d_i| = Li.

One leg at one plate state (x, ẋ) is evaluated by :func:`leg` (numba),
level by level:

- ``IK``: q_i = −φ − ψ, elbow out, with φ = atan2(c, a), ψ = acos(K/R),
  where p = C_i − A_i, a = p·u_i, c = p·ẑ, R = √(a² + c²),
  K = (|p|² + li² − Li²)/(2·li). cos q and sin q come from the triangle
  (cos φ = a/R, cos ψ = K/R, no trigonometric call) and q = atan2(sin q,
  cos q), in (−π, π]. The plate must hang below the elbow (d_i·ẑ < 0): the
  mirrored assembly above it is refused.
- ``RATES``: what VELOCITY gives (below) without q itself, for the
  dynamics, which need only Jm and J̇m·ẋ.
- ``JACOBIAN``: row i of Jm (q̇ = Jm·ẋ, paper eq. 2): d_iᵀ/(d_i·s_i) with
  s_i = ∂B_i/∂q_i; refused when |d_i·s_i|/(li·Li) < SERIAL_SINGULARITY_TOLERANCE.
- ``VELOCITY``: q̇_i and (J̇m·ẋ)_i = (|ḋ_i|² + q̇_i²·d_i·(B_i − A_i))/(d_i·s_i),
  ḋ_i = ẋ − s_i·q̇_i (the joint acceleration at ẍ = 0).
- ``TREE``: the forearm's universal-joint angles in the arm frame
  R = Rz(α_i)·Ry(q_i): direction l = Ry(q)ᵀ·Rz(α)ᵀ·d/Li = (−cos θ2·sin θ1,
  sin θ2, −cos θ2·cos θ1), swing θ1 = atan2(−l_x, −l_z), tilt θ2 = asin(l_y),
  and their rates (l̇ = Rᵀ·ḋ/Li − ω × l, ω = (0, q̇, 0)).
  The cosine and sine of q, θ1 and θ2 are written too, from the same
  quantities without a trigonometric call: (cos q, sin q) from the triangle,
  cos θ1 = −l_z/ρ, sin θ1 = −l_x/ρ, cos θ2 = ρ, sin θ2 = l_y, ρ = √(l_x² + l_z²).
- ``TREE_ACCEL``: the rows of θ̇ = (∂θ/∂x)·ẋ (the velocity basis S of the
  closed-loop tree) and θ̈ at ẍ = 0 (its a₀ = Ṡ·ẋ), from
  l̈ = Rᵀ·d̈/Li − 2ω × l̇ − ω × (ω × l) − ω̇ × l with d̈ = (B − A)·q̇² − s·(J̇m·ẋ).
- ``TREE_TRIG``: TREE_ACCEL's quantities with the three angles as their cosines
  and sines only (Q, SWING, TILT not written: no atan2, no asin), what the
  closed-loop dynamics need at every RK4 stage.
"""

from __future__ import annotations

import math

from numba import njit

from .leg_constants import (
    ARM,
    ARM2,
    FOREARM2,
    HALF_INV_ARM,
    HEIGHT,
    IK,
    INV_ARM_FOREARM,
    INV_FOREARM,
    JACOBIAN,
    JD,
    JX,
    JY,
    JZ,
    MIRRORED,
    OK,
    OX,
    OY,
    OZ,
    Q_CS,
    QD,
    RATES,
    SERIAL,
    SERIAL_LIMIT,
    SWING,
    SWING_A0,
    SWING_CS,
    SWING_D,
    SWING_S,
    TILT,
    TILT_A0,
    TILT_CS,
    TILT_D,
    TILT_S,
    TRANSMISSION,
    TREE,
    TREE_ACCEL,
    TREE_TRIG,
    TX,
    TY,
    UNREACHABLE,
    UX,
    UY,
    VELOCITY,
    Q,
)

__all__ = ["leg"]


@njit(cache=True)
def _rates(cq, sq, ux, uy, tx, ty, lx, lz, inv_den, inv_cos_tilt, inv_Li, qd, ex, ey, ez):
    """(θ̇1, θ̇2, l̇x, l̇z): the forearm's swing and tilt rates, and the rates of its direction's arm-frame
    x and z components, for a forearm rate ḋ = (ex, ey, ez) and q̇ (l̇ = Ry(q)ᵀ·ḋ/Li − ω × l); the
    reciprocals of lx² + lz², cos θ2 and Li given."""
    ex, ey, ez = ex * inv_Li, ey * inv_Li, ez * inv_Li
    du, dt, dz = ex * ux + ey * uy, ex * tx + ey * ty, ez
    lxd = cq * du - sq * dz - qd * lz
    lzd = sq * du + cq * dz + qd * lx
    return (lz * lxd - lx * lzd) * inv_den, dt * inv_cos_tilt, lxd, lzd


# The leg's arithmetic in stages, one a level, each typed and compiled once by numba and inlined by LLVM where it
# is called (forceinline: LLVM's alwaysinline; numba's own inlining, inline="always", types the inlined code again
# at every call, several times the first-use compilation: docs/performance.md, "By module"). A kernel of one level
# compiles its stages only. The composers (leg, _leg_ik, _leg_rates, ...) write out; they and the kernels they are
# inlined into count no references (_nrt=False), so passing them the table costs nothing.
@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _triangle(table, i, x0, x1, x2):
    """Level IK's arithmetic for leg i (the module docstring's triangle) but the angle: (status OK, UNREACHABLE
    or MIRRORED, u (x, y), t (x, y), cos q, sin q, p, li·cos q, li·sin q, d_z)."""
    ux, uy, tx, ty, li = table[i, UX], table[i, UY], table[i, TX], table[i, TY], table[i, ARM]
    px, py, pz = x0 + table[i, OX], x1 + table[i, OY], x2 + table[i, OZ]
    a = px * ux + py * uy
    b = px * tx + py * ty
    r2 = a * a + pz * pz
    k = (r2 + b * b + table[i, ARM2] - table[i, FOREARM2]) * table[i, HALF_INV_ARM]
    inv_r = 1.0 / math.sqrt(r2)
    cos_psi = k * inv_r
    # no triangle: the attachment on the actuator axis (r2 = 0), out of the arm's reach, or NaN
    status = OK if r2 > 0.0 and -1.0 <= cos_psi <= 1.0 else UNREACHABLE
    sin_psi = math.sqrt(1.0 - cos_psi * cos_psi)
    cos_phi, sin_phi = a * inv_r, pz * inv_r
    cq = cos_phi * cos_psi - sin_phi * sin_psi  # q = −φ − ψ
    sq = -(sin_phi * cos_psi + cos_phi * sin_psi)
    lc, ls = li * cq, li * sq
    dz = pz + ls  # forearm d = C − B: its z component
    if status == OK and not dz < 0.0:
        status = MIRRORED
    return status, ux, uy, tx, ty, cq, sq, px, py, pz, lc, ls, dz


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _jacobian(status, serial_limit, ux, uy, px, py, lc, ls, dz):
    """Level JACOBIAN's stage after :func:`_triangle`: (status, now SERIAL too, d·s, B − A (x, y), d (x, y),
    s, 1/(d·s), the Jm row)."""
    ax, ay = lc * ux, lc * uy  # B − A = (ax, ay, −ls)
    dx, dy = px - ax, py - ay
    sx, sy, sz = -ls * ux, -ls * uy, -lc  # s = ∂B/∂q
    ds = dx * sx + dy * sy + dz * sz
    if status == OK and abs(ds) < serial_limit:
        status = SERIAL
    inv_ds = 1.0 / ds
    return status, ds, ax, ay, dx, dy, sx, sy, sz, inv_ds, dx * inv_ds, dy * inv_ds, dz * inv_ds


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _velocity(v0, v1, v2, ax, ay, dx, dy, dz, ls, sx, sy, sz, inv_ds, jx, jy, jz):
    """Level VELOCITY's stage at ẋ = v: (q̇, ḋ, J̇m·ẋ)."""
    qd = jx * v0 + jy * v1 + jz * v2
    ex, ey, ez = v0 - sx * qd, v1 - sy * qd, v2 - sz * qd  # ḋ
    jd = (ex * ex + ey * ey + ez * ez + qd * qd * (dx * ax + dy * ay - dz * ls)) * inv_ds
    return qd, ex, ey, ez, jd


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def leg(table, i, x0, x1, x2, v0, v1, v2, level, out):
    """Leg i at the plate state (x, ẋ), evaluated up to ``level``; writes row i of ``out`` (4, OUT_COLUMNS).

    Returns the status (OK, UNREACHABLE, MIRRORED, SERIAL: the first of the checks the leg fails, in that
    order). Every quantity of ``level`` is written whatever the status, with no early exit (a refused leg's
    are meaningless, NaN or infinite: IEEE arithmetic, nothing raises), so that the four legs of
    :func:`~r4pin.robot.leg_batch.point`, inlined there, overlap in the CPU's pipeline. ẋ is read from level
    VELOCITY on. Level RATES: VELOCITY's quantities except q (column Q is left as it was); level TREE_TRIG:
    TREE_ACCEL's except the angles. Levels IK, VELOCITY and RATES have composers of their own (:func:`_leg_ik`,
    :func:`_leg_rates`) of the same stages.
    """
    status, ux, uy, tx, ty, cq, sq, px, py, pz, lc, ls, dz = _triangle(table, i, x0, x1, x2)
    out[i, HEIGHT] = dz
    angles = level != RATES and level != TREE_TRIG
    if level == RATES:
        level = VELOCITY
    elif level == TREE_TRIG:
        level = TREE_ACCEL
    if angles:
        out[i, Q] = math.atan2(sq, cq)
    if level == IK:
        return status
    status, ds, ax, ay, dx, dy, sx, sy, sz, inv_ds, jx, jy, jz = _jacobian(status, table[i, SERIAL_LIMIT], ux, uy,
                                                                           px, py, lc, ls, dz)
    out[i, TRANSMISSION] = abs(ds) * table[i, INV_ARM_FOREARM]
    out[i, JX], out[i, JY], out[i, JZ] = jx, jy, jz
    if level == JACOBIAN:
        return status
    qd, ex, ey, ez, jd = _velocity(v0, v1, v2, ax, ay, dx, dy, dz, ls, sx, sy, sz, inv_ds, jx, jy, jz)
    out[i, QD], out[i, JD] = qd, jd
    if level == VELOCITY:
        return status
    inv_Li, lx, lz, inv_den, inv_cos_tilt, swing_d, tilt_d, lxd, lzd, ly = _tree(
        table, i, ux, uy, tx, ty, cq, sq, dx, dy, dz, qd, ex, ey, ez, angles, out)
    if level == TREE:
        return status
    _tree_accel(i, ux, uy, tx, ty, cq, sq, ax, ay, ls, sx, sy, sz, jx, jy, jz, qd, jd, inv_Li, lx, ly, lz, inv_den,
                inv_cos_tilt, swing_d, tilt_d, lxd, lzd, out)
    return status


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _tree(table, i, ux, uy, tx, ty, cq, sq, dx, dy, dz, qd, ex, ey, ez, angles, out):
    """Level TREE's stage after :func:`_velocity`: the forearm's universal-joint angles (with ``angles``), their
    rates and the cosines and sines of q, θ1, θ2 into row i of ``out``; returns what level TREE_ACCEL's stage
    reads."""
    inv_Li = table[i, INV_FOREARM]
    du, dt, dzz = (dx * ux + dy * uy) * inv_Li, (dx * tx + dy * ty) * inv_Li, dz * inv_Li
    lx, ly, lz = cq * du - sq * dzz, dt, sq * du + cq * dzz  # forearm direction in the arm frame
    sin_tilt = ly if -1.0 <= ly <= 1.0 else (-1.0 if ly < -1.0 else 1.0)
    den = lx * lx + lz * lz
    cos_tilt = math.sqrt(den)  # |l| = 1: cos θ2 = √(lx² + lz²)
    inv_cos_tilt = 1.0 / cos_tilt
    inv_den = inv_cos_tilt * inv_cos_tilt
    swing_d, tilt_d, lxd, lzd = _rates(cq, sq, ux, uy, tx, ty, lx, lz, inv_den, inv_cos_tilt, inv_Li, qd, ex, ey,
                                       ez)
    if angles:
        out[i, SWING], out[i, TILT] = math.atan2(-lx, -lz), math.asin(sin_tilt)
    out[i, SWING_D], out[i, TILT_D] = swing_d, tilt_d
    out[i, Q_CS], out[i, Q_CS + 1] = cq, sq
    out[i, SWING_CS], out[i, SWING_CS + 1] = -lz * inv_cos_tilt, -lx * inv_cos_tilt
    out[i, TILT_CS], out[i, TILT_CS + 1] = cos_tilt, sin_tilt
    return inv_Li, lx, lz, inv_den, inv_cos_tilt, swing_d, tilt_d, lxd, lzd, ly


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _tree_accel(i, ux, uy, tx, ty, cq, sq, ax, ay, ls, sx, sy, sz, jx, jy, jz, qd, jd, inv_Li, lx, ly, lz, inv_den,
                inv_cos_tilt, swing_d, tilt_d, lxd, lzd, out):
    """Level TREE_ACCEL's stage after :func:`_tree`: the rows of ∂θ/∂x and θ̈ at ẍ = 0 into row i of ``out``."""
    # rows of ∂θ/∂x: the rates for ẋ = e_x, e_y, e_z (q̇ = Jm row, ḋ = e − s·q̇)
    for col in range(3):
        jc = jx if col == 0 else (jy if col == 1 else jz)
        wx = (1.0 if col == 0 else 0.0) - sx * jc
        wy = (1.0 if col == 1 else 0.0) - sy * jc
        wz = (1.0 if col == 2 else 0.0) - sz * jc
        s1, s2, _, _ = _rates(cq, sq, ux, uy, tx, ty, lx, lz, inv_den, inv_cos_tilt, inv_Li, jc, wx, wy, wz)
        out[i, SWING_S + col] = s1
        out[i, TILT_S + col] = s2
    # θ̈ at ẍ = 0: d̈ = (B − A)·q̇² − s·(J̇m·ẋ), then l̈ in the arm frame (see the module docstring)
    qd2 = qd * qd
    fx, fy, fz = (ax * qd2 - sx * jd) * inv_Li, (ay * qd2 - sy * jd) * inv_Li, (-ls * qd2 - sz * jd) * inv_Li
    fu, ft = fx * ux + fy * uy, fx * tx + fy * ty
    lxdd = cq * fu - sq * fz - 2.0 * qd * lzd + qd2 * lx - jd * lz
    lydd = ft
    lzdd = sq * fu + cq * fz + 2.0 * qd * lxd + qd2 * lz + jd * lx
    out[i, SWING_A0] = (lz * lxdd - lx * lzdd) * inv_den - swing_d * 2.0 * (lx * lxd + lz * lzd) * inv_den
    out[i, TILT_A0] = (lydd + ly * tilt_d * tilt_d) * inv_cos_tilt


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _leg_jacobian(table, i, x0, x1, x2, out):
    """:func:`leg` at level JACOBIAN."""
    status, ux, uy, _, _, cq, sq, px, py, pz, lc, ls, dz = _triangle(table, i, x0, x1, x2)
    out[i, HEIGHT] = dz
    out[i, Q] = math.atan2(sq, cq)
    status, ds, _, _, _, _, _, _, _, _, jx, jy, jz = _jacobian(status, table[i, SERIAL_LIMIT], ux, uy, px, py, lc, ls,
                                                               dz)
    out[i, TRANSMISSION] = abs(ds) * table[i, INV_ARM_FOREARM]
    out[i, JX], out[i, JY], out[i, JZ] = jx, jy, jz
    return status


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _leg_tree_trig(table, i, x0, x1, x2, v0, v1, v2, out):
    """:func:`leg` at level TREE_TRIG (TREE_ACCEL's quantities without the angles)."""
    status, ux, uy, tx, ty, cq, sq, px, py, pz, lc, ls, dz = _triangle(table, i, x0, x1, x2)
    out[i, HEIGHT] = dz
    status, ds, ax, ay, dx, dy, sx, sy, sz, inv_ds, jx, jy, jz = _jacobian(status, table[i, SERIAL_LIMIT], ux, uy,
                                                                           px, py, lc, ls, dz)
    out[i, TRANSMISSION] = abs(ds) * table[i, INV_ARM_FOREARM]
    out[i, JX], out[i, JY], out[i, JZ] = jx, jy, jz
    qd, ex, ey, ez, jd = _velocity(v0, v1, v2, ax, ay, dx, dy, dz, ls, sx, sy, sz, inv_ds, jx, jy, jz)
    out[i, QD], out[i, JD] = qd, jd
    inv_Li, lx, lz, inv_den, inv_cos_tilt, swing_d, tilt_d, lxd, lzd, ly = _tree(
        table, i, ux, uy, tx, ty, cq, sq, dx, dy, dz, qd, ex, ey, ez, False, out)
    _tree_accel(i, ux, uy, tx, ty, cq, sq, ax, ay, ls, sx, sy, sz, jx, jy, jz, qd, jd, inv_Li, lx, ly, lz, inv_den,
                inv_cos_tilt, swing_d, tilt_d, lxd, lzd, out)
    return status


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _leg_ik(table, i, x0, x1, x2, out):
    """:func:`leg` at level IK."""
    status, _, _, _, _, cq, sq, _, _, _, _, _, dz = _triangle(table, i, x0, x1, x2)
    out[i, HEIGHT] = dz
    out[i, Q] = math.atan2(sq, cq)
    return status


@njit(cache=True, error_model="numpy", _nrt=False, forceinline=True)
def _leg_rates(table, i, x0, x1, x2, v0, v1, v2, angle, out):
    """:func:`leg` at level VELOCITY, or RATES without ``angle``."""
    status, ux, uy, _, _, cq, sq, px, py, pz, lc, ls, dz = _triangle(table, i, x0, x1, x2)
    out[i, HEIGHT] = dz
    if angle:
        out[i, Q] = math.atan2(sq, cq)
    status, ds, ax, ay, dx, dy, sx, sy, sz, inv_ds, jx, jy, jz = _jacobian(status, table[i, SERIAL_LIMIT], ux, uy,
                                                                           px, py, lc, ls, dz)
    out[i, TRANSMISSION] = abs(ds) * table[i, INV_ARM_FOREARM]
    out[i, JX], out[i, JY], out[i, JZ] = jx, jy, jz
    qd, _, _, _, jd = _velocity(v0, v1, v2, ax, ay, dx, dy, dz, ls, sx, sy, sz, inv_ds, jx, jy, jz)
    out[i, QD], out[i, JD] = qd, jd
    return status
