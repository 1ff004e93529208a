"""Compile r4pin's kernels for this CPU once, ahead of their first use, in parallel processes (``r4pin warmup``).

numba compiles each kernel the first time a process calls it and keeps the
result in its on-disk cache (r4pin's folder: r4pin._numba_cache): a later
process loads it in milliseconds. :func:`warm_up` does the compiling on
purpose, group by group (:data:`TARGETS`), the independent groups in
separate processes that fill the same cache (the closed-loop plant's
generated terms, the slowest kernel, beside everything else), then the
groups that call into them. It leaves a marker in the cache folder
(:func:`is_warm`: this r4pin's sources, this numba, this CPU), so that the
command line, the report and a study's driver (before it starts its
workers) can call :func:`ensure_warm` and no worker compiles.

A controller of one's own compiles its law at its first use (seconds; its
own file's cache), outside these groups: :func:`compile_controller`.

One run needs far less than every group: :func:`ensure_warm_for_run` compiles
only its plant's step (in a second process), its controller's law and the
loop for the two (a rehearsal of the run over a few samples), and remembers
the pair (plant class, controller class) as compiled. ``r4pin simulate`` uses
it; the commands that run many kinds of runs (the report, studies, the bench)
compile every group.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from ._warmup_groups import (
    _GROUPS,
    REHEARSAL,
    _compile_for_a_run,
    _compile_group,
    _compile_step,
    _legs_at_level,
    _legs_for_checks,
)

__all__ = ["TARGETS", "warm_up", "is_warm", "announce", "ensure_warm", "cache_folder", "compile_controller",
           "WarmupReport", "run_key", "ensure_warm_for_run", "REHEARSAL"]

#: The groups of kernels, in the order they are compiled, each with the groups it needs compiled before it
#: (its kernels call theirs: compiling them again in another process would double the work).
TARGETS = {
    "closed-loop plant": (),
    "legs and kinematics": (),
    "simplified plant": (),
    "torque distribution": (),
    "controllers": ("legs and kinematics", "torque distribution"),
    "computed torque": ("closed-loop plant", "controllers", "simplified plant"),
    "the 10 kHz loop": ("closed-loop plant", "simplified plant", "controllers", "computed torque"),
    "the field's controllers": ("controllers", "computed torque"),
}


def cache_folder() -> Path:
    """The folder numba caches r4pin's kernels in."""
    import numba

    from .. import _numba_cache  # noqa: F401  (sets it)

    return Path(numba.config.CACHE_DIR) if numba.config.CACHE_DIR else Path(__file__).resolve().parent / "__pycache__"


def _fingerprint() -> dict:
    """What the compiled kernels depend on: r4pin's sources, numba and LLVM's target CPU."""
    import numba
    from llvmlite import binding as ll

    from .._numba_cache import source_digest

    return {"sources": source_digest(), "numba": numba.__version__, "cpu": ll.get_host_cpu_name(),
            "features": ll.get_host_cpu_features().flatten()}


def _marker() -> Path:
    return cache_folder() / "r4pin-warm.json"


def _runs_marker() -> Path:
    return cache_folder() / "r4pin-warm-runs.json"


def is_warm() -> bool:
    """Whether :func:`warm_up` ran to its end for these sources, this numba and this CPU (a cache filled)."""
    from numba import config

    if config.DISABLE_JIT:
        return True
    try:
        return json.loads(_marker().read_text()) == _fingerprint()
    except (OSError, ValueError):
        return False


class WarmupReport:
    """What :func:`warm_up` did: (group, seconds) in the order they ended, the wall time [s], the processes."""

    def __init__(self, groups: list[tuple[str, float]], wall: float, processes: int, folder: Path):
        self.groups, self.wall, self.processes, self.folder = groups, wall, processes, folder

    def text(self) -> str:
        lines = [f"compiled r4pin's kernels in {self.wall:.1f} s ({self.processes} processes), cached in {self.folder}"]
        lines += [f"  {name}: {seconds:.1f} s" for name, seconds in self.groups]
        return "\n".join(lines)


