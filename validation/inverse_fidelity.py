"""Section 7: what robot do the paper's measurements imply? The inverse fidelity study (issue 20).

The inverse problem: which departures of the nominal robot and controller (masses,
inertias, realised feedback gains, joint friction; a one-sample delay checked apart),
each within a stated prior range, make the simulated Cartesian PID row of Table 4 (X error
peaks, X RMSE, motor-0 torque peaks in the paper's window) match the published one, every
metric within TOLERANCE of it? The consistent region is mapped for several parameter sets
(:data:`PARAMETER_SETS`) by :func:`validation.inverse_search.search`; then, without
refitting, the dual-space row of Table 4 (Kffc 0.33, Kffa 0.012 on the fitted plant) and
Table 5 (pick-and-place at 40 G) are predicted at every consistent point, beside the
nominal robot's predictions. :func:`inverse_part` computes the section (a JSON-able dict)
and its figures; :mod:`validation.inverse_markdown` renders it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from r4pin import R4Params

from .inverse_runs import SPIRAL_FADE, SPIRAL_JOIN, Realisation, Runner, StudyRun
from .inverse_search import ParameterSet, SearchConfig, Target, Unknown, maximin, residuals, search

__all__ = ["TOLERANCE", "PARAMETER_SETS", "pid_target", "dual_space_target", "pick_and_place_target",
           "prediction_errors", "plate_inertia", "StudyConfig", "FULL", "QUICK", "inverse_part"]

#: Consistency: every fitted metric within this fraction of its published value (see the report for why)
TOLERANCE = 0.10


_WHY = {
    "mass": "Table 2 reads as the bare parts; the real plate carries what the 40 G test's accelerometer, the "
            "ball-joint housings and their closing springs, fasteners add; a plate of 0.2 kg easily doubles",
    "inertia": "the paper's own Itot 0.012 is 1.29x what Table 2 implies (0.0093); a rotor's datasheet inertia "
               "leaves out the encoder disc, coupling and the arm's hub",
    "all": "all masses and inertias at once (gravity follows): exactly equivalent to a motor torque constant "
           "1/s times the assumed one (M·ẍ + c + g scales as a whole)",
    "gains": "the PID was tuned 'experimentally through small steps'; a realised loop gain differs from Table 3 "
             "by any units, encoder-count or drive-amplifier factor; a decade-wide log range",
    "kp": "Kp alone (Ki with it): at the spiral's 6.5 Hz a derivative filter of time constant T acts as Kp + "
          "Kd·ω²T/(1+ω²T²) and Kd/(1+ω²T²), so a (Kp, Kd) pair stands in for a filter on this data",
    "kd": "Kd alone, as the Kp row says",
    "viscous": "joint speeds peak near 20 rad/s: 0.5 N·m·s/rad is 10 N·m, a third of the measured torque, an "
               "upper bound for bearings and motors of this size",
    "coulomb": "3 N·m is a tenth of the measured peak torque, above what bearings and a direct-drive motor give",
}
_MASS = Unknown("mass", ("mass_scale",), 0.5, 4.0, True, 1.0, "× (Mtp, Mforearm)", _WHY["mass"])
_INERTIA = Unknown("inertia", ("inertia_scale",), 0.5, 4.0, True, 1.0, "× (Iarm, Iact)", _WHY["inertia"])
_ALL = Unknown("all inertia", ("mass_scale", "inertia_scale"), 0.5, 4.0, True, 1.0, "× every mass and inertia",
               _WHY["all"])
_GAINS = Unknown("gains", ("kp_scale", "ki_scale", "kd_scale"), 0.5, 6.0, True, 1.0, "× (Kp, Ki, Kd)", _WHY["gains"])
_KP = Unknown("Kp", ("kp_scale", "ki_scale"), 0.5, 6.0, True, 1.0, "× (Kp, Ki)", _WHY["kp"])
_KD = Unknown("Kd", ("kd_scale",), 0.5, 6.0, True, 1.0, "× Kd", _WHY["kd"])
_VISCOUS = Unknown("viscous", ("viscous",), 0.0, 0.5, False, 0.0, "N·m·s/rad", _WHY["viscous"])
_COULOMB = Unknown("coulomb", ("coulomb",), 0.0, 3.0, False, 0.0, "N·m", _WHY["coulomb"])
_SIMPLE_MASS = Unknown("Mtot", ("mass_scale",), 0.5, 4.0, True, 1.0, "× Mtot 0.33 kg", _WHY["mass"])
_SIMPLE_INERTIA = Unknown("Itot", ("inertia_scale",), 0.5, 4.0, True, 1.0, "× Itot 0.012 kg·m²", _WHY["inertia"])

#: The parameter sets of the study (robustness to the choice of unknowns)
PARAMETER_SETS = {
    "A": ParameterSet("A", "plate/forearm mass, arm/rotor inertia, gains", "closed-loop", (_MASS, _INERTIA, _GAINS)),
    "B": ParameterSet("B", "one inertia scale, gains, viscous and Coulomb friction", "closed-loop",
                      (_ALL, _GAINS, _VISCOUS, _COULOMB)),
    "C": ParameterSet("C", "one inertia scale, Kp and Kd apart (stands in for a derivative filter)", "closed-loop",
                      (_ALL, _KP, _KD)),
    "A-simplified": ParameterSet("A-simplified", "Mtot, Itot, gains on the paper's simplified plant", "simplified",
                                 (_SIMPLE_MASS, _SIMPLE_INERTIA, _GAINS)),
}


def pid_target(paper: dict, case: str = "spiral", tolerance: float = TOLERANCE) -> Target:
    """Table 4's Cartesian PID row (X error peaks, RMSE, torque peaks) as a Target."""
    row = paper["spiral"]["pid"]
    values = (*row["error_peaks_mm"], row["rmse_mm"], *row["torque_peaks"])
    return Target(case, "pid", tuple(float(v) for v in values), tuple(tolerance * abs(float(v)) for v in values))



