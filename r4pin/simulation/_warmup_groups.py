"""What each group of r4pin's kernels compiles (r4pin.simulation.warmup's :data:`~r4pin.simulation.warmup.TARGETS`
and its one-run warm-up): each function builds a small case and calls the kernels once, in the process it runs
in, which loads them from numba's cache where they are already there. Private to r4pin.simulation.warmup.
"""

from __future__ import annotations

import time

from ..control.base import Controller
from ..control.laws import law

#: the duration [s] of a rehearsal (ten samples at 10 kHz): the run over so few samples compiles its loop
REHEARSAL = 1e-3


def _compile_group(name: str) -> float:
    """Compile (or load) one group's kernels in this process; the seconds it took."""
    start = time.perf_counter()
    _GROUPS[name]()
    return time.perf_counter() - start


def _closed_loop_step():
    """The closed-loop plant's RK4 step, its generated terms first (the slowest kernel). Returns the model."""
    import numpy as np

    from ..models.closed_loop import ClosedLoopModel
    from ..models.tree_dynamics import new_work
    from ..models.tree_terms import reduced_terms
    from ..robot.params import R4Params

    p = R4Params()
    model = ClosedLoopModel(p)
    q, cs, v, s, a0, out = new_work(15)
    reduced_terms(model.kernel().parameters, q, cs, v, s, a0, out)
    x, v = np.array(p.home), np.zeros(3)
    model.fast_stepper(p.sample_time, 1)(tuple(x), tuple(v), (0.0, 0.0, 0.0, 0.0))
    return model


def _closed_loop_plant():
    """The step, then the terms (M, h) the model-based controllers read (the legs' kernels the plant also calls
    are meanwhile compiled by another process, and loaded from the cache when the plant's step needs them)."""
    import numpy as np

    model = _closed_loop_step()
    x = np.array(model.params.home)
    model.fast_terms()(tuple(x), (0.0, 0.0, 0.0))


def _legs_and_kinematics():
    import numpy as np

    from ..robot import kinematics, legs
    from ..robot.params import R4Params

    p = R4Params()
    x = np.array([p.home, (0.01, 0.02, -0.55)])
    robot = legs.Legs(p)
    for level in (legs.IK, legs.JACOBIAN, legs.VELOCITY, legs.RATES, legs.TREE_TRIG):  # (TREE and TREE_ACCEL: the
        robot.evaluate(x, x * 0.1, level=level)  # public tree functions only, compiled at their first use)
    q = kinematics.inverse_kinematics(x, p)
    kinematics.forward_kinematics(q, p)
    jm = kinematics.inverse_jacobian(x, p)
    kinematics.inverse_jacobian_derivative_times_velocity(x, x * 0.1, p)
    kinematics.pseudo_inverse(jm)
    kinematics.null_space(jm)
    _legs_for_checks()


def _legs_for_checks():
    """The kernels r4pin.simulation.loop.check_trajectory runs on a reference (inverse kinematics, the leg
    Jacobians and their conditioning)."""
    import numpy as np

    from ..robot.params import R4Params
    from .loop import check_trajectory

    p = R4Params()
    x = np.array([p.home, (0.01, 0.02, -0.55)])
    check_trajectory(x, np.arange(2) * 1e-4, p)


def _simplified_step():
    """The simplified plant's RK4 step. Returns the model."""
    import numpy as np

    from ..models.simplified import SimplifiedModel
    from ..robot.params import R4Params

    p = R4Params()
    model = SimplifiedModel(p)
    x, v = np.array(p.home), np.zeros(3)
    model.fast_stepper(p.sample_time, 1)(tuple(x), tuple(v), (0.0, 0.0, 0.0, 0.0))
    return model


def _simplified_plant():
    import numpy as np

    model = _simplified_step()
    x, v = np.array(model.params.home), np.zeros(3)
    model.task_space_terms(x, v)
    model.forward_dynamics(x, v, np.zeros(4))
    model.inverse_dynamics(x, v, v)


def _torque_distribution():
    import numpy as np

    from ..control import distribution
    from ..robot.kinematics import inverse_jacobian
    from ..robot.params import R4Params

    p = R4Params()
    jm = inverse_jacobian(np.array(p.home), p)
    for strategy in (distribution.Strategy.min_2_norm(), distribution.Strategy.min_inf_norm(),
                     distribution.Strategy.preload(5.0)):
        distribution.distribute(strategy, jm, np.array([1.0, 2.0, 3.0]), p.torque_limit)


def _controllers():
    """The built-in laws without a model, from Python (their laws, the blocks, the checked call)."""
    from ..control import CartesianPID, DualSpace, JointPID
    from ..control.distribution import Strategy
    from ..robot.params import R4Params
    from ..trajectories import Spiral

    p = R4Params()
    ref = Spiral().sample(0.0)
    import numpy as np

    from ..robot.kinematics import inverse_kinematics

    q = np.ascontiguousarray(inverse_kinematics(np.array(p.home), p))
    for c in (DualSpace(p), CartesianPID(p), JointPID(p, kffa=0.01),
              DualSpace(p, distribution=Strategy.min_inf_norm())):
        c.compute(0.0, q, ref)
    c = DualSpace(p)
    estimate = c.measure(q)
    c.distribute(np.ones(3), estimate)


