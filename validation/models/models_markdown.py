"""Report sections 1 and 4 as Markdown: what the simplified model gives up against the closed-loop one (the
Cartesian mass matrix, forward dynamics with where its largest relative errors sit, the torques along the case
studies, the equivalent Mtot and Itot, gravity), from summary["fidelity"], and the MuJoCo cross-check, from
summary["mujoco"].
"""

from __future__ import annotations

from ..text import _f, _pct

__all__ = ["render_fidelity", "render_mujoco"]


def render_fidelity(fid: dict) -> list[str]:
    """Section 1's lines, from summary["fidelity"]."""
    L = []
    add = L.append
    add("## 1. What the simplified model gives up")
    add("")
    add("The closed-loop model (`ClosedLoopModel`: uniform-rod forearms on universal joints, arm rods, rotor "
        "armature, the four loops closed by Pinocchio's constraint dynamics) against the paper's mass split "
        "(eq. 1/7), with Itot = 0.012 (the paper's value and Kffa) and 0.0093 (what Table 2 implies). "
        "Gravity is off in both unless stated.")
    add("")
    add("### 1.1 Cartesian mass matrix")
    add("")
    g = fid["mass_matrix"]["grid"]
    add(f"Relative error ‖M_s − M_cl‖₂ / ‖M_cl‖₂ on a {g['n']}×{g['n']} x–y grid inside the workspace cylinder "
        f"(radius {g['radius']} m) at z = {', '.join(str(h) for h in g['heights'])} m.")
    add("")
    add("| model | z [m] | min | mean | max | eigenvalues of M over the grid [kg] |")
    add("|---|---|---|---|---|---|")
    cl = fid["mass_matrix"]["closed-loop"]["eigenvalue_range"]
    for label, data in fid["mass_matrix"].items():
        if label in ("closed-loop", "grid"):
            continue
        eig = data["eigenvalue_range"]
        for i, (z, e) in enumerate(data["relative_error"].items()):
            eig_text = f"{_f(eig[0], 3)} – {_f(eig[1], 3)}" if i == 0 else ""
            add(f"| simplified, Itot {label} | {z} | {_pct(100 * e['min'])} | {_pct(100 * e['mean'])} | "
                f"{_pct(100 * e['max'])} | {eig_text} |")
    add(f"| closed loop | all | | | | {_f(cl[0], 3)} – {_f(cl[1], 3)} |")
    add("")
    add(f"![mass-matrix error maps]({fid['figures']['mass_matrix_error_maps']})")
    add("")
    add(f"![eigenvalues]({fid['figures']['eigenvalue_profile']})")
    add("")
    acc = fid["acceleration"]
    add("### 1.2 Forward dynamics")
    add("")
    add(f"Relative plate-acceleration error ‖ẍ_s − ẍ_cl‖ / ‖ẍ_cl‖ over {acc['n']} seeded random states (workspace "
        f"cylinder, speed up to {acc['max_speed']} m/s) and torques (uniform in ±{acc['max_torque']} N·m per motor; "
        f"seed {acc['seed']}).")
    add("")
    add("| simplified model | against | mean | median | 95th percentile | max |")
    add("|---|---|---|---|---|---|")
    for label, rows in acc["models"].items():
        for key, name in (("vs_closed_loop_no_gravity", "closed loop, no gravity"),
                          ("vs_closed_loop_with_gravity", "closed loop with gravity")):
            st = rows[key]
            add(f"| Itot {label} | {name} | {_pct(100 * st['mean'])} | {_pct(100 * st['median'])} | "
                f"{_pct(100 * st['p95'])} | {_pct(100 * st['max'])} |")
    add("")
    if "largest" in acc:
        add(_largest_relative_errors(acc))
        add("")
    add(f"![acceleration error]({fid['figures']['acceleration_error_cdf']})")
    add("")
    add("### 1.3 The torque each model demands along the case studies")
    add("")
    add("Inverse dynamics at the reference. The closed-loop torque is the minimum-norm solution; eq. (12) is another "
        "particular solution of the redundant system, so it is compared through its minimum-norm part (its "
        "projection on range(Jm), the only part that moves the plate); its null-space (internal-load) component "
        "is listed apart.")
    add("")
    add("| case | simplified model | max abs difference per motor [N·m] | RMS difference per motor [N·m] | "
        "max / peak closed-loop torque | eq. 12 null-space component, max [N·m] |")
    add("|---|---|---|---|---|---|")
    for case, data in fid["torque"].items():
        for label, row in data["models"].items():
            add(f"| {case} (peak {data['peak_closed_loop']:.1f} N·m) | Itot {label} | "
                f"{', '.join(_f(x) for x in row['max_abs_per_motor'])} | "
                f"{', '.join(_f(x) for x in row['rms_per_motor'])} "
                f"| {_pct(100 * row['max_abs_over_peak'])} | {_f(row['null_component_max'])} |")
    add("")
    add(f"![torques, pick-and-place]({fid['figures']['torque_pick_and_place']})")
    add("")
    add(f"![torques, spiral]({fid['figures']['torque_spiral_window']})")
    add("")
    add("### 1.4 Equivalent Mtot and Itot")
    add("")
    add("The values of the simplified form Mtot·I + Itot·JmᵀJm that fit the closed-loop model best (least squares): "
        "on its mass matrix over the workspace, and on the plate-moving torque Jmᵀ·τ = Mtot·ẍ + Itot·Jmᵀ·q̈ along each "
        "case study (gravity off).")
    add("")
    add("| source | Mtot [kg] | Itot [kg·m²] | relative residual |")
    add("|---|---|---|---|")
    add(f"| paper (eq. 7, Table 3) | {PAPER_MTOT_TEXT} | 0.012 | |")
    add("| Table 2 (mass split) | 0.33 | 0.0093 | |")
    for key, name in (("mass_matrix", "fit: mass matrix over the workspace"),
                      ("pick-and-place", "fit: torques along the pick-and-place"),
                      ("spiral", "fit: torques along the spiral")):
        row = fid["fit"].get(key)
        if row:
            add(f"| {name} | {_f(row['mtot'], 4)} | {_f(row['itot'], 5)} | {_pct(100 * row['relative_residual'])} |")
    add("")
    add("### 1.5 Gravity")
    add("")
    add("| case | peak gravity torque [N·m] | peak dynamic torque, no gravity [N·m] | share |")
    add("|---|---|---|---|")
    for case, row in fid["gravity_share"].items():
        add(f"| {case} | {_f(row['peak_gravity'])} | {_f(row['peak_dynamic'])} | {_pct(100 * row['share'])} |")
    add("")
    add(f"The tie between the models (docs/model.md §2.3) holds: with dumbbell forearms, no gravity and no "
        f"friction, the closed-loop model reproduces the simplified one with Itot = 0.0093 to "
        f"{fid['dumbbell_tie_max_relative']:.1e} (relative, "
        "50 random states). Everything above is therefore what the forearms' own inertia and the 0.012 value cost.")
    add("")
    return L