def dual_space_target(paper: dict, case: str = "spiral", tolerance: float = TOLERANCE) -> Target:
    """Table 4's dual-space row, as :func:`pid_target`."""
    row = paper["spiral"]["dual-space"]
    values = (*row["error_peaks_mm"], row["rmse_mm"], *row["torque_peaks"])
    return Target(case, "dual-space", tuple(float(v) for v in values), tuple(tolerance * abs(float(v)) for v in values))


def pick_and_place_target(paper: dict, tolerance: float = TOLERANCE) -> Target:
    """Table 5 (X–Y peaks, Z peaks, the stop-point bound ±1.5 mm): the first five metrics of the pick-and-place."""
    row = paper["pick-and-place"]["dual-space"]
    values = (*row["xy_error_peaks_mm"], *row["z_error_peaks_mm"], row["stop_error_mm"])
    return Target("pick-and-place", "dual-space", tuple(float(v) for v in values),
                  tuple(tolerance * abs(float(v)) for v in values))


#: index of Table 5's stop-point number: a bound ("within ±1.5 mm"), so only an excess counts as an error
_STOP = 4


def prediction_errors(metrics, target: Target) -> np.ndarray:
    """(predicted − published) / tolerance on the target's metrics, (n, k); the stop-point bound one-sided."""
    m = np.atleast_2d(np.asarray(metrics, dtype=float))[:, :len(target.values)]
    r = residuals(m, target)
    if target.case == "pick-and-place":
        r[:, _STOP] = np.maximum(r[:, _STOP], 0.0)
    return r


def _spread(metrics: np.ndarray, target: Target) -> dict:
    """Spread of predictions over the points used: per metric min/median/max, the same of the errors, and how
    many points predict every published number within tolerance."""
    e = prediction_errors(metrics, target)
    return {"min": metrics.min(axis=0).tolist(), "median": np.median(metrics, axis=0).tolist(),
            "max": metrics.max(axis=0).tolist(), "error_min": e.min(axis=0).tolist(),
            "error_median": np.median(e, axis=0).tolist(), "error_max": e.max(axis=0).tolist(),
            "all_within": int(np.sum(np.all(np.abs(e) <= 1.0, axis=1))),
            "within_by_metric": np.sum(np.abs(e) <= 1.0, axis=0).tolist(), "points": int(len(metrics))}


