"""A study: a base run and the dimensions that vary it (grids, variants, seeded draws), in TOML or Python.

Every dimension names a *path* into the :class:`RunConfig` of a run:
``case``, ``duration``, ``window``, ``robot.<R4Params field>``,
``controller.<field>``, ``plant.<field>``, ``plant.params.<R4Params field>``,
``plant.friction.<field>``, ``options.<field>``; an array field takes an
index (``plant.params.leg_arm_length_errors[2]``, ``...leg_shoulder_errors[1][0]``).

- :class:`Grid`: one path, a list of values; grids combine as a cartesian product.
- :class:`Variants`: named bundles of (path, value) settings, one bundle per point
  (e.g. plants of different kinds with their own options).
- :class:`Draw`: a seeded random value per draw: ``uniform`` (low, high), ``normal``
  (mean, std, optional low/high: truncated by rejection), ``choice`` (values).
  An array field without an index draws every element independently.

Runs: for each draw index d (``draws`` of them, or one without random dimensions)
and each grid point, the base run with the point's and the draw's values. A
draw's values depend only on (seed, d, the dimension's name): the same for
every grid point (paired comparisons) and unchanged when dimensions or draws
are added. Run ids are a hash of the run's configuration, so the same study
gives the same ids. With noise on and no seed, a run's noise seed is derived
from (seed, d), the same for every grid point.

TOML keys are the dataclass fields (plus ``linspace``/``geomspace`` = [start, stop, num]
for a grid's values); see r4pin/study/studies/*.toml.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..errors import InvalidParameterError, ModelFileError
from ..params import R4Params, read_toml
from .runconfig import ControllerConfig, FrictionConfig, Options, PlantConfig, RunConfig, _default_params

__all__ = ["StudyError", "Grid", "Variants", "Draw", "Contrast", "Study", "StudyRun", "CONTRAST_KINDS",
           "shipped_studies", "load_study"]

CONTRAST_KINDS = ("improvement_percent", "difference", "ratio")
_INT_FIELDS = {"substeps", "quantization", "seed"}
_PATH = re.compile(r"^([a-z_]+(?:\.[a-z_]+)*)((?:\[\d+\])*)$")


class StudyError(InvalidParameterError):
    """A study description is invalid; ``field`` names the offending key or path."""


def _fail(where: str, message: str):
    raise StudyError(f"{where}: {message}", where)


def _sections():
    return {"controller": ControllerConfig, "plant": PlantConfig, "options": Options,
            "plant.friction": FrictionConfig}


@functools.lru_cache(maxsize=1024)
def parse_path(path: str) -> tuple[str, tuple[int, ...]]:
    """(dotted name, indices) of a dimension path, checked against RunConfig's fields."""
    m = _PATH.match(path) if isinstance(path, str) else None
    if not m:
        _fail(str(path), "not a path (e.g. 'controller.kp', 'plant.params.leg_arm_length_errors[0]')")
    name, idx = m.group(1), tuple(int(i) for i in re.findall(r"\d+", m.group(2)))
    head, _, last = name.rpartition(".")
    params = [f.name for f in fields(R4Params)]
    if head in ("robot", "plant.params"):
        if last not in params:
            _fail(path, f"not an R4Params field; allowed: {params}")
        shape = np.shape(getattr(_default_params(), last))
        if len(idx) > len(shape) or any(i >= n for i, n in zip(idx, shape, strict=False)):
            _fail(path, f"index out of range for {last} of shape {shape}")
        return name, idx
    if idx:
        _fail(path, "only R4Params array fields take an index")
    if head == "":
        allowed = [f.name for f in fields(RunConfig) if f.name not in ("controller", "plant", "options", "robot")]
    elif head in _sections():
        allowed = [f.name for f in fields(_sections()[head])]
    else:
        _fail(path, "unknown section; paths start with case, duration, window, robot., controller., plant., "
                    "plant.params., plant.friction. or options.")
    if last not in allowed or (head == "plant" and last in ("params", "friction")):
        _fail(path, f"unknown field {last!r} of {head or 'the run'}; allowed: {allowed}")
    return name, idx


