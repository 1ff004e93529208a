"""``r4pin report``: the validation report (report.md, PNG figures, summary.json).

Ten sections:

1. Model fidelity: the paper's simplified model (Itot 0.012 and 0.0093)
   against the closed-loop model (mass matrix, forward and inverse dynamics,
   equivalent parameters, gravity's share).
2. Paper reproduction: Tables 4 and 5 beside simulation on both plants.
3. Robustness: the dual-space-vs-PID improvement under encoder quantisation,
   noise, a one-sample delay and leg geometric errors.
4. The MuJoCo cross-check (:mod:`r4pin.validation.models.mujoco_crosscheck`), when
   MuJoCo is installed (the ``mujoco`` extra); the report says so otherwise.
5. What the fourth motor buys (validation/capability/capability_study.py,
   failure_study.py): acceleration capability, torque distribution, internal
   loads, a motor failing during the cycle.
6. Identification (validation/identification/identification_study.py): the robot's
   parameters recovered from simulated encoder and torque records.
7. The fastest cycle (validation/timing/timing_study.py): time-optimal cycles under
   the torque limits, four motors and three, and their tracking.
8. Studies (validation/studies/study_section.py): the shipped studies on Dask
   (Monte-Carlo robustness, a gain map, the fidelity headline's sensitivity).
9. Inverse fidelity (validation/identification/inverse_fidelity.py): which departures of
   the nominal robot reproduce Table 4's PID row, and what they predict.
10. The controller benchmark (validation/benchmark/benchmark_section.py, r4pin.benchmark):
   every controller tuned alike and run on the benchmark's named scenarios.

Every number of report.md is in summary.json (schema: validation/README.md).
By default every part runs at its report size (``quick``: what README's first command writes to
validation/reports/, checked by the tests); ``--full`` at the full sizes (validation/reports/full/);
``--check`` reruns and compares the numbers with the committed summary (within the tolerances of
validation/compare.py). The simulation runs are kept (``OUT/runs/*.npz``) only when asked for; what
summary.json holds of each is validation/summary_numbers.py's.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np

import r4pin
from r4pin import PAPER_ITOT, R4Params
from r4pin.atomic import atomic_write_text

from . import plots
from .compare import LOOSER, STD_FRACTION, compare_summaries  # noqa: F401 (report.compare_summaries, ...)
from .identification.identification_study import identification_part
from .models import fidelity as F
from .runs import CASES, RunSpec, run_all
from .summary_numbers import _case_metrics, _round

__all__ = ["generate", "report_owns", "check", "compare_summaries", "mujoco_part", "SCHEMA_VERSION",
           "SHIPPED_SUMMARIES"]

SCHEMA_VERSION = 1
#: The committed reports (in a source checkout) and the summaries an installed package ships with them.
SHIPPED_SUMMARIES = Path(__file__).resolve().parent / "reports"

#: The paper's real-robot results (Tables 4 and 5).
PAPER = {
    "spiral": {
        "pid": {"error_peaks_mm": [-4.62, 5.33], "percent": 4.0, "rmse_mm": 3.6, "torque_peaks": [-28.0, 28.0]},
        "dual-space": {"error_peaks_mm": [-1.55, 2.34], "percent": 1.56, "rmse_mm": 1.3,
                       "torque_peaks": [-26.4, 26.2]},
    },
    "pick-and-place": {
        "dual-space": {"xy_error_peaks_mm": [-3.21, 4.4], "xy_percent": 3.8, "z_error_peaks_mm": [-6.66, 6.27],
                       "z_percent": 25.9, "stop_error_mm": 1.5, "torque": "smooth, far below 127 N·m"},
    },
    "improvement": {"peak_to_peak_percent": 60.0, "rmse_percent": 64.0},
}

_TABLE2 = R4Params().itot_table2
_CONTROLLERS = [  # (controller, kffa, label)
    ("pid", None, "Cartesian PID"),
    ("dual-space", PAPER_ITOT, "dual-space, Kffa 0.012"),
    ("dual-space", _TABLE2, "dual-space, Kffa 0.0093"),
    ("computed-torque", PAPER_ITOT, "computed torque, simplified model (0.012)"),
    ("computed-torque", None, "computed torque, closed-loop model"),
]
_PLANTS = [("closed-loop", PAPER_ITOT, "closed-loop"), ("simplified", PAPER_ITOT, "simplified (Itot 0.012)")]


# ---------------------------------------------------------------------------------------------- specs
def reproduction_specs(quick: bool) -> list[RunSpec]:
    spiral = "spiral-quick" if quick else "spiral"
    specs = []
    controllers = _CONTROLLERS if not quick else [c for c in _CONTROLLERS if not (c[0] == "computed-torque"
                                                                                  and c[1] is None)]
    for case in (spiral, "pick-and-place"):
        for plant, itot, plant_label in _PLANTS:
            for controller, kffa, label in controllers:
                if case == "pick-and-place" and controller == "pid":
                    continue  # the paper ran only dual-space on the 40 G case (safety); so do we
                # the spiral's numbers are read in [10.46, 10.64] s: stop at 10.7 s except the headline pair
                headline = plant == "closed-loop" and (controller == "pid" or (controller == "dual-space"
                                                                                and kffa == PAPER_ITOT))
                duration = None if (quick or case != "spiral" or headline) else 10.7
                specs.append(RunSpec(case, controller, plant, plant_itot=itot, kffa=kffa, duration=duration,
                                     label=f"{label} on {plant_label}"))
    return specs


#: Hardware effects of the robustness study (seeded). Leg errors: ±0.2 mm on the arm lengths.
ROBUSTNESS = [
    ("ideal", {}),
    ("encoders 2^17 counts/rev", {"quantization": 2**17}),
    ("encoder noise 2e-5 rad", {"noise": 2e-5, "seed": 11}),
    ("one-sample delay", {"delay": True}),
    ("leg geometric errors", {"leg_errors": (2e-4, -1e-4, 0.0, 1.5e-4)}),
    ("all of the above", {"quantization": 2**17, "noise": 2e-5, "seed": 11, "delay": True,
                          "leg_errors": (2e-4, -1e-4, 0.0, 1.5e-4)}),
]


def robustness_specs(quick: bool) -> list[RunSpec]:
    case = "spiral-quick" if quick else "spiral"
    plant = "simplified" if quick else "closed-loop"
    specs = []
    for name, opts in ROBUSTNESS:
        for controller, kffa in (("pid", None), ("dual-space", PAPER_ITOT)):
            specs.append(RunSpec(case, controller, plant, kffa=kffa, duration=None if quick else 10.7,
                                 label=f"{controller} / {name}", **opts))
    return specs


# ---------------------------------------------------------------------------------------------- fidelity
def fidelity_part(out: Path, quick: bool, progress: bool) -> dict:
    from tqdm import tqdm

    models = F.ModelSet()
    steps = tqdm(total=6, desc="model fidelity", disable=not progress)
    maps = F.mass_matrix_maps(models, n=9 if quick else 41)
    steps.update()
    acc = F.acceleration_errors(models, n=200 if quick else 4000)
    steps.update()
    spiral = r4pin.Spiral() if not quick else r4pin.Spiral(ramp_start=0.0, ramp_duration=1.0, duration=1.0)
    pp = r4pin.PickAndPlace.paper()
    sp_window = CASES["spiral-quick" if quick else "spiral"]["window"]
    torques = {
        "spiral": F.torque_along(models, spiral, 1e-3 if not quick else 5e-3, window=None),
        "pick-and-place": F.torque_along(models, pp, 1e-4 if not quick else 1e-3),
    }
    steps.update()
    fit = F.fit_equivalent_parameters(models, n=60 if quick else 400, trajectories=[
        ("pick-and-place", pp, 1e-4 if not quick else 2e-3), ("spiral", spiral, 2e-3 if not quick else 1e-2)])
    steps.update()
    # the tie (docs/model.md §2): dumbbell forearms reproduce the simplified model with Itot 0.0093
    rng = np.random.default_rng(5)
    x = F.workspace_sample(rng, 50)
    v, tau = rng.normal(0, 2, (50, 3)), rng.normal(0, 20, (50, 4))
    dumbbell = r4pin.ClosedLoopModel(models.params, gravity=False, forearm="dumbbell")
    a_db = dumbbell.forward_dynamics(x, v, tau)
    a_s = r4pin.SimplifiedModel(models.params, itot=models.params.itot_table2).forward_dynamics(x, v, tau)
    tie = float(np.max(np.linalg.norm(a_db - a_s, axis=1) / np.linalg.norm(a_s, axis=1)))
    steps.update()

    figs = {
        "mass_matrix_error_maps": plots.mass_matrix_error_maps(maps, out / "fidelity_mass_matrix_maps.png"),
        "eigenvalue_profile": plots.eigenvalue_profile(maps, out / "fidelity_eigenvalues.png"),
        "acceleration_error_cdf": plots.acceleration_error_cdf(acc, out / "fidelity_acceleration_error.png"),
        "torque_pick_and_place": plots.torque_comparison(torques["pick-and-place"],
                                                          "Inverse dynamics along the pick-and-place reference",
                                                          out / "fidelity_torque_pick_and_place.png"),
        "torque_spiral_window": plots.torque_comparison(_window(torques["spiral"], sp_window),
                                                         "Inverse dynamics along the spiral, analysis window",
                                                         out / "fidelity_torque_spiral.png"),
    }
    steps.update()
    steps.close()

    summary = {"mass_matrix": {}, "acceleration": {"n": acc["n"], "seed": acc["seed"], "max_speed": acc["max_speed"],
                                                   "max_torque": acc["max_torque"], "models": {}},
               "torque": {}, "fit": fit, "gravity_share": {}, "dumbbell_tie_max_relative": tie,
               "figures": {k: v.name for k, v in figs.items()}}
    for label, data in maps["simplified"].items():
        per_height = {}
        for z in maps["heights"]:
            err = data["rel_error"][z]
            per_height[f"{z:.2f}"] = {"mean": float(np.nanmean(err)), "min": float(np.nanmin(err)),
                                      "max": float(np.nanmax(err))}
        eig = np.concatenate([data["eig"][z][np.isfinite(data["eig"][z][..., 0])] for z in maps["heights"]])
        summary["mass_matrix"][label] = {"relative_error": per_height,
                                         "eigenvalue_range": [float(eig.min()), float(eig.max())]}
    eig_cl = np.concatenate([maps["closed_loop_eig"][z][np.isfinite(maps["closed_loop_eig"][z][..., 0])]
                             for z in maps["heights"]])
    summary["mass_matrix"]["closed-loop"] = {"eigenvalue_range": [float(eig_cl.min()), float(eig_cl.max())]}
    summary["mass_matrix"]["grid"] = {"n": len(maps["x"]), "heights": maps["heights"], "radius": 0.3}
    for label, stats in acc["models"].items():
        summary["acceleration"]["models"][label] = {k: s.as_dict() for k, s in stats.items()}
    summary["acceleration"]["largest"] = acc["largest"]
    for case, tq in torques.items():
        peak = float(np.abs(tq["closed_loop"]).max())
        per = {"peak_closed_loop": peak, "models": {}}
        for label, data in tq["simplified"].items():
            d = data["difference"]
            per["models"][label] = {"max_abs_per_motor": np.abs(d).max(axis=0).tolist(),
                                    "rms_per_motor": np.sqrt(np.mean(d**2, axis=0)).tolist(),
                                    "max_abs_over_peak": float(np.abs(d).max() / peak),
                                    "null_component_max": float(np.abs(data["null_component"]).max())}
        summary["torque"][case] = per
        summary["gravity_share"][case] = F.gravity_share(tq)
    return summary


def _window(torques: dict, window) -> dict:
    t = torques["t"]
    keep = (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)
    out = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in torques.items() if k != "simplified"}
    out["simplified"] = {label: {k: v[keep] for k, v in data.items()} for label, data in torques["simplified"].items()}
    return out


# ---------------------------------------------------------------------------------------------- generate
def mujoco_part(quick: bool) -> dict:
    """The MuJoCo cross-check's numbers, or {"available": False, "reason": ...} without MuJoCo."""
    import importlib.util

    if importlib.util.find_spec("mujoco") is None:
        return {"available": False, "reason": 'MuJoCo is not installed (pip install "r4pin[mujoco]")'}
    from r4pin.io.mjcf import require_mujoco

    try:
        require_mujoco()
    except r4pin.R4Error as exc:
        return {"available": False, "reason": str(exc)}
    from .models import mujoco_crosscheck

    return {"available": True, **mujoco_crosscheck.summary(n=50 if quick else 500)}