PAPER_MTOT_TEXT = "0.33"


#: A column's largest relative error is put down to its denominator when the closed-loop acceleration there is
#: below this fraction of the sample's median acceleration.
SMALL_DENOMINATOR = 0.1


def _range(values, scale=100.0, digits=0) -> str:
    lo, hi = scale * min(values), scale * max(values)
    return f"{lo:.{digits}f}" if round(lo, digits) == round(hi, digits) else f"{lo:.{digits}f}–{hi:.{digits}f}"


def _largest_relative_errors(acc: dict) -> str:
    """What the max column's largest relative errors are: where each sits (a small closed-loop acceleration in
    the denominator, or not), and the largest errors against the median acceleration instead."""
    rows = [(label, key, d) for label, per in acc["largest"].items() for key, d in per.items()]
    median = rows[0][2]["closed_loop_norm_median"]
    small = [(label, key, d) for label, key, d in rows if d["closed_loop_norm_at_max"] < SMALL_DENOMINATOR * median]
    paper = [d["max_over_median_norm"] for label, _, d in rows if label.split()[0] == "0.012"]
    table2 = [d["max_over_median_norm"] for label, _, d in rows if label.split()[0] != "0.012"]
    against_median = (f"Measured against the median acceleration ({median:.0f} m/s²) instead of each state's own, the "
                      f"largest error is {_range(paper)} % for Itot 0.012 and {_range(table2)} % for Itot 0.0093.")
    if not small:
        at = [d["closed_loop_norm_at_max"] for _, _, d in rows]
        return (f"Each column's largest relative error sits at an ordinary acceleration ({_range(at, 1.0)} m/s² "
                f"against a median of {median:.0f} m/s²): it is a model error, not a small denominator. "
                + against_median)
    maxima = ", ".join(f"{100 * acc['models'][label][key]['max']:.0f} %" for label, key, _ in small)
    at = [d["closed_loop_norm_at_max"] for _, _, d in small]
    return (f"The largest relative errors of the max column ({maxima}) come from near-zero accelerations in the "
            f"denominator, not from larger model errors: at those states the closed-loop acceleration is "
            f"{_range(at, 1.0, 1)} m/s², against a median of {median:.0f} m/s² over the sample. " + against_median)


