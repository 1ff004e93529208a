import math

import numpy as np
import pytest
from conftest import workspace_points

import r4pin
from r4pin import InvalidInputError, SingularityError, UnreachableError


def spec_leg_frames(i):
    """u_i, t_i from docs/model.md §1, written out independently of the library."""
    a = i * math.pi / 2
    u = np.array([math.cos(a), math.sin(a), 0.0])
    t = np.array([-math.sin(a), math.cos(a), 0.0])  # ẑ × u
    return u, t


def spec_closure_residuals(x, q, p):
    """|C_i − B_i| − Li for each leg, straight from the formulas of docs/model.md §1."""
    out = []
    for i in range(4):
        u, _ = spec_leg_frames(i)
        a_i = p.base_radius * u
        b_i = a_i + p.arm_length * (math.cos(q[i]) * u - math.sin(q[i]) * np.array([0, 0, 1.0]))
        c_i = np.asarray(x) + p.plate_radius * u
        out.append(np.linalg.norm(c_i - b_i) - p.forearm_length)
    return np.array(out)


def test_shoulders_and_axes_are_the_spec_frames(params):
    g = r4pin.leg_geometry(params)
    for i in range(4):
        u, t = spec_leg_frames(i)
        np.testing.assert_allclose(g.u[i], u, atol=1e-16)
        np.testing.assert_allclose(g.t[i], t, atol=1e-16)
        np.testing.assert_allclose(g.shoulders[i], 0.135 * u, atol=1e-16)


def test_home_angles(params):
    q = r4pin.inverse_kinematics(params.home, params)
    np.testing.assert_allclose(q, 0.467, atol=1e-3)
    assert np.ptp(q) < 1e-14
    np.testing.assert_allclose(spec_closure_residuals(params.home, q, params), 0, atol=1e-15)


def test_ik_closes_every_loop_elbow_out(params, rng):
    x = workspace_points(rng, 500)
    q = r4pin.inverse_kinematics(x, params)
    for xi, qi in zip(x, q, strict=True):
        np.testing.assert_allclose(spec_closure_residuals(xi, qi, params), 0, atol=1e-14)
    # one working mode everywhere: the elbow bends the same way as at home (elbows outward),
    # i.e. the sign of t_i·((B_i − A_i) × (C_i − B_i)) never changes
    g = r4pin.leg_geometry(params)

    def bend(x, q):
        b = r4pin.elbow_positions(q, params)
        c = x[..., None, :] + g.plate_offsets
        return np.einsum("...ij,ij->...i", np.cross(b - g.shoulders, c - b), g.t)

    home = np.array(params.home)
    sign = np.sign(bend(home, r4pin.inverse_kinematics(home, params)))
    assert np.all(sign == sign[0])
    assert np.all(np.sign(bend(x, q)) == sign)
    # and the other root of the closure (the elbow-in mode) bends the other way
    q_in = q.copy()
    a_i = np.einsum("nij,ij->ni", x[:, None, :] + g.plate_offsets - g.shoulders, g.u)
    c_i = x[:, None, 2] * np.ones(4)
    q_in = 2 * (-np.arctan2(c_i, a_i)) - q  # reflection of the root about −φ
    np.testing.assert_allclose(
        [spec_closure_residuals(xi, qi, params) for xi, qi in zip(x[:20], q_in[:20], strict=True)], 0, atol=1e-13)
    assert np.all(np.sign(bend(x, q_in)) == -sign)


def test_ik_fk_round_trip(params, rng):
    x = workspace_points(rng, 2000)
    q = r4pin.inverse_kinematics(x, params)
    sol = r4pin.solve_forward_kinematics(q, params)
    err = np.linalg.norm(sol.x - x, axis=1)
    assert err.max() < 1e-10
    assert np.abs(sol.residual).max() < 1e-12
    # FK∘IK in joint space too
    np.testing.assert_allclose(r4pin.inverse_kinematics(sol.x, params), q, atol=1e-10)


def test_batch_equals_pointwise(params, rng):
    x = workspace_points(rng, 12).reshape(3, 4, 3)
    q = r4pin.inverse_kinematics(x, params)
    jm = r4pin.inverse_jacobian(x, params)
    assert q.shape == (3, 4, 4) and jm.shape == (3, 4, 4, 3)
    for idx in np.ndindex(3, 4):
        np.testing.assert_array_equal(q[idx], r4pin.inverse_kinematics(x[idx], params))
        np.testing.assert_allclose(jm[idx], r4pin.inverse_jacobian(x[idx], params), rtol=1e-14)


