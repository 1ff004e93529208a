"""``r4pin simulate``: a case study in closed loop at 10 kHz, its metrics and result file."""

from __future__ import annotations

import argparse
import functools
import sys

from .common import (
    _announce,
    _case_duration,
    _command,
    _failure,
    _number,
    _positive_int,
    _quiet,
    _run_options,
    _setup,
    _UsageError,
    _write_result,
)


def _check_simulate(args: argparse.Namespace) -> None:
    """Everything simulate can check before simulating."""
    from ..paths import check_output_path

    duration = _case_duration(args.case) if args.duration is None else args.duration
    if args.window is not None:
        t0, t1 = args.window
        if not (0.0 <= t0 < t1 <= duration + 1e-12):
            raise _UsageError(f"--window {t0:g} {t1:g}: needs 0 <= T0 < T1 <= the simulated duration ({duration:g} s)")
    if args.out is None:
        if args.stream:
            raise _UsageError("--stream writes the record to --out as the run goes: give --out FILE.npz")
        return
    args.out = str(check_output_path(args.out, "--out"))


class _StageBar:
    """A progress bar per stage of a run (simulate's ``progress`` with a ``stage`` method): the check of the
    reference, the run, the save."""

    UNITS = {"check": "sample", "run": "sample", "save": "B"}

    def __init__(self, desc: str):
        self.desc, self.bar = desc, None

    def stage(self, name: str, total: int) -> None:
        from tqdm import tqdm

        self.close()
        self.bar = tqdm(total=total, unit=self.UNITS.get(name, "it"), unit_scale=True, file=sys.stderr,
                        desc=f"{self.desc}: {name}")

    def __call__(self, n: int) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _cmd_simulate(args: argparse.Namespace) -> int:
    import time

    from ..errors import SimulationDivergedError
    from ..simulation.loop import simulate
    from ..simulation.metrics import PAPER_SPIRAL_WINDOW, metrics
    from ..simulation.warmup import REHEARSAL, compile_controller, ensure_warm_for_run

    _check_simulate(args)
    _announce(args)  # the first-use notice at once: building the run below may already compile
    params, trajectory, controller, plant = _setup(args, args.controller, args.plant)
    options = dict(substeps=args.substeps, quantization=args.quantization, noise=args.noise, delay=args.delay,
                   seed=args.seed, failure=_failure(args))
    # this run's kernels (its plant's step, its law, the loop for them), compiled before the clock starts
    rehearsal = functools.partial(simulate, trajectory, controller, plant, duration=REHEARSAL, **options)
    ensure_warm_for_run(controller, plant, rehearsal, quiet=_quiet(args))
    law_s = compile_controller(controller)  # a law of one's own: compiled (or loaded) before the clock starts
    bar = None
    if not args.quiet and sys.stderr.isatty():
        bar = _StageBar(f"{args.case} {args.controller}")
    start = time.perf_counter()
    try:
        result = simulate(trajectory, controller, plant, duration=args.duration, record_every=args.record_every,
                          out=args.out if args.stream else None, progress=bar, **options)
    except SimulationDivergedError as exc:
        partial = exc.result
        if partial is not None and args.out is None:
            if bar is not None:
                bar.close()
            print(f"r4pin simulate: error: {exc}\n(the partial result, {len(partial)} samples, is not saved: "
                  "--out FILE.npz keeps it)", file=sys.stderr)
            return 1
        if partial is not None:
            path, _ = _write_result(lambda p: partial.save(p, progress=bar), args.out, "simulate")
            rows = len(partial)
        else:  # streamed: the partial result is already in its file
            from ..simulation.results import SimulationResult

            path, rows = exc.path, len(SimulationResult.load(exc.path))
        if bar is not None:
            bar.close()
        print(f"r4pin simulate: error: {exc}\n(the partial result, {rows} samples, is in {path})", file=sys.stderr)
        return 1
    except BaseException:
        if bar is not None:
            bar.close()
        raise
    if bar is not None and args.stream:
        bar.close()
    wall = time.perf_counter() - start
    if args.stream:
        from ..simulation.results import SimulationResult

        path, result, lost = result, SimulationResult.load(result), None
    elif args.out is None:
        if bar is not None:
            bar.close()
        path, lost = None, None
    else:
        try:
            path, lost = _write_result(lambda p: result.save(p, progress=bar), args.out, "simulate")
        finally:
            if bar is not None:
                bar.close()
    if args.window is not None:
        window = tuple(args.window)
    elif args.case == "spiral" and result.t[-1] >= PAPER_SPIRAL_WINDOW[1]:
        window = PAPER_SPIRAL_WINDOW
    else:
        window = None
    stops = None
    if args.case == "pick-and-place":
        stops = [t for t in trajectory.stop_times if t <= result.t[-1] + 1e-9] or None
    compiled = f"; its law compiled in {law_s:.1f} s before" if law_s > 0.5 else ""
    print(f"{args.case}, {controller!r} on {plant!r}: {len(result)} samples in {wall:.2f} s "
          f"({wall / len(result) * 1e6:.1f} µs a sample, the run's wall time: compilation excluded{compiled}); "
          + (f"wrote {path}\n" if path is not None else "not saved (--out FILE.npz saves it with its configuration)\n"))
    print(metrics(result, window=window, stop_times=stops).table())
    return 0 if lost is None else 1