def warm_up(processes: int | None = None, progress: Callable[[int, int, str], None] | None = None) -> WarmupReport:
    """Compile every group of :data:`TARGETS` (loaded from the cache where it is already there), in up to
    ``processes`` processes at once (default: the CPUs this process may use, at most 4), a group once the
    groups it needs are done; then write the marker :func:`is_warm` reads. ``progress(k, n, name)`` is called as
    each group ends. Returns what was done."""
    from numba import config

    from .._validate import whole

    folder = cache_folder()
    if config.DISABLE_JIT:
        return WarmupReport([], 0.0, 0, folder)
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    processes = min(4, cpus) if processes is None else whole(processes, "processes", low=1, high=64)
    start, done, times = time.perf_counter(), [], []
    pending = dict(TARGETS)
    if processes == 1:
        for name in TARGETS:
            times.append((name, _compile_group(name)))
            done.append(name)
            if progress is not None:
                progress(len(done), len(TARGETS), name)
    else:
        import multiprocessing

        with ProcessPoolExecutor(max_workers=processes, mp_context=multiprocessing.get_context("spawn")) as pool:
            running = {}
            while pending or running:
                for name in [n for n, needs in pending.items() if all(d in done for d in needs)]:
                    running[pool.submit(_compile_group, name)] = name
                    del pending[name]
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    name = running.pop(future)
                    times.append((name, future.result()))
                    done.append(name)
                    if progress is not None:
                        progress(len(done), len(TARGETS), name)
    folder.mkdir(parents=True, exist_ok=True)
    from ..atomic import atomic_write_text

    atomic_write_text(_marker(), json.dumps(_fingerprint()) + "\n")
    return WarmupReport(times, time.perf_counter() - start, processes, folder)


def run_key(controller, plant) -> str:
    """What :func:`ensure_warm_for_run` remembers as compiled: the plant's and the controller's classes (a law's
    compiled code depends on its class; the loop's on the law and the plant, not on their numbers)."""
    return " / ".join(f"{type(o).__module__}.{type(o).__qualname__}" for o in (plant, controller))


def _warm_runs() -> set[str]:
    """The run keys compiled for these sources, this numba and this CPU."""
    try:
        record = json.loads(_runs_marker().read_text())
    except (OSError, ValueError):
        return set()
    if not isinstance(record, dict) or record.get("fingerprint") != _fingerprint():
        return set()
    return {k for k in record.get("runs", ()) if isinstance(k, str)}


def _remember_run(key: str) -> None:
    from ..atomic import atomic_write_text

    runs = sorted(_warm_runs() | {key})
    cache_folder().mkdir(parents=True, exist_ok=True)
    atomic_write_text(_runs_marker(), json.dumps({"fingerprint": _fingerprint(), "runs": runs}) + "\n")


def _plant_step(plant) -> str | None:
    """The name of the :data:`_STEPS` entry that compiles ``plant``'s step, or None (a plant without one)."""
    from ..models.closed_loop import ClosedLoopModel
    from ..models.simplified import SimplifiedModel

    if isinstance(plant, ClosedLoopModel):
        return "closed-loop"
    if isinstance(plant, SimplifiedModel):
        return "simplified"
    return None


def ensure_warm_for_run(controller, plant, rehearse: Callable[[], object], quiet: bool = False,
                        stream=None) -> float | None:
    """Compile what one run of ``controller`` on ``plant`` needs, if it is not compiled yet for this CPU: the
    torque split its law ends with, the plant's step and the loop for that plant (the same loop for every law;
    for a controller that runs compiled) in a second process while this one compiles the reference's check and
    the controller's law, then ``rehearse()`` (the same run over a few samples, which loads them all from the
    cache and compiles what is left). Progress on ``stream`` (standard error) unless ``quiet``. The seconds it
    took, or None (at once) if every group (:func:`is_warm`) or this pair (:func:`run_key`) is compiled
    already."""
    from numba import config

    key = run_key(controller, plant)
    if config.DISABLE_JIT or is_warm() or key in _warm_runs():
        return None
    stream = sys.stderr if stream is None else stream
    start = time.perf_counter()

    def show(text):
        if not quiet:
            print(f"\r  {text} ({time.perf_counter() - start:.0f} s)" + " " * 24, end="", file=stream, flush=True)

    if not quiet:
        announce(stream)
        print("  this run's kernels only (r4pin warmup compiles them all)", file=stream, flush=True)
    step = _plant_step(plant)
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    compiled = _runs_compiled(controller)
    split = compiled and _splits_torque(controller)
    child = _Child(step, split, compiled) if step is not None and cpus > 1 else None
    parts = {}
    try:
        # The order shares the work out: the other process compiles the torque split (if the law calls it),
        # the plant's step, then the compiled run's loop for the plant (if the controller runs compiled: a
        # Python controller runs the Python loop); this one meanwhile the legs at the levels the
        # reference's check and the law call and the check, then the law (the split loaded from the cache by
        # the time its typing reaches it), then rehearses the run, which needs everything.
        name = f"the {type(plant).__name__} step"
        if child is not None:
            name = ", ".join(["the torque split"] * split + [name] + ["the loop"] * compiled) + " (another process)"
        show(f"{name}; here the reference's check")
        parts["the reference's check"] = _timed(lambda: _check(child is not None))
        show("the controller's law")
        parts["the law"] = compile_controller(controller)
        if child is not None:
            show(f"waiting for {name}")
            parts[name] = child.result()
        elif step is not None:
            show(name)
            parts["the plant's step"] = _compile_step(step)
        show("a rehearsal of the run")
        parts["the rehearsal"] = _timed(rehearse)
    finally:
        if child is not None:
            child.stop()
    _remember_run(key)
    seconds = time.perf_counter() - start
    if not quiet:
        print(f"\r  compiled in {seconds:.0f} s (" + ", ".join(f"{k} {v:.1f} s" for k, v in parts.items()) + ")"
              + " " * 24, file=stream, flush=True)
    return seconds