def report_owns(name: str) -> bool:
    """True for an entry of a report folder that :func:`generate` writes (and so replaces): report.md, the
    JSON files, the figures, runs/ and studies/. Anything else in the folder (the nested ``full/`` report, a
    file of the user's) is kept as it is."""
    return name in ("report.md", "summary.json", "timing.json", "runs", "studies", "benchmark") or name.endswith(
        ".png") or (
        name.startswith("study_") and name.endswith(".json"))


def generate(out: str | Path, quick: bool = False, progress: bool = True, workers: int = 2,
             runs_dir: str | Path | None = None, keep_runs: bool = False, studies: str | None = None) -> dict:
    """Write report.md, figures and summary.json under ``out``; return the summary.

    The report folder is replaced as a set (r4pin.atomic.replaced_folder): everything is written into a
    sibling temporary folder, which is swapped with ``out`` at the end, so that ``out`` holds the whole old
    report or the whole new one, never a mix, whatever stops the run (Ctrl+C, kill -9, an error); what a
    killed run leaves is removed by the next one. Entries of ``out`` the report does not own
    (:func:`report_owns`: a nested ``quick/`` report, the user's files) are carried over.

    The simulation runs are saved (``.npz`` with their configuration) under
    ``runs_dir``, or ``out/runs`` with ``keep_runs``; by default not at all.
    ``studies``: the size of section 8 (validation/study_section.SIZES: "quick", "report", "full"; "off":
    none; default "quick" with ``quick``, else "report").
    """
    from r4pin.atomic import replaced_folder

    with replaced_folder(out, keep=lambda name: not report_owns(name)) as new:
        return _generate(new, quick, progress, workers, runs_dir, keep_runs, studies)


