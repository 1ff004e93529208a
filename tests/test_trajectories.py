import math

import numpy as np
import pytest

from r4pin import G, InvalidParameterError, PickAndPlace, QuinticMove, Spiral

TRAJECTORIES = {
    "spiral": Spiral(),
    "quintic": QuinticMove([-0.1, 0.1, -0.55], [0.1, -0.1, -0.5], 0.07),
    "pick-and-place": PickAndPlace.paper(),
    "custom cycle": PickAndPlace([(0, 0), (0.2, 0), (0.1, 0.15)], move_time=0.1, lift=0.03, height=-0.52, cycles=3),
}


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_derivatives_match_finite_differences(name, rng):
    traj = TRAJECTORIES[name]
    t = rng.uniform(0, traj.duration, 400)
    h = 1e-6
    s, sp, sm = traj.sample(t), traj.sample(t + h), traj.sample(t - h)
    scale_v = np.abs(s.velocity).max() + 1e-12
    scale_a = np.abs(s.acceleration).max() + 1e-12
    np.testing.assert_allclose(s.velocity, (sp.position - sm.position) / (2 * h), atol=1e-6 * scale_v)
    np.testing.assert_allclose(s.acceleration, (sp.velocity - sm.velocity) / (2 * h), atol=1e-6 * scale_a)


def _boundaries(traj):
    if isinstance(traj, Spiral):
        return [traj.ramp_start, traj.ramp_start + traj.ramp_duration]
    if isinstance(traj, PickAndPlace):
        tf = traj.move_time
        return sorted(set(np.round(np.concatenate([traj.stop_times, traj.stop_times - tf / 2]), 12)))
    return [0.0, traj.duration / 2, traj.duration]


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_continuity_at_every_junction(name):
    """Left and right limits agree at every junction (ramp ends, move ends, Z apex)."""
    traj = TRAJECTORIES[name]
    eps = 1e-9
    for tb in _boundaries(traj):
        left, right = traj.sample(tb - eps), traj.sample(tb + eps)
        assert np.abs(right.position - left.position).max() < 1e-7
        assert np.abs(right.velocity - left.velocity).max() < 1e-5
        jump = np.abs(right.acceleration - left.acceleration).max()
        if isinstance(traj, Spiral):
            # Kmod = ½(1 − cos Ω(t − t0)) has k'' = Ω²/2 ≠ 0 at the ramp ends: the spiral of docs/model.md §4
            # steps its acceleration by r·Ω²/2 = 0.011 m/s² there (0.005 % of its 208 m/s² peak)
            omega = 2 * math.pi / traj.ramp_duration
            assert jump == pytest.approx(traj.radius * omega**2 / 2, rel=1e-3)
        else:
            assert jump < 1e-3


def test_spiral_shape_and_peak():
    sp = Spiral()
    center = np.array([0, 0, -0.55])
    np.testing.assert_allclose(sp.start, center)
    quiet = sp.sample(np.array([0.0, 1.0, 2.999, 18.001, 20.0]))
    np.testing.assert_allclose(quiet.position, np.broadcast_to(center, (5, 3)), atol=1e-15)
    np.testing.assert_allclose(quiet.velocity, 0, atol=1e-15)
    # radius 0.125 m at 10.5 s (Kmod with its 0.5 offset, docs/model.md §4)
    k, k1, _ = sp.modulation(10.5)
    assert k == pytest.approx(1.0) and k1 == pytest.approx(0.0, abs=1e-12)
    t = np.linspace(10.4, 10.6, 5001)
    radius = np.linalg.norm(sp.sample(t).position - center, axis=1)
    assert radius.max() == pytest.approx(0.125, rel=1e-6)
    # 0.125·(13π)² = 208.5 m/s² = 21.3 G
    assert sp.peak_acceleration_g() == pytest.approx(0.125 * (13 * math.pi) ** 2 / 9.81, rel=5e-3)
    assert sp.peak_acceleration_g() == pytest.approx(21.3, abs=0.1)
    # 6.5 revolutions per second: the direction repeats after 1/6.5 s
    d = sp.sample(np.array([10.5, 10.5 + 1 / 6.5])).position - center
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(d[1], d[0], atol=1e-12)


def test_pick_and_place_is_the_papers_cycle():
    pp = PickAndPlace.paper()
    assert pp.duration == pytest.approx(8 * 0.07)
    np.testing.assert_allclose(pp.start, [-0.1, 0.1, -0.55])
    # stop points P2, P3, P4, P1, P2, ... reached at rest
    s = pp.sample(pp.stop_times)
    expected = np.array([(0.1, -0.1), (0.1, 0.1), (-0.1, -0.1), (-0.1, 0.1)] * 2)
    np.testing.assert_allclose(s.position[:, :2], expected, atol=1e-15)
    np.testing.assert_allclose(s.position[:, 2], -0.55, atol=1e-15)
    np.testing.assert_allclose(s.velocity, 0, atol=1e-12)
    np.testing.assert_allclose(pp.stop_points[:, :2], expected)
    # 5 cm maximum height, reached at mid-move
    mid = pp.sample(pp.stop_times - 0.035)
    np.testing.assert_allclose(mid.position[:, 2], -0.50, atol=1e-15)
    z = pp.sample(np.linspace(0, pp.duration, 100_001)).position[:, 2]
    assert z.max() == pytest.approx(-0.5, abs=1e-12) and z.min() == pytest.approx(-0.55, abs=1e-12)
    # 428 cycles a minute: 60 s / (0.07 s · 2 moves per pick-and-place)
    assert 60 / (2 * pp.move_time) == pytest.approx(428.6, abs=0.1)
    assert pp.peak_acceleration_g(1e-5) == pytest.approx(37.9, abs=0.1)


def test_quintic_profile():
    mv = QuinticMove([0, 0, -0.55], [0.2, 0, -0.55], 0.07)
    s = mv.sample(np.array([0.0, 0.035, 0.07]))
    np.testing.assert_allclose(s.position[:, 0], [0, 0.1, 0.2], atol=1e-15)
    np.testing.assert_allclose(s.velocity[[0, 2]], 0, atol=1e-15)
    np.testing.assert_allclose(s.acceleration[[0, 2]], 0, atol=1e-12)
    # peak acceleration of the quintic: (10/√3)·Δ/tf²
    assert mv.peak_acceleration(1e-7) == pytest.approx(10 / math.sqrt(3) * 0.2 / 0.07**2, rel=1e-6)
    assert G == 9.81


@pytest.mark.parametrize(
    "kwargs",
    [dict(points=[(0, 0)]), dict(points=[(0, 0), (0, 0)]), dict(points=[(0, 0), (1, 0)], move_time=0),
     dict(points=[(0, 0), (1, 0)], lift=-1), dict(points=[(0, 0), (1, 0)], cycles=0),
     dict(points=[(0, 0), (np.nan, 0)])],
)
def test_invalid_cycles_are_refused(kwargs):
    with pytest.raises((InvalidParameterError, ValueError)):
        PickAndPlace(**kwargs)


def test_invalid_spiral():
    with pytest.raises(InvalidParameterError, match="ramp"):
        Spiral(ramp_start=10, ramp_duration=15, duration=20)
    with pytest.raises(InvalidParameterError, match="radius"):
        Spiral(radius=-0.1)