def _computed_torque():
    from ..control import ComputedTorque
    from ..models.closed_loop import ClosedLoopModel
    from ..models.simplified import SimplifiedModel
    from ..robot.params import R4Params
    from ..trajectories import Spiral

    p = R4Params()
    ref = Spiral().sample(0.0)
    import numpy as np

    from ..robot.kinematics import inverse_kinematics

    q = np.ascontiguousarray(inverse_kinematics(np.array(p.home), p))
    for model in (SimplifiedModel(p), ClosedLoopModel(p)):
        ComputedTorque(model).compute(0.0, q, ref)


def _loop():
    """Short compiled runs of every built-in law on both plants, and the Python loop."""
    from ..control import ComputedTorque, Controller, DualSpace
    from ..models.closed_loop import ClosedLoopModel
    from ..models.simplified import SimplifiedModel
    from ..robot.params import R4Params
    from ..trajectories import Spiral
    from .loop import simulate

    p = R4Params()
    spiral = Spiral(ramp_start=0.0, ramp_duration=0.3, duration=0.3)

    class _Python(Controller):
        def __init__(self):
            super().__init__(p)
            self.inner = DualSpace(p)

        def compute(self, t, q, ref):
            return self.inner.compute(t, q, ref)

    for plant in (SimplifiedModel(p), ClosedLoopModel(p)):
        for controller in (DualSpace(p), ComputedTorque(SimplifiedModel(p)), _Python()):
            simulate(spiral, controller, plant, duration=0.0003, quantization=2**17, noise=1e-6, seed=1)


def _field():
    """The laws of the field's controllers (r4pin.control.registry.FIELD), compiled (their blocks are)."""
    from ..control import registry
    from ..robot.params import R4Params

    p = R4Params()
    for name in registry.FIELD:
        registry.build(name, p).kernel()


_GROUPS = {"closed-loop plant": _closed_loop_plant, "legs and kinematics": _legs_and_kinematics,
           "simplified plant": _simplified_plant, "torque distribution": _torque_distribution,
           "controllers": _controllers, "computed torque": _computed_torque, "the 10 kHz loop": _loop,
           "the field's controllers": _field}
_STEPS = {"closed-loop": _closed_loop_step, "simplified": _simplified_step}


def _compile_step(name: str) -> float:
    """Compile (or load) one plant's step in this process (a :data:`_STEPS` name); the seconds it took."""
    start = time.perf_counter()
    _STEPS[name]()
    return time.perf_counter() - start


def _legs_at_level(level: str) -> None:
    """The four legs' kernel of one level (r4pin.robot.legs: "VELOCITY", "RATES", ...), as compiled code calls
    it (legs.point at a constant level)."""
    import numpy as np

    from ..robot import legs
    from ..robot.params import R4Params

    p = R4Params()
    x = np.array([p.home])
    legs.Legs(p).evaluate(x, x * 0.1, level=getattr(legs, level))


def _compile_for_a_run(step: str, split: bool = False, loop: bool = True) -> float:
    """In the second process of r4pin.simulation.warmup.ensure_warm_for_run: with ``split`` the torque split
    (:func:`_torque_split`), the plant's step, then with ``loop`` the compiled run's loop for that plant
    (:func:`_loop_for`); the seconds it took."""
    start = time.perf_counter()
    if split:
        _torque_split()
    plant = _STEPS[step]()
    if loop:
        _loop_for(plant)
    return time.perf_counter() - start


def _torque_split() -> None:
    """r4pin.control.blocks.split compiled for the types a law calls it with (the law's context, t, τ), and with
    it the torque distribution's kernels, which blocks.distribute calls too (r4pin.control.distribution)."""
    from numba import types

    from ..control import blocks, laws

    blocks.split.compile((laws.context_type(), types.float64, laws.VECTOR))


def _loop_for(plant) -> None:
    """The compiled run's loop for ``plant``: the loop calls the law through a function pointer of the one law
    signature (r4pin.control.laws), so it is the same loop for every law, compiled here by a short run of
    :class:`_Idle` (whose law compiles in a fraction of a second) and loaded from the cache by any law's run."""
    from ..trajectories import Spiral
    from .loop import simulate

    simulate(Spiral(), _Idle(plant.params), plant, duration=REHEARSAL)


@law
def _idle_law(t, q, xd, vd, ad, gains, memory, ctx, tau):
    """A law that commands no torque (what :func:`_loop_for` compiles the loop with)."""
    for i in range(4):
        tau[i] = 0.0
    return 0


class _Idle(Controller):
    """No torque: the loop's rehearsal only."""

    law = _idle_law
