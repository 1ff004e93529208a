"""``r4pin report``: the validation report, or its check against the committed numbers."""

from __future__ import annotations

import argparse
import sys

from .common import _command, _positive_int, _warm


def _report_out(args: argparse.Namespace):
    """The report folder: --out, else the source checkout's validation/reports[/quick], else ./r4pin-report[-quick]."""
    from pathlib import Path

    from ..paths import source_checkout

    if args.out:
        return Path(args.out).expanduser().absolute()
    checkout = source_checkout()
    if checkout is not None:
        base = checkout / "validation" / "reports"
        return base / "full" if args.full else base
    return Path.cwd() / ("r4pin-report-full" if args.full else "r4pin-report")


def _cmd_report(args: argparse.Namespace) -> int:
    import tempfile
    from pathlib import Path

    from ..paths import check_output_path
    from ..validation.report import SHIPPED_SUMMARIES, check, generate

    progress = not args.no_progress
    _warm(args)
    if args.check:
        # the committed numbers: --out, else those r4pin ships (the checkout's validation/reports, or their copy
        # in an installed package)
        if args.out:
            committed = Path(args.out).expanduser().absolute()
        else:
            committed = SHIPPED_SUMMARIES / "full" if args.full else SHIPPED_SUMMARIES
        summary = committed / "summary.json"
        if not summary.exists():
            print(f"r4pin report: error: no committed summary.json in {committed} to check against", file=sys.stderr)
            return 2
        with tempfile.TemporaryDirectory(prefix="r4pin-report-") as scratch:
            diffs, notes = check(committed, not args.full, scratch, progress=progress, workers=args.workers,
                                 studies=args.studies)
        for note in notes:
            print(f"r4pin report --check: {note}", file=sys.stderr)
        if diffs:
            print(f"r4pin report --check: {len(diffs)} number(s) differ from {summary}:", file=sys.stderr)
            for d in diffs[:50]:
                print(f"  {d}", file=sys.stderr)
            return 1
        print(f"r4pin report --check: every number of {summary} reproduced")
        return 0
    out = check_output_path(_report_out(args), "--out", directory=True, as_set=True)
    generate(out, quick=not args.full, progress=progress, workers=args.workers, keep_runs=args.keep_runs,
             studies=args.studies)
    runs = f", the runs in {out / 'runs'}" if args.keep_runs else ""
    print(f"wrote the report to {out}: {out / 'report.md'}, summary.json, timing.json and the figures{runs}")
    return 0


def add(sub) -> None:
    """Add the ``report`` subcommand to ``sub``."""
    p = _command(sub, "report", "the validation report: model fidelity, Tables 4-5, robustness, MuJoCo",
                 "Run the validation report: what the paper's simplified model gives up against the closed-loop "
                 "model, the paper's Tables 4 and 5 beside simulation, the robustness of the dual-space gain to "
                 "hardware effects, and the MuJoCo cross-check (with the mujoco extra). Writes report.md, "
                 "summary.json, timing.json and PNG figures into the report folder and prints its absolute path. "
                 "By default every part at its report size (about a minute once compiled); --full at the sizes "
                 "of the committed full report (many minutes: the 1000-draw study, the full identification).",
                 ["r4pin report --out /tmp/r4-report", "r4pin report --check",
                  "r4pin report --full --out report/ --keep-runs"], _cmd_report)
    p.add_argument("--out", help="report folder (default: validation/reports[/full] in a source checkout, "
                   "else ./r4pin-report[-full]; with --check: the folder whose summary.json is compared, by "
                   "default the committed one)")
    p.add_argument("--full", action="store_true", help="every part at its full size (the 20 s spiral, the full "
                   "identification, larger studies and grids: many minutes)")
    p.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)  # the default, still accepted
    p.add_argument("--check", action="store_true",
                   help="regenerate in a scratch folder and compare every number with the committed summary.json")
    p.add_argument("--studies", choices=("off", "quick", "report", "full"),
                   help="size of section 8, the shipped studies on Dask (default: quick, with --full report; "
                   "full: the shipped sizes)")
    p.add_argument("--keep-runs", action="store_true",
                   help="also save every simulation as .npz under OUT/runs (about 16 MB quick, 250 MB full)")
    p.add_argument("--workers", type=_positive_int, default=2, help="simulation processes")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
