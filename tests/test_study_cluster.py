"""Studies on a real Dask LocalCluster (two worker processes) and a real Zarr store: results equal serial
r4pin.simulate runs; a raising run is recorded; a killed driver resumes exactly; a killed worker's run is retried."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("distributed")
import r4pin  # noqa: E402
from r4pin.study.engine import WORKER_ENV, run_study  # noqa: E402
from r4pin.study.record import INFO, METRICS, flat_metrics  # noqa: E402
from r4pin.study.spec import Study  # noqa: E402
from r4pin.study.store import open_results  # noqa: E402
from r4pin.study.summary import summarize  # noqa: E402

SMALL = """
[study]
name = "small"
seed = 11
draws = 3

[base]
case = "spiral-quick"
duration = 0.03
window = [0.0, 0.03]
[base.plant]
kind = "simplified"

[[grid]]
path = "controller.kind"
values = ["pid", "dual-space"]

[[random]]
path = "plant.params.leg_arm_length_errors"
low = -2e-4
high = 2e-4

[[random]]
path = "plant.payload"
low = 0.0
high = 0.1

[[contrast]]
name = "improvement"
dimension = "controller.kind"
baseline = "pid"
"""


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      env=WORKER_ENV) as cluster, Client(cluster) as c:
        yield c


def _small(tmp_path, text=SMALL):
    path = tmp_path / "study.toml"
    path.write_text(text)
    return Study.load(path)


def _serial(values: dict, controller_kind: str):
    """The same run built by hand from r4pin's public API, simulated in this process."""
    p = r4pin.R4Params()
    plant_params = p.replace(leg_arm_length_errors=tuple(values["plant.params.leg_arm_length_errors"]),
                             plate_mass=p.plate_mass + values["plant.payload"])
    plant = r4pin.SimplifiedModel(plant_params)
    controller = r4pin.CartesianPID(p) if controller_kind == "pid" else r4pin.DualSpace(p)
    trajectory = r4pin.Spiral(ramp_start=0.0, ramp_duration=1.0, duration=1.0)
    result = r4pin.simulate(trajectory, controller, plant, duration=0.03)
    return flat_metrics(r4pin.metrics(result, window=(0.0, 0.03)), float(result.t[-1]))


def test_sweep_matches_serial_runs_and_records_a_failing_run(tmp_path, client):
    study = _small(tmp_path)
    store = tmp_path / "small.zarr"
    report = run_study(study, store, client=client, progress=False)
    assert (report.total, report.computed, report.failed) == (6, 6, 0)
    ds = open_results(store)
    metrics = ds["metrics"].values
    for i, run in enumerate(study.runs()):
        assert str(ds["run"].values[i]) == run.run_id and ds["done"].values[i] == 1
        assert str(ds["status"].values[i]) == "completed"
        expected = _serial(run.values, run.values["controller.kind"])
        # same code, same inputs, another process: identical floating-point operations
        np.testing.assert_array_equal(metrics[i], [expected[m] for m in METRICS])
        assert json.loads(str(ds["config"].values[i]))["config"] == run.config.to_dict()
    # the summary's paired contrast is 100·(1 − dual-space/pid) of the same draw
    rmse = metrics[:, METRICS.index("rmse_x")]
    hand = [100 * (1 - rmse[2 * d + 1] / rmse[2 * d]) for d in range(3)]
    got = summarize(store).contrasts[0]["by"]["dual-space"]
    assert got["n"] == 3 and got["min"] == pytest.approx(min(hand), rel=1e-12)
    assert got["max"] == pytest.approx(max(hand), rel=1e-12)

    # a study whose short-forearm plant cannot reach the pick-and-place start: those runs raise on the
    # worker (UnreachableError in r4pin.simulate), are recorded with their error, and the others complete
    mixed = Study.from_dict({"study": {"name": "mixed"}, "base": {
        "case": "pick-and-place", "duration": 0.02, "plant": {"kind": "simplified"}}, "grid": [
        {"path": "controller.kind", "values": ["pid", "dual-space"]},
        {"path": "plant.params.forearm_length", "values": [0.53, 0.38]}]})
    report = run_study(mixed, tmp_path / "mixed.zarr", client=client, progress=False)
    assert (report.computed, report.failed) == (4, 2)
    ds = open_results(tmp_path / "mixed.zarr")
    short = ds["value.plant.params.forearm_length"].values == 0.38
    assert (ds["status"].values[short] == "error").all() and (ds["status"].values[~short] == "completed").all()
    assert all(str(e).startswith("UnreachableError: the trajectory leaves the workspace for the plant")
               for e in ds["error"].values[short])
    assert np.isnan(ds["metrics"].values[short]).all() and np.isfinite(ds["metrics"].values[~short, 0]).all()


