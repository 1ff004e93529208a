"""The hot-path versions against the reference implementations they replace (issue 7).

Fused float functions (compiled with numba, r4pin._kernels) must do exactly
the same floating-point operations as the plain ones: compared bit for bit,
and whole runs compared bit for bit with the same kernels run as plain
Python (NUMBA_DISABLE_JIT=1). Vectorised reference tables and the
closed-loop model's float task-space terms take other routes to the same
numbers: compared to 1e-12. No timings are asserted anywhere.
"""

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import workspace_points

from r4pin import (
    CartesianPID,
    ComputedTorque,
    DualSpace,
    R4Params,
    SimplifiedModel,
    Spiral,
    TrajectorySample,
    UnreachableError,
    _kernels,
    simulate,
)
from r4pin._fastkin import (
    PointKinematics,
    SimplifiedPointDynamics,
    ik_table,
    inv_sym3,
    joint_state_table,
    normal_matrix,
    rk4_floats,
    sym_mul,
)
from r4pin.bench import run_bench
from r4pin.closed_loop import ClosedLoopModel
from r4pin.control import Controller

P = R4Params()
LEG_ERRORS = R4Params(leg_arm_length_errors=(1e-3, -1e-3, 5e-4, 0.0),
                      leg_shoulder_errors=((0.0, 1e-3, 0.0), (0.0, 0.0, -5e-4), (0.0, 0.0, 0.0), (5e-4, 0.0, 0.0)))
ROBOTS = pytest.mark.parametrize("p", [P, LEG_ERRORS], ids=["nominal", "leg-errors"])
FAST_SPIRAL = Spiral(ramp_start=0.0, ramp_duration=0.3, duration=0.3)


@pytest.fixture(scope="module")
def closed():
    return ClosedLoopModel(P)


class SlowClosedLoop(ClosedLoopModel):
    """A subclass: ComputedTorque must then use task_space_terms (no fast path)."""


class Hidden(Controller):
    """Wraps a controller without forwarding prepare(): the per-sample path only."""

    def __init__(self, inner):
        super().__init__(inner.params)
        self.inner = inner

    def reset(self):
        super().reset()
        self.inner.reset()

    def compute(self, t, q_measured, reference):
        return self.inner(t, q_measured, reference)


def _states(rng, n, speed=3.0):
    return workspace_points(rng, n), rng.normal(0, speed, (n, 3))


# ------------------------------------------------------------------ fused floats: bit for bit
@ROBOTS
def test_fused_kinematics_are_the_plain_ones_bit_for_bit(p, rng):
    kin = PointKinematics(p)
    dyn = SimplifiedPointDynamics(SimplifiedModel(p, itot=0.012))
    for x, v in zip(*_states(rng, 200), strict=True):
        x, v, tau = x.tolist(), v.tolist(), rng.normal(0, 5, 4).tolist()
        rows, normal = kin.rows_and_normal(x)
        assert rows == kin.jacobian_rows(x)
        assert normal == normal_matrix(rows)
        mass, bias, _, force = dyn.terms(x, v, tau)
        assert dyn.mass_bias(x, v) == (mass, dyn.terms(x, v)[1])
        assert dyn.acceleration(x, v, tau) == sym_mul(inv_sym3(mass), *(f - c for f, c in zip(force, bias,
                                                                                               strict=True)))


@ROBOTS
def test_leg_major_assembly_is_the_scalar_one_reordered(p, rng):
    model = ClosedLoopModel(p)
    assert model._leg_major
    for x, v in zip(*_states(rng, 100), strict=True):
        q_r, v_r = model._scalar(x.tolist(), v.tolist())
        q_p, v_p = model._scalar.leg_major(x.tolist(), v.tolist())
        assert q_p == [q_r[k] for k in model._to_pin]
        assert v_p == [v_r[k] for k in model._to_pin]


