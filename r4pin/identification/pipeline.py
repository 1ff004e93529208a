"""The whole identification study in one call: design, experiments, IDIM, DIDIM, payload, validation.

:func:`run_identification` does what ``r4pin identify`` and the report's
identification section show, against the ground truth of the simulation:

1. an excitation trajectory optimised for the condition number of a
   regressor, and a second (random) one kept for cross-validation;
2. experiments on the closed-loop plant with friction (the "real robot"),
   recorded as a controller records them; the same with a payload; the same
   robot with dumbbell forearms (where form (a) is exact);
3. IDIM-WLS of form (a) and of form (b)'s base parameters, from the ideal
   data (the simulator's own state, to round-off) and from the realistic
   data (encoder counts, torque noise, filtering); DIDIM of form (a);
4. the torque prediction error on the validation trajectory, the payload
   mass recovered, and the internal-load direction: a preload changes τ,
   not the estimate.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .._validate import choice, describe, real, whole
from ..errors import InvalidParameterError
from ..params import R4Params
from .didim import didim
from .estimation import BaseParameters, Estimate, least_squares
from .excitation import Workspace, optimise_excitation, random_excitation
from .experiment import DEFAULT_QUANTIZATION, Truth, run_experiment
from .processing import Processing, exact_samples, measured_samples
from .regressors import SimplifiedForm, TreeForm

__all__ = ["StudyConfig", "run_identification", "QUICK", "FULL", "payload_mass"]


def _friction_class():
    from ..closed_loop import Friction

    return Friction


def _friction():
    from ..closed_loop import Friction

    return Friction(viscous=(0.05, 0.04, 0.06, 0.05), coulomb=(0.3, 0.35, 0.25, 0.3), coulomb_velocity=0.01)


@dataclass(frozen=True)
class StudyConfig:
    """Settings of :func:`run_identification` (SI units).

    Attributes:
        harmonics, frequency [Hz], periods: the Fourier excitation.
        design_form: "tree" (form (b)'s base regressor, slower) or "simplified":
            whose condition number the excitation minimises; design_iterations: SLSQP's limit.
        friction: the real robot's motor friction; payload [kg]: the payload experiment's mass.
        quantization: encoder counts a turn; torque_noise [N·m]: the torque measurement noise.
        preload [N·m]: the internal load of the preload experiment.
        didim_iterations: Gauss–Newton steps of DIDIM; seed: of every random choice.
        processing: the filter (its ω_c must be the friction's).
    """

    harmonics: int = 5
    frequency: float = 1.0
    periods: int = 2
    design_form: str = "tree"
    design_iterations: int = 25
    friction: object = field(default_factory=_friction)
    payload: float = 0.1
    quantization: int | None = DEFAULT_QUANTIZATION
    torque_noise: float = 0.05
    preload: float = 5.0
    didim_iterations: int = 3
    seed: int = 1
    processing: Processing = field(default_factory=lambda: Processing(coulomb_velocity=0.01))
    workspace: Workspace = field(default_factory=Workspace)

    def __post_init__(self):
        def store(name, value):
            object.__setattr__(self, name, value)

        err = InvalidParameterError
        for name, low in (("harmonics", 2), ("periods", 1), ("design_iterations", 1), ("didim_iterations", 1),
                          ("seed", 0)):
            store(name, whole(getattr(self, name), name, low=low, high=2**63 - 1, error=err))
        if self.quantization is not None:
            store("quantization", whole(self.quantization, "quantization", low=1, high=2**62, error=err))
        for name in ("frequency", "payload", "torque_noise", "preload"):
            store(name, real(getattr(self, name), name, low=0.0, low_open=name == "frequency", error=err))
        choice(self.design_form, "design_form", ("tree", "simplified"), error=err)
        if not isinstance(self.processing, Processing) or not isinstance(self.workspace, Workspace):
            raise err(f"processing must be a Processing and workspace a Workspace, got {describe(self.processing)}, "
                      f"{describe(self.workspace)}", "processing")
        if self.friction is not None and not isinstance(self.friction, _friction_class()):
            raise err(f"friction must be an r4pin.Friction or None, got {describe(self.friction)}", "friction")
        if self.friction is not None and self.processing.coulomb_velocity != self.friction.coulomb_velocity:
            raise InvalidParameterError("processing.coulomb_velocity must be the friction's coulomb_velocity",
                                        "processing")

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        fr = self.friction
        d["friction"] = None if fr is None else {"viscous": list(np.broadcast_to(fr.viscous, 4).tolist()),
                                                 "coulomb": list(np.broadcast_to(fr.coulomb, 4).tolist()),
                                                 "coulomb_velocity": fr.coulomb_velocity}
        d["processing"] = dataclasses.asdict(self.processing)
        d["workspace"] = dataclasses.asdict(self.workspace)
        return d


#: Seconds-long variant (the quick report): a quarter-second excitation, no friction (the closed-loop
#: plant's fast path), few iterations. A check that the code runs, not a study.
QUICK = StudyConfig(harmonics=3, frequency=4.0, periods=1, design_form="simplified", design_iterations=5,
                    didim_iterations=1, friction=None, processing=Processing(coulomb_velocity=None))
#: The report's variant (a few minutes on two cores).
FULL = StudyConfig()


def payload_mass(samples, form, theta, base=None) -> tuple[float, float]:
    """Payload m [kg] and its standard deviation from a known robot: the residual
    Jmᵀ·τ − Y·θ regressed on the payload's column ẍ − g⃗ (a point mass on the plate)."""
    cols = form.columns(samples)
    cols = base.columns(cols) if base is not None else cols
    residual = form.lhs(samples) - cols @ theta
    g = form.params.gravity if getattr(form, "gravity", True) else 0.0
    column = (samples.xddot + np.array([0.0, 0.0, g]))[..., None]
    est = least_squares(column, residual, ("payload",))
    return float(est.theta[0]), float(est.std[0])


def _compare(est: Estimate, truth) -> dict:
    truth = np.asarray(truth, dtype=float)
    scale = np.max(np.abs(truth))
    return {**est.as_dict(), "truth": truth.tolist(), "error": (est.theta - truth).tolist(),
            "max_error_over_max_truth": float(np.max(np.abs(est.theta - truth)) / scale)}


def _prediction_error(est: Estimate, cols: np.ndarray, y: np.ndarray) -> dict:
    r = y - est.predict(cols)
    return {"relative": float(np.linalg.norm(r) / np.linalg.norm(y)),
            "rms_per_axis": np.sqrt(np.mean(r**2, axis=0)).tolist(), "lhs_rms_per_axis":
            np.sqrt(np.mean(y**2, axis=0)).tolist()}


def run_identification(config: StudyConfig | None = None, params: R4Params | None = None, progress=None) -> dict:
    """Run the study (module docstring); returns plain data (JSON-able) plus ``objects``.

    ``out["objects"]`` holds the Python objects (trajectories, estimates,
    forms) for callers that put them to work; drop it before serialising.
    ``progress`` is called with a short text before each step.
    """
    from ..closed_loop import ClosedLoopModel
    from ..control import DualSpace

    cfg = config if config is not None else StudyConfig()
    p = params if params is not None else R4Params()
    say = progress if progress is not None else (lambda text: None)
    omega = cfg.processing.coulomb_velocity if cfg.friction is not None else 1e-3
    mode = "per-motor" if cfg.friction is not None else "none"
    form_a = SimplifiedForm(p, friction=mode, coulomb_velocity=omega)
    form_b = TreeForm(ClosedLoopModel(p), friction=mode, coulomb_velocity=omega)
    base = BaseParameters.of(form_b)
    out = {"config": cfg.to_dict(), "base": {"rank": base.rank, "parameters": len(form_b.names),
                                             "condition_number_random_states": base.condition_number,
                                             "names": list(base.base_names),
                                             "combinations": [base.describe(i) for i in range(base.rank)]}}

    say("designing the excitation")
    design = optimise_excitation(form_b if cfg.design_form == "tree" else form_a, p,
                                 base=base if cfg.design_form == "tree" else None, harmonics=cfg.harmonics,
                                 frequency=cfg.frequency, periods=cfg.periods, workspace=cfg.workspace,
                                 seed=cfg.seed, max_iterations=cfg.design_iterations)
    validation = random_excitation(p, harmonics=cfg.harmonics, frequency=cfg.frequency, periods=cfg.periods,
                                   workspace=cfg.workspace, seed=cfg.seed + 1000)
    traj = design.trajectory
    samples_t = np.linspace(0, traj.duration, 2001)
    ref = traj.sample(samples_t)
    out["excitation"] = {"trajectory": traj.to_dict(), "validation": validation.to_dict(),
                         "design_form": cfg.design_form, "condition_number": design.condition_number,
                         "initial_condition_number": design.initial_condition_number,
                         "iterations": design.iterations, "success": design.success,
                         "peak_speed": float(np.max(np.linalg.norm(ref.velocity, axis=1))),
                         "peak_acceleration": float(np.max(np.linalg.norm(ref.acceleration, axis=1))),
                         "duration": traj.duration}

    record = {"quantization": cfg.quantization, "torque_noise": cfg.torque_noise}
    rod = Truth(p, friction=cfg.friction)
    experiments = {}
    for key, truth, trajectory, extra in (
            ("identification", rod, traj, {}),
            ("validation", rod, validation, {}),
            ("payload", dataclasses.replace(rod, payload=cfg.payload), traj, {}),
            ("dumbbell", dataclasses.replace(rod, forearm="dumbbell"), traj, {}),
            ("preload", rod, traj, {"controller": DualSpace(p, preload=cfg.preload)})):
        say(f"experiment: {key}")
        experiments[key] = run_experiment(trajectory, truth, seed=cfg.seed, **record, **extra)
    measured = {k: measured_samples(e, cfg.processing) for k, e in experiments.items()}
    dec = cfg.processing.decimation
    exact = {k: exact_samples(experiments[k].result, experiments[k].truth.plant(), decimation=dec)
             for k in ("identification", "dumbbell")}

    say("IDIM: form (a) and form (b)")
    truth_a = form_a.parameters_of(p, cfg.friction)  # exact for the dumbbell robot
    truth_b = base.reduce(form_b.parameters_of(rod.plant(), cfg.friction))
    cols = {k: {"a": form_a.columns(s), "b": base.columns(form_b.columns(s))} for k, s in measured.items()}
    lhs = {k: form_a.lhs(s) for k, s in measured.items()}
    est = {
        "a_rod": least_squares(cols["identification"]["a"], lhs["identification"], form_a.names),
        "a_dumbbell": least_squares(cols["dumbbell"]["a"], lhs["dumbbell"], form_a.names),
        "b": least_squares(cols["identification"]["b"], lhs["identification"], base.base_names),
        "a_payload": least_squares(cols["payload"]["a"], lhs["payload"], form_a.names),
        "b_preload": least_squares(cols["preload"]["b"], lhs["preload"], base.base_names),
        "a_preload": least_squares(cols["preload"]["a"], lhs["preload"], form_a.names),
    }
    ideal_b_cols = base.columns(form_b.columns(exact["identification"]))
    est["b_ideal"] = least_squares(ideal_b_cols, form_b.lhs(exact["identification"]), base.base_names)
    est["a_ideal_dumbbell"] = least_squares(form_a.columns(exact["dumbbell"]), form_a.lhs(exact["dumbbell"]),
                                            form_a.names)
    out["idim"] = {
        "form_a_names": list(form_a.names),
        "ideal": {"form_b": _compare(est["b_ideal"], truth_b),
                  "form_a_dumbbell": _compare(est["a_ideal_dumbbell"], truth_a)},
        "realistic": {"form_b": _compare(est["b"], truth_b), "form_a_dumbbell": _compare(est["a_dumbbell"], truth_a),
                      "form_a_rod": est["a_rod"].as_dict()},
    }

    say("DIDIM: form (a)")
    d_db = didim(experiments["dumbbell"], form_a, est["a_dumbbell"].theta, processing=cfg.processing,
                 iterations=cfg.didim_iterations)
    d_rod = didim(experiments["identification"], form_a, est["a_rod"].theta, processing=cfg.processing,
                  iterations=cfg.didim_iterations)
    out["didim"] = {"form_a_dumbbell": {**_compare(d_db.estimate, truth_a), "torque_error": d_db.torque_error.tolist()},
                    "form_a_rod": {**d_rod.estimate.as_dict(), "torque_error": d_rod.torque_error.tolist()}}

    say("cross-validation, payload, preload")
    val = cols["validation"]
    out["cross_validation"] = {
        "form_b": _prediction_error(est["b"], val["b"], lhs["validation"]),
        "form_a_idim": _prediction_error(est["a_rod"], val["a"], lhs["validation"]),
        "form_a_didim": _prediction_error(d_rod.estimate, val["a"], lhs["validation"]),
        "form_a_truth_mass_split": _prediction_error(
            Estimate(form_a.names, truth_a, truth_a * 0, np.zeros((len(truth_a),) * 2), np.zeros(3), 0, 0.0, 0.0),
            val["a"], lhs["validation"]),
    }
    m_b, s_b = payload_mass(measured["payload"], form_b, est["b"].theta, base)
    m_a, s_a = payload_mass(measured["payload"], form_a, est["a_rod"].theta)
    i_m = form_a.names.index("Mtot")
    out["payload"] = {"truth": cfg.payload, "form_b_known_robot": [m_b, s_b], "form_a_known_robot": [m_a, s_a],
                      "form_a_mtot_difference": [float(est["a_payload"].theta[i_m] - est["a_rod"].theta[i_m]),
                                                 float(np.hypot(est["a_payload"].std[i_m], est["a_rod"].std[i_m]))]}
    dtau = experiments["preload"].tau_measured - experiments["identification"].tau_measured
    out["preload"] = {
        "preload": cfg.preload, "torque_change_rms": float(np.sqrt(np.mean(dtau**2))),
        "lhs_change_rms": float(np.sqrt(np.mean((lhs["preload"] - lhs["identification"]) ** 2))),
        "form_b_max_change_over_std": float(np.max(np.abs(est["b_preload"].theta - est["b"].theta) / est["b"].std)),
        "form_a_max_change_over_std": float(np.max(np.abs(est["a_preload"].theta - est["a_rod"].theta)
                                                   / est["a_rod"].std)),
    }
    out["objects"] = {"form_a": form_a, "form_b": form_b, "base": base, "estimates": est, "didim_rod": d_rod,
                      "didim_dumbbell": d_db, "trajectory": traj, "validation": validation,
                      "experiments": experiments}
    return out
