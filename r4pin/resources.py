"""What this machine can give a long piece of work: memory and disk, checked before it starts.

:func:`available_memory` is the memory a new allocation can get without
swapping or being killed [bytes]: on Linux the smallest of the kernel's
``MemAvailable``, the room left under this process's cgroup limit (v2
``memory.max``, v1 ``memory.limit_in_bytes``, the reclaimable page cache
counted as free) and under ``ulimit -v``; elsewhere psutil's estimate if
psutil is installed, else None (unknown: nothing is checked).
:func:`require` raises :class:`r4pin.ResourceLimitError` when an estimate
does not fit.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .errors import ResourceLimitError
from .paths import first_existing

__all__ = ["available_memory", "available_disk", "require", "format_bytes"]


def format_bytes(n: float) -> str:
    """``n`` bytes as a short text: 930 B, 12.3 MB, 5.6 GB (powers of 1000)."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(n) >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n:.0f} B"


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _stat(path: Path, key: str) -> int:
    try:
        for line in path.read_text().splitlines():
            name, _, value = line.partition(" ")
            if name == key:
                return int(value)
    except (OSError, ValueError):
        pass
    return 0


def _cgroup_room() -> int | None:
    """Bytes left under this process's cgroup memory limit (reclaimable page cache counted free), or None."""
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return None
    root = Path("/sys/fs/cgroup")
    rooms = []
    for line in lines:
        _, controllers, rel = line.split(":", 2)
        rel = rel.lstrip("/")
        if controllers == "":  # v2
            folders, limit, usage, stat, cache = [root / rel, root], "memory.max", "memory.current", "memory.stat", \
                "inactive_file"
        elif "memory" in controllers.split(","):  # v1
            folders, limit, usage, stat, cache = [root / "memory" / rel, root / "memory"], "memory.limit_in_bytes", \
                "memory.usage_in_bytes", "memory.stat", "total_inactive_file"
        else:
            continue
        for folder in folders:  # the process's own cgroup, or (in a namespace) the one mounted at the root
            lim = _read_int(folder / limit)
            if lim is None:
                continue
            use = _read_int(folder / usage)
            if lim < 2**60 and use is not None:
                rooms.append(max(0, lim - use + _stat(folder / stat, cache)))
            break
    return min(rooms) if rooms else None


def _address_space_room() -> int | None:
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return None
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    size = _stat(Path("/proc/self/status"), "VmSize:")  # in kB
    return max(0, soft - size * 1024) if size else None


def available_memory() -> int | None:
    """Memory [bytes] a new allocation can get now, or None when this platform does not say (see the module)."""
    rooms = []
    mem = _stat(Path("/proc/meminfo"), "MemAvailable:")
    if mem:
        rooms.append(mem * 1024)
        rooms += [r for r in (_cgroup_room(), _address_space_room()) if r is not None]
    else:
        try:
            import psutil

            rooms.append(int(psutil.virtual_memory().available))
        except (ImportError, OSError, AttributeError):
            return None
    return min(rooms)


def available_disk(path: str | os.PathLike) -> int | None:
    """Free disk [bytes] for an unprivileged writer in the folder that holds (or will hold) ``path``."""
    p = first_existing(Path(path).expanduser().absolute())
    try:
        return shutil.disk_usage(p if p.is_dir() else p.parent).free
    except OSError:
        return None


def require(needed: float, available: int | None, resource: str, what: str, options: list[str]) -> None:
    """Raise ResourceLimitError if ``needed`` bytes of ``resource`` ("memory" or "disk") exceed ``available``.

    ``what``: the work, e.g. "a 600 s run"; ``options``: what would fit, each a short sentence.
    ``available`` None: unknown, nothing is checked.
    """
    if available is None or needed <= available:
        return
    fits = "; ".join(options) if options else "nothing smaller of this kind fits"
    raise ResourceLimitError(f"{what} needs about {format_bytes(needed)} of {resource}, and "
                             f"{format_bytes(available)} is available. What fits: {fits}",
                             resource=resource, needed=int(needed), available=int(available))