def _generate(out: Path, quick: bool, progress: bool, workers: int, runs_dir, keep_runs: bool,
              studies: str | None) -> dict:
    started = time.perf_counter()
    fid = fidelity_part(out, quick, progress)
    t_fid = time.perf_counter() - started

    specs = reproduction_specs(quick) + robustness_specs(quick)
    unique = list({s.key: s for s in specs}.values())
    if runs_dir is None and keep_runs:
        runs_dir = out / "runs"
    done = run_all(unique, None if runs_dir is None else Path(runs_dir), workers=workers, progress=progress)
    t_sim = time.perf_counter() - started - t_fid
    mj = mujoco_part(quick)
    t_mj = time.perf_counter() - started - t_fid - t_sim

    reproduction = {}
    for spec in reproduction_specs(quick):
        _, result, _ = done[spec.key]
        reproduction[spec.key] = {"spec": spec.to_dict(), "metrics": _case_metrics(spec, result),
                                  "status": result.metadata.status}
    robustness = {}
    for name, _ in ROBUSTNESS:
        row = {}
        for spec in robustness_specs(quick):
            if spec.label.endswith(f"/ {name}"):
                _, result, _ = done[spec.key]
                row[spec.controller] = {"spec": spec.to_dict(), "metrics": _case_metrics(spec, result),
                                        "status": result.metadata.status}
        pid, ds = row["pid"]["metrics"], row["dual-space"]["metrics"]
        row["improvement"] = {
            "peak_to_peak_percent": 100 * (1 - ds["peak_to_peak_percent"][0] / pid["peak_to_peak_percent"][0]),
            "rmse_percent": 100 * (1 - ds["rmse_mm"][0] / pid["rmse_mm"][0]),
        }
        robustness[name] = row

    figs = _reproduction_figures(out, quick, done)
    # section 4: acceleration capability, torque distribution, internal loads, a motor failing
    from .capability.capability_study import capability_part
    from .capability.failure_study import failure_part

    t_cap_start = time.perf_counter()
    capability = capability_part(out, quick, progress)
    failure = failure_part(quick)
    t_cap = time.perf_counter() - t_cap_start
    t_ident = time.perf_counter()
    ident = identification_part(out, quick, progress)  # section 5 (r4pin.identification)
    t_ident = time.perf_counter() - t_ident
    # --- section 7: the fastest cycle, time-optimal under the torque limits
    from .timing.timing_study import timing_part

    t_cycle = time.perf_counter()
    cycle_timing = timing_part(out, quick, progress)
    t_cycle = time.perf_counter() - t_cycle
    # ---

    # section 8: the shipped studies (r4pin.study on Dask), validation/studies/study_section.py
    from .studies.study_section import studies_part

    t_studies = time.perf_counter()
    size = studies or ("quick" if quick else "report")
    study_summary = {} if size == "off" else studies_part(out, size, workers=workers, progress=progress)
    for st in study_summary.values():
        if isinstance(st, dict):
            figs.update({f"study_{Path(f).stem.removeprefix('study_')}": f for f in st.get("figures", [])})
    t_studies = time.perf_counter() - t_studies

    # --- section 9: the inverse fidelity study
    from .identification.inverse_fidelity import inverse_part

    t_inverse = time.perf_counter()
    inverse = inverse_part(out, quick, progress, PAPER, workers=workers)
    t_inverse = time.perf_counter() - t_inverse
    # --- section 10: the controller benchmark
    from .benchmark.benchmark_section import benchmark_part

    bench, t_bench = benchmark_part(out, quick, progress)
    # ---
    summary = {
        "schema": SCHEMA_VERSION,
        "quick": quick,
        "versions": _versions(),
        "params": R4Params().to_dict(),
        "paper": PAPER,
        "fidelity": fid,
        "reproduction": reproduction,
        "robustness": robustness,
        "robustness_conditions": [name for name, _ in ROBUSTNESS],
        "figures": {**fid["figures"], **figs, **capability["figures"],
                    "identification_cross_validation": ident["figure"], **cycle_timing["figures"]},
        "capability": capability,
        "failure": failure,
        "identification": ident,
        "mujoco": {k: v for k, v in mj.items() if k != "version"},
        "studies": study_summary,
        "timing": cycle_timing,  # section 7
        "inverse_fidelity": inverse,  # section 9
        "benchmark": bench,  # section 10
    }
    summary["figures"].update(inverse["figures"])
    summary["figures"].update({Path(f).stem: f for f in bench["figures"]})
    if mj.get("version"):
        summary["versions"]["mujoco"] = mj["version"]
    summary = _round(summary)
    timing = {"fidelity_s": t_fid, "simulations_s": t_sim, "capability_s": t_cap, "identification_s": t_ident,
              "mujoco_s": t_mj, "studies_s": t_studies, "timing_s": t_cycle,
              "inverse_fidelity_s": t_inverse, "benchmark_s": t_bench, "total_s": time.perf_counter() - started,
              "runs": {k: v[2] for k, v in done.items()}, "machine": platform.machine(), "workers": workers}
    from .markdown import render

    # render what summary.json holds (sorted keys), so the report's row order is fixed too
    atomic_write_text(out / "report.md", render(json.loads(json.dumps(summary, sort_keys=True)), timing))
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
    atomic_write_text(out / "timing.json", json.dumps(_round(timing, 4), indent=1, sort_keys=True) + "\n")
    return summary


