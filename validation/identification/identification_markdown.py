"""Report section 6 as Markdown: the robot identified from simulated encoder and torque records (the excitation,
the base parameters, IDIM and DIDIM against the ground truth, cross-validation, the identified feedforward on the
spiral), from summary["identification"].
"""

from __future__ import annotations

from ..text import _f, _find, _pct, _peaks, _pm

__all__ = ["render_identification"]


def render_identification(s) -> list[str]:
    """Section 6: the robot identified from simulated encoder and torque records (summary key "identification")."""
    d = s["identification"]
    cfg, ex, base = d["config"], d["excitation"], d["base"]
    ia, di = d["idim"], d["didim"]
    fr = cfg["friction"]
    proc = cfg["processing"]
    L = ["## 6. Identifying the robot from its encoders and motor torques", ""]
    add = L.append
    friction = ("no friction" if fr is None else
                f"motor friction b = {', '.join(f'{v:g}' for v in fr['viscous'])} N·m·s/rad and τ_c = "
                f"{', '.join(f'{v:g}' for v in fr['coulomb'])} N·m (tanh, ω_c = {fr['coulomb_velocity']:g} rad/s)")
    quant = cfg["quantization"]
    kappa = f"κ of the {ex['design_form']} regressor {ex['initial_condition_number']:.3g}"
    if ex["condition_number"] < 0.99 * ex["initial_condition_number"]:
        design = (f"whose coefficients minimise the condition number ({kappa} → {ex['condition_number']:.3g}; "
                  f"SLSQP, {ex['iterations']} iterations{'' if ex['success'] else ', its limit'}; the feedforward "
                  f"torque peaks at {100 * ex['torque_usage']:.1f} % of Γmax)")
    else:  # say so: SLSQP stopped without improving on its seeded start (or left the workspace and was undone)
        design = (f"with seeded coefficients: the optimiser (SLSQP, {ex['iterations']} iterations"
                  f"{'' if ex['success'] else ', not converged'}) did not improve on them ({kappa})")
    add("The \"real robot\" is the closed-loop plant (rod forearms, gravity) with "
        f"{friction}, driven by dual-space (Table 3, Kffa 0.012) along a Fourier excitation of {ex['duration']:g} s "
        f"({cfg['harmonics']} harmonics of {cfg['frequency']:g} Hz, at rest at both ends, inside the workspace "
        f"cylinder; peak {ex['peak_speed']:.2f} m/s, {ex['peak_acceleration'] / 9.81:.1f} G) {design}. "
        "Recorded as a controller records it: encoder readings "
        f"({'ideal' if quant is None else f'{quant} counts a turn'}) and commanded torques plus Gaussian noise of "
        f"{cfg['torque_noise']:g} N·m, at 10 kHz. Processing: forward kinematics of the readings, zero-phase "
        f"Butterworth (order {proc['order']}, {proc['cutoff']:g} Hz) of positions and torques, central differences, "
        f"decimation by {proc['decimation']}, {proc['edge']:g} s dropped at each end. Only Jmᵀ·τ (three equations a "
        "sample) carries dynamics. Form (a) is the paper's Mtot·(ẍ − g⃗) + Itot·Jmᵀ·q̈ − Ga·Jmᵀ·cos q (+ friction); "
        "form (b) the closed-loop model's bodies through Pinocchio's joint-torque regressor projected on the plate "
        f"coordinates: {base['rank']} base parameters of {base['parameters']} (QR in the columns' own order, κ "
        f"{base['condition_number_random_states']:.0f} over random states).")
    add("")
    add("### 6.1 Form (a): Mtot, Itot, gravity, friction")
    add("")
    add("Form (a) is exact for dumbbell forearms, so its ground truth is that robot's (Table 2's mass split); for the "
        "rod robot it is an approximation whose best values depend on the motion (section 1.4).")
    add("")
    add("| parameter | truth (dumbbell) | IDIM, dumbbell | DIDIM, dumbbell | IDIM, rod | DIDIM, rod |")
    add("|---|---|---|---|---|---|")
    a, da, ar, dr = ia["realistic"]["form_a_dumbbell"], di["form_a_dumbbell"], ia["realistic"]["form_a_rod"], \
        di["form_a_rod"]
    for i, n in enumerate(ia["form_a_names"]):
        add(f"| {n} | {a['truth'][i]:.4g} | {_pm(a['theta'][i], a['std'][i])} | {_pm(da['theta'][i], da['std'][i])} "
            f"| {_pm(ar['theta'][i], ar['std'][i])} | {_pm(dr['theta'][i], dr['std'][i])} |")
    add("")
    add(f"Largest error over the largest parameter: {a['max_error_over_max_truth']:.1e} (IDIM) and "
        f"{da['max_error_over_max_truth']:.1e} (DIDIM) on the realistic data; "
        f"{ia['ideal']['form_a_dumbbell']['max_error_over_max_truth']:.1e} from ideal data (the simulator's own "
        "state and acceleration). DIDIM's torque error over its iterations: "
        f"{', '.join(f'{100 * v:.2f} %' for v in da['torque_error'])} (dumbbell), "
        f"{', '.join(f'{100 * v:.2f} %' for v in dr['torque_error'])} (rod). Units: kg, kg·m², N·m, N·m·s/rad, N·m; "
        "± one standard deviation from the weighted least squares, by Newey–West over "
        f"{ia['correlation_lags']} samples (the filtered residuals' correlation length, 2/f_c).")
    add("")
    add("### 6.2 Form (b): the closed-loop model's base parameters")
    add("")
    b_ideal, b_real = ia["ideal"]["form_b"], ia["realistic"]["form_b"]
    add(f"Ideal data: largest error {b_ideal['max_error_over_max_truth']:.1e} of the largest base parameter "
        f"(κ {b_ideal['condition_number']:.3g}). Realistic data: {b_real['max_error_over_max_truth']:.2e} "
        f"(κ {b_real['condition_number']:.3g}, relative residual {100 * b_real['relative_residual']:.2f} %). "
        "The eight largest base parameters (each a combination of body parameters):")
    add("")
    add("| base parameter | truth | estimate (realistic) | error / std |")
    add("|---|---|---|---|")
    truth = b_real["truth"]
    for i in sorted(range(len(truth)), key=lambda k: -abs(truth[k]))[:8]:
        err = (b_real["theta"][i] - truth[i]) / b_real["std"][i]
        add(f"| {base['combinations'][i]} | {truth[i]:.4g} | {_pm(b_real['theta'][i], b_real['std'][i])} | "
            f"{err:.1f} |")
    add("")
    add("### 6.3 Cross-validation, payload, internal load")
    add("")
    cv = d["cross_validation"]
    labels = {"form_b": "form (b), IDIM", "form_a_idim": "form (a), IDIM (rod)",
              "form_a_didim": "form (a), DIDIM (rod)", "form_a_truth_mass_split": "form (a) at Table 2's values"}
    add("Plate-moving torque Jmᵀ·τ predicted on a second (random) trajectory, not used for identification:")
    add("")
    add("| model | relative error | RMS error x, y, z [N] |")
    add("|---|---|---|")
    for k, v in cv.items():
        rms = ", ".join(f"{e:.3f}" for e in v["rms_per_axis"])
        add(f"| {labels.get(k, k)} | {_pct(100 * v['relative'])} | {rms} |")
    add("")
    pl, pr = d["payload"], d["preload"]
    add(f"Payload: {pl['truth']:g} kg on the plate (the plant's plate mass + payload: a point mass on a translating "
        f"plate adds its mass only). Recovered with the robot known: {_pm(*pl['form_b_known_robot'])} kg (form b), "
        f"{_pm(*pl['form_a_known_robot'])} kg (form a); as the change of Mtot between two identifications: "
        f"{_pm(*pl['form_a_mtot_difference'])} kg.")
    add("")
    add(f"Internal load: τ along null(Jmᵀ) loads the legs against each other and moves nothing, so no rigid model "
        f"can see it. A preload of {pr['preload']:g} N·m in the controller changes the recorded torques by "
        f"{pr['torque_change_rms']:.2f} N·m (RMS) but Jmᵀ·τ by {pr['lhs_change_rms']:.1e} N (the preload's leak "
        "through the estimated Jm), and the estimates by at most "
        f"{pr['form_a_max_change_over_std']:.2f} (form a) and {pr['form_b_max_change_over_std']:.2f} (form b) "
        "standard deviations.")
    add("")
    sp = d.get("spiral")
    if sp:
        add("### 6.4 The identified feedforward on the spiral")
        add("")
        add("Closed-loop plant (no friction, as in section 2), spiral, X axis, t ∈ [10.46, 10.64] s.")
        add("")
        add("| controller | Kffc [kg] | Kffa [kg·m²] | RMSE [mm] | error peaks [mm] |")
        add("|---|---|---|---|---|")
        case = "spiral-quick" if s["quick"] else "spiral"
        for kffa, text in ((0.012, "paper"), (0.0093, "Table 2")):
            m = _find(s, case, "dual-space", "closed-loop", kffa=kffa)
            if m:
                add(f"| dual-space ({text}, section 2) | 0.33 | {kffa} | {_f(m['rmse_mm'][0], 3)} | "
                    f"{_peaks(m['error_peaks_mm'][0])} |")
        for key, text in (("dual_space_idim", "dual-space, IDIM form (a)"), ("dual_space_didim",
                                                                                  "dual-space, DIDIM form (a)")):
            r = sp[key]
            add(f"| {text} | {r['kffc']:.4f} | {r['kffa']:.5f} | {_f(r['rmse_mm'][0], 3)} | "
                f"{_peaks(r['error_peaks_mm'])} |")
        r = sp["computed_torque_didim"]
        add(f"| computed torque on the DIDIM model | | | {_f(r['rmse_mm'][0], 3)} | {_peaks(r['error_peaks_mm'])} |")
        add("")
    add(f"![cross-validation]({d['figure']})")
    add("")
    return L