def test_acceleration_hot_path_is_forward_dynamics(closed, rng):
    general = ClosedLoopModel(P)
    general._leg_major = False  # the path for a URDF whose joint order is not leg-major
    for x, v in zip(*_states(rng, 50), strict=True):
        tau = rng.normal(0, 5, 4)
        fast = closed.acceleration(x.tolist(), v.tolist(), tau.tolist())
        assert fast == general.acceleration(x.tolist(), v.tolist(), tau.tolist())
        np.testing.assert_allclose(fast, closed.forward_dynamics(x, v, tau), rtol=1e-12, atol=1e-12)


def test_fast_paths_refuse_unreachable_states_with_the_typed_error(closed):
    far, still = [0.6, 0.0, -0.5], [0.0, 0.0, 0.0]
    dyn = SimplifiedPointDynamics(SimplifiedModel(P))
    calls = [lambda: closed.point_terms(far, still), lambda: closed.acceleration(far, still, [0.0] * 4),
             lambda: closed.step_floats(far, still, [0.0] * 4, 1e-4),
             lambda: dyn.acceleration(far, still, [0.0] * 4), lambda: dyn.mass_bias(far, still),
             lambda: dyn.rk4(far, still, [0.0] * 4, 1e-4, 2),
             lambda: PointKinematics(P).rows_and_normal(far), lambda: PointKinematics(P).ik(far)]
    for call in calls:
        with pytest.raises(UnreachableError):
            call()


@ROBOTS
def test_compiled_ik_is_the_plain_one_bit_for_bit(p, rng):
    kin = PointKinematics(p)
    for x in workspace_points(rng, 300).tolist():
        assert kin.ik(x) == kin.ik_reference(x)


@ROBOTS
def test_compiled_rk4_steps_are_rk4_floats_bit_for_bit(p, rng):
    model = ClosedLoopModel(p)
    dyn = SimplifiedPointDynamics(SimplifiedModel(p, itot=0.012))
    for x, v in zip(*_states(rng, 40), strict=True):
        x, v, tau = tuple(x.tolist()), tuple(v.tolist()), rng.normal(0, 5, 4).tolist()
        assert model.step_floats(x, v, tau, 1e-4) == rk4_floats(model.acceleration, x, v, tau, 1e-4)
        two = rk4_floats(dyn._reference_acceleration, *rk4_floats(dyn._reference_acceleration, x, v, tau, 1e-4),
                         tau, 1e-4)
        assert dyn.rk4(x, v, tau, 1e-4, 2) == two


def test_closed_loop_step_of_a_subclass_uses_its_acceleration(rng):
    class Damped(ClosedLoopModel):
        def acceleration(self, x, xdot, tau):
            a = super().acceleration(x, xdot, tau)
            return tuple(ai - 10.0 * vi for ai, vi in zip(a, xdot, strict=True))

    model, plain = Damped(P), ClosedLoopModel(P)
    x, v = (0.01, -0.02, -0.45), (0.5, 0.2, -0.3)
    assert model.step_floats(x, v, [1.0] * 4, 1e-4) == rk4_floats(model.acceleration, x, v, [1.0] * 4, 1e-4)
    assert model.step_floats(x, v, [1.0] * 4, 1e-4) != plain.step_floats(x, v, [1.0] * 4, 1e-4)


def test_encoder_readings_are_ik_plus_noise_rounded_to_counts(rng):
    kin = PointKinematics(P)
    step = 2.0 * math.pi / 2**17
    xs = workspace_points(rng, 60).tolist()
    noise = rng.normal(0.0, 1e-4, (len(xs), 4))
    out = np.empty((len(xs), 4))
    for k, x in enumerate(xs):
        assert _kernels.read_encoders(kin.hot, tuple(x), noise, step, out, k) == _kernels.OK
        expected = [step * math.floor((q + n) / step + 0.5) for q, n in zip(kin.ik_reference(x), noise[k].tolist(),
                                                                             strict=True)]
        assert out[k].tolist() == expected
        assert _kernels.read_encoders(kin.hot, tuple(x), np.empty((0, 4)), 0.0, out, k) == _kernels.OK
        assert out[k].tolist() == kin.ik_reference(x)
    assert _kernels.read_encoders(kin.hot, (0.6, 0.0, -0.5), noise, step, out, 0) == _kernels.UNREACHABLE