def _reproduction_figures(out: Path, quick: bool, done: dict) -> dict:
    spiral = "spiral-quick" if quick else "spiral"
    window = CASES[spiral]["window"]
    figs = {}

    def pick(case, controller, plant, kffa=PAPER_ITOT):
        for spec, result, _ in done.values():
            if (spec.case, spec.controller, spec.plant) == (case, controller, plant) and spec.kffa == (
                    None if controller == "pid" else kffa) and not (spec.quantization or spec.noise or spec.delay
                                                                   or any(spec.leg_errors)) and (
                    spec.plant != "simplified" or spec.plant_itot == PAPER_ITOT):
                return result
        return None

    for plant in ("closed-loop", "simplified"):
        runs = {"Cartesian PID": pick(spiral, "pid", plant), "dual-space": pick(spiral, "dual-space", plant)}
        runs = {k: v for k, v in runs.items() if v is not None}
        if runs:
            path = out / f"spiral_{plant}.png"
            figs[f"spiral_{plant}"] = plots.tracking_figure(
                runs, window, f"Spiral, {plant} plant, X axis (cf. paper Figs. 11–13)", path).name
    pp = pick("pick-and-place", "dual-space", "closed-loop")
    if pp is not None:
        for axis, name in ((0, "x"), (2, "z")):
            path = out / f"pick_and_place_{name}.png"
            figs[f"pick_and_place_{name}"] = plots.tracking_figure(
                {"dual-space": pp}, (0.0, float(pp.t[-1])),
                f"Pick-and-place 40 G, closed-loop plant, {name.upper()} axis (cf. Figs. 15–17)", path, axis=axis).name
    full = pick(spiral, "dual-space", "closed-loop")
    if full is not None and not quick:
        pid = pick(spiral, "pid", "closed-loop")
        figs["spiral_full"] = plots.tracking_figure({"Cartesian PID": pid, "dual-space": full}, (0.0, 20.0),
                                                    "Spiral, whole run, X axis (cf. Fig. 10)",
                                                    out / "spiral_full.png").name
    return figs


def _versions() -> dict:
    import pinocchio

    return {"r4pin": r4pin.__version__, "pinocchio": pinocchio.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


# ---------------------------------------------------------------------------------------------- check
def check(committed_dir: str | Path, quick: bool, scratch: str | Path, progress: bool = True,
          workers: int = 2, studies: str | None = None) -> tuple[list, list]:
    """Regenerate into ``scratch`` and compare with the summary.json in ``committed_dir``.

    Returns (differences, notes). Without MuJoCo here, the MuJoCo section is
    not compared (a note says so) rather than reported as missing.
    """
    committed = json.loads((Path(committed_dir) / "summary.json").read_text())
    fresh = generate(scratch, quick=quick, progress=progress, workers=workers, studies=studies)
    notes = []
    if not fresh.get("mujoco", {}).get("available", False) and committed.get("mujoco", {}).get("available", False):
        notes.append(f"the MuJoCo section is not compared: {fresh['mujoco'].get('reason')}")
        committed, fresh = dict(committed), dict(fresh)
        committed.pop("mujoco")
        fresh.pop("mujoco")
    return compare_summaries(fresh, committed), notes
