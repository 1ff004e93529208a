"""Where r4pin's own files are, and where it may write.

The robot description folders live in the repository's top-level ``urdf/``
folder and are installed as package data, ``r4pin/robots/`` (the layout of
example-robot-data's ``robots/`` folder: one ``<name>_description`` folder
per robot). :data:`ROBOTS_DIR` is the installed copy when there is one, else
the source checkout's ``urdf/``.

Nothing r4pin writes goes into an installed package: :func:`check_output_path`
refuses any path inside ``site-packages`` (or the interpreter's other
library folders), and the commands that regenerate committed files (``r4pin
urdf``, ``r4pin report`` without ``--out``) only do so in a source checkout
(:func:`source_checkout`).
"""

from __future__ import annotations

import os
import sysconfig
from pathlib import Path

from .errors import InvalidInputError

__all__ = ["ROBOTS_DIR", "PACKAGE_DIR", "source_checkout", "check_output_path", "inside_installed_packages",
           "first_existing"]

#: The installed r4pin package folder.
PACKAGE_DIR = Path(__file__).resolve().parent


def _robots_dir() -> Path:
    installed = PACKAGE_DIR / "robots"  # a wheel: package data
    if (installed / "r4_description").is_dir():
        return installed
    source = PACKAGE_DIR.parent / "urdf"  # a source checkout or an editable install
    if (source / "r4_description").is_dir():
        return source
    return installed  # missing files: the loaders say which one when asked for it


#: The folder that holds ``r4_description/`` and ``r4_parallelogram_description/``.
ROBOTS_DIR = _robots_dir()


def source_checkout() -> Path | None:
    """The repository root when r4pin runs from a source checkout (or an editable install), else None."""
    root = PACKAGE_DIR.parent
    try:
        text = (root / "pyproject.toml").read_text()
    except OSError:
        return None
    if 'name = "r4pin"' not in text or not (root / "urdf").is_dir() or inside_installed_packages(root):
        return None
    return root


def _library_dirs() -> list[Path]:
    names = ("purelib", "platlib", "stdlib", "platstdlib")
    dirs = {Path(p).resolve() for key, p in sysconfig.get_paths().items() if key in names and p}
    return sorted(dirs)


def inside_installed_packages(path: str | os.PathLike) -> bool:
    """True if ``path`` is inside site-packages or another of the interpreter's library folders."""
    p = Path(path).resolve()
    return any(p == d or d in p.parents for d in _library_dirs())


def check_output_path(path: str | os.PathLike, what: str, directory: bool = False, as_set: bool = False) -> Path:
    """Refuse an output path before any work is done: inside installed packages, an existing
    directory where a file is wanted (or the reverse), or a folder that cannot be written.

    "Cannot be written" is tried, not guessed from permission bits: a probe file is created (and
    removed) in the folder that will hold the output, or in the first of its ancestors that exists
    (a read-only mount, a full quota, root on a read-only file system are all caught). ``as_set``: the
    output is a folder replaced as a whole (r4pin.atomic.replaced_folder), so it is its parent that
    must be writable.

    Returns the absolute path. Raises InvalidInputError naming ``what`` and the path.
    """
    p = Path(path).expanduser().absolute()
    if inside_installed_packages(p):
        raise InvalidInputError(f"{what} {p}: inside the installed packages ({', '.join(map(str, _library_dirs()))}); "
                                "r4pin never writes there: choose another folder")
    if directory:
        if p.exists() and not p.is_dir():
            raise InvalidInputError(f"{what} {p}: exists and is not a folder")
    elif p.is_dir():
        raise InvalidInputError(f"{what} {p}: is a folder, a file name is needed")
    # the folders still to be made are made in the first existing one: that one must be writable
    existing = first_existing(p if directory and not as_set and p.is_dir() else p.parent)
    if not existing.is_dir():
        raise InvalidInputError(f"{what} {p}: cannot write in {existing}: it is not a folder")
    problem = _cannot_write(existing)
    if problem:
        raise InvalidInputError(f"{what} {p}: cannot write in {existing}: {problem}")
    return p


def first_existing(path: str | os.PathLike) -> Path:
    """``path`` or its nearest ancestor that exists (the folder an output's missing folders would be made in)."""
    p = Path(path)
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _cannot_write(folder: Path) -> str | None:
    """Why a file cannot be made in ``folder`` (tried with a probe file), or None if it can."""
    from .atomic import temporary_name

    if not os.access(folder, os.W_OK | os.X_OK):
        return "permission denied"
    probe = temporary_name(folder / "write-probe", "tmp")
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass
    return None