_SAME_CODE_AS_PYTHON = """
import sys
import numpy as np
from r4pin import ClosedLoopModel, ComputedTorque, DualSpace, R4Params, SimplifiedModel, Spiral, simulate
p = R4Params()
short = Spiral(ramp_start=0.0, ramp_duration=0.3, duration=0.3)
runs = [simulate(short, DualSpace(p, preload=5.0), SimplifiedModel(p), duration=0.02, quantization=2**17,
                 noise=1e-5, seed=3),
        simulate(short, ComputedTorque(SimplifiedModel(p)), SimplifiedModel(p), duration=0.02, substeps=2),
        simulate(short, ComputedTorque(ClosedLoopModel(p)), ClosedLoopModel(p), duration=0.003),
        simulate(short, DualSpace(p), ClosedLoopModel(p), duration=0.003)]
np.save(sys.argv[1], np.vstack([np.hstack([r.x, r.xdot, r.tau, r.q_measured]) for r in runs]))
"""


def test_compiled_runs_are_the_same_code_run_as_python_bit_for_bit(tmp_path):
    """numba compiles without fast-math: same IEEE operations, same order, same bits (no FMA
    contraction, same libm) as the kernels executed by the interpreter."""
    outputs = []
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT="1" if jit == "0" else "0")
        path = tmp_path / f"jit{jit}.npy"
        subprocess.run([sys.executable, "-c", _SAME_CODE_AS_PYTHON, str(path)], env=env, check=True, timeout=600)
        outputs.append(np.load(path))
    assert outputs[0].shape == outputs[1].shape
    assert np.array_equal(outputs[0], outputs[1])


# ------------------------------------------------------------------ other routes: 1e-12
@ROBOTS
def test_vectorised_reference_tables_are_the_per_point_functions(p, rng):
    kin = PointKinematics(p)
    x, v = _states(rng, 300)
    q, jm, jd = joint_state_table(kin, x, v)
    for k in range(len(x)):
        qk, rows, jdk = kin.joint_state(x[k].tolist(), v[k].tolist())
        np.testing.assert_allclose(q[k], qk, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jm[k], rows, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(jd[k], jdk, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ik_table(kin, x), [kin.ik(xk) for xk in x.tolist()], rtol=0, atol=1e-12)
    far = np.vstack([x[:3], [[0.0, 0.0, -2.0]]])  # out of reach: no table (the per-point path raises)
    assert joint_state_table(kin, far, np.zeros_like(far)) is None
    assert ik_table(kin, far) is None


def test_float_task_space_terms_are_task_space_terms(closed, rng):
    for x, v in zip(*_states(rng, 60), strict=True):
        terms = closed.task_space_terms(x, v)
        (a, b, c, d, e, f), cg = closed.point_terms(x.tolist(), v.tolist())
        mass = np.array([[a, b, c], [b, d, e], [c, e, f]])
        np.testing.assert_allclose(mass, terms.mass, rtol=0, atol=1e-12 * np.abs(terms.mass).max())
        force = terms.bias + terms.gravity
        np.testing.assert_allclose(cg, force, rtol=0, atol=1e-12 * np.abs(force).max())


def test_computed_torque_on_the_closed_loop_model_uses_its_float_terms(closed, rng):
    fast, slow = ComputedTorque(closed), ComputedTorque(SlowClosedLoop(P))
    assert fast._point_terms is not None and slow._point_terms is None
    x = np.array([0.05, -0.03, -0.55])
    for k in range(30):
        xk = x + 1e-4 * k * np.array([1.0, -0.5, 0.2])
        q = PointKinematics(P).ik(xk.tolist())
        ref = TrajectorySample(xk + 1e-4, rng.normal(0, 1, 3), rng.normal(0, 50, 3))
        tau_fast, tau_slow = fast(k * 1e-4, np.array(q), ref), slow(k * 1e-4, np.array(q), ref)
        np.testing.assert_allclose(tau_fast, tau_slow, rtol=0, atol=1e-12 * max(1.0, np.abs(tau_slow).max()))


# ------------------------------------------------------------------ prepare(): same torques
@pytest.mark.parametrize("make", [lambda: DualSpace(P), lambda: CartesianPID(P), lambda: DualSpace(P, preload=0.3),
                                  lambda: DualSpace(LEG_ERRORS)], ids=["dual", "pid", "preload", "leg-errors"])
def test_prepared_reference_changes_no_torque(make):
    plant = SimplifiedModel(P, itot=0.012)
    prepared = make()
    a = simulate(FAST_SPIRAL, prepared, plant, duration=0.05)
    assert prepared._table is not None and prepared._table.next == len(a)  # every sample came from the table
    b = simulate(FAST_SPIRAL, Hidden(make()), plant, duration=0.05)
    np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-15)


