"""A readable NumPy reference of one R4 leg, written from the model's definitions (docs/model.md §1).

Independent of r4pin's kernels: rotation matrices and vectors instead of the
kernels' scalar triangle, so that tests can hold the compiled leg maths to it
with tolerances from an error bound.
"""

import math

import numpy as np

Z = np.array([0.0, 0.0, 1.0])


def frames(p, i):
    """u_i, t_i, shoulder A_i, arm length li, forearm length Li, plate offset rtp·u_i."""
    a = i * math.pi / 2
    u = np.array([math.cos(a), math.sin(a), 0.0])
    t = np.cross(Z, u)
    shoulder = p.base_radius * u + np.array(p.leg_shoulder_errors[i])
    return u, t, shoulder, p.arm_length + p.leg_arm_length_errors[i], p.forearm_length, p.plate_radius * u


def ik(p, i, x):
    """Elbow-out root of |C − B(q)| = L: with w = C − A, (w·u)·cos q − (w·z)·sin q = K."""
    u, _, a_i, li, Li, off = frames(p, i)
    w = np.asarray(x) + off - a_i
    k = (w @ w + li * li - Li * Li) / (2 * li)
    phi = math.atan2(w[2], w @ u)
    return -phi - math.acos(k / math.hypot(w @ u, w[2]))


def elbow(p, i, q):
    u, _, a_i, li, _, _ = frames(p, i)
    return a_i + li * (math.cos(q) * u - math.sin(q) * Z)


def jacobian_row(p, i, x):
    """∂q/∂x from differentiating |C − B|² = L²: (C − B)ᵀ / ((C − B)·∂B/∂q)."""
    u, _, _, li, _, off = frames(p, i)
    q = ik(p, i, x)
    d = np.asarray(x) + off - elbow(p, i, q)
    s = li * (-math.sin(q) * u - math.cos(q) * Z)
    return d / (d @ s)


def arm_rotation(p, i, q):
    """R = Rz(α_i)·Ry(q): the arm frame in the base frame."""
    a = i * math.pi / 2
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    ry = np.array([[math.cos(q), 0, math.sin(q)], [0, 1, 0], [-math.sin(q), 0, math.cos(q)]])
    return rz @ ry


def forearm_angles(p, i, x):
    """(swing, tilt): the forearm direction in the arm frame is Ry(swing)·Rx(tilt)·(0, 0, −1)."""
    q = ik(p, i, x)
    d = np.asarray(x) + frames(p, i)[5] - elbow(p, i, q)
    lx, ly, lz = arm_rotation(p, i, q).T @ (d / np.linalg.norm(d))
    return math.atan2(-lx, -lz), math.asin(ly)


def direction_from_angles(swing, tilt):
    ry = np.array([[math.cos(swing), 0, math.sin(swing)], [0, 1, 0], [-math.sin(swing), 0, math.cos(swing)]])
    rx = np.array([[1, 0, 0], [0, math.cos(tilt), -math.sin(tilt)], [0, math.sin(tilt), math.cos(tilt)]])
    return ry @ rx @ np.array([0.0, 0.0, -1.0])