MINE = """
[study]
name = "mine"
seed = 3
draws = 100

[base]
case = "spiral-quick"
duration = 0.01
window = [0.0, 0.01]
[base.plant]
kind = "simplified"
[base.controller]
kind = "r4pin.examples.custom_controller:PDComputedTorque"

[[grid]]
path = "controller.parameters.model"
values = ["simplified", "closed-loop"]

[[random]]
path = "controller.parameters.kp"
low = 10000.0
high = 30000.0

[[random]]
path = "plant.params.leg_arm_length_errors"
low = -2e-4
high = 2e-4
"""


def test_a_controller_of_ones_own_by_import_path_on_dask_gives_the_runs_done_here(tmp_path, client):
    """200 runs of the example's compiled PD computed torque, named by import path in the study file, on the two
    worker processes: every run's metrics are exactly those of the same configuration simulated in this process
    (the same compiled law and loop, the same inputs)."""
    from r4pin.study.record import simulate_config

    study = _small(tmp_path, MINE)
    store = tmp_path / "mine.zarr"
    report = run_study(study, store, client=client, progress=False)
    assert (report.total, report.computed, report.failed) == (200, 200, 0)
    # the driver compiled r4pin's kernels and this law before the runs: no worker compiled (numba's compile
    # events on the worker, timed by each run)
    info = open_results(store)["run_info"].values
    assert report.worker_compile_s == 0.0 and (info[:, INFO.index("compile_s")] == 0.0).all()
    metrics = open_results(store)["metrics"].values
    for i, run in enumerate(study.runs()):
        result, m, _ = simulate_config(run.config)
        assert result.metadata.controller_spec["class"] == "r4pin.examples.custom_controller:PDComputedTorque"
        expected = flat_metrics(m, float(result.t[-1]))
        np.testing.assert_array_equal(metrics[i], [expected[k] for k in METRICS], err_msg=run.run_id)


def _done(store) -> np.ndarray:
    """The done markers of a store another process is writing: a marker chunk caught half-written (it does not
    decode) counts as not done, row by row (the store's own reader), rather than hiding every other row."""
    import zarr

    from r4pin.study.integrity import read_rows

    try:
        return read_rows(zarr.open_group(str(store), mode="r")["done"])[0] == 1
    except Exception:  # not created yet
        return np.zeros(0, dtype=bool)