def set_path(config: dict, path: str, value) -> None:
    """Set ``path`` in a RunConfig dict (:meth:`RunConfig.to_dict` form) in place."""
    name, idx = parse_path(path)
    parts = name.split(".")
    if parts[0] == "robot" or parts[:2] == ["plant", "params"]:
        table = config.setdefault("robot", {}) if parts[0] == "robot" else config["plant"].setdefault("params", {})
        fname = parts[-1]
        if idx:
            current = table.get(fname)
            if current is None and parts[0] == "plant":
                current = config.get("robot", {}).get(fname)
            if current is None:
                current = getattr(_default_params(), fname)
            arr = json.loads(json.dumps(current))  # nested lists
            target = arr
            for i in idx[:-1]:
                target = target[i]
            target[idx[-1]] = value
            value = arr
        table[fname] = value
        return
    target = config
    for p in parts[:-1]:
        if target.get(p) is None:
            target[p] = {}
        target = target[p]
    target[parts[-1]] = value


def _plain(value):
    """TOML/JSON-able copy: tuples as lists, numpy scalars as Python numbers."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return value.item()
    return value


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
            return picks[0] if not shape else _plain(np.array(picks, dtype=object).reshape(shape).tolist())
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
        return float(out[0]) if not shape else _plain(out.reshape(shape).tolist())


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


@dataclass(frozen=True)
class StudyRun:
    """One run of a study: its position (index, draw, grid point labels), values per dimension, and config."""

    index: int
    run_id: str
    draw: int
    point: tuple
    values: dict
    config: RunConfig


@dataclass(frozen=True)
class Study:
    """A base run and its dimensions (see the module docstring).

    Attributes:
        name, description: what it is. seed: of every draw. draws: number of random draws.
        base: the base run. grid: Grid and Variants axes (cartesian product). random: Draw dimensions.
        contrasts: paired comparisons for the summary. metrics: the metrics the summary reports.
        traces_every: store the error and torque every n-th sample (None: no traces).
    """

    name: str
    base: RunConfig = field(default_factory=RunConfig)
    grid: tuple[Grid | Variants, ...] = ()
    random: tuple[Draw, ...] = ()
    draws: int = 0
    seed: int = 0
    contrasts: tuple[Contrast, ...] = ()
    metrics: tuple[str, ...] = ("rmse_x", "ptp_percent_x", "torque_max_abs", "saturation_count")
    traces_every: int | None = None
    description: str = ""

    def __post_init__(self):
        _check_study(self)

    # ---------------------------------------------------------------- runs
    @property
    def dimensions(self) -> tuple:
        return (*self.grid, *self.random)

    def runs(self) -> list[StudyRun]:
        """Every run, in a fixed order: draws outermost, then the grid (first axis slowest)."""
        base = self.base.to_dict()
        axes = [range(len(g.values)) if isinstance(g, Grid) else range(len(g.labels)) for g in self.grid]
        shapes = {d.label: np.shape(_current(base, d.path)) for d in self.random}
        out, seen = [], {}
        for draw in range(max(self.draws, 1) if self.random else 1):
            drawn = {d.label: d.sample(self.seed, draw, shapes[d.label]) for d in self.random}
            for point in itertools.product(*axes):
                config, values = copy.deepcopy(base), {}
                for g, k in zip(self.grid, point, strict=True):
                    if isinstance(g, Grid):
                        set_path(config, g.path, _plain(g.values[k]))
                        values[g.label] = g.values[k]
                    else:
                        for path, value in g.settings[k]:
                            set_path(config, path, _plain(value))
                        values[g.label] = g.labels[k]
                for d in self.random:
                    set_path(config, d.path, drawn[d.label])
                    values[d.label] = drawn[d.label]
                opts = config.get("options", {})
                if opts.get("noise") and opts.get("seed") is None:
                    seq = np.random.SeedSequence(self.seed, spawn_key=(draw, 0x6E6F697365))
                    opts["seed"] = int(seq.generate_state(1, np.uint64)[0] >> np.uint64(1))
                where = f"run {len(out)} ({', '.join(f'{k}={v!r}' for k, v in values.items()) or 'base'})"
                try:
                    cfg = RunConfig.from_dict(config)
                except InvalidParameterError as exc:
                    raise StudyError(f"{where}: {exc}", exc.field) from exc
                rid = run_id(cfg)
                if rid in seen:
                    _fail("grid", f"{where} is the same run as run {seen[rid]}: repeated values")
                seen[rid] = len(out)
                labels = tuple(g.labels[k] if isinstance(g, Variants) else g.values[k]
                               for g, k in zip(self.grid, point, strict=True))
                out.append(StudyRun(len(out), rid, draw, labels, values, cfg))
        return out

    def with_changes(self, draws: int | None = None, settings: dict | None = None,
                     grids: dict | None = None) -> Study:
        """A copy with another number of draws, base settings {path: value} and/or grid values
        {dimension name: values} (e.g. a quick variant of a shipped study)."""
        import dataclasses

        base = self.base
        if settings:
            cfg = base.to_dict()
            for path, value in settings.items():
                set_path(cfg, path, value)
            try:
                base = RunConfig.from_dict(cfg)
            except InvalidParameterError as exc:
                raise StudyError(f"base: {exc}", exc.field) from exc
        grid = list(self.grid)
        for name, values in (grids or {}).items():
            k = next((i for i, g in enumerate(grid) if g.label == name and isinstance(g, Grid)), None)
            if k is None:
                _fail(f"grid.{name}", f"no grid dimension of that name: {[g.label for g in grid]}")
            grid[k] = dataclasses.replace(grid[k], values=tuple(values))
        return dataclasses.replace(self, base=base, grid=tuple(grid), draws=self.draws if draws is None else draws)

    # ---------------------------------------------------------------- plain data
    def to_dict(self) -> dict:
        out = {"study": {"name": self.name, "description": self.description, "seed": self.seed,
                         "draws": self.draws, "metrics": list(self.metrics)},
               "base": self.base.to_dict(), "grid": [], "random": [], "contrast": []}
        if self.traces_every is not None:
            out["study"]["traces_every"] = self.traces_every
        for g in self.grid:
            if isinstance(g, Grid):
                out["grid"].append({"path": g.path, "values": _plain(g.values), **({"name": g.name} if g.name else {})})
            else:
                out["grid"].append({"name": g.name, "variants": [
                    {"label": lab, **{p: _plain(v) for p, v in s}} for lab, s in zip(g.labels, g.settings,
                                                                                      strict=True)]})
        for d in self.random:
            out["random"].append({f.name: _plain(getattr(d, f.name)) for f in fields(d)
                                  if getattr(d, f.name) not in (None, "")})
        for c in self.contrasts:
            out["contrast"].append({f.name: _plain(getattr(c, f.name)) for f in fields(c)})
        return {k: v for k, v in out.items() if v != []}

    @classmethod
    def from_dict(cls, data: dict, source: str = "study") -> Study:
        """From the TOML layout ([study], [base], [[grid]], [[random]], [[contrast]]); errors name the key."""
        if not isinstance(data, dict):
            _fail(source, "expected a table")
        _keys(source, data, ("study", "base", "grid", "random", "contrast"))
        head = data.get("study")
        if not isinstance(head, dict) or "name" not in head:
            _fail("study.name", "every study has a [study] table with a name")
        _keys("study", head, ("name", "description", "seed", "draws", "metrics", "traces_every"))
        try:
            base = RunConfig.from_dict(data.get("base", {}))
        except InvalidParameterError as exc:
            raise StudyError(f"base.{exc.field}: {exc}", f"base.{exc.field}") from exc
        grid = tuple(_grid(f"grid[{i}]", g) for i, g in enumerate(_list("grid", data.get("grid", []))))
        rand = tuple(_draw(f"random[{i}]", d) for i, d in enumerate(_list("random", data.get("random", []))))
        cons = []
        for i, c in enumerate(_list("contrast", data.get("contrast", []))):
            _keys(f"contrast[{i}]", c, [f.name for f in fields(Contrast)])
            try:
                cons.append(Contrast(**c))
            except TypeError as exc:
                _fail(f"contrast[{i}]", f"needs name, dimension and baseline ({exc})")
        head = dict(head)
        if "metrics" in head:
            head["metrics"] = tuple(_list("study.metrics", head["metrics"]))
        return cls(base=base, grid=grid, random=rand, contrasts=tuple(cons), **head)

    @classmethod
    def load(cls, path) -> Study:
        """Read a study TOML file."""
        return cls.from_dict(read_toml(Path(path), "study file"), source=str(path))

    def to_toml(self) -> str:
        import tomli_w

        return tomli_w.dumps(_drop_none(self.to_dict()))

    @property
    def fingerprint(self) -> str:
        """sha256 of the study's canonical form: equal for equal studies, whatever their source."""
        return hashlib.sha256(_canonical(self.to_dict()).encode()).hexdigest()


