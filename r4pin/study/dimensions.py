"""The dimensions of a study: grid axes, named variants, seeded random draws, and paired contrasts."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from .paths import plain

__all__ = ["Grid", "Variants", "Draw", "Contrast", "CONTRAST_KINDS"]

CONTRAST_KINDS = ("improvement_percent", "difference", "ratio")


@dataclass(frozen=True)
class Grid:
    """A path and its values (one grid axis)."""

    path: str
    values: tuple
    name: str = ""

    @property
    def label(self) -> str:
        return self.name or self.path

    @classmethod
    def linspace(cls, path: str, start: float, stop: float, num: int, name: str = "") -> Grid:
        return cls(path, tuple(float(v) for v in np.linspace(start, stop, num)), name)


@dataclass(frozen=True)
class Variants:
    """Named bundles of settings: ``settings[k]`` is a tuple of (path, value) pairs labelled ``labels[k]``."""

    name: str
    labels: tuple[str, ...]
    settings: tuple[tuple[tuple[str, object], ...], ...]

    @property
    def label(self) -> str:
        return self.name


@dataclass(frozen=True)
class Draw:
    """A seeded random value of ``path`` per draw (see the module docstring)."""

    path: str
    distribution: str = "uniform"
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple | None = None
    name: str = ""

    @property
    def label(self) -> str:
        return self.name or self.path

    def sample(self, seed: int, draw: int, shape=()):
        """The value of draw ``draw`` (a float, or nested tuples of ``shape``)."""
        key = int.from_bytes(hashlib.sha256(self.label.encode()).digest()[:8], "little")
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(draw, key)))
        n = int(np.prod(shape)) if shape else 1
        if self.distribution == "choice":
            picks = [self.values[int(k)] for k in rng.integers(len(self.values), size=n)]
            return picks[0] if not shape else plain(np.array(picks, dtype=object).reshape(shape).tolist())
        if self.distribution == "uniform":
            out = rng.uniform(self.low, self.high, size=n)
        else:
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            out = np.empty(0)
            for _ in range(1000):  # acceptance >= 1 % (checked): this ends long before
                x = rng.normal(self.mean, self.std, size=n)
                out = np.concatenate([out, x[(x >= lo) & (x <= hi)]])
                if len(out) >= n:
                    break
            out = out[:n]
        return float(out[0]) if not shape else plain(out.reshape(shape).tolist())


@dataclass(frozen=True)
class Contrast:
    """A paired comparison: each run against the run with ``baseline`` on ``dimension`` and all else equal.

    kind: ``improvement_percent`` 100·(1 − m/m_base), ``difference`` m − m_base, ``ratio`` m/m_base.
    """

    name: str
    dimension: str
    baseline: object
    metric: str = "rmse_x"
    kind: str = "improvement_percent"
