"""The first-use compilation (r4pin.simulation.warmup): what is remembered as compiled, and that compiling a run's
kernels ahead (a rehearsal of the run) leaves the run itself as it is without it.

The kernels themselves come from the suite's numba cache (compiled by earlier tests or loaded); the markers that
say what is compiled are redirected to a temporary folder, so each test starts from "nothing compiled".
"""

from __future__ import annotations

import numpy as np
import pytest

from r4pin.control import DualSpace, JointPID
from r4pin.models.simplified import SimplifiedModel
from r4pin.robot.params import R4Params
from r4pin.simulation import warmup
from r4pin.simulation.loop import simulate
from r4pin.trajectories import Spiral


@pytest.fixture
def markers(tmp_path, monkeypatch):
    """The warm markers in tmp_path (nothing compiled as far as they say), the kernels in the real cache."""
    monkeypatch.setattr(warmup, "_marker", lambda: tmp_path / "r4pin-warm.json")
    monkeypatch.setattr(warmup, "_runs_marker", lambda: tmp_path / "r4pin-warm-runs.json")
    monkeypatch.setattr(warmup, "cache_folder", lambda: tmp_path)
    monkeypatch.setattr(warmup, "_ANNOUNCED", [])  # the notice not yet given in this process
    return tmp_path


def _setup():
    p = R4Params()
    return p, Spiral(ramp_start=0.0, ramp_duration=0.2, duration=0.2), SimplifiedModel(p)


def test_a_run_is_compiled_once_and_then_remembered_for_its_plant_and_controller_classes(markers):
    p, spiral, plant = _setup()
    controller = DualSpace(p)
    rehearsals = []
    seconds = warmup.ensure_warm_for_run(controller, plant, lambda: rehearsals.append(1), quiet=True)
    assert seconds is not None and seconds >= 0 and rehearsals == [1]
    assert warmup.ensure_warm_for_run(DualSpace(p, kp=1.0), SimplifiedModel(p), lambda: rehearsals.append(2),
                                      quiet=True) is None  # another instance of the same classes: compiled
    assert rehearsals == [1]
    # another controller class is not; and every group compiled (r4pin warmup's marker) covers every pair
    assert warmup.ensure_warm_for_run(JointPID(p), plant, lambda: rehearsals.append(3), quiet=True) is not None
    assert rehearsals == [1, 3]
    assert warmup._warm_runs() == {warmup.run_key(controller, plant), warmup.run_key(JointPID(p), plant)}


def test_what_is_remembered_is_forgotten_when_the_sources_numba_or_the_cpu_change(markers, monkeypatch):
    p, _, plant = _setup()
    warmup.ensure_warm_for_run(DualSpace(p), plant, lambda: None, quiet=True)
    assert warmup._warm_runs()
    real = warmup._fingerprint()
    monkeypatch.setattr(warmup, "_fingerprint", lambda: {**real, "cpu": real["cpu"] + "-other"})
    assert warmup._warm_runs() == set() and not warmup.is_warm()
    (markers / "r4pin-warm-runs.json").write_text("{not json")  # a damaged marker: nothing compiled, no error
    assert warmup._warm_runs() == set()


def test_the_rehearsal_that_compiles_a_run_leaves_the_run_bit_for_bit_as_it_is_without_it(markers):
    p, spiral, plant = _setup()
    reference = simulate(spiral, DualSpace(p), SimplifiedModel(p), duration=0.05, noise=1e-6, seed=3)
    controller = DualSpace(p)
    warmup.ensure_warm_for_run(controller, plant, lambda: simulate(spiral, controller, plant, duration=1e-3,
                                                                   noise=1e-6, seed=3), quiet=True)
    after = simulate(spiral, controller, plant, duration=0.05, noise=1e-6, seed=3)
    np.testing.assert_array_equal(after.tau, reference.tau)
    np.testing.assert_array_equal(after.x, reference.x)


def test_simulate_on_the_command_line_compiles_its_own_run_first_and_says_so(markers, capsys):
    from r4pin.cli import main

    argv = ["simulate", "--case", "spiral", "--duration", "0.01", "--plant", "simplified"]
    assert main(argv) == 0
    first = capsys.readouterr()
    assert "compiling r4pin's kernels for this CPU" in first.err and "compiled in" in first.err
    assert "compilation excluded" in first.out
    assert main(argv) == 0
    second = capsys.readouterr()
    assert "compiling" not in second.err  # remembered: at once to the run


def test_the_second_process_reports_its_failure_and_is_stopped_when_interrupted():
    child = warmup._Child("no such plant")
    with pytest.raises(RuntimeError, match="second process failed: KeyError"):
        child.result()
    child.stop()
    running = warmup._Child("closed-loop")  # stopped at once, mid-compile or mid-import: no process left
    running.stop()
    assert not running._process.is_alive() and running._process.exitcode is not None


def test_the_loop_compiled_with_the_idle_law_is_the_loop_every_law_runs_in():
    # the second process compiles the loop for the plant with a law that commands no torque (_loop_for): a run
    # of any other law on that plant must find it compiled, not compile a loop of its own
    from r4pin.simulation import sampled_loop
    from r4pin.simulation._warmup_groups import _loop_for

    p, spiral, plant = _setup()
    _loop_for(plant)
    compiled = set(sampled_loop._samples.overloads)
    assert compiled
    for controller in (DualSpace(p), JointPID(p, kffa=0.01)):
        result = simulate(spiral, controller, plant, duration=1e-3)
        assert np.abs(result.tau).max() > 0.0  # a law of its own ran, not the idle one
    assert set(sampled_loop._samples.overloads) == compiled


def test_the_split_the_second_process_compiles_is_the_one_a_law_calls():
    # _torque_split compiles blocks.split for the types it names; a law compiled afresh (not from the cache)
    # that calls the split must find that specialisation, not type one of its own
    from r4pin.control import blocks
    from r4pin.control.laws import compile_law, law
    from r4pin.simulation._warmup_groups import _torque_split

    @law(cache=False)
    def splitting(t, q, xd, vd, ad, gains, memory, ctx, tau):
        blocks.split(ctx, t, tau)
        return blocks.OK

    _torque_split()
    compiled = set(blocks.split.overloads)
    compile_law(splitting)
    assert set(blocks.split.overloads) == compiled
    assert warmup._splits_torque(DualSpace(R4Params())) and not warmup._splits_torque(JointPID(R4Params()))


def test_the_second_process_compiles_the_compiled_loop_only_for_a_controller_that_runs_compiled():
    class InPython(DualSpace):  # a Python compute() over the class's law: the Python loop runs it
        def compute(self, t, q, ref):
            return np.zeros(4)

    p = R4Params()
    assert warmup._runs_compiled(DualSpace(p)) and not warmup._runs_compiled(InPython(p))
    assert warmup._runs_compiled(object())  # not an r4pin Controller: taken as compiled (the loop compiled ahead)
