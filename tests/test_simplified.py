import numpy as np
import pytest
from conftest import workspace_points

import r4pin
from r4pin import SimplifiedModel


def spec_forward_dynamics(x, xdot, tau, p, itot):
    """Eq. (1)/(7) evaluated from scratch, leg by leg, with FD Jacobians (a second algorithm)."""
    h = 1e-6

    def ik(y):
        return r4pin.inverse_kinematics(y, p)

    jm = np.column_stack([(ik(x + h * e) - ik(x - h * e)) / (2 * h) for e in np.eye(3)])
    jdxd = (ik(x + h * xdot) - 2 * ik(x) + ik(x - h * xdot)) / h**2  # d²/ds² q(x + s·ẋ) = ẋᵀ∇²q ẋ
    m = p.mtot * np.eye(3) + itot * jm.T @ jm
    return np.linalg.solve(m, jm.T @ (tau - itot * jdxd))


def test_forward_dynamics_is_eq_7(params, rng):
    model = SimplifiedModel(params)
    for x in workspace_points(rng, 20):
        xdot = rng.normal(0, 2, 3)
        tau = rng.normal(0, 20, 4)
        np.testing.assert_allclose(model.forward_dynamics(x, xdot, tau),
                                   spec_forward_dynamics(x, xdot, tau, params, 0.012), rtol=2e-4, atol=1e-2)


@pytest.mark.parametrize("itot", [r4pin.PAPER_ITOT, 0.0093])
def test_inverse_then_forward_is_identity(params, rng, itot):
    model = SimplifiedModel(params, itot=itot)
    x = workspace_points(rng, 200)
    xdot = rng.normal(0, 3, (200, 3))
    xddot = rng.normal(0, 200, (200, 3))
    tau = model.inverse_dynamics(x, xdot, xddot)
    np.testing.assert_allclose(model.forward_dynamics(x, xdot, tau), xddot, rtol=1e-10, atol=1e-9)


def test_mass_matrix_is_symmetric_positive_and_the_papers(params):
    model = SimplifiedModel(params)
    m = model.mass_matrix(params.home)
    np.testing.assert_allclose(m, m.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(m) > params.mtot - 1e-12)
    assert model.itot == 0.012 and model.mtot == pytest.approx(0.33)
    assert SimplifiedModel(params, itot=params.itot_table2).itot == pytest.approx(0.0093)


def test_energy_is_conserved_without_torque(params):
    """Eq. (7) is the Euler–Lagrange equation of T = ½Mtot|ẋ|² + ½Itot|Jm·ẋ|²: with Γ = 0, T is constant."""
    model = SimplifiedModel(params)
    x, v = np.array([0.05, -0.02, -0.55]), np.array([0.8, 0.5, -0.3])

    def energy(x, v):
        return 0.5 * v @ model.mass_matrix(x) @ v

    e0, dt = energy(x, v), 1e-4
    zero = np.zeros(4)
    for _ in range(1000):  # 0.1 s, RK4
        k1x, k1v = v, model.forward_dynamics(x, v, zero)
        k2x, k2v = v + 0.5 * dt * k1v, model.forward_dynamics(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v, zero)
        k3x, k3v = v + 0.5 * dt * k2v, model.forward_dynamics(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, zero)
        k4x, k4v = v + dt * k3v, model.forward_dynamics(x + dt * k3x, v + dt * k3v, zero)
        x = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    assert abs(energy(x, v) - e0) / e0 < 1e-9


def test_internal_preload_changes_nothing(params, rng):
    model = SimplifiedModel(params)
    x, xdot, tau = np.array([0.1, 0.1, -0.52]), np.array([1.0, 0, 0]), rng.normal(0, 10, 4)
    n = r4pin.null_space(r4pin.inverse_jacobian(x, params))
    np.testing.assert_allclose(model.forward_dynamics(x, xdot, tau + 30 * n), model.forward_dynamics(x, xdot, tau),
                               atol=1e-10)


def test_invalid_model_arguments(params):
    with pytest.raises(r4pin.InvalidParameterError, match="itot"):
        SimplifiedModel(params, itot=-1)
    with pytest.raises(r4pin.InvalidInputError, match="tau"):
        SimplifiedModel(params).forward_dynamics(params.home, [0, 0, 0], [1, 2, 3])
    with pytest.raises(r4pin.InvalidInputError, match="finite"):
        SimplifiedModel(params).forward_dynamics(params.home, [0, np.nan, 0], [1, 2, 3, 4])