def test_killed_driver_resumes_exactly(tmp_path, client):
    import psutil

    # long enough that the kill lands mid-study however fast a run is: the driver writes a task's runs together,
    # and a study has about BATCHES_PER_WORKER tasks a worker whatever its size, so the window between the first
    # task done and the last is a few tasks long: 200 runs of 0.6 s (the whole spiral-quick case), tasks of 25
    # runs (60 runs, tasks of 7, all finished before the kill once on a slow CI host)
    text = SMALL.replace("draws = 3", "draws = 100").replace("duration = 0.03", "duration = 0.6")
    study = _small(tmp_path, text)
    n = len(study.runs())
    store = tmp_path / "resume.zarr"
    cmd = [sys.executable, "-m", "r4pin", "sweep", str(tmp_path / "study.toml"), "--out", str(store),
           "--workers", "2", "--no-progress"]
    driver = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    workers = []
    while time.monotonic() < deadline:  # wait until some runs are done (polling the store, not guessing)
        if not workers:
            workers = [p for p in psutil.Process(driver.pid).children(recursive=True)]
        if _done(store).sum() >= 3:
            break
        assert driver.poll() is None, driver.communicate()
        time.sleep(0.02)
    workers = psutil.Process(driver.pid).children(recursive=True) or workers
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    killed_at = time.monotonic()
    done_before = _done(store)
    assert 3 <= done_before.sum() < n, "the kill came too late to test a resume"
    # the workers notice that their driver is gone and exit (distributed's parent-death pipe)
    gone, alive = psutil.wait_procs(workers, timeout=60)
    assert not alive, f"workers outlived the driver: {alive}"
    lingered = time.monotonic() - killed_at
    ds = open_results(store)
    before = {i: ds["run_info"].values[i].copy() for i in np.flatnonzero(done_before)}

    # resume on another cluster (the suite's): the store alone decides what is missing
    resume = cmd[:-3] + ["--scheduler", client.cluster.scheduler_address, "--no-progress"]
    out = subprocess.run(resume, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert f"{done_before.sum()} already done, {n - done_before.sum()} computed now" in out.stdout
    ds = open_results(store)
    info = ds["run_info"].values
    assert (ds["done"].values == 1).all() and set(ds["status"].values.tolist()) == {"completed"}
    assert len(set(ds["run"].values.tolist())) == n  # one row per run id: no duplicate
    k_pass = INFO.index("pass")
    for i in range(n):  # done before the kill: untouched (same pass, same timestamps); the rest: the second pass
        if done_before[i]:
            np.testing.assert_array_equal(info[i], before[i])
            assert info[i, k_pass] == 1
        else:
            assert info[i, k_pass] == 2
    assert len(ds.attrs["passes"]) == 2
    print(f"workers exited {lingered:.2f} s after the driver's SIGKILL")


def test_killed_worker_gets_its_run_retried(tmp_path, client):
    text = SMALL.replace("duration = 0.03", "duration = 0.6").replace("draws = 3", "draws = 2")
    study = _small(tmp_path, text)
    pids = client.run(os.getpid)  # {worker address: pid}
    killed = {}

    def kill_a_busy_worker():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            for address, keys in client.processing().items():
                if address in pids and any(k.startswith("r4pin-runs-") for k in keys):
                    os.kill(pids[address], signal.SIGKILL)
                    killed.update(address=address, keys=list(keys), at=time.time())
                    return
            time.sleep(0.005)

    thread = threading.Thread(target=kill_a_busy_worker)
    thread.start()
    report = run_study(study, tmp_path / "retry.zarr", client=client, progress=False)
    thread.join()
    assert killed, "no worker was busy"
    assert report.counts == {"completed": len(study.runs()), "not done": 0}  # none lost, none "worker-died"
    ds = open_results(tmp_path / "retry.zarr")
    info = ds["run_info"].values
    dead = float(pids[killed["address"]])
    rows = [list(ds["run"].values).index(k.split("-")[2]) for k in killed["keys"]]  # (batches of one run here)
    # what the dead worker held either had finished just before the kill, or ran again after it elsewhere
    again = [i for i in rows if info[i, INFO.index("pid")] != dead]
    # (one machine, one clock: a rerun starts after the kill; 0.1 s covers time.time() granularity)
    assert again and all(info[i, INFO.index("started_at")] >= killed["at"] - 0.1 for i in again)
    assert all(info[i, INFO.index("finished_at")] <= killed["at"] for i in rows if i not in again)
    client.wait_for_workers(2, timeout=60)


# ------------------------------------------------------------------------------------ damaged stores (issue 31)
PER_RUN = ("metrics", "run_info", "status", "error", "worker", "done")
STATIC = ("run", "draw", "config", "metric", "info_field", "value.controller.kind", "value.plant.payload")
LAYOUT_ATTRIBUTES = ("study", "fingerprint", "run_count", "dimensions", "format")


def _chunk_path(store, array: str, run: int):
    return store / array / (f"c.{run}.0" if array in ("metrics", "run_info") else f"c.{run}")


def _damage_bytes(path, how: str, at: int, mask: int) -> None:
    if not path.exists():  # deleted by an earlier damage
        return
    data = bytearray(path.read_bytes())
    if how == "delete":
        path.unlink()
        return
    if how == "flip" and data:
        data[at % len(data)] ^= mask
    elif how == "truncate":
        del data[at % max(len(data), 1):]
    else:  # append
        data += bytes([mask])
    path.write_bytes(bytes(data))


def _apply(store, damage) -> set | None:
    """Damage a copy of a store; returns the runs that must be recomputed, or None if the store must be refused
    (what is damaged cannot be recomputed). Independent of r4pin's check: derived from the damage alone."""
    kind = damage[0]
    if kind == "chunk":
        _, array, run, how, at, mask = damage
        _damage_bytes(_chunk_path(store, array, run), how, at, mask)
        return {run}
    if kind == "static":
        _, array, how, at, mask = damage
        _damage_bytes(store / array / "c" / "0", how, at, mask)
        return None
    meta = store / "zarr.json"
    if kind == "attribute":
        _, name, how = damage
        data = json.loads(meta.read_text())
        if how == "delete":
            data["attributes"].pop(name, None)
        else:
            data["attributes"][name] = 12345 if name != "run_count" else 7
        meta.write_text(json.dumps(data))
        return None
    _, array, k = damage  # an edited shape
    meta = store / array / "zarr.json"
    data = json.loads(meta.read_text())
    data["shape"][-1] += k
    meta.write_text(json.dumps(data))
    return None


_DAMAGE = st.one_of(
    st.tuples(st.just("chunk"), st.sampled_from(PER_RUN), st.integers(0, 5),
              st.sampled_from(("delete", "flip", "truncate", "append")), st.integers(0, 10**6), st.integers(1, 255)),
    st.tuples(st.just("static"), st.sampled_from(STATIC), st.sampled_from(("delete", "flip", "truncate")),
              st.integers(0, 10**6), st.integers(1, 255)),
    st.tuples(st.just("attribute"), st.sampled_from(LAYOUT_ATTRIBUTES), st.sampled_from(("delete", "junk"))),
    st.tuples(st.just("shape"), st.sampled_from(PER_RUN + STATIC[:3]), st.integers(1, 3)))


@pytest.fixture(scope="module")
def pristine(tmp_path_factory, client):
    folder = tmp_path_factory.mktemp("pristine")
    study = _small(folder)
    store = folder / "small.zarr"
    report = run_study(study, store, client=client, progress=False)
    assert report.computed == 6 and report.counts == {"completed": 6, "not done": 0}
    return study, store, open_results(store)


def test_a_store_with_missing_or_corrupt_data_is_recomputed_or_refused_never_counted_done(tmp_path, client, pristine):
    """1 to 3 damages of a finished store (a chunk deleted, a bit flipped, a file truncated or grown, an attribute
    deleted or replaced, a shape edited): the summary never counts a damaged run as done, and a resume recomputes
    exactly the damaged runs, giving the pristine numbers again; damage to what cannot be recomputed refuses the
    store in both."""
    import shutil

    from r4pin.study.store import StoreError, open_checked

    study, store, clean = pristine
    counter = iter(range(10**6))

    @settings(max_examples=24, derandomize=True, database=None, deadline=None, print_blob=False,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(_DAMAGE, min_size=1, max_size=3))
    def run(damages):
        copy = tmp_path / f"copy{next(counter)}.zarr"
        shutil.copytree(store, copy)
        redo, refuse = set(), False
        for d in damages:
            out = _apply(copy, d)
            if out is None:
                refuse = True
            else:
                redo |= out
        if refuse:
            with pytest.raises(StoreError):
                summarize(copy)
            with pytest.raises(StoreError):
                run_study(study, copy, client=client, progress=False)
            return
        summary = summarize(copy)
        assert summary.counts["completed"] == 6 - len(redo)  # a damaged run is never counted done
        assert summary.counts.get("damaged", 0) + summary.counts["not done"] == len(redo)
        assert (summary.damaged != "") == (summary.counts.get("damaged", 0) > 0)
        report = run_study(study, copy, client=client, progress=False)
        assert (report.already_done, report.computed) == (6 - len(redo), len(redo))
        assert report.counts == {"completed": 6, "not done": 0}
        _, check = open_checked(copy)
        assert check.damaged_count == 0 and check.done.all()
        again = open_results(copy)
        for name in ("metrics", "status", "error"):  # the same code on the same inputs: the same numbers
            np.testing.assert_array_equal(again[name].values, clean[name].values)
        shutil.rmtree(copy)

    run()


def test_the_summary_command_says_a_store_is_damaged(tmp_path, pristine, capsys):
    import shutil

    from r4pin.cli import main

    _, store, _ = pristine
    copy = tmp_path / "damaged.zarr"
    shutil.copytree(store, copy)
    _apply(copy, ("chunk", "metrics", 2, "delete", 0, 1))
    assert main(["sweep", "--summary", str(copy), "--plots", str(tmp_path / "plots")]) == 1
    out = capsys.readouterr()
    assert "1 damaged" in out.out and "Damaged store" in out.out
    err = out.err.strip().splitlines()
    assert len(err) == 1 and "run 2: its metrics chunk is missing" in err[0] and "Traceback" not in out.err
    _apply(copy, ("attribute", "dimensions", "delete"))
    assert main(["sweep", "--summary", str(copy)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "attribute 'dimensions' is missing" in err[0]


# ------------------------------------------------------------------------------------ a study grows (issue 34)
def test_more_draws_extend_a_store_without_recomputing_the_stored_runs(tmp_path, client):
    """3 draws, then 5: the stored 6 runs keep their rows (the first pass's timestamps), the 4 new ones are
    computed, and the whole equals a 5-draw store made at once (draw k does not depend on the total); a store
    does not shrink; an extension killed midway (its "extending" marker left) is finished by the next run."""
    small = _small(tmp_path)
    store = tmp_path / "grow.zarr"
    run_study(small, store, client=client, progress=False)
    before = open_results(store)["run_info"].values.copy()
    more = small.with_changes(draws=5)
    report = run_study(more, store, client=client, progress=False)
    assert (report.total, report.already_done, report.computed) == (10, 6, 4)
    grown = open_results(store)
    np.testing.assert_array_equal(grown["run_info"].values[:6], before)
    once = tmp_path / "once.zarr"
    run_study(more, once, client=client, progress=False)
    fresh = open_results(once)
    assert list(grown["run"].values) == list(fresh["run"].values)
    np.testing.assert_array_equal(grown["metrics"].values, fresh["metrics"].values)
    for name in ("value.plant.payload", "draw", "config"):
        np.testing.assert_array_equal(grown[name].values, fresh[name].values)
    with pytest.raises(r4pin.R4Error, match="a store only grows"):
        run_study(small, store, client=client, progress=False)

    import zarr  # an extension interrupted after its first step: the next run with that study finishes it

    group = zarr.open_group(str(store), mode="r+")
    bigger = small.with_changes(draws=6)
    group.attrs.update({"layout": "extending", "extending_to": bigger.fingerprint, "run_count_to": 12})
    with pytest.raises(r4pin.R4Error, match="extension to 12 runs was interrupted"):
        run_study(more, store, client=client, progress=False)
    report = run_study(bigger, store, client=client, progress=False)
    assert (report.total, report.already_done, report.computed) == (12, 10, 2)