def render_mujoco(mj: dict, versions: dict, number: int = 4) -> list[str]:
    """Section 4: MuJoCo (soft closures) against the closed-loop model, from summary["mujoco"]."""
    out = [f"## {number}. MuJoCo cross-check", ""]
    if not mj.get("available"):
        return out + [f"Not run: {mj.get('reason', 'MuJoCo is not available')}. "
                      "`validation/models/mujoco_crosscheck.py` has the full cross-check.", ""]
    soft, proj, run = mj["acceleration_soft"], mj["acceleration_projected"], mj["open_loop_run"]
    out.append(f"The same robot as MJCF (`r4pin export mjcf`, MuJoCo {versions.get('mujoco', '?')}: the loops as "
               "`<connect>` equality constraints at MuJoCo's stiffest impedance, contacts off, the thin rods given "
               "1e-6 of their perpendicular inertia about their axis, which MuJoCo needs) against "
               f"`ClosedLoopModel`, gravity on, over {mj['states']} random states (workspace cylinder, ẋ ~ N(0, 2) "
               "m/s, τ ~ N(0, 20) N·m). MuJoCo's closures are soft, so its raw plate acceleration is off by a "
               "closure-force error that no motion of the mechanism feels; projected on the mechanism's motions it "
               "is the rigid answer.")
    out.append("")
    out.append("| quantity | median | 95th percentile | max |")
    out.append("|---|---|---|---|")
    out.append(f"| ‖ẍ_MuJoCo − ẍ‖ / ‖ẍ‖, raw `d.qacc` (soft closures) | {soft['median']:.1e} | {soft['p95']:.1e} | "
               f"{soft['max']:.1e} |")
    out.append(f"| the same, `d.qacc` projected on the mechanism | {proj['median']:.1e} | {proj['p95']:.1e} | "
               f"{proj['max']:.1e} |")
    out.append("")
    out.append(f"Tree mass matrix (MuJoCo's `d.M` against Pinocchio's CRBA plus armature, by joint name): "
               f"{mj['mass_matrix_max_relative']:.1e} relative at most over {mj['mass_matrix_states']} states (the "
               f"rods' axial inertia). A {run['duration_s']:g} s open-loop run along a "
               f"{run['peak_acceleration_g']:.1f} G quintic move under the closed-loop model's inverse-dynamics "
               f"torques, {run['integrator']} at 10 kHz in both: the plate positions differ by "
               f"{1e9 * run['max_position_difference_m']:.1f} nm at most, and MuJoCo's loops stay closed to "
               f"{1e9 * run['max_closure_residual_m']:.1f} nm. "
               "`python validation/models/mujoco_crosscheck.py` prints the full cross-check (sensitivities, "
               "integrators, step costs).")
    out.append("")
    return out