def _check(shared: bool) -> None:
    """The reference's check (with ``shared``, first the legs at the levels the law calls too)."""
    if shared:
        for level in ("RATES", "VELOCITY"):
            _legs_at_level(level)
    _legs_for_checks()


def _runs_compiled(controller) -> bool:
    """Whether ``controller`` runs a compiled law (r4pin.control.base.Controller: its class's law, not a Python
    compute()); a controller of another kind is taken as one that does."""
    runs = getattr(controller, "_runs_compiled", None)
    return bool(runs()) if callable(runs) else True


def _splits_torque(controller) -> bool:
    """Whether the controller's law calls r4pin.control.blocks.split or blocks.distribute by name (then the
    second process compiles the split ahead: a guess that orders the work, not one that decides what is
    compiled)."""
    from ..control.base import _class_law

    law = _class_law(type(controller))
    code = getattr(getattr(law, "py_func", law), "__code__", None)
    return code is not None and bool({"split", "distribute"} & set(code.co_names))


class _Child:
    """:func:`_compile_for_a_run` in a process of its own (spawned: nothing of this one's state), stopped by
    :meth:`stop` whatever it is doing (an interrupted warm-up leaves no process behind)."""

    def __init__(self, step: str, split: bool = False, loop: bool = True):
        import multiprocessing

        context = multiprocessing.get_context("spawn")
        self._receive, send = context.Pipe(duplex=False)
        self._process = context.Process(target=_child_main, args=(step, split, loop, send), daemon=True)
        self._process.start()
        send.close()

    def result(self) -> float:
        """The seconds the other process took; RuntimeError naming its error if it failed."""
        try:
            ok, value = self._receive.recv()
        except EOFError:
            raise RuntimeError(f"the warm-up's second process ended with status {self._process.exitcode}") from None
        if not ok:
            raise RuntimeError(f"the warm-up's second process failed: {value}")
        return value

    def stop(self) -> None:
        if self._process.is_alive():
            self._process.terminate()
        self._process.join()
        self._receive.close()


def _child_main(step: str, split: bool, loop: bool, send) -> None:
    try:
        send.send((True, _compile_for_a_run(step, split, loop)))
    except BaseException as exc:  # reported to the parent, which raises it
        send.send((False, f"{type(exc).__name__}: {exc}"))
    finally:
        send.close()


def _timed(work: Callable[[], object]) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


_ANNOUNCED: list[bool] = []


def announce(stream=None) -> bool:
    """Print the first-use notice on ``stream`` (standard error) once a process, if the kernels are not compiled
    for this CPU yet; whether they are not."""
    if is_warm():
        return False
    if not _ANNOUNCED:
        print(f"compiling r4pin's kernels for this CPU, once (a minute or two; cached in {cache_folder()}; "
              "r4pin warmup does it ahead):", file=sys.stderr if stream is None else stream, flush=True)
        _ANNOUNCED.append(True)
    return True


def ensure_warm(quiet: bool = False, stream=None) -> WarmupReport | None:
    """:func:`warm_up` with a notice (:func:`announce`) and progress on ``stream`` (standard error) if the kernels
    are not compiled for this CPU yet; None (at once) if they are."""
    if is_warm():
        return None
    stream = sys.stderr if stream is None else stream

    def show(k, n, name):
        if not quiet:
            print(f"\r  {k} of {n} done ({name})" + " " * 24, end="" if k < n else "\n", file=stream, flush=True)

    if not quiet:
        announce(stream)
    report = warm_up(progress=show)
    if not quiet:
        print(f"  compiled in {report.wall:.0f} s", file=stream, flush=True)
    return report


def compile_controller(controller) -> float:
    """Compile a controller's law (a controller of one's own: not among :data:`TARGETS`) ahead of a run: the
    seconds it took (0 for a Python controller, or one loaded from numba's cache)."""
    start = time.perf_counter()
    make = getattr(controller, "kernel", None)
    if callable(make):
        make()
    return time.perf_counter() - start


assert set(_GROUPS) == set(TARGETS)