def add(sub) -> None:
    """Add the ``simulate`` subcommand to ``sub``."""
    p = _command(sub, "simulate", "run a case study in closed loop at 10 kHz and print its metrics",
                 "Simulate the sampled controller at 10 kHz on a plant along a case study (docs/model.md §3-5), "
                 "save the run with its configuration (.npz) and print the tracking metrics of Tables 4-5.",
                 ["r4pin simulate --out run.npz",
                  "r4pin simulate --case spiral --plant simplified --controller pid --out pid.npz",
                  "r4pin simulate --case spiral --duration 10.7 --window 10.46 10.64 --noise 2e-5 --out noisy.npz"],
                 _cmd_simulate)
    _run_options(p)
    p.add_argument("--duration", type=_number(0.0, strict=True),
                   help="simulated time [s] (default: the whole case, 20 s spiral, 0.56 s pick-and-place)")
    p.add_argument("--quantization", type=_positive_int, metavar="COUNTS",
                   help="encoder counts per revolution (default: ideal encoders)")
    p.add_argument("--noise", type=_number(0.0), default=0.0, metavar="STD", help="encoder noise std [rad]")
    p.add_argument("--delay", action="store_true", help="one-sample computation delay")
    p.add_argument("--seed", type=int, help="seed of the noise generator (default: drawn and recorded)")
    p.add_argument("--substeps", type=_positive_int, default=1, help="RK4 steps per 0.1 ms sample")
    p.add_argument("--fail-motor", type=int, choices=range(4), metavar="K",
                   help="a plant motor (0-3) that stops giving torque from --fail-at on")
    p.add_argument("--fail-at", type=_number(0.0), metavar="T", help="when it fails [s] (default 0)")
    p.add_argument("--fail-mode", choices=("free", "stuck"), default="free",
                   help="a failed motor swings free or sticks at its torque")
    p.add_argument("--reconfigure-at", type=_number(0.0), metavar="T",
                   help="the controller learns of the failure at T [s] and distributes over the three others "
                        "(default: it is not told)")
    p.add_argument("--window", type=_number(0.0), nargs=2, metavar=("T0", "T1"),
                   help="metrics window [s] (default: the paper's [10.46, 10.64] s for the spiral, the whole run "
                        "otherwise)")
    p.add_argument("--out", help="result file to write (.npz; default: the metrics are printed, the run not saved)")
    p.add_argument("--record-every", type=_positive_int, default=1, metavar="N",
                   help="keep every N-th sample in the record (the run still computes every one)")
    p.add_argument("--stream", action="store_true",
                   help="write the record to --out as the run goes (constant memory; for long runs)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
