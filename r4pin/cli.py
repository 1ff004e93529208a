"""The ``r4pin`` command line. Subcommands import their modules lazily, so
``r4pin --help`` is instant."""

from __future__ import annotations

import argparse
import sys


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def _cmd_home(args: argparse.Namespace) -> int:
    from .home import home_table

    print(home_table(args.params))
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    from .params import R4Params

    path = R4Params().save(args.out)
    print(f"wrote the default parameters to {path}")
    return 0


def _cmd_urdf(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .description import DEFAULT_DESCRIPTION_DIR, write_description
    from .description_parallelogram import write_parallelogram_description
    from .params import R4Params

    params = R4Params.load(args.params) if args.params else R4Params()
    root = Path(args.out) if args.out else DEFAULT_DESCRIPTION_DIR.parent
    written = write_description(root / "r4_description", params)
    written += write_parallelogram_description(root / "r4_parallelogram_description", params)
    for path in written:
        print(f"wrote {path}")
    return 0


_CONTROLLERS = ("pid", "dual-space", "joint-pid", "computed-torque")


def _setup(args: argparse.Namespace, controller_name: str, plant_name: str):
    """(params, trajectory, controller, plant) from the simulate/view options."""
    from .control import CartesianPID, ComputedTorque, DualSpace, JointPID
    from .errors import InvalidParameterError
    from .params import PAPER_ITOT, R4Params
    from .simplified import SimplifiedModel
    from .trajectories import PickAndPlace, Spiral

    params = R4Params.load(args.params) if args.params else R4Params()
    plant_params = R4Params.load(args.plant_params) if args.plant_params else params
    if controller_name in ("pid", "joint-pid") and (args.kffa is not None or args.kffc is not None):
        raise InvalidParameterError(f"--kffa/--kffc set a feedforward or a model; '{controller_name}' has neither")
    trajectory = Spiral() if args.case == "spiral" else PickAndPlace.paper()
    if plant_name == "simplified":
        plant = SimplifiedModel(plant_params, itot=PAPER_ITOT if args.itot is None else args.itot)
    else:
        if args.itot is not None:
            raise InvalidParameterError("--itot sets the simplified plant's Itot; the closed-loop plant has none")
        try:
            from .closed_loop import ClosedLoopModel
        except ImportError as exc:
            from .errors import R4Error

            raise R4Error(f"the closed-loop plant is not available in this installation ({exc})") from exc
        plant = ClosedLoopModel(plant_params)
    kffc = params.kffc if args.kffc is None else args.kffc
    kffa = params.kffa if args.kffa is None else args.kffa
    if controller_name == "pid":
        controller = CartesianPID(params)
    elif controller_name == "dual-space":
        controller = DualSpace(params, kffc=kffc, kffa=kffa)
    elif controller_name == "joint-pid":
        controller = JointPID(params)
    else:  # the controller's model: the simplified one with Mtot = Kffc, Itot = Kffa
        controller = ComputedTorque(SimplifiedModel(params, itot=kffa, mtot=kffc))
    return params, trajectory, controller, plant


def _cmd_simulate(args: argparse.Namespace) -> int:
    import time

    from .errors import SimulationDivergedError
    from .metrics import PAPER_SPIRAL_WINDOW, metrics
    from .simulation import simulate

    params, trajectory, controller, plant = _setup(args, args.controller, args.plant)
    duration = trajectory.duration if args.duration is None else args.duration
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=int(round(duration / controller.sample_time)) + 1, unit="sample", unit_scale=True,
                   desc=f"{args.case} {args.controller}", file=sys.stderr)
    start = time.perf_counter()
    try:
        result = simulate(trajectory, controller, plant, duration=args.duration, substeps=args.substeps,
                          quantization=args.quantization, noise=args.noise, delay=args.delay, seed=args.seed,
                          progress=None if bar is None else bar.update)
    except SimulationDivergedError as exc:
        path = exc.result.save(args.out)
        print(f"r4pin simulate: error: {exc}\n(the partial result, {len(exc.result)} samples, is in {path})",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("r4pin simulate: interrupted, nothing written", file=sys.stderr)
        return 130
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    path = result.save(args.out)
    if args.window is not None:
        window = args.window
    elif args.case == "spiral" and result.t[-1] >= PAPER_SPIRAL_WINDOW[1]:
        window = PAPER_SPIRAL_WINDOW
    else:
        window = None
    stops = None
    if args.case == "pick-and-place":
        stops = [t for t in trajectory.stop_times if t <= result.t[-1] + 1e-9] or None
    print(f"{args.case}, {controller!r} on {plant!r}: {len(result)} samples in {wall:.1f} s "
          f"({wall / len(result) * 1e6:.0f} µs a sample); wrote {path}\n")
    print(metrics(result, window=window, stop_times=stops).table())
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    import tempfile
    from pathlib import Path

    from .validation.report import DEFAULT_OUT, check, generate

    out = Path(args.out) if args.out else (DEFAULT_OUT / "quick" if args.quick else DEFAULT_OUT)
    progress = not args.no_progress
    if args.check:
        if not (out / "summary.json").exists():
            print(f"r4pin report: error: no committed summary.json in {out} to check against", file=sys.stderr)
            return 1
        with tempfile.TemporaryDirectory(prefix="r4pin-report-") as scratch:
            diffs = check(out, args.quick, scratch, progress=progress, workers=args.workers)
        if diffs:
            print(f"r4pin report --check: {len(diffs)} number(s) differ from {out / 'summary.json'}:", file=sys.stderr)
            for d in diffs[:50]:
                print(f"  {d}", file=sys.stderr)
            return 1
        print(f"r4pin report --check: every number of {out / 'summary.json'} reproduced")
        return 0
    generate(out, quick=args.quick, progress=progress, workers=args.workers)
    print(f"wrote {out / 'report.md'}, {out / 'summary.json'} and the figures")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from .simulation import simulate
    from .viewer.player import PlaybackOptions, build_playback, export_html, serve
    from .viewer.scene import Motion

    options = PlaybackOptions(slow_motion=args.slow_motion, magnify=args.magnify, loop=not args.no_loop,
                              frame_dt=args.frame_dt)
    motions = []
    if args.result:
        from .results import SimulationResult

        for path in args.result:
            result = SimulationResult.load(path)
            motions.append(Motion.from_result(result, label=f"{path}"))
    else:
        start, end = args.start, args.end
        if args.case == "spiral" and start is None and end is None:
            start, end = 10.3, 10.8  # around the paper's analysis window [10.46, 10.64] s
        runs = [(args.controller, args.plant)]
        if args.compare in _CONTROLLERS:
            runs.append((args.compare, args.plant))
        elif args.compare in ("simplified", "closed-loop"):
            runs.append((args.controller, args.compare))
        for controller_name, plant_name in runs:
            params, trajectory, controller, plant = _setup(args, controller_name, plant_name)
            duration = min(trajectory.duration, end) if end is not None else None
            print(f"simulating {args.case}: {controller_name} on the {plant_name} plant ...", file=sys.stderr)
            result = simulate(trajectory, controller, plant, duration=duration)
            motions.append(Motion.from_result(result, label=f"{controller_name} on {plant_name}"))
        motions = [m.window(start, end) for m in motions]
    if len(motions) > 2:
        print("r4pin view: error: the viewer shows one or two motions", file=sys.stderr)
        return 2
    playback = build_playback(motions, options=options)
    if args.export:
        path = export_html(playback, args.export)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in a browser, no Python needed")
        if args.serve_for is None:
            return 0
    if args.open:
        playback.vis.open()
    serve(playback, seconds=args.serve_for)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_bench

    print(run_bench(repeats=args.repeats, quick=args.quick, first_use=args.first_use))
    return 0


# ---------------------------------------------------------------------------------------------- identify
def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from exc
    if not (value >= 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return value


def _positive_float(text: str) -> float:
    value = _non_negative_float(text)
    if value == 0:
        raise argparse.ArgumentTypeError("expected a number > 0, got 0")
    return value


def _identify_config(args: argparse.Namespace):
    """The StudyConfig of the ``identify`` options (checked before any work)."""
    import dataclasses

    from .closed_loop import Friction
    from .identification import FULL, QUICK, Processing

    base = QUICK if args.quick else FULL
    changes = {k: v for k, v in (("harmonics", args.harmonics), ("frequency", args.frequency),
                                 ("periods", args.periods), ("design_form", args.design), ("payload", args.payload),
                                 ("torque_noise", args.torque_noise), ("seed", args.seed),
                                 ("didim_iterations", args.didim_iterations)) if v is not None}
    if args.quantization is not None:
        changes["quantization"] = None if args.quantization == 0 else args.quantization
    if args.viscous is not None or args.coulomb is not None:
        omega = base.friction.coulomb_velocity if base.friction is not None else 0.01
        friction = Friction(viscous=args.viscous or 0.0, coulomb=args.coulomb or 0.0, coulomb_velocity=omega)
        changes["friction"] = friction
        changes["processing"] = dataclasses.replace(base.processing, coulomb_velocity=omega)
    if changes.get("friction", base.friction) is None:
        changes["processing"] = Processing(coulomb_velocity=None)
    return dataclasses.replace(base, **changes)


def _identify_table(out: dict) -> str:
    ia, ib = out["idim"], out["didim"]
    names = ia["form_a_names"]
    lines = [f"excitation: {out['excitation']['duration']:g} s, κ {out['excitation']['initial_condition_number']:.1f} "
             f"-> {out['excitation']['condition_number']:.1f} ({out['excitation']['design_form']} regressor), "
             f"peak {out['excitation']['peak_speed']:.2f} m/s, {out['excitation']['peak_acceleration'] / 9.81:.1f} G",
             f"form (b): {out['base']['rank']} base parameters of {out['base']['parameters']}; max error / max |θ_b|: "
             f"ideal data {ia['ideal']['form_b']['max_error_over_max_truth']:.1e}, realistic "
             f"{ia['realistic']['form_b']['max_error_over_max_truth']:.2e} "
             f"(κ {ia['realistic']['form_b']['condition_number']:.3g})",
             "", f"{'form (a)':10s} {'truth*':>10s} {'IDIM dumbbell':>22s} {'DIDIM dumbbell':>22s} {'IDIM rod':>10s} "
             f"{'DIDIM rod':>10s}"]
    for i, n in enumerate(names):
        a, d = ia["realistic"]["form_a_dumbbell"], ib["form_a_dumbbell"]
        lines.append(f"{n:10s} {a['truth'][i]:10.5g} {a['theta'][i]:10.5g} ± {a['std'][i]:8.2g}  "
                     f"{d['theta'][i]:10.5g} ± {d['std'][i]:8.2g} {ia['realistic']['form_a_rod']['theta'][i]:10.5g} "
                     f"{ib['form_a_rod']['theta'][i]:10.5g}")
    lines.append("* the dumbbell robot's (form (a) is exact for it); the rod robot has no form-(a) truth")
    cv = out["cross_validation"]
    lines.append("cross-validation, relative torque prediction error: " + ", ".join(
        f"{k} {100 * v['relative']:.2f} %" for k, v in cv.items()))
    pl = out["payload"]
    lines.append(f"payload {pl['truth']:g} kg: form (b) known robot {pl['form_b_known_robot'][0]:.4f} ± "
                 f"{pl['form_b_known_robot'][1]:.1g}, form (a) ΔMtot {pl['form_a_mtot_difference'][0]:.4f} ± "
                 f"{pl['form_a_mtot_difference'][1]:.1g} kg")
    pr = out["preload"]
    lines.append(f"preload {pr['preload']:g} N·m: τ changes by {pr['torque_change_rms']:.2f} N·m rms, Jmᵀτ by "
                 f"{pr['lhs_change_rms']:.1e} N, the estimates by at most {pr['form_a_max_change_over_std']:.2f} σ "
                 f"(form a) and {pr['form_b_max_change_over_std']:.2f} σ (form b)")
    return "\n".join(lines)


def _cmd_identify(args: argparse.Namespace) -> int:
    import json

    config = _identify_config(args)  # raises the typed errors before any simulation
    from .identification import run_identification
    from .params import atomic_write_text

    out = run_identification(config, progress=None if args.quiet else
                             (lambda text: print(f"... {text}", file=sys.stderr, flush=True)))
    out.pop("objects")
    print(_identify_table(out))
    if args.out:
        atomic_write_text(args.out, json.dumps(out, indent=1, sort_keys=True) + "\n")
        print(f"wrote {args.out}")
    return 0


def _add_identify(sub) -> None:
    p = sub.add_parser(
        "identify", help="identify the robot's dynamics from simulated encoder and torque records",
        description="Excite the simulated R4 (closed-loop plant with friction) along an optimised Fourier "
                    "trajectory, record encoder counts and noisy torques at 10 kHz, and identify the paper's "
                    "(Mtot, Itot) and the closed-loop model's base parameters (IDIM-WLS, DIDIM), against the "
                    "simulation's ground truth. Defaults: the full study (minutes); --quick: seconds, no friction.",
        epilog="example: r4pin identify --quick --out ident.json")
    p.add_argument("--quick", action="store_true", help="the seconds-long configuration (no friction; default: the "
                   "full study)")
    p.add_argument("--harmonics", type=_positive_int, help="Fourier harmonics K (default: 5, quick 3)")
    p.add_argument("--frequency", type=_positive_float, help="fundamental [Hz] (default: 1, quick 4)")
    p.add_argument("--periods", type=_positive_int, help="periods of the excitation (default: 2, quick 1)")
    p.add_argument("--design", choices=("tree", "simplified"),
                   help="regressor whose condition number the excitation minimises (default: tree, quick simplified)")
    p.add_argument("--payload", type=_non_negative_float, help="payload of the payload experiment [kg] (0.1)")
    p.add_argument("--viscous", type=_non_negative_float, help="viscous friction of every motor [N·m·s/rad] "
                   "(default: 0.04-0.06 per motor, quick none)")
    p.add_argument("--coulomb", type=_non_negative_float, help="Coulomb friction of every motor [N·m] "
                   "(default: 0.25-0.35 per motor, quick none)")
    p.add_argument("--torque-noise", type=_non_negative_float, help="torque measurement noise std [N·m] (0.05)")
    p.add_argument("--quantization", type=int, metavar="COUNTS", help="encoder counts a turn, 0 = ideal (131072)")
    p.add_argument("--didim-iterations", type=_positive_int, help="DIDIM Gauss-Newton steps (default: 3, quick 1)")
    p.add_argument("--seed", type=int, help="seed of every random choice (1)")
    p.add_argument("--out", help="write every number as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_identify)


def _cmd_capability(args: argparse.Namespace) -> int:
    import math
    from pathlib import Path

    from .errors import InvalidParameterError

    # every argument checked before the models are built
    for name in ("x", "xdot"):
        value = getattr(args, name)
        if value is not None and not all(math.isfinite(v) for v in value):
            raise InvalidParameterError(f"--{name} must be three finite numbers, got {value}")
    if args.limit is not None and not (math.isfinite(args.limit) and args.limit > 0):
        raise InvalidParameterError(f"--limit must be a number > 0 [N·m], got {args.limit}")
    if args.itot is not None and (args.model != "simplified" or not (math.isfinite(args.itot) and args.itot > 0)):
        raise InvalidParameterError("--itot sets the simplified model's Itot (a number > 0 [kg·m²])")
    if args.map_n < 5:
        raise InvalidParameterError(f"--map-n must be at least 5, got {args.map_n}")
    if args.map is not None and not Path(args.map).resolve().parent.is_dir():
        raise InvalidParameterError(f"--map: the folder of {args.map} does not exist")

    import numpy as np

    from .capability import STANDARD_GRAVITY, acceleration_capability
    from .params import PAPER_ITOT, R4Params

    params = R4Params.load(args.params) if args.params else R4Params()
    if args.model == "simplified":
        from .simplified import SimplifiedModel

        model = SimplifiedModel(params, itot=PAPER_ITOT if args.itot is None else args.itot)
    else:
        from .closed_loop import ClosedLoopModel

        model = ClosedLoopModel(params, gravity=not args.no_gravity)
    x = params.home if args.x is None else args.x
    cases = {"4 motors": ()} | {f"motor {k} failed": (k,) for k in range(4)}
    caps = {label: acceleration_capability(model, x, args.xdot, limits=args.limit, failed=f)
            for label, f in cases.items()}
    chosen = caps["4 motors" if args.failed is None else f"motor {args.failed} failed"]

    def g(v):
        return f"{v:9.2f} m/s² = {v / STANDARD_GRAVITY:7.2f} G"

    up, down = chosen.along([0, 0, 1]), chosen.along([0, 0, -1])
    print(f"acceleration capability of {model!r} at x = {chosen.x.tolist()} m, ẋ = {chosen.xdot.tolist()} m/s")
    print(f"torque bounds {chosen.limits.tolist()} N·m; G = {STANDARD_GRAVITY} m/s² (standard gravity)\n")
    print(f"  isotropic radius (ball about ẍ = 0)   {g(chosen.isotropic)}"
          + ("" if chosen.margin >= 0 else f"  (0 ∉ set: margin {chosen.margin:.2f} m/s²)"))
    print(f"  isotropic radius, 2-norm split τ = Hᵀf {g(chosen.min_norm_isotropic)}")
    direction = np.round(chosen.best_direction, 4).tolist()
    print(f"  best-direction maximum                {g(chosen.best)} along {direction}")
    print(f"  maximum straight up (+z)              {g(up.maximum)}")
    print(f"  maximum straight down (−z)            {g(down.maximum)}")
    print(f"  facets of the set                     {len(chosen.force_offsets)}\n")
    print("| case | isotropic [G] | 2-norm split [G] | best [G] |")
    print("|---|---|---|---|")
    for label, cap in caps.items():
        print(f"| {label} | {cap.isotropic_g:.2f} | {cap.min_norm_isotropic_g:.2f} | {cap.best_g:.2f} |")
    if args.map:
        from .capability_maps import capability_slice
        from .capability_plots import WORST, plot_capability_maps

        failures = {k: v for k, v in cases.items() if k == "4 motors" or len(v) == 1}
        maps = [capability_slice(model, "xy", float(x[2]), n=args.map_n, xdot=args.xdot, limits=args.limit,
                                 failures=failures),
                capability_slice(model, "xz", float(x[1]), n=args.map_n, xdot=args.xdot, limits=args.limit,
                                 failures=failures)]
        columns = ["4 motors", WORST] + ([] if args.failed is None else [f"motor {args.failed} failed"])
        path = plot_capability_maps(maps, args.map, columns=columns, title=f"{model!r}")
        print(f"\nwrote {path}")
    return 0


def _cmd_cycle(args: argparse.Namespace) -> int:
    """The time-optimal cycle (issue 16): r4pin.timing."""
    import json
    import math

    from .errors import InvalidParameterError

    if args.limit is not None and not (math.isfinite(args.limit) and args.limit > 0):
        raise InvalidParameterError(f"--limit must be a number > 0 [N·m], got {args.limit}")
    if args.path == "waypoints" and not args.points:
        raise InvalidParameterError("--path waypoints needs --points X,Y,Z X,Y,Z ... [m]")
    if args.path != "waypoints" and args.points:
        raise InvalidParameterError("--points goes with --path waypoints")
    points = None
    if args.points:
        try:
            points = [[float(v) for v in p.split(",")] for p in args.points]
        except ValueError as exc:
            raise InvalidParameterError(f"--points must be X,Y,Z triples [m], got {args.points}") from exc
        if any(len(p) != 3 for p in points):
            raise InvalidParameterError(f"--points must be X,Y,Z triples [m], got {args.points}")
    from .params import R4Params
    from .timing import adept_cycle, optimal_cycle, paper_cycle, waypoint_cycle
    from .timing.verification import check_move

    params = R4Params.load(args.params) if args.params else R4Params()
    if args.model == "simplified":
        from .simplified import SimplifiedModel

        model = SimplifiedModel(params)
    else:
        from .closed_loop import ClosedLoopModel

        model = ClosedLoopModel(params)
    cycle = {"paper": paper_cycle, "adept": lambda: adept_cycle(blend=args.blend),
             "waypoints": lambda: waypoint_cycle(points)}[args.path]()
    timing = optimal_cycle(model, cycle, limits=args.limit, failed=() if args.failed is None else (args.failed,),
                           split=args.split, grid=args.grid, motor_speed=args.motor_speed, margin=args.margin)
    out = timing.summary()
    out["max_usage"] = max(check_move(model, m).max_usage for m in timing.moves)
    print(f"time-optimal {cycle.name} cycle ({cycle.description}), {model!r}")
    print(f"split {args.split}, bounds {out['bounds']} N·m, grid {args.grid}, motor speed limit "
          f"{'none' if args.motor_speed is None else f'{args.motor_speed:g} rad/s'}\n")
    print(f"  cycle time        {1e3 * out['cycle_time']:.2f} ms  ({out['cycles_per_minute']:.0f} cycles/min)")
    print(f"  move times        {', '.join(f'{1e3 * t:.2f}' for t in out['move_times'])} ms")
    print(f"  peak acceleration {out['peak_acceleration_g']:.1f} G")
    print(f"  max torque usage  {out['max_usage']:.4f} (inverse dynamics at 8 instants a grid segment)")
    if args.out:
        from .params import atomic_write_text

        atomic_write_text(args.out, json.dumps(out, indent=1, sort_keys=True) + "\n")
        print(f"\nwrote {args.out}")
    return 0


def _add_cycle(sub) -> None:
    p = sub.add_parser("cycle", help="the fastest cycle along a path under the torque limits (TOPP-RA)",
                       description="Time-optimal rest-to-rest moves along the paper's square cycle, the standard "
                                   "25/305/25 mm cycle or your waypoints, with four motors (exact force set), one "
                                   "failed, or the 2-norm split of today's controllers.",
                       epilog="example: r4pin cycle --path adept --failed 0")
    p.add_argument("--path", choices=("paper", "adept", "waypoints"), default="adept", help="the cycle (adept)")
    p.add_argument("--points", nargs="+", metavar="X,Y,Z", help="waypoints [m] for --path waypoints")
    p.add_argument("--blend", type=_non_negative_float, default=0.0125, help="adept corner radius [m] (0.0125)")
    p.add_argument("--model", choices=("simplified", "closed-loop"), default="closed-loop", help="dynamics")
    p.add_argument("--split", choices=("exact", "2-norm"), default="exact", help="torque split assumed (exact)")
    p.add_argument("--failed", type=int, choices=range(4), help="a failed (free-swinging) motor")
    p.add_argument("--limit", type=float, help="torque bound of every motor [N·m] (default: 127)")
    p.add_argument("--motor-speed", type=_positive_float, help="motor speed limit [rad/s] (default: none)")
    p.add_argument("--margin", type=float, default=0.0, help="share of the limits kept for feedback, in [0, 1)")
    p.add_argument("--grid", type=_positive_int, default=400, help="grid segments a move (400)")
    p.add_argument("--params", help="TOML parameter file (default: the paper's robot)")
    p.add_argument("--out", help="write the numbers as JSON")
    p.set_defaults(func=_cmd_cycle)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="r4pin", description="Model, simulate and control the R4 parallel robot.")
    parser.add_argument("--version", action="store_true", help="print the r4pin version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("home", help="the robot at home: joint angles, Jacobian, Cartesian inertia")
    p.add_argument("--params", help="TOML parameter file (default: the paper's robot)")
    p.set_defaults(func=_cmd_home)

    p = sub.add_parser("urdf", help="generate the URDF trees, SRDF and loop-closure files from the parameters")
    p.add_argument("--out", help="folder for r4_description/ and r4_parallelogram_description/ "
                   "(default: the repository's urdf/)")
    p.add_argument("--params", help="TOML parameter file (default: the paper's robot)")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("report", help="the validation report: model fidelity, Tables 4-5, robustness")
    p.add_argument("--out", help="report folder (default validation/reports, or validation/reports/quick)")
    p.add_argument("--quick", action="store_true", help="small variants of every part (under a minute)")
    p.add_argument("--check", action="store_true",
                   help="regenerate in a scratch folder and compare every number with the summary.json in --out")
    p.add_argument("--workers", type=_positive_int, default=2, help="simulation processes (default 2)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("view", help="watch the R4 track in a meshcat scene (browser), or export it as HTML")
    p.add_argument("--case", choices=("spiral", "pick-and-place"), default="pick-and-place", help="case study")
    p.add_argument("--controller", choices=_CONTROLLERS, default="dual-space", help="control law")
    p.add_argument("--plant", choices=("simplified", "closed-loop"), default="closed-loop", help="plant model")
    p.add_argument("--compare", choices=_CONTROLLERS + ("simplified", "closed-loop"),
                   help="a second robot beside the first: another controller, or the same one on another plant")
    p.add_argument("--result", nargs="+", metavar="FILE", help="play saved results (r4pin simulate --out) instead")
    p.add_argument("--start", type=float, help="first simulated instant shown [s]")
    p.add_argument("--end", type=float, help="last simulated instant shown [s]")
    p.add_argument("--slow-motion", type=float, default=20.0, help="wall seconds per simulated second (20)")
    p.add_argument("--magnify", type=float, help="tracking-error magnification (default: automatic, the largest "
                   "error drawn 5 cm)")
    p.add_argument("--frame-dt", type=float, default=1e-3, help="simulated time between frames [s] (1e-3)")
    p.add_argument("--no-loop", action="store_true", help="play once")
    p.add_argument("--export", metavar="FILE.html", help="write a self-contained HTML animation")
    p.add_argument("--open", action="store_true", help="also open the live scene in the default browser")
    p.add_argument("--serve-for", type=float, help="seconds to keep the live scene up (default: until Ctrl+C; "
                   "with --export: do not serve)")
    for name in ("--params", "--plant-params"):
        p.add_argument(name, help="TOML parameter file")
    p.add_argument("--itot", type=float, help="Itot of the simplified plant [kg·m²]")
    p.add_argument("--kffa", type=float, help="Kffa [kg·m²]")
    p.add_argument("--kffc", type=float, help="Kffc [kg]")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("bench", help="per-sample wall times against MuJoCo, one core")
    p.add_argument("--repeats", type=_positive_int, default=5, help="repetitions, median reported (5)")
    p.add_argument("--quick", action="store_true", help="fewer iterations")
    p.add_argument("--first-use", action="store_true",
                   help="also time the hot path's compilation on first use (empty numba cache; a minute or more)")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("params", help="write the default parameters as an editable TOML file")
    p.add_argument("--out", required=True, help="file to write")
    p.set_defaults(func=_cmd_params)

    p = sub.add_parser(
        "capability", help="acceleration capability at a plate state: the set bounded torques reach, failures",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="The exact set of plate accelerations reachable with |τ_i| ≤ Γmax at one plate state\n"
        "(the image of a zonotope; r4pin.capability), in m/s² and G (9.80665 m/s²): isotropic radius,\n"
        "the same with today's 2-norm torque split, best direction, straight up and down; then a table\n"
        "of 4 motors and each single failure (a failed motor swings free: no torque, inertia kept).",
        epilog="example:\n  r4pin capability --model closed-loop --failed 2 --x 0.1 0 -0.55 --map capability.png\n")
    p.add_argument("--model", choices=("simplified", "closed-loop"), default="closed-loop",
                   help="dynamic model (default: closed-loop)")
    p.add_argument("--no-gravity", action="store_true", help="closed-loop model without gravity (default: with)")
    p.add_argument("--itot", type=float, help="Itot of the simplified model [kg·m²] (default: the paper's 0.012)")
    p.add_argument("--x", type=float, nargs=3, metavar=("X", "Y", "Z"), help="plate position [m] (default: home)")
    p.add_argument("--xdot", type=float, nargs=3, metavar=("VX", "VY", "VZ"), help="plate velocity [m/s] (default 0)")
    p.add_argument("--failed", type=int, choices=range(4), metavar="K",
                   help="show the robot with motor K (0..3) failed in detail (default: 4 motors)")
    p.add_argument("--limit", type=float, help="torque bound of every motor [N·m] (default: Γmax, 127)")
    p.add_argument("--params", help="TOML parameter file (default: the paper's robot)")
    p.add_argument("--map", metavar="FILE.png", help="also write heat maps of the isotropic radius (x–y at the "
                   "point's z, x–z at its y; default: none)")
    p.add_argument("--map-n", type=int, default=41, help="grid points per axis of the maps (default 41)")
    p.set_defaults(func=_cmd_capability)

    p = sub.add_parser("simulate", help="run a case study in closed loop at 10 kHz and print its metrics")
    p.add_argument("--case", choices=("spiral", "pick-and-place"), default="spiral", help="case study (spec §4–5)")
    p.add_argument("--controller", choices=_CONTROLLERS, default="dual-space", help="control law")
    p.add_argument("--plant", choices=("simplified", "closed-loop"), default="simplified", help="plant model")
    p.add_argument("--itot", type=float, help="Itot of the simplified plant [kg·m²] (default 0.012; Table 2: 0.0093)")
    p.add_argument("--kffa", type=float, help="Kffa [kg·m²] of dual-space, Itot of computed-torque's model")
    p.add_argument("--kffc", type=float, help="Kffc [kg] of dual-space, Mtot of computed-torque's model")
    p.add_argument("--params", help="TOML parameter file of the robot and gains (default: the paper's)")
    p.add_argument("--plant-params", help="TOML parameter file of the plant only (e.g. with leg errors)")
    p.add_argument("--duration", type=float, help="simulated time [s] (default: the whole case)")
    p.add_argument("--quantization", type=int, metavar="COUNTS", help="encoder counts per revolution")
    p.add_argument("--noise", type=float, default=0.0, metavar="STD", help="encoder noise std [rad]")
    p.add_argument("--delay", action="store_true", help="one-sample computation delay")
    p.add_argument("--seed", type=int, help="seed of the noise generator")
    p.add_argument("--substeps", type=int, default=1, help="RK4 steps per 0.1 ms sample (default 1)")
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"),
                   help="metrics window [s] (default: the paper's [10.46, 10.64] s for the spiral)")
    p.add_argument("--out", required=True, help="result file to write (.npz)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_simulate)

    _add_identify(sub)
    _add_cycle(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from . import __version__

        print(__version__)
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from .errors import R4Error

    try:
        return args.func(args)
    except R4Error as exc:
        print(f"r4pin {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