def test_prepared_table_is_used_only_in_order_and_for_its_reference(rng):
    times = np.arange(5) * 1e-4
    ref = FAST_SPIRAL.sample(times)
    q = [np.array(PointKinematics(P).ik(x)) for x in ref.position.tolist()]

    def sample(k, copy=False):
        pick = (lambda a: a[k].copy()) if copy else (lambda a: a[k])
        return TrajectorySample(*(pick(a) for a in ref))

    plain, prepared = DualSpace(P), DualSpace(P)
    prepared.prepare(times, ref)
    for k in (0, 1):
        np.testing.assert_allclose(prepared(times[k], q[k], sample(k)), plain(times[k], q[k], sample(k)), atol=1e-12)
    assert prepared._table.next == 2
    # a copy of the reference (not a view of the prepared arrays), then an out-of-order time: per-sample path
    np.testing.assert_allclose(prepared(times[2], q[2], sample(2, copy=True)), plain(times[2], q[2], sample(2)),
                               atol=1e-12)
    np.testing.assert_allclose(prepared(times[4], q[4], sample(4)), plain(times[4], q[4], sample(4)), atol=1e-12)
    assert prepared._table.next == 2
    prepared.kffa = 0.0  # gains changed after prepare: the table (computed with feedforward) is not used
    plain.kffa = 0.0
    np.testing.assert_allclose(prepared(times[2], q[2], sample(2)), plain(times[2], q[2], sample(2)), atol=1e-12)
    assert prepared._table.next == 2
    prepared.reset()
    assert prepared._table is None


def test_simulate_prepares_after_reset():
    calls = []

    class Logged(DualSpace):
        def reset(self):
            calls.append("reset")
            super().reset()

        def prepare(self, times, reference):
            calls.append(("prepare", len(times), reference.position.shape))
            super().prepare(times, reference)

    controller = Logged(P)
    calls.clear()  # the constructor resets too
    simulate(FAST_SPIRAL, controller, SimplifiedModel(P), duration=0.001)
    assert calls == ["reset", ("prepare", 11, (11, 3))]


# ------------------------------------------------------------------ the benchmark runs
def test_bench_quick_report_has_every_line():
    text = run_bench(repeats=1, quick=True)
    for needle in ("baselines", "controllers alone", "DualSpace", "CartesianPID", "ComputedTorque on ClosedLoopModel",
                   "simplified plant: RK4 step", "closed-loop plant: RK4 step", "loop: DualSpace + closed-loop plant",
                   "targets:", "20 s spiral on the closed-loop plant", "extrapolated"):
        assert needle in text, needle
    assert ("MuJoCo loop" in text) or ("MuJoCo not available" in text)