def run_id(config: RunConfig) -> str:
    """16 hex digits of the sha256 of a run's canonical configuration."""
    return hashlib.sha256(_canonical(config.to_dict()).encode()).hexdigest()[:16]


def _canonical(data) -> str:
    def norm(v, key=""):
        if isinstance(v, dict):
            return {k: norm(x, k) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [norm(x, key) for x in v]
        if isinstance(v, int) and not isinstance(v, bool) and key not in _INT_FIELDS and key != "draws":
            return float(v)
        return v

    return json.dumps(norm(data), sort_keys=True, separators=(",", ":"))


def _drop_none(v):
    if isinstance(v, dict):
        return {k: _drop_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [_drop_none(x) for x in v]
    return v


def _current(config: dict, path: str):
    """The value ``path`` has in a config dict (R4Params defaults for unset robot/plant parameters)."""
    name, idx = parse_path(path)
    parts = name.split(".")
    if parts[0] == "robot" or parts[:2] == ["plant", "params"]:
        value = getattr(_default_params(), parts[-1])
        value = config.get("robot", {}).get(parts[-1], value)
        if parts[0] == "plant":
            value = config.get("plant", {}).get("params", {}).get(parts[-1], value)
    else:
        value = config
        for p in parts:
            value = value.get(p) if isinstance(value, dict) else None
    for i in idx:
        value = value[i]
    return value


def _keys(where, table, allowed):
    if not isinstance(table, dict):
        _fail(where, f"expected a table, got {table!r}")
    for k in table:
        if k not in allowed:
            _fail(f"{where}.{k}", f"unknown key; allowed: {list(allowed)}")


def _list(where, value) -> list:
    if not isinstance(value, (list, tuple)):
        _fail(where, f"expected a list, got {value!r}")
    return list(value)


def _grid(where, g) -> Grid | Variants:
    if isinstance(g, (Grid, Variants)):
        return g
    if isinstance(g, dict) and "variants" in g:
        _keys(where, g, ("name", "variants"))
        labels, settings = [], []
        for k, v in enumerate(_list(f"{where}.variants", g["variants"])):
            if not isinstance(v, dict) or not isinstance(v.get("label"), str):
                _fail(f"{where}.variants[{k}]", "each variant is a table with a label and path = value pairs")
            labels.append(v["label"])
            settings.append(tuple((p, _tuple(x)) for p, x in v.items() if p != "label"))
        return Variants(g.get("name", ""), tuple(labels), tuple(settings))
    _keys(where, g, ("path", "values", "name", "linspace", "geomspace"))
    spaces = [k for k in ("values", "linspace", "geomspace") if k in g]
    if len(spaces) != 1:
        _fail(f"{where}.values", "give exactly one of values, linspace = [start, stop, num], geomspace")
    if "values" in g:
        return Grid(g.get("path"), tuple(_tuple(v) for v in _list(f"{where}.values", g["values"])), g.get("name", ""))
    spec = _list(f"{where}.{spaces[0]}", g[spaces[0]])
    if len(spec) != 3 or not isinstance(spec[2], int) or spec[2] < 1 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in spec[:2]):
        _fail(f"{where}.{spaces[0]}", f"expected [start, stop, num] with num a whole number >= 1, got {spec!r}")
    if spaces[0] == "geomspace" and (spec[0] <= 0 or spec[1] <= 0):
        _fail(f"{where}.geomspace", f"start and stop must be > 0, got {spec[:2]}")
    fn = np.linspace if spaces[0] == "linspace" else np.geomspace
    return Grid(g.get("path"), tuple(float(v) for v in fn(*spec)), g.get("name", ""))


def _tuple(v):
    return tuple(_tuple(x) for x in v) if isinstance(v, list) else v


def _draw(where, d) -> Draw:
    if isinstance(d, Draw):
        return d
    _keys(where, d, [f.name for f in fields(Draw)])
    d = dict(d)
    if "values" in d:
        d["values"] = tuple(_tuple(v) for v in _list(f"{where}.values", d["values"]))
    if "path" not in d:
        _fail(f"{where}.path", "every random dimension has a path")
    return Draw(**d)


def _num(where, v, required=True):
    if v is None and not required:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _fail(where, f"expected a finite number, got {v!r}")
    return float(v)


def _check_study(s: Study) -> None:
    if not isinstance(s.name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", s.name):
        _fail("study.name", f"a name of letters, digits, '-', '_', '.', got {s.name!r}")
    for key in ("seed", "draws"):
        v = getattr(s, key)
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            _fail(f"study.{key}", f"expected a whole number >= 0, got {v!r}")
    if s.random and s.draws < 1:
        _fail("study.draws", "random dimensions need draws >= 1")
    if s.traces_every is not None and (isinstance(s.traces_every, bool) or not isinstance(s.traces_every, int)
                                       or s.traces_every < 1):
        _fail("study.traces_every", f"expected a whole number >= 1, got {s.traces_every!r}")
    if not isinstance(s.base, RunConfig):
        _fail("base", f"expected a RunConfig, got {type(s.base).__name__}")
    from .record import METRICS

    for m in s.metrics:
        if m not in METRICS:
            _fail("study.metrics", f"unknown metric {m!r}; known: {list(METRICS)}")
    paths, labels = [], set()
    for i, g in enumerate(s.grid):
        where = f"grid[{i}]"
        if isinstance(g, Grid):
            parse_path(g.path)
            if not isinstance(g.values, tuple) or not g.values:
                _fail(f"{where}.values", "a grid needs at least one value")
            paths.append((g.path, where))
        elif isinstance(g, Variants):
            if not g.name:
                _fail(f"{where}.name", "variants need a name")
            if not g.labels or len(g.labels) != len(g.settings) or len(set(g.labels)) != len(g.labels):
                _fail(f"{where}.variants", "one distinct label per variant, at least one variant")
            vpaths = {p for st in g.settings for p, _ in st}
            for p in vpaths:
                parse_path(p)
                paths.append((p, where))
        else:
            _fail(where, f"expected a Grid or Variants, got {type(g).__name__}")
        if g.label in labels:
            _fail(where, f"two dimensions named {g.label!r}")
        labels.add(g.label)
    for i, d in enumerate(s.random):
        where = f"random[{i}]"
        if not isinstance(d, Draw):
            _fail(where, f"expected a Draw, got {type(d).__name__}")
        parse_path(d.path)
        paths.append((d.path, where))
        if d.label in labels:
            _fail(where, f"two dimensions named {d.label!r}")
        labels.add(d.label)
        if d.distribution == "uniform":
            lo, hi = _num(f"{where}.low", d.low), _num(f"{where}.high", d.high)
            if not lo < hi:
                _fail(f"{where}.high", f"uniform needs low < high, got [{lo}, {hi}]")
        elif d.distribution == "normal":
            _num(f"{where}.mean", d.mean)
            if _num(f"{where}.std", d.std) <= 0:
                _fail(f"{where}.std", f"must be > 0, got {d.std}")
            lo, hi = _num(f"{where}.low", d.low, False), _num(f"{where}.high", d.high, False)
            lo, hi = -math.inf if lo is None else lo, math.inf if hi is None else hi

            def cdf(x, mean=d.mean, std=d.std):
                return 0.5 * (1 + math.erf((x - mean) / (std * math.sqrt(2))))

            if not (lo < hi and cdf(hi) - cdf(lo) >= 0.01):
                _fail(f"{where}.low", f"the bounds [{lo}, {hi}] must hold at least 1 % of the normal distribution")
        elif d.distribution == "choice":
            if not isinstance(d.values, tuple) or not d.values:
                _fail(f"{where}.values", "choice needs a list of values")
        else:
            _fail(f"{where}.distribution", f"one of 'uniform', 'normal', 'choice', got {d.distribution!r}")
        if d.distribution != "choice" and d.values is not None:
            _fail(f"{where}.values", "only choice takes values")
    for a, (p, w) in enumerate(paths):
        for q, v in paths[a + 1:]:
            if w != v and (p == q or p.startswith(q + "[") or q.startswith(p + "[")):
                _fail(v, f"{q!r} is also set by {w} ({p!r}): a path can vary in one dimension only")
    names = {g.label: g for g in s.grid}
    for i, c in enumerate(s.contrasts):
        where = f"contrast[{i}]"
        if c.dimension not in names:
            _fail(f"{where}.dimension", f"not a grid dimension; grid dimensions: {list(names)}")
        g = names[c.dimension]
        choices = g.values if isinstance(g, Grid) else g.labels
        if c.baseline not in choices:
            _fail(f"{where}.baseline", f"{c.baseline!r} is not a value of {c.dimension}: {list(choices)}")
        if c.metric not in METRICS:
            _fail(f"{where}.metric", f"unknown metric {c.metric!r}; known: {list(METRICS)}")
        if c.kind not in CONTRAST_KINDS:
            _fail(f"{where}.kind", f"one of {list(CONTRAST_KINDS)}, got {c.kind!r}")


STUDIES_DIR = Path(__file__).resolve().parent / "studies"


def shipped_studies() -> dict[str, Path]:
    """{name: path} of the studies shipped with r4pin (r4pin/study/studies/*.toml)."""
    return {p.stem: p for p in sorted(STUDIES_DIR.glob("*.toml"))}


def load_study(name_or_path) -> Study:
    """A study from a TOML path, or a shipped study by name."""
    path = Path(name_or_path)
    if not path.exists() and str(name_or_path) in shipped_studies():
        path = shipped_studies()[str(name_or_path)]
    if not path.exists():
        raise ModelFileError(f"{name_or_path}: no such study file, and no shipped study of that name "
                             f"(shipped: {list(shipped_studies())})")
    return Study.load(path)
