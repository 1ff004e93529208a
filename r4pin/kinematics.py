"""Closed-form kinematics of the R4 (docs/model.md §1).

Frames: base frame at the centre of the actuator circle, z up, the plate
below (z < 0). Leg i stands at azimuth α_i = i·π/2 with radial unit vector
u_i = (cos α_i, sin α_i, 0) and actuator axis t_i = ẑ × u_i.

- shoulder A_i = rb·u_i (+ the leg's shoulder error, if any)
- elbow    B_i = A_i + li·(cos q_i·u_i − sin q_i·ẑ)  (q_i > 0 turns the arm down)
- plate attachment C_i = x + rtp·u_i
- loop closure |C_i − B_i| = Li

Differentiating the closure gives the inverse Jacobian Jm (q̇ = Jm·ẋ, paper
eq. 2) and the velocity product J̇m·ẋ (q̈ = Jm·ẍ + J̇m·ẋ). H = Jm⁺ (eq. 3).

Every function accepts a single point (shape (3,) or (4,)) or a batch with
any leading shape (..., 3) / (..., 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ._validate import as_points, same_batch
from .errors import SingularityError, UnreachableError
from .params import N_LEGS, R4Params

__all__ = [
    "LegGeometry",
    "leg_geometry",
    "inverse_kinematics",
    "forward_kinematics",
    "solve_forward_kinematics",
    "ForwardKinematicsSolution",
    "inverse_jacobian",
    "inverse_jacobian_derivative_times_velocity",
    "pseudo_inverse",
    "elbow_positions",
    "null_space",
    "SERIAL_SINGULARITY_TOLERANCE",
    "PARALLEL_SINGULARITY_TOLERANCE",
]

#: A leg is serially singular when |sin| of the angle between its forearm and
#: its elbow's direction of motion falls below this: its joint rate per unit
#: plate velocity then exceeds 1/(tolerance·li) = 5000 rad/m.
SERIAL_SINGULARITY_TOLERANCE = 1e-3

#: Jm is parallel-singular when its smallest singular value over its largest
#: falls below this (the plate loses stiffness in one direction).
PARALLEL_SINGULARITY_TOLERANCE = 1e-6

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class LegGeometry:
    """Per-leg geometric quantities, stacked over the four legs.

    Attributes (all in the base frame):
        u: (4, 3) radial unit vectors u_i.
        t: (4, 3) actuator axes t_i = ẑ × u_i.
        shoulders: (4, 3) shoulder points A_i [m].
        arm_lengths: (4,) li [m].
        forearm_lengths: (4,) Li [m].
        plate_offsets: (4, 3) rtp·u_i, attachment points relative to x [m].
    """

    u: np.ndarray
    t: np.ndarray
    shoulders: np.ndarray
    arm_lengths: np.ndarray
    forearm_lengths: np.ndarray
    plate_offsets: np.ndarray


@lru_cache(maxsize=64)
def leg_geometry(params: R4Params) -> LegGeometry:
    """The per-leg arrays of ``params`` (cached; arrays are read-only)."""
    alpha = np.array(params.leg_azimuths)
    u = np.stack([np.cos(alpha), np.sin(alpha), np.zeros(N_LEGS)], axis=1)
    t = np.cross(_Z, u)
    shoulders = params.base_radius * u + np.array(params.leg_shoulder_errors, dtype=float)
    arms = params.arm_length + np.array(params.leg_arm_length_errors, dtype=float)
    forearms = np.full(N_LEGS, params.forearm_length)
    plate = params.plate_radius * u
    geo = LegGeometry(u, t, shoulders, arms, forearms, plate)
    for a in (u, t, shoulders, arms, forearms, plate):
        a.setflags(write=False)
    return geo


def _fmt(x: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in np.ravel(x)) + ")"


def inverse_kinematics(x, params: R4Params) -> np.ndarray:
    """Joint angles q [rad], shape (..., 4), that put the plate centre at x [m].

    Closed form per leg, elbow-out root (q ≈ 0.467 rad for all legs at the
    home position). With p = x + rtp·u_i − A_i and its components a = p·u_i,
    c = p·ẑ, the closure reads a·cos q − c·sin q = K with
    K = (|p|² + li² − Li²)/(2·li), so q = −atan2(c, a) − acos(K/√(a² + c²)).

    Raises:
        UnreachableError: a leg cannot reach x (names the leg and the shortfall).
        InvalidInputError: x is not finite or not of shape (..., 3).
    """
    x = as_points(x, 3, "x")
    g = leg_geometry(params)
    p = x[..., None, :] + g.plate_offsets - g.shoulders  # (..., 4, 3)
    a = np.einsum("...ij,ij->...i", p, g.u)
    b = np.einsum("...ij,ij->...i", p, g.t)
    c = p[..., 2]
    li, Li = g.arm_lengths, g.forearm_lengths
    R = np.sqrt(a * a + c * c)
    K = (a * a + b * b + c * c + li * li - Li * Li) / (2.0 * li)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = K / R
    bad = ~(np.abs(ratio) <= 1.0)
    if np.any(bad):
        # first bad sample; within it, the leg that misses by the most
        sample = tuple(int(i) for i in np.argwhere(np.any(bad, axis=-1))[0]) if bad.ndim > 1 else ()
        a_s, b_s, c_s = a[sample], b[sample], c[sample]
        radial = np.hypot(a_s, c_s)
        d_min = np.hypot(b_s, radial - li)  # nearest and farthest points of the elbow circle
        d_max = np.hypot(b_s, radial + li)
        miss = np.where(bad[sample], np.maximum(d_min - Li, Li - d_max), -np.inf)
        leg = int(np.argmax(miss))
        d_min, d_max = d_min[leg], d_max[leg]
        where = f" (sample {sample})" if sample else ""
        xs = x[sample] if sample else x
        if d_min > Li[leg]:
            short = d_min - Li[leg]
            msg = (
                f"leg {leg} cannot reach x = {_fmt(xs)} m{where}: the attachment point is "
                f"{d_min:.4f} m from the nearest elbow position, {short * 1e3:.2f} mm more than "
                f"the forearm length {Li[leg]:.4f} m"
            )
        else:
            short = d_max - Li[leg]
            msg = (
                f"leg {leg} cannot reach x = {_fmt(xs)} m{where}: the attachment point is at most "
                f"{d_max:.4f} m from the elbow circle, {-short * 1e3:.2f} mm less than the "
                f"forearm length {Li[leg]:.4f} m (too close to the base)"
            )
        raise UnreachableError(msg, leg=leg, shortfall=float(short))
    q = -np.arctan2(c, a) - np.arccos(ratio)
    return (q + np.pi) % (2.0 * np.pi) - np.pi


def elbow_positions(q, params: R4Params) -> np.ndarray:
    """Elbow points B_i [m], shape (..., 4, 3), for joint angles q (..., 4)."""
    q = as_points(q, N_LEGS, "q")
    g = leg_geometry(params)
    li = g.arm_lengths[:, None]
    return g.shoulders + li * (np.cos(q)[..., None] * g.u - np.sin(q)[..., None] * _Z)


def _legs(x: np.ndarray, q: np.ndarray, g: LegGeometry):
    """Forearm vectors d = C − B and elbow velocity directions s = ∂B/∂q."""
    cq, sq = np.cos(q)[..., None], np.sin(q)[..., None]
    li = g.arm_lengths[:, None]
    arm = li * (cq * g.u - sq * _Z)  # B − A
    d = x[..., None, :] + g.plate_offsets - g.shoulders - arm
    s = li * (-sq * g.u - cq * _Z)
    return d, s, arm


def _check_serial(ds: np.ndarray, g: LegGeometry) -> None:
    measure = np.abs(ds) / (g.forearm_lengths * g.arm_lengths)
    if np.any(measure < SERIAL_SINGULARITY_TOLERANCE):
        idx = np.argwhere(measure < SERIAL_SINGULARITY_TOLERANCE)[0]
        leg = int(idx[-1])
        m = float(measure[tuple(idx)])
        raise SingularityError(
            f"leg {leg} is serially singular (arm and forearm aligned): sin of the transmission "
            f"angle {m:.2e} < {SERIAL_SINGULARITY_TOLERANCE:.0e}",
            kind="serial",
            measure=m,
        )


def inverse_jacobian(x, params: R4Params, q=None) -> np.ndarray:
    """Inverse Jacobian Jm (..., 4, 3) at plate position x [m]: q̇ = Jm·ẋ (eq. 2).

    Row i is (C_i − B_i)ᵀ / ((C_i − B_i)·∂B_i/∂q_i). ``q`` may be passed if
    already known (it must be IK(x)).

    Raises:
        SingularityError: a leg is serially singular, or Jm has lost rank.
    """
    x = as_points(x, 3, "x")
    g = leg_geometry(params)
    q = inverse_kinematics(x, params) if q is None else as_points(q, N_LEGS, "q")
    d, s, _ = _legs(x, q, g)
    ds = np.einsum("...ij,...ij->...i", d, s)
    _check_serial(ds, g)
    jm = d / ds[..., None]
    _check_parallel(jm)
    return jm


def _check_parallel(jm: np.ndarray) -> None:
    # σ_min/σ_max of Jm from the eigenvalues of JmᵀJm (half the cost of a batched SVD; the
    # same ratio to ~1e-14, far inside the tolerance)
    lam = np.linalg.eigvalsh(np.matmul(np.swapaxes(jm, -1, -2), jm))
    ratio = np.sqrt(np.maximum(lam[..., 0], 0.0) / lam[..., -1])
    if np.any(ratio < PARALLEL_SINGULARITY_TOLERANCE):
        m = float(np.min(ratio))
        raise SingularityError(
            f"inverse Jacobian lost rank (parallel singularity): σ_min/σ_max = {m:.2e} "
            f"< {PARALLEL_SINGULARITY_TOLERANCE:.0e}",
            kind="parallel",
            measure=m,
        )


def inverse_jacobian_derivative_times_velocity(x, xdot, params: R4Params, q=None) -> np.ndarray:
    """J̇m·ẋ [rad/s²], shape (..., 4): the joint acceleration at ẍ = 0.

    From d = C − B, s = ∂B/∂q and ḋ = ẋ − s·q̇, differentiating the closure
    twice gives (J̇m·ẋ)_i = (|ḋ_i|² + q̇_i²·d_i·(B_i − A_i)) / (d_i·s_i).
    """
    x = as_points(x, 3, "x")
    xdot = as_points(xdot, 3, "xdot")
    same_batch(x, xdot, "x and xdot")
    g = leg_geometry(params)
    q = inverse_kinematics(x, params) if q is None else as_points(q, N_LEGS, "q")
    d, s, arm = _legs(x, q, g)
    ds = np.einsum("...ij,...ij->...i", d, s)
    _check_serial(ds, g)
    qdot = np.einsum("...ij,...j->...i", d, xdot) / ds
    ddot = xdot[..., None, :] - s * qdot[..., None]
    num = np.einsum("...ij,...ij->...i", ddot, ddot) + qdot**2 * np.einsum("...ij,...ij->...i", d, arm)
    return num / ds


def pseudo_inverse(jm) -> np.ndarray:
    """H = Jm⁺ = (Jmᵀ·Jm)⁻¹·Jmᵀ, shape (..., 3, 4) (eq. 3)."""
    jm = np.asarray(jm, dtype=float)
    jt = np.swapaxes(jm, -1, -2)
    return np.linalg.solve(jt @ jm, jt)


def null_space(jm) -> np.ndarray:
    """Unit vector n (..., 4) spanning the null space of Jmᵀ (Jmᵀ·n = 0).

    Torques along n move nothing: they load the legs against each other (an
    internal, antagonistic preload). Sign: the component of leg 0 is positive.
    """
    jm = np.asarray(jm, dtype=float)
    u, _, _ = np.linalg.svd(jm, full_matrices=True)
    n = u[..., :, -1]
    sign = np.where(n[..., :1] < 0, -1.0, 1.0)
    return n * sign


@dataclass(frozen=True)
class ForwardKinematicsSolution:
    """Least-squares forward kinematics.

    Attributes:
        x: (..., 3) plate position [m] minimising Σ r_i².
        residual: (..., 4) r_i = |x + rtp·u_i − B_i| − Li [m]; zero for
            consistent encoder readings.
        iterations: Gauss–Newton iterations used.
    """

    x: np.ndarray
    residual: np.ndarray
    iterations: int

    @property
    def rms_residual(self) -> np.ndarray:
        """Root mean square of the four closure residuals [m], shape (...)."""
        return np.sqrt(np.mean(self.residual**2, axis=-1))


def solve_forward_kinematics(
    q, params: R4Params, x0=None, tol: float = 1e-14, max_iterations: int = 50
) -> ForwardKinematicsSolution:
    """Plate position from four joint readings that need not be consistent.

    With actuation redundancy, real encoders never agree exactly (paper
    Fig. 4): the four spheres |x − D_i| = Li, D_i = B_i − rtp·u_i, have no
    common point. This returns the least-squares point (Gauss–Newton on the
    four closure residuals, lower branch: the plate below the elbows) and the
    residuals. Consistent readings give the exact point.

    Raises:
        SingularityError: the normal equations are singular at the solution.
    """
    q = as_points(q, N_LEGS, "q")
    g = leg_geometry(params)
    centres = elbow_positions(q, params) - g.plate_offsets  # D_i, (..., 4, 3)
    Li = g.forearm_lengths
    if x0 is None:
        xy = centres[..., :2].mean(axis=-2)
        rho2 = np.sum((centres[..., :2] - xy[..., None, :]) ** 2, axis=-1).mean(axis=-1)
        dz = np.sqrt(np.maximum(np.mean(Li**2) - rho2, 0.25 * np.mean(Li**2)))
        x = np.concatenate([xy, (centres[..., 2].mean(axis=-1) - dz)[..., None]], axis=-1)
    else:
        x = np.array(as_points(x0, 3, "x0"), dtype=float) * np.ones(q.shape[:-1] + (3,))
    iterations = 0
    for _ in range(max_iterations):
        iterations += 1
        diff = x[..., None, :] - centres
        dist = np.linalg.norm(diff, axis=-1)
        jac = diff / dist[..., None]  # (..., 4, 3)
        jt = np.swapaxes(jac, -1, -2)
        try:
            step = np.linalg.solve(jt @ jac, jt @ (dist - Li)[..., None])[..., 0]
        except np.linalg.LinAlgError:
            break  # singular normal equations: reported by the check below
        x = x - step
        if not np.all(np.isfinite(x)) or np.max(np.abs(step)) < tol:
            break
    # conditioning at the solution (once, not per iteration: an SVD costs more than a step)
    diff = x[..., None, :] - centres
    jac = diff / np.linalg.norm(diff, axis=-1)[..., None]
    cond = np.linalg.cond(np.swapaxes(jac, -1, -2) @ jac)
    if np.any(~np.isfinite(cond) | (cond > 1.0 / PARALLEL_SINGULARITY_TOLERANCE**2)):
        raise SingularityError(
            "forward kinematics is singular: the four forearms do not fix the plate "
            f"(condition number of the normal equations {np.max(cond):.2e})",
            kind="parallel",
            measure=float(1.0 / np.max(cond)),
        )
    diff = x[..., None, :] - centres
    r = np.linalg.norm(diff, axis=-1) - Li
    return ForwardKinematicsSolution(x=x, residual=r, iterations=iterations)


def forward_kinematics(q, params: R4Params) -> np.ndarray:
    """Plate position x [m], shape (..., 3), from joint angles q (..., 4).

    The least-squares point over all four closures; see
    :func:`solve_forward_kinematics` for the residuals.
    """
    return solve_forward_kinematics(q, params).x