def test_inverse_jacobian_matches_finite_differences(params, rng):
    h = 1e-6
    for x in workspace_points(rng, 50):
        jm = r4pin.inverse_jacobian(x, params)
        fd = np.empty((4, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            fd[:, k] = (r4pin.inverse_kinematics(x + e, params) - r4pin.inverse_kinematics(x - e, params)) / (2 * h)
        np.testing.assert_allclose(jm, fd, rtol=1e-6, atol=1e-6 * np.abs(jm).max())


def test_jdot_xdot_matches_finite_differences(params, rng):
    h = 1e-6
    for x in workspace_points(rng, 50):
        xdot = rng.normal(0, 3.0, 3)
        jdxd = r4pin.inverse_jacobian_derivative_times_velocity(x, xdot, params)
        # d/dt Jm(x(t)) along x(t) = x + t·xdot, applied to xdot
        fd = (r4pin.inverse_jacobian(x + h * xdot, params) - r4pin.inverse_jacobian(x - h * xdot, params)) / (2 * h)
        np.testing.assert_allclose(jdxd, fd @ xdot, rtol=1e-6, atol=1e-6 * np.abs(jdxd).max())


def test_joint_acceleration_along_a_curve(params):
    """q̈ = Jm·ẍ + J̇m·ẋ against the second difference of IK along a path."""
    def path(t):
        return np.array([0.1 * math.sin(7 * t), 0.08 * math.cos(5 * t), -0.55 + 0.03 * math.sin(3 * t)])

    t0, h = 0.37, 1e-4
    x = path(t0)
    xdot = (path(t0 + h) - path(t0 - h)) / (2 * h)
    xddot = (path(t0 + h) - 2 * x + path(t0 - h)) / h**2
    ik = [r4pin.inverse_kinematics(path(t0 + k * h), params) for k in (-1, 0, 1)]
    qddot_fd = (ik[2] - 2 * ik[1] + ik[0]) / h**2
    qddot = r4pin.inverse_jacobian(x, params) @ xddot + r4pin.inverse_jacobian_derivative_times_velocity(
        x, xdot, params)
    np.testing.assert_allclose(qddot, qddot_fd, rtol=1e-5, atol=1e-5)


def test_pseudo_inverse_and_null_space(params, rng):
    x = workspace_points(rng, 100)
    jm = r4pin.inverse_jacobian(x, params)
    h = r4pin.pseudo_inverse(jm)
    np.testing.assert_allclose(h @ jm, np.broadcast_to(np.eye(3), (100, 3, 3)), atol=1e-12)
    np.testing.assert_allclose(h, np.linalg.pinv(jm), atol=1e-12)  # a second algorithm (SVD)
    n = r4pin.null_space(jm)
    np.testing.assert_allclose(np.einsum("nij,ni->nj", jm, n), 0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1, atol=1e-12)
    assert np.all(n[:, 0] > 0)
    # at home, opposite legs pull together: (1, -1, 1, -1)/2
    np.testing.assert_allclose(r4pin.null_space(r4pin.inverse_jacobian(params.home, params)),
                               [0.5, -0.5, 0.5, -0.5], atol=1e-12)


def test_fk_with_inconsistent_encoders_is_least_squares(params, rng):
    x = np.array([0.05, -0.12, -0.53])
    q = r4pin.inverse_kinematics(x, params) + np.array([2e-4, -1e-4, 0.0, 3e-4])
    sol = r4pin.solve_forward_kinematics(q, params)
    assert np.abs(sol.residual).max() > 1e-6  # the four closures cannot all hold
    assert sol.rms_residual > 1e-6
    np.testing.assert_allclose(spec_closure_residuals(sol.x, q, params), sol.residual, atol=1e-15)

    def cost(p):
        return float(np.sum(spec_closure_residuals(p, q, params) ** 2))

    # any nearby point is worse: the returned point is the least-squares one
    c0 = cost(sol.x)
    for d in rng.normal(size=(50, 3)):
        d *= 1e-5 / np.linalg.norm(d)
        assert cost(sol.x + d) > c0
    # and it lies within the encoder error of the true point
    assert np.linalg.norm(sol.x - x) < 1e-4


def _distance_to_elbow_circle(x, leg, p, n=200_000):
    """Brute force: distances from C_leg to densely sampled elbow positions (min, max)."""
    u, _ = spec_leg_frames(leg)
    q = np.linspace(-np.pi, np.pi, n)
    b = p.base_radius * u + p.arm_length * (np.cos(q)[:, None] * u - np.sin(q)[:, None] * np.array([0, 0, 1.0]))
    d = np.linalg.norm(np.asarray(x) + p.plate_radius * u - b, axis=1)
    return d.min(), d.max()


@pytest.mark.parametrize("x", [[0.0, -0.6, -0.5], [0.45, 0.2, -0.6], [0.1, 0.0, -0.95]])
def test_unreachable_point_names_leg_and_shortfall(params, x):
    with pytest.raises(UnreachableError) as info:
        r4pin.inverse_kinematics(x, params)
    err = info.value
    misses = [_distance_to_elbow_circle(x, i, params)[0] - params.forearm_length for i in range(4)]
    assert err.leg == int(np.argmax(misses))  # the worst leg is named
    assert err.shortfall == pytest.approx(max(misses), abs=1e-6)
    assert f"leg {err.leg}" in str(err) and f"{err.shortfall * 1e3:.2f} mm" in str(err)


def test_too_close_and_batched_unreachable(params):
    with pytest.raises(UnreachableError, match="too close") as info:
        r4pin.inverse_kinematics([0.0, 0.0, -0.05], params)
    d_max = _distance_to_elbow_circle([0.0, 0.0, -0.05], info.value.leg, params)[1]
    assert info.value.shortfall == pytest.approx(d_max - params.forearm_length, abs=1e-6)
    with pytest.raises(UnreachableError, match=r"sample \(1,\)"):
        r4pin.inverse_kinematics([params.home, [0.0, -0.6, -0.5]], params)


def _workspace_boundary(params, direction):
    """The point where the workspace ends along a ray from home (bisection, 1e-13 m inside)."""
    home, d = np.array(params.home), np.asarray(direction, float) / np.linalg.norm(direction)
    lo, hi = 0.0, 1.0
    while hi - lo > 1e-13:
        mid = 0.5 * (lo + hi)
        try:
            r4pin.inverse_kinematics(home + mid * d, params)
            lo = mid
        except UnreachableError:
            hi = mid
    return home + lo * d


@pytest.mark.parametrize("direction", [(1, 0, 0), (1, 1, 0.2), (0, 0, -1), (0.3, -1, 0.5)])
def test_singular_configuration_is_refused(params, direction):
    # at the edge of the workspace one leg is fully stretched or folded: serial singularity
    x = _workspace_boundary(params, direction)
    r4pin.inverse_kinematics(x, params)  # reachable...
    with pytest.raises(SingularityError) as info:
        r4pin.inverse_jacobian(x, params)  # ...but the joint rates are unbounded
    assert info.value.kind == "serial" and info.value.measure < 1e-3
    with pytest.raises(SingularityError):
        r4pin.inverse_jacobian_derivative_times_velocity(x, [0.1, 0, 0], params)
    # a millimetre inside, the Jacobian exists again
    home = np.array(params.home)
    r4pin.inverse_jacobian(x + 1e-3 * (home - x) / np.linalg.norm(home - x), params)


def test_parallel_singularity_is_refused():
    jm = np.array([[1.0, 0, 0], [0, 1, 0], [1, 1, 0], [2, 0, 0]])  # no z: rank 2
    for f in (r4pin.pseudo_inverse, r4pin.null_space):
        with pytest.raises(SingularityError) as info:
            f(jm)
        assert info.value.kind == "parallel"


@pytest.mark.parametrize("bad", [[0.0, np.nan, -0.5], [np.inf, 0, -0.5], [0.0, 0.0], "home", [[0, 0, -0.5, 1]]])
def test_bad_input_raises_clear_errors(params, bad):
    with pytest.raises(InvalidInputError):
        r4pin.inverse_kinematics(bad, params)
    with pytest.raises(InvalidInputError):
        r4pin.inverse_jacobian(bad, params)


def test_bad_joint_input(params):
    with pytest.raises(InvalidInputError, match=r"shape \(4,\)"):
        r4pin.forward_kinematics([0.4, 0.4, 0.4], params)
    with pytest.raises(InvalidInputError, match="finite"):
        r4pin.forward_kinematics([0.4, np.nan, 0.4, 0.4], params)
    with pytest.raises(InvalidInputError, match="leading shape"):
        r4pin.inverse_jacobian_derivative_times_velocity(np.zeros((2, 3)) + params.home, np.zeros((3, 3)), params)


def test_every_error_is_an_r4error():
    for cls in (InvalidInputError, UnreachableError, SingularityError, r4pin.InvalidParameterError,
                r4pin.ModelFileError):
        assert issubclass(cls, r4pin.R4Error)


def test_leg_errors_make_nominal_fk_inconsistent(params):
    """A plant with geometric errors, read through the nominal model, gives inconsistent encoders."""
    real = params.replace(leg_arm_length_errors=(5e-4, 0.0, -3e-4, 0.0))
    x = np.array([0.02, 0.03, -0.55])
    q_real = r4pin.inverse_kinematics(x, real)
    np.testing.assert_allclose(r4pin.solve_forward_kinematics(q_real, real).residual, 0, atol=1e-13)
    sol = r4pin.solve_forward_kinematics(q_real, params.nominal())
    assert np.abs(sol.residual).max() > 1e-6  # 0.5 mm of arm error: µm-level disagreement
