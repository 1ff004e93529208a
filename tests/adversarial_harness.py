"""The adversarial harness (issue 19): every case of the adversarial suite with many examples, each call under
a time bound, and the table of outcomes (input class × cases tried × valid × typed error × generic error ×
hang × silent garbage).

Each case runs in a worker process (forked after the parent compiled and built what the cases need). The
worker reports the start and the outcome of every call; a call that has not returned after ``--timeout``
seconds is counted as a hang, the worker is killed (a LAPACK or compiled loop cannot be interrupted from
inside) and a new one resumes after that example (hypothesis is derandomized: the same examples in the same
order). A worker that dies (a crash) counts its call as a generic error.

Not collected by pytest (no ``test_`` prefix). Run from the repository root:

    .venv/bin/python tests/adversarial_harness.py --examples 3000 --out ADVERSARIAL-TABLE.md
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from adversarial_api import API_CASES  # noqa: E402
from adversarial_cases import CASES  # noqa: E402
from adversarial_values import GARBAGE, GENERIC, HANG, OK, OUTCOMES, TYPED, classify  # noqa: E402
from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402

ALL_CASES = CASES + API_CASES
STARTUP = 600.0  # the most a worker may take before its first call [s]


def _worker(index: int, examples: int, skip: int, conn) -> None:
    case = ALL_CASES[index]
    case.warm()
    counter = itertools.count()

    @settings(max_examples=examples, derandomize=True, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck), print_blob=False)
    @given(case.strategy)
    def run(args):
        i = next(counter)
        if i < skip:
            return
        conn.send(("start", i))
        outcome, detail = classify(case, args)
        conn.send(("done", i, outcome, detail[:300], repr(args)[:300] if outcome not in (OK, TYPED) else ""))

    run()
    conn.send(("end",))


def run_case(index: int, examples: int, timeout: float) -> tuple[dict, list, float]:
    """(counts per outcome, up to 5 (outcome, detail, args) of the bad ones, wall time [s]) of one case."""
    counts = dict.fromkeys(OUTCOMES, 0)
    bad = []
    skip, started = 0, time.perf_counter()
    ctx = mp.get_context("fork")
    while True:
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_worker, args=(index, examples, skip, child), daemon=True)
        proc.start()
        child.close()
        current, limit, finished = None, STARTUP, False
        while True:
            if not parent.poll(limit):
                counts[HANG] += 1
                bad.append((HANG, f"no answer after {limit:g} s", f"example {current}"))
                break
            try:
                msg = parent.recv()
            except EOFError:  # the worker died
                if current is not None:
                    counts[GENERIC] += 1
                    bad.append((GENERIC, f"the worker died (exit code {proc.exitcode})", f"example {current}"))
                else:
                    finished = True
                    bad.append((GENERIC, f"the worker died before a call (exit code {proc.exitcode})", ""))
                break
            if msg[0] == "start":
                current, limit = msg[1], timeout
            elif msg[0] == "done":
                _, i, outcome, detail, args = msg
                counts[outcome] += 1
                if outcome not in (OK, TYPED) and len(bad) < 5:
                    bad.append((outcome, detail, args))
                current, limit = None, timeout
            else:
                finished = True
                break
        if proc.is_alive():
            proc.kill()
        proc.join()
        parent.close()
        if finished or current is None:
            break
        skip = current + 1
    return counts, bad, time.perf_counter() - started


def table(rows) -> str:
    head = "| input class | cases tried | valid result | typed error | generic error | hang | silent garbage |"
    lines = [head, "|---|---:|---:|---:|---:|---:|---:|"]
    total = dict.fromkeys(OUTCOMES, 0)
    for name, counts, _bad, _wall in rows:
        for k in OUTCOMES:
            total[k] += counts[k]
        lines.append(f"| {name} | {sum(counts.values())} | " + " | ".join(str(counts[k]) for k in OUTCOMES) + " |")
    lines.append(f"| **all** | **{sum(total.values())}** | " + " | ".join(f"**{total[k]}**" for k in OUTCOMES)
                 + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", type=int, default=3000,
                        help="examples of a cheap case (a case with fewer in the suite gets proportionally fewer)")
    parser.add_argument("--timeout", type=float, default=20.0, help="time bound of one call [s] (a hang beyond)")
    parser.add_argument("--only", default=None, help="run the cases whose name contains this text")
    parser.add_argument("--out", default=None, help="also write the table (markdown) to this file")
    args = parser.parse_args(argv)
    chosen = [i for i, c in enumerate(ALL_CASES) if args.only is None or args.only in c.name]
    for i in chosen:  # compile and build once, in the parent: the forked workers inherit it
        ALL_CASES[i].warm()
    rows = []
    started = time.perf_counter()
    for i in chosen:
        case = ALL_CASES[i]
        n = max(1, round(args.examples * min(case.examples, 1000) / 1000))
        counts, bad, wall = run_case(i, n, max(args.timeout, 4 * case.deadline))
        rows.append((case.name, counts, bad, wall))
        print(f"{case.name}: {sum(counts.values())} cases in {wall:.1f} s: "
              + ", ".join(f"{k} {v}" for k, v in counts.items() if v), flush=True)
        for outcome, detail, example in bad:
            print(f"    {outcome}: {detail}\n        {example}", flush=True)
    wall = time.perf_counter() - started
    text = table(rows)
    command = "python tests/adversarial_harness.py " + " ".join(argv if argv is not None else sys.argv[1:])
    note = (f"\n\n`{command}`: {len(rows)} input classes in {wall:.0f} s on {os.cpu_count()} cores; each call "
            f"bounded to {args.timeout:g} s (or 4× the case's deadline) in a killable worker.\n")
    print("\n" + text + note)
    if args.out:
        details = ["", "Bad outcomes (first 5 per class):", ""]
        for name, _counts, bad, _wall in rows:
            details += [f"- {name}: {o}: {d} — {e}" for o, d, e in bad]
        Path(args.out).write_text(text + note + ("\n".join(details) + "\n" if len(details) > 3 else ""),
                                  encoding="utf-8")
    return 0 if all(c[GENERIC] == c[HANG] == c[GARBAGE] == 0 for _, c, _, _ in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
