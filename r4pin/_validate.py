"""Argument checks shared by the public functions (private module)."""

from __future__ import annotations

import numpy as np

from .errors import InvalidInputError


def as_points(value, width: int, name: str) -> np.ndarray:
    """Return ``value`` as a float array of shape (..., width), all finite.

    Raises InvalidInputError naming the argument, the expected trailing
    dimension and what was received.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {value!r}") from exc
    if arr.ndim == 0 or arr.shape[-1] != width:
        raise InvalidInputError(
            f"{name} must have shape ({width},) or (..., {width}), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidInputError(
            f"{name} must be finite, got {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}"
        )
    return arr


def as_times(value, name: str = "t") -> np.ndarray:
    """Return ``value`` as a finite float array of any shape (scalar allowed)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite")
    return arr


def same_batch(a: np.ndarray, b: np.ndarray, names: str) -> None:
    """Check that two (..., k) arrays share their leading (batch) shape."""
    if a.shape[:-1] != b.shape[:-1]:
        raise InvalidInputError(
            f"{names} must share their leading shape, got {a.shape} and {b.shape}"
        )
