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
            diffs = check(out, args.quick, scratch, progress=progress, workers=args.workers, studies=args.studies)
        if diffs:
            print(f"r4pin report --check: {len(diffs)} number(s) differ from {out / 'summary.json'}:", file=sys.stderr)
            for d in diffs[:50]:
                print(f"  {d}", file=sys.stderr)
            return 1
        print(f"r4pin report --check: every number of {out / 'summary.json'} reproduced")
        return 0
    generate(out, quick=args.quick, progress=progress, workers=args.workers, studies=args.studies)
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

    print(run_bench(repeats=args.repeats, quick=args.quick))
    return 0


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
    p.add_argument("--studies", choices=("off", "quick", "report", "full"),
                   help="size of part 4, the shipped studies on Dask (default: quick with --quick, else report; "
                   "full: the shipped sizes, hours on two cores today)")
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
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("params", help="write the default parameters as an editable TOML file")
    p.add_argument("--out", required=True, help="file to write")
    p.set_defaults(func=_cmd_params)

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

    _add_sweep_parser(sub)
    return parser


# ---------------------------------------------------------------------------------------------- sweep
_SWEEP_EXAMPLE = """examples:
  r4pin sweep --list
  r4pin sweep mc-robustness --out mc.zarr --draws 200          # a shipped study, 200 draws, one worker per core
  r4pin sweep my-study.toml --out runs.zarr --workers 2         # rerun the same line to resume after a crash
  r4pin sweep my-study.toml --out runs.zarr --scheduler tcp://10.0.0.5:8786
  r4pin sweep gain-map --out map.zarr --set case=\"spiral-quick\" --set plant.kind=\"simplified\"
  r4pin sweep --summary runs.zarr --plots runs-summary/"""


def _parse_setting(text: str):
    import tomllib

    path, sep, value = text.partition("=")
    if not sep or not path.strip():
        raise argparse.ArgumentTypeError(f"expected PATH=VALUE (a TOML value), got {text!r}")
    try:
        return path.strip(), tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return path.strip(), value  # a bare word: a string


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .errors import InvalidInputError

    if args.list:
        from .study.spec import Study, shipped_studies

        for name, path in shipped_studies().items():
            study = Study.load(path)
            first = study.description.strip().splitlines()[0] if study.description.strip() else ""
            print(f"{name}: {len(study.runs())} runs. {first}")
        return 0
    if args.summary:
        if args.study or args.out:
            raise InvalidInputError("--summary STORE takes no STUDY and no --out")
        from .study.summary import summarize, write_summary

        summary = summarize(args.summary)
        plots = write_summary(summary, args.plots or f"{str(args.summary).rstrip('/')}.summary")
        print(summary.text())
        print(f"\nplots: {', '.join(str(p) for p in plots)}")
        return 0
    if not args.study or not (args.out or args.dry_run):
        raise InvalidInputError("give a STUDY (a TOML file or a shipped study's name) and --out STORE "
                                "(or --summary STORE, or --list)")
    from .study.spec import load_study
    from .study.store import require

    study = load_study(args.study)
    if args.draws is not None or args.set:
        study = study.with_changes(draws=args.draws, settings=dict(args.set or []))
    runs = study.runs()  # every run's configuration is checked here, before any work
    if args.dry_run:
        for run in runs[:20]:
            print(f"{run.index:6d} {run.run_id} " + ", ".join(f"{k}={v}" for k, v in run.values.items()))
        print(f"{study.name}: {len(runs)} runs" + (" (first 20 shown)" if len(runs) > 20 else ""))
        return 0
    require("dask", "distributed", "zarr")
    from .study.engine import run_study

    try:
        report = run_study(study, args.out, workers=args.workers, scheduler=args.scheduler,
                           progress=not args.no_progress, retry_failed=args.retry_failed)
    except KeyboardInterrupt:
        print(f"r4pin sweep: interrupted; every run written to {args.out} is complete: rerun to resume",
              file=sys.stderr)
        return 130
    counts = ", ".join(f"{v} {k}" for k, v in report.counts.items() if v)
    print(f"{study.name}: {report.total} runs in {args.out}: {report.already_done} already done, "
          f"{report.computed} computed now ({report.failed} failed) in {report.wall_s:.1f} s; store: {counts}")
    return 0 if report.counts.get("not done", 0) == 0 else 1


def _add_sweep_parser(sub) -> None:
    p = sub.add_parser("sweep", help="run a study (grids, Monte Carlo) on Dask into a resumable Zarr store",
                       description="Run every run of a study not yet in the store, on a Dask cluster, writing each "
                       "as it finishes; kill it and rerun the same command to resume. Studies: TOML files "
                       "(see r4pin/study/studies/), or a shipped study's name.",
                       epilog=_SWEEP_EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("study", nargs="?", help="study TOML file, or the name of a shipped study (--list)")
    p.add_argument("--out", help="the Zarr store (a folder; created, or resumed if it holds this study)")
    p.add_argument("--workers", type=_positive_int, help="worker processes of the local cluster "
                   "(default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use an existing Dask scheduler instead of a local "
                   "cluster (its workers need r4pin)")
    p.add_argument("--draws", type=int, help="number of random draws (default: the study's)")
    p.add_argument("--set", action="append", type=_parse_setting, metavar="PATH=VALUE",
                   help="change the base run, e.g. plant.kind=simplified or duration=2.0 (a TOML value, "
                   "or a bare word as a string; repeatable)")
    p.add_argument("--retry-failed", action="store_true", help="also recompute runs recorded as failed")
    p.add_argument("--dry-run", action="store_true", help="list the runs and stop")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--summary", metavar="STORE", help="print percentiles of a store and write its plots")
    p.add_argument("--plots", metavar="DIR", help="folder of the --summary plots (default: STORE.summary)")
    p.add_argument("--list", action="store_true", help="list the shipped studies")
    p.set_defaults(func=_cmd_sweep)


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
