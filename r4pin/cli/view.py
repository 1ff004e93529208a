"""``r4pin view``: the R4 tracking in a meshcat scene, or exported as HTML."""

from __future__ import annotations

import argparse
import sys
from functools import partial

from .common import (
    _CONTROLLERS,
    PLANTS,
    _case_duration,
    _command,
    _compare_name,
    _number,
    _quiet,
    _run_options,
    _setup,
    _UsageError,
)


def _check_view(args: argparse.Namespace) -> None:
    from ..paths import check_output_path

    if args.start is not None and args.end is not None and not args.start < args.end:
        raise _UsageError(f"--start {args.start:g} --end {args.end:g}: the window needs start < end")
    if args.result and args.compare:
        raise _UsageError("--compare simulates a second robot; with --result, give two result files instead")
    if args.export:
        args.export = str(check_output_path(args.export, "--export"))


def _cmd_view(args: argparse.Namespace) -> int:
    from ..simulation.loop import simulate
    from ..simulation.warmup import REHEARSAL, ensure_warm_for_run
    from ..viewer.player import (
        PlaybackOptions,
        build_playback,
        check_export_size,
        export_html,
        new_visualizer,
        serve,
    )
    from ..viewer.scene import Motion, require_meshcat, run_label

    require_meshcat()
    _check_view(args)
    options = PlaybackOptions(slow_motion=args.slow_motion, magnify=args.magnify, loop=not args.no_loop,
                              frame_dt=args.frame_dt)
    start, end = args.start, args.end
    motions = []
    if args.result:
        from ..simulation.results import SimulationResult

        if len(args.result) > 2:
            raise _UsageError("the viewer shows one or two motions: give at most two result files")
        results = [SimulationResult.load(path) for path in args.result]
        motions = [Motion.from_result(r, label=run_label(r.metadata)).window(start, end) for r in results]
        if args.export:
            check_export_size(options, [len(m.t) for m in motions], [float(m.t[-1] - m.t[0]) for m in motions],
                              force=args.force)
    else:
        if args.case == "spiral" and start is None and end is None:
            start, end = 10.3, 10.8  # around the paper's analysis window [10.46, 10.64] s
        duration = _case_duration(args.case)
        if start is not None and start >= duration:
            raise _UsageError(f"--start {start:g}: the {args.case} case lasts {duration:g} s")
        runs = [(args.controller, args.plant)]
        if args.compare in PLANTS:
            runs.append((args.controller, args.compare))
        elif args.compare is not None:
            runs.append((args.compare, args.plant))
        shown = min(duration, end if end is not None else duration) - (start or 0.0)
        if args.export:
            check_export_size(options, None, [shown] * len(runs), force=args.force)
        setups = [(c, p, _setup(args, c, p)) for c, p in runs]  # every file and option read before simulating
        for controller_name, plant_name, (_, trajectory, controller, plant) in setups:
            sim_end = min(trajectory.duration, end) if end is not None else None
            ensure_warm_for_run(controller, plant, partial(simulate, trajectory, controller, plant,
                                                           duration=REHEARSAL), quiet=_quiet(args))
            print(f"simulating {args.case}: {controller_name} on the {plant_name} plant ...", file=sys.stderr)
            result = simulate(trajectory, controller, plant, duration=sim_end)
            motions.append(Motion.from_result(result, label=f"{controller_name} on {plant_name}"))
        motions = [m.window(start, end) for m in motions]
    vis = new_visualizer(quiet=bool(args.export) and args.serve_for is None and not args.open)
    try:
        playback = build_playback(motions, options=options, vis=vis, progress=sys.stderr.isatty())
        if args.export:
            path = export_html(playback, args.export)
            print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in a browser, no Python needed")
            if args.serve_for is None and not args.open:
                return 0
        if args.open:
            playback.vis.open()
        serve(playback, seconds=args.serve_for)
    finally:
        proc = getattr(vis.window, "server_proc", None)  # meshcat 0.3.2 has no working close()
        if proc is not None:
            proc.terminate()
    return 0


_GAUGE = ("Each robot is drawn with its tracking error magnified (--magnify) beside a translucent green ghost at "
          "the desired pose; its drawn plate path is red (first robot, left) or blue (second, right), the desired "
          "path green. The error gauge is the grey ruler under each robot: its red or blue marker shows the "
          "current tracking error |e| = |x_d - x| at 1 cm per mm, with a tick every 5 mm.")


def add(sub) -> None:
    """Add the ``view`` subcommand to ``sub``."""
    from ..viewer.player import MAX_EXPORT_MB

    p = _command(sub, "view", "watch the R4 track in a meshcat scene (browser), or export it as HTML",
                 "Simulate a case study (or load saved runs) and play it in slow motion in a meshcat scene, live "
                 "in the browser or as a self-contained HTML file (--export). " + _GAUGE + " An export is "
                 f"refused above {MAX_EXPORT_MB} MB (estimated before anything runs) unless --force; the "
                 "viewer needs the viewer extra (pip install \"r4pin[viewer]\").",
                 ["r4pin view --export pick_and_place.html",
                  "r4pin view --case spiral --compare pid --start 10.4 --end 10.7 --export spiral.html",
                  "r4pin simulate --out run.npz && r4pin view --result run.npz --start 0.1 --end 0.3"], _cmd_view)
    _run_options(p)
    p.add_argument("--compare", type=_compare_name, metavar="NAME",
                   help=f"a second robot beside the first: another controller ({', '.join(_CONTROLLERS)} or "
                        f"package.module:ClassName), or the same one on another plant ({', '.join(PLANTS)})")
    p.add_argument("--result", nargs="+", metavar="FILE",
                   help="play one or two saved results (r4pin simulate --out) instead of simulating; --start/--end "
                        "select the part shown")
    p.add_argument("--start", type=_number(0.0), help="first simulated instant shown [s] (default: the start; "
                   "10.3 s for the spiral)")
    p.add_argument("--end", type=_number(0.0, strict=True), help="last simulated instant shown [s] (default: the end; "
                   "10.8 s for the spiral)")
    p.add_argument("--slow-motion", type=_number(1.0), default=20.0, help="wall seconds per simulated second")
    p.add_argument("--magnify", type=_number(1.0), help="tracking-error magnification (default: automatic, the "
                   "largest error drawn 5 cm)")
    p.add_argument("--frame-dt", type=_number(0.0, strict=True), default=1e-3,
                   help="simulated time between frames [s]")
    p.add_argument("--no-loop", action="store_true", help="play once")
    p.add_argument("--export", metavar="FILE.html", help="write a self-contained HTML animation (no server kept)")
    p.add_argument("--force", action="store_true", help=f"export even above {MAX_EXPORT_MB} MB")
    p.add_argument("--open", action="store_true", help="also open the live scene in the default browser")
    p.add_argument("--serve-for", type=_number(0.0), help="seconds to keep the live scene up (default: until "
                   "Ctrl+C; with --export: do not serve)")