@dataclass(frozen=True)
class StudyConfig:
    """The study's sizes: the spiral case, the parameter sets, a SearchConfig per number of unknowns, how many
    consistent points carry predictions, and whether the late-spiral shortcut is checked against whole runs."""

    case: str
    sets: tuple[str, ...]
    searches: tuple[tuple[int, SearchConfig], ...]
    max_predictions: int
    shortcut_check: bool

    def search_for(self, pset: ParameterSet) -> SearchConfig:
        return dict(self.searches)[len(pset.unknowns)]

    def to_dict(self) -> dict:
        return {"case": self.case, "sets": list(self.sets), "max_predictions": self.max_predictions,
                "shortcut_check": self.shortcut_check, "tolerance": TOLERANCE,
                "searches": {str(d): asdict(c) for d, c in self.searches}}


FULL = StudyConfig("spiral", ("A", "B", "C", "A-simplified"),
                   ((3, SearchConfig(n_initial=32, rounds=4, per_round=16, candidates=2**15)),
                    (4, SearchConfig(n_initial=64, rounds=5, per_round=16, candidates=2**15))), max_predictions=16,
                   shortcut_check=True)
QUICK = StudyConfig("spiral-quick", ("A", "A-simplified"),
                    ((3, SearchConfig(n_initial=8, rounds=1, per_round=4, candidates=512)),), max_predictions=2,
                    shortcut_check=False)


def _prediction_points(found: dict, limit: int) -> list[int]:
    """Indices (into found["points"]) of the consistent points that carry predictions: all of them, or ``limit``
    spread by maximin starting from the best; the best point alone if none is consistent."""
    best = found["best"]["index"]
    idx = list(found["consistent"]["indices"])
    if not idx:
        return [best]
    if len(idx) <= limit:
        return idx
    unit = np.asarray(found["points"]["unit"])[idx]
    start = idx.index(best) if best in idx else 0
    order = [start] + [i for i in range(len(idx)) if i != start]
    chosen = maximin(unit[order], unit[[start]], limit - 1)
    return [idx[start]] + [idx[order[c]] for c in chosen]


def _predict(pset: ParameterSet, found: dict, config: StudyConfig, targets: dict, runner) -> dict:
    """Dual-space spiral and pick-and-place, and the PID with a one-sample delay, at the prediction points."""
    use = _prediction_points(found, config.max_predictions)
    values = np.asarray(found["points"]["values"])[use]
    reals = [pset.realisation(v) for v in values]
    runs = ([StudyRun(config.case, "dual-space", pset.plant, r) for r in reals]
            + [StudyRun("pick-and-place", "dual-space", pset.plant, r) for r in reals]
            + [StudyRun(config.case, "pid", pset.plant, r.replace(delay=True)) for r in reals])
    m = runner(runs)
    n = len(use)
    ds, pp, delayed = np.array(m[:n]), np.array(m[n:2 * n]), np.array(m[2 * n:])
    base = np.asarray(found["points"]["metrics"])[use]
    worst_delayed = np.max(np.abs(residuals(delayed, targets["pid"])), axis=1)
    return {"points": use, "from_best_only": not found["consistent"]["indices"],
            "dual-space": {"metrics": ds.tolist(), **_spread(ds, targets["dual-space"])},
            "pick-and-place": {"metrics": pp.tolist(), **_spread(pp, targets["pick-and-place"])},
            "delay": {"metrics": delayed.tolist(), "still_consistent": int(np.sum(worst_delayed <= 1.0)),
                      "of": n, "max_abs_shift": np.max(np.abs(delayed - base), axis=0).tolist()}}


def plate_inertia(real: Realisation, plant: str) -> float:
    """M_xx at home [kg]: the plate-space inertia along X (= along Y, by symmetry) of the realisation's plant,
    the combination of masses and inertias that the spiral's torque amplitude weighs."""
    return float(real.plant(plant).mass_matrix(np.asarray(R4Params().home))[0, 0])


def _plate_inertias(pset: ParameterSet, found: dict) -> dict:
    values = np.asarray(found["points"]["values"])
    at = [plate_inertia(pset.realisation(values[i]), pset.plant) for i in found["consistent"]["indices"]]
    return {"nominal": plate_inertia(Realisation(), pset.plant), "consistent": at,
            "best": plate_inertia(pset.realisation(found["best"]["values"]), pset.plant)}


def _nominal(plant: str, config: StudyConfig, targets: dict, runner) -> dict:
    real = Realisation()
    runs = [StudyRun(config.case, "pid", plant, real), StudyRun(config.case, "dual-space", plant, real),
            StudyRun("pick-and-place", "dual-space", plant, real)]
    pid, ds, pp = runner(runs)
    return {"pid": pid.tolist(), "pid_residuals": residuals(pid, targets["pid"]).tolist(),
            "dual-space": ds.tolist(), "dual-space_errors": prediction_errors(ds, targets["dual-space"])[0].tolist(),
            "pick-and-place": pp.tolist(),
            "pick-and-place_errors": prediction_errors(pp, targets["pick-and-place"])[0].tolist()}


def _shortcut(points: dict, runner) -> dict:
    """The late spiral against the whole 10.7 s run: metrics of both at each given realisation, PID and dual-space."""
    labels, runs = [], []
    for label, real in points.items():
        for controller in ("pid", "dual-space"):
            labels.append(f"{controller} at {label}")
            runs += [StudyRun("spiral", controller, "closed-loop", real),
                     StudyRun("spiral-full", controller, "closed-loop", real)]
    m = np.array(runner(runs))
    late, full = m[0::2], m[1::2]
    return {"labels": labels, "late": late.tolist(), "full": full.tolist(),
            "max_abs_difference": np.max(np.abs(late - full), axis=0).tolist()}


def inverse_part(out: Path, quick: bool, progress: bool, paper: dict, workers: int = 2) -> dict:
    """Section 7's numbers (JSON-able) and figures under ``out``."""
    from tqdm import tqdm

    from .inverse_plots import prediction_figure, region_figure

    config = QUICK if quick else FULL
    targets = {"pid": pid_target(paper, config.case), "dual-space": dual_space_target(paper, config.case),
               "pick-and-place": pick_and_place_target(paper)}
    sets = {}
    bar = tqdm(total=len(config.sets) + 1, desc="inverse fidelity", disable=not progress)
    with Runner(workers) as runner:
        nominal = {plant: _nominal(plant, config, targets, runner)
                   for plant in sorted({PARAMETER_SETS[k].plant for k in config.sets})}
        bar.update()
        for key in config.sets:
            pset = PARAMETER_SETS[key]
            found = search(pset, targets["pid"], config.search_for(pset), runner)
            found["predictions"] = _predict(pset, found, config, targets, runner)
            found["plate_inertia"] = _plate_inertias(pset, found)
            sets[key] = found
            bar.update()
        shortcut = None
        if config.shortcut_check and "A" in sets:
            best = PARAMETER_SETS["A"].realisation(sets["A"]["best"]["values"])
            shortcut = _shortcut({"the nominal robot": Realisation(), "set A's best point": best}, runner)
        runs = runner.count
    bar.close()
    summary = {"config": config.to_dict(), "published": {k: asdict(t) for k, t in targets.items()},
               "nominal": nominal, "sets": sets, "shortcut": shortcut, "runs": runs,
               "join": {"at": SPIRAL_JOIN, "fade": SPIRAL_FADE}}
    summary["figures"] = {"inverse_region": region_figure(summary, out / "inverse_region.png"),
                          "inverse_predictions": prediction_figure(summary, out / "inverse_predictions.png")}
    return summary
