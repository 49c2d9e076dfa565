"""Monte-Carlo sweeps: thousands to millions of closed-loop runs from one file, to one table.

A *sweep file* (TOML; the full format is ``docs/studies.md``) names a base scenario and the
dotted scenario keys to vary::

    [sweep]
    base = "paper"     # "paper", "experiment", or a scenario TOML path relative to this file
    seed = 1           # the sweep's seed, integer >= 0 (default 0)
    samples = 200      # random draws; required when [random] has entries
    repeats = 1        # runs (seeds) per parameter point, integer >= 1 (default 1)

    [grid]             # Cartesian product of these axes
    "follower.lambda[0]" = [1.0, 2.0, 4.0]
    "plant.kind" = ["kinematic", "wheels"]         # string values: separate base scenarios
    "follower.beta" = [[2.0, 3.0], [4.0, 6.0]]     # a whole vector: one axis, its components
    [grid.gains]       # a table: keys that vary *together* (one axis; column "gains" = set 0, 1, ...)
    "follower.lambda" = [[2.0, 3.0], [4.0, 6.0]]
    "follower.m" = [[0.01, 0.01], [0.2, 0.2]]

    [random]           # every draw sets all of these
    "follower.pose[0]" = { uniform = [-0.5, 0.5] }
    "follower.pose[2]" = { normal = [1.57, 0.1] }      # [mean, std]
    "follower.m[0]" = { loguniform = [0.001, 1.0] }
    "sim.substeps" = { integers = [1, 4] }             # inclusive
    "leader.pose[1]" = { uniform = [-0.7, 0.7] }
    "follower.pose[1]" = { uniform = [-0.5, 0.5], relative_to = "leader.pose[1]" }

An entry with ``relative_to`` draws an offset: the run's value is the draw plus the value
that the named key has in the same run (a grid column, an earlier [random] entry, or the
base scenario), so a follower can start relative to a randomly placed leader. Its column
holds the value the run used.

Runs = grid points x samples x repeats (samples counts 1 when [random] is empty).

Run numbering (the table's ``run`` index, 0-based) is fixed by the file alone::

    run = ((point * samples) + draw) * repeats + repeat

where grid points are numbered in C order (the last axis fastest) over the axes in file
order, except that axes holding string values (``plant.kind``, ``follower.law``, ...) come
first: each combination of their values is a separate base scenario, and its runs are one
contiguous block, so a chunk never spans two bases.

Randomness (so that any run is computable alone: chunk sizes, worker counts, executors and
interruptions cannot change a result):

- the run's scenario seed (``sim.seed``, every random stream of the run: noise, random
  disturbances) is ``SeedSequence([seed, run]).generate_state(1, uint64)[0]``;
- draw j's values come from ``Generator(PCG64(SeedSequence([seed, j], spawn_key=(1,))))``,
  one value per [random] key in file order. Draw j is the same at every grid point and
  repeat (common random numbers: grid points are compared on the same draws; repeats of
  a point differ only in their seed).

:meth:`SweepSpec.scenario` gives any run's scenario, to rerun it alone with its full record.

The table (a pandas DataFrame, index ``run``): ``seed`` (uint64), one column per swept key
(named as the key; a whole-vector key gives one column per component, ``key[i]``; a zipped
table gives its set number under its name), ``d0`` [m] and ``alpha0`` [rad] (the initial
relative state, eqs. 7-8), every metric of ``METRIC_NAMES`` (float64; NaN where the run never
started), and

- ``status``: ``"converged"``, ``"not-converged"`` (completed, not inside the bands),
  ``"invalid"`` (the run's scenario breaks a rule: it never started), ``"coincident"``
  (the front points met, d = 0: the run stopped), ``"diverged"`` (a non-finite value: the
  run stopped), ``"error"`` (any other failure the core reports; none is known);
- ``singular_engaged``: the singularity policy acted (``singular_samples > 0``);
- ``collision``: the front points came closer than ``robot.l`` (``min_d < l``);
- ``saturated``: some commanded input asked a wheel of either robot for more than the
  motor's no-load speed ``plant.free_speed``: ``max(peak_wheel_speed_leader,
  peak_wheel_speed_follower) > free_speed``, where a sample's wheel speed is
  (|v| + |omega| b / 2) / r (r = ``robot.wheel_radius``, b = ``robot.wheelbase``). It is
  computed whatever ``plant.kind`` (for the kinematic plant: the motors of the experiment
  could not have followed);
- ``message``: why the run did not complete ("" where it did).

A failing run is a row, never the end of the sweep.

Chunks, files and resuming: runs go in chunks of ``chunk_size``. With ``out``, each finished
chunk is written (parquet, atomically, fsynced) to the sidecar folder ``OUT.parts/`` as
``runs-A-B.parquet`` (runs A..B-1) before the next one is counted; ``OUT.parts/manifest.json``
holds the sweep's digest (its resolved content: base scenario, axes, seed, counts, lfsmc
version). At the end the parts are concatenated in run order into ``OUT`` (parquet, or CSV
when the name ends in ``.csv``; written to a temporary file and renamed), and the folder is
removed. Ctrl-C stops within a block of runs (the engine is asked between blocks of about
0.1 s) and keeps every run that finished, the interrupted chunk's included; ``resume=True``
computes only the runs not on disk and gives the same file as an uninterrupted sweep. A
parts folder of a different sweep is refused.

Executors: locally each chunk is one call of the Rust batch engine on ``workers`` threads
(the GIL released). With ``executor=`` (any ``concurrent.futures.Executor``, or a
``dask.distributed.Client``; the CLI's ``--scheduler ADDRESS``) each chunk is one task,
:func:`run_chunk`, running the same engine single-threaded on a worker, at most ``workers``
tasks in flight; chunks are written as they complete. The results are identical.

Progress: a tqdm bar on stderr (runs done, runs/s, time left), only when stderr is a
terminal (``progress=None``, the default) or when asked (``progress=True``).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import itertools
import json
import math
import numbers
import os
import re
import shutil
import sys
import tomllib
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _lfsmc
from .errors import LfsmcError, ScenarioError
from .physics import relative_state
from .scenario import Scenario, read_toml_text
from .simulate import METRIC_NAMES

if TYPE_CHECKING:  # pragma: no cover - pandas is imported where a table is made
    import pandas as pd

__all__ = [
    "DISTRIBUTIONS",
    "MAX_RUNS",
    "STATUSES",
    "Distribution",
    "SweepSpec",
    "load_sweep",
    "read_results",
    "results_base",
    "run_chunk",
    "sweep",
]

FORMAT = "lfsmc-sweep-1"

MAX_RUNS = 100_000_000
"""Most runs of one sweep: the table (about 300 bytes a row) must fit its output."""

STATUSES = ("converged", "not-converged", "invalid", "coincident", "diverged", "error")
"""The values of the ``status`` column."""

DISTRIBUTIONS = ("uniform", "normal", "loguniform", "integers")
"""The distributions of ``[random]`` entries: ``{ NAME = [a, b] }``."""

BUILTIN_BASES: dict[str, Callable[[], Scenario]] = {
    "paper": Scenario.paper,
    "experiment": Scenario.experiment,
}

#: Columns besides the swept keys; a zipped axis may not take one of these names.
FIXED_COLUMNS: tuple[str, ...] = (
    "run",
    "seed",
    "d0",
    "alpha0",
    *METRIC_NAMES,
    "status",
    "singular_engaged",
    "collision",
    "saturated",
    "message",
)

_KINDS_TO_STATUS = {"invalid": "invalid", "coincident": "coincident", "non-finite": "diverged"}
_SECTIONS = ("sweep", "grid", "random")
_SWEEP_KEYS = ("base", "seed", "samples", "repeats")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")
_INDEXED = re.compile(r"(?P<path>.*)\[(?P<index>-?\d+)\]")
_PART = re.compile(r"runs-(\d{12})-(\d{12})\.parquet")
_SCENARIO_SECTIONS = frozenset(k.split(".")[0] for k in Scenario.keys())  # noqa: SIM118 - a classmethod


# --------------------------------------------------------------------------- messages


def _show(value: Any) -> str:
    """A user's value in a message: one line, bounded, strings in double quotes."""
    text = json.dumps(value) if isinstance(value, str) else repr(value)
    text = " ".join(text.split())
    return text if len(text) <= 80 else text[:77] + "..."


def _count(where: str, value: Any, low: int, high: int | None = None) -> int:
    """An integer count in [low, high] (bool and float refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low or (
        high is not None and value > high
    ):
        rule = f"an integer >= {low}" + ("" if high is None else f" and < {high + 1}")
        raise ScenarioError(f"{where}: must be {rule} (got {_show(value)})")
    return int(value)


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ScenarioError(f"{where}: must be a finite number (got {_show(value)})")
    return float(value)


# ---------------------------------------------------------------------- distributions


@dataclass(frozen=True)
class Distribution:
    """One ``[random]`` entry: ``kind`` in :data:`DISTRIBUTIONS` with parameters (a, b).

    ``uniform``: [low, high], low <= high; ``loguniform``: [low, high], 0 < low <= high;
    ``normal``: [mean, std], std >= 0; ``integers``: [low, high] integers, inclusive.
    """

    kind: str
    a: float
    b: float
    #: a dotted key whose value in the same run is added to the draw (an offset distribution)
    relative_to: str | None = None

    @classmethod
    def parse(cls, where: str, spec: Any) -> Distribution:
        """From ``{ kind = [a, b] }`` or ``{ kind = [a, b], relative_to = "KEY" }`` (or a
        Distribution); ``where`` names it in messages."""
        if isinstance(spec, Distribution):
            spec = spec.to_dict()
        names = " | ".join(DISTRIBUTIONS)
        relative_to = None
        if isinstance(spec, Mapping) and "relative_to" in spec:
            spec = dict(spec)
            relative_to = spec.pop("relative_to")
            if not isinstance(relative_to, str):
                raise ScenarioError(f"{where}: relative_to must be a dotted scenario key (got {_show(relative_to)})")
        if not isinstance(spec, Mapping) or len(spec) != 1:
            raise ScenarioError(
                f"{where}: must be one of {{ {names} = [a, b] }}, optionally with relative_to = \"KEY\" (got {_show(spec)})"
            )
        ((kind, pair),) = spec.items()
        if kind not in DISTRIBUTIONS:
            raise ScenarioError(f"{where}: unknown distribution {_show(kind)} (one of {names})")
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ScenarioError(f"{where}: {kind} takes a list of 2 numbers (got {_show(pair)})")
        if kind == "integers":
            a, b = (_count(f"{where}: integers", v, -(2**63), 2**63 - 1) for v in pair)
        else:
            a, b = (_number(f"{where}: {kind}", v) for v in pair)
        if kind == "normal":
            if b < 0:
                raise ScenarioError(f"{where}: normal = [mean, std]: std must be >= 0 (got {b!r})")
        elif a > b:
            raise ScenarioError(f"{where}: {kind} = [low, high]: low must be <= high (got {_show(list(pair))})")
        if kind == "loguniform" and a <= 0:
            raise ScenarioError(f"{where}: loguniform = [low, high]: low must be > 0 (got {a!r})")
        if relative_to is not None and kind == "integers":
            raise ScenarioError(f"{where}: relative_to takes a continuous distribution, not integers")
        return cls(kind, a, b, relative_to)

    def draw(self, rng: np.random.Generator) -> float | int:
        """One value."""
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.kind == "normal":
            return float(rng.normal(self.a, self.b))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.a), math.log(self.b))))
        return int(rng.integers(self.a, self.b, endpoint=True))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {self.kind: [self.a, self.b]}
        if self.relative_to is not None:
            out["relative_to"] = self.relative_to
        return out


# ------------------------------------------------------------------------------- axes


@dataclass(frozen=True)
class _Axis:
    """One grid axis: one key (maybe a whole vector), or a zipped table of keys."""

    name: str  # the key as written, or the zipped table's name
    label: bool  # a zipped table: column `name` holds the set number
    keys: tuple[str, ...]  # the keys as written (for to_dict)
    values: tuple[tuple, ...]  # per key, its normalised values (for to_dict)
    columns: tuple[str, ...]  # component columns
    types: tuple[str, ...]  # per column: "float" | "int" | "str"
    points: tuple[tuple, ...]  # per point, one value per column

    @property
    def group(self) -> bool:
        """Whether it holds a string value: its points are separate base scenarios."""
        return "str" in self.types

    def __len__(self) -> int:
        return len(self.points)


def _canonical(key: str) -> str:
    """``a.b[01]`` -> ``a.b[1]`` (the column name of a component)."""
    m = _INDEXED.fullmatch(key)
    return f"{m['path']}[{int(m['index'])}]" if m else key


def _resolve(base: Scenario, key: Any, where: str) -> list[tuple[str, str]]:
    """The (column, type) pairs a dotted key sets, checked by the scenario layer."""
    if not isinstance(key, str):
        raise ScenarioError(f"{where}: keys must be strings (got {_show(key)})")
    try:
        value = base.get(key)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    key = _canonical(key)
    if key.split("[")[0] == "sim.seed":
        raise ScenarioError(
            f'{where}: "sim.seed": cannot be swept: every run\'s seed comes from sweep.seed '
            "and the run index (use repeats for more seeds per point)"
        )
    if isinstance(value, tuple):
        return [(f"{key}[{i}]", "float") for i in range(len(value))]
    if isinstance(value, str):
        return [(key, "str")]
    if isinstance(value, numbers.Integral):
        return [(key, "int")]
    return [(key, "float")]


def _grid_values(base: Scenario, key: str, values: Any, where: str) -> list[Any]:
    """A key's grid values, each checked alone on the base scenario, in normal form."""
    if not isinstance(values, (list, tuple)) or not values:
        raise ScenarioError(f"{where} {_show(key)}: must be a non-empty list of values (got {_show(values)})")
    out = []
    for v in values:
        if hasattr(v, "tolist"):
            v = v.tolist()
        try:
            out.append(base.with_value(key, v).get(key))
        except ScenarioError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
    return out


def _parse_axis(base: Scenario, name: Any, entry: Any) -> _Axis:
    if isinstance(entry, Mapping):  # a zipped table
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise ScenarioError(f"grid: a table's name must be a plain name like \"gains\" (got {_show(name)})")
        if name in _SCENARIO_SECTIONS:
            raise ScenarioError(
                f"grid.{name}: names a scenario section: write dotted keys in quotes, "
                f'"{name}.KEY" = [...] (unquoted, TOML reads them as nested tables)'
            )
        if name in FIXED_COLUMNS:
            raise ScenarioError(f"grid.{name}: is the name of a column of the table; pick another")
        if not entry:
            raise ScenarioError(f"grid.{name}: an empty table (give keys that vary together)")
        where = f"grid.{name}"
        keys, lists, columns, types = [], [], [], []
        for key, values in entry.items():
            cols = _resolve(base, key, where)
            lists.append(_grid_values(base, key, values, where))
            keys.append(key)
            columns += [c for c, _ in cols]
            types += [t for _, t in cols]
        lengths = {len(v) for v in lists}
        if len(lengths) > 1:
            got = ", ".join(f"{len(v)} for {_show(k)}" for k, v in zip(keys, lists))
            raise ScenarioError(f"{where}: every key must have the same number of values (got {got})")
        points = tuple(
            tuple(itertools.chain.from_iterable(_flat(v[i]) for v in lists)) for i in range(len(lists[0]))
        )
        return _Axis(name, True, tuple(keys), tuple(tuple(v) for v in lists), tuple(columns), tuple(types), points)
    cols = _resolve(base, name, "grid")
    values = _grid_values(base, name, entry, "grid")
    points = tuple(tuple(_flat(v)) for v in values)
    return _Axis(
        name, False, (name,), (tuple(values),), tuple(c for c, _ in cols), tuple(t for _, t in cols), points
    )


def _flat(value: Any) -> tuple:
    return tuple(value) if isinstance(value, tuple) else (value,)


def _check_relative(base: Scenario, key: str, dist: Distribution) -> Distribution:
    """An offset distribution's reference, resolved to its column: one float component."""
    where = f"random: {_show(key)}: relative_to"
    cols = _resolve(base, dist.relative_to, where)
    if len(cols) != 1 or cols[0][1] != "float":
        raise ScenarioError(f"{where}: must name one number of the scenario (got {_show(dist.relative_to)})")
    reference = cols[0][0]
    if reference == _canonical(key):
        raise ScenarioError(f"{where}: cannot be the key itself")
    return Distribution(dist.kind, dist.a, dist.b, reference)


# ------------------------------------------------------------------------------- spec


def _load_base(value: Any, base_dir: Path) -> Scenario:
    if isinstance(value, Scenario):
        return value
    if not isinstance(value, (str, os.PathLike)):
        raise ScenarioError(
            f'sweep.base: must be "paper", "experiment" or a scenario TOML path (got {_show(value)})'
        )
    path = base_dir / os.fspath(value)
    if isinstance(value, str) and value in BUILTIN_BASES and not path.exists():
        return BUILTIN_BASES[value]()
    if not path.exists():
        raise ScenarioError(
            f"sweep.base: {_show(os.fspath(value))}: no such scenario file (relative to {os.fspath(base_dir) or '.'}), "
            'and not "paper" or "experiment"'
        )
    return Scenario.from_toml(path)


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """A validated sweep: build with :func:`load_sweep`, :meth:`from_toml` or :meth:`from_dict`.

    Attributes
    ----------
    base : Scenario
        The scenario every run starts from.
    axes : tuple
        The grid axes in file order.
    random : tuple of (column, Distribution)
        The ``[random]`` entries in file order.
    seed, samples, repeats : int
        As in the file (``samples`` is 1 when ``random`` is empty).
    """

    base: Scenario
    axes: tuple[_Axis, ...]
    random: tuple[tuple[str, Distribution], ...]
    seed: int
    samples: int
    repeats: int

    # -------------------------------------------------------------- constructors

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], *, base_dir: str | os.PathLike = ".") -> SweepSpec:
        """From a dict shaped like the file (``{"sweep": {...}, "grid": {...}, "random": {...}}``).

        ``sweep.base`` may also be a :class:`Scenario`; a path is relative to ``base_dir``.

        Raises
        ------
        ScenarioError
            One line naming the section and key that break a rule.
        """
        if not isinstance(table, Mapping):
            raise ScenarioError(f"sweep file: must be a table (got {_show(table)})")
        for name, section in table.items():
            if name not in _SECTIONS:
                raise ScenarioError(f"unknown section {_show(name)} (a sweep file has [sweep], [grid], [random])")
            if not isinstance(section, Mapping):
                raise ScenarioError(f"{name}: must be a table (got {_show(section)})")
        head = table.get("sweep", {})
        for key in head:
            if key not in _SWEEP_KEYS:
                raise ScenarioError(f"sweep: unknown key {_show(key)} (one of {', '.join(_SWEEP_KEYS)})")
        base = _load_base(head.get("base", "paper"), Path(base_dir))
        seed = _count("sweep.seed", head.get("seed", 0), 0, 2**64 - 1)
        repeats = _count("sweep.repeats", head.get("repeats", 1), 1)
        samples = head.get("samples")
        if samples is not None:
            samples = _count("sweep.samples", samples, 1)

        axes = tuple(_parse_axis(base, name, entry) for name, entry in table.get("grid", {}).items())
        random = []
        for key, spec in table.get("random", {}).items():
            cols = _resolve(base, key, "random")
            if len(cols) > 1:
                raise ScenarioError(f"random: {_show(key)}: is a vector: pick a component with [i]")
            ((column, kind),) = cols
            if kind == "str":
                raise ScenarioError(f"random: {_show(key)}: takes strings; put it in [grid]")
            dist = Distribution.parse(f"random: {_show(key)}", spec)
            if kind == "int" and dist.kind != "integers":
                raise ScenarioError(f"random: {_show(key)}: is an integer; draw it with {{ integers = [low, high] }}")
            if dist.relative_to is not None:
                dist = _check_relative(base, key, dist)
            random.append((column, dist))
        columns = [c for c, _ in random]
        for i, (column, dist) in enumerate(random):
            if dist.relative_to in columns[i:]:
                raise ScenarioError(
                    f"random: {_show(column)}: relative_to {_show(dist.relative_to)}: must come before it in [random]"
                )
        if random and samples is None:
            raise ScenarioError("sweep.samples: required when [random] has entries (the number of draws)")
        return cls.create(base, axes, tuple(random), seed, samples if random else 1, repeats)

    @classmethod
    def create(cls, base: Scenario, axes: tuple, random: tuple, seed: int, samples: int, repeats: int) -> SweepSpec:
        """Checks the cross-section rules (no column swept twice, the size) and builds."""
        seen: dict[str, str] = {}
        for where, columns in [("grid", a.columns + ((a.name,) if a.label else ())) for a in axes] + [
            ("random", (c,)) for c, _ in random
        ]:
            for c in columns:
                if c in seen:
                    raise ScenarioError(f"{where}: {_show(c)}: swept twice (also in [{seen[c]}])")
                seen[c] = where
        spec = cls(base, axes, random, seed, samples, repeats)
        if spec.n_runs > MAX_RUNS:
            sizes = " x ".join(str(len(a)) for a in axes) or "1"
            raise ScenarioError(
                f"sweep: {spec.n_runs} runs (grid {sizes} x samples {samples} x repeats {repeats}), "
                f"more than {MAX_RUNS}: the table would not fit its output; split the sweep"
            )
        return spec

    @classmethod
    def from_toml_string(cls, text: str, *, base_dir: str | os.PathLike = ".", source: str = "<string>") -> SweepSpec:
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{source}: invalid TOML: {' '.join(str(exc).split())}") from None
        return cls.from_dict(table, base_dir=base_dir)

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> SweepSpec:
        """Reads a sweep file; ``sweep.base`` paths are relative to its folder."""
        name, text = read_toml_text(path)
        return cls.from_toml_string(text, base_dir=Path(path).parent, source=name)

    # ------------------------------------------------------------------ shape

    @property
    def group_axes(self) -> tuple[_Axis, ...]:
        return tuple(a for a in self.axes if a.group)

    @property
    def numeric_axes(self) -> tuple[_Axis, ...]:
        return tuple(a for a in self.axes if not a.group)

    @property
    def n_points(self) -> int:
        return math.prod(len(a) for a in self.axes)

    @property
    def n_groups(self) -> int:
        """Base scenarios: combinations of the string-valued axes."""
        return math.prod(len(a) for a in self.group_axes)

    @property
    def runs_per_group(self) -> int:
        return math.prod(len(a) for a in self.numeric_axes) * self.samples * self.repeats

    @property
    def n_runs(self) -> int:
        return self.n_points * self.samples * self.repeats

    @property
    def columns(self) -> tuple[str, ...]:
        """The swept columns of the table, in file order."""
        out: list[str] = []
        for a in self.axes:
            out += ([a.name] if a.label else []) + list(a.columns)
        return tuple(out + [c for c, _ in self.random])

    @property
    def batch_keys(self) -> tuple[str, ...]:
        """The keys the batch engine sets per run: numeric grid columns, then [random]."""
        return tuple(c for a in self.numeric_axes for c in a.columns) + tuple(c for c, _ in self.random)

    def to_dict(self) -> dict[str, Any]:
        """The resolved sweep, JSON-able (the base scenario in full); the digest's input."""
        return {
            "base": self.base.to_dict(),
            "seed": self.seed,
            "samples": self.samples,
            "repeats": self.repeats,
            "grid": [
                [a.name, [[k, [list(v) if isinstance(v, tuple) else v for v in vs]] for k, vs in zip(a.keys, a.values)]]
                if a.label
                else [a.name, [list(v) if isinstance(v, tuple) else v for v in a.values[0]]]
                for a in self.axes
            ],
            "random": [[c, d.to_dict()] for c, d in self.random],
        }

    @property
    def digest(self) -> str:
        """SHA-256 of the resolved sweep and the lfsmc version (what --resume compares)."""
        payload = json.dumps({"format": FORMAT, "lfsmc": _lfsmc.__version__, "sweep": self.to_dict()})
        return hashlib.sha256(payload.encode()).hexdigest()

    # ------------------------------------------------------------------- runs

    def run_seeds(self, runs: np.ndarray) -> np.ndarray:
        """Each run's scenario seed: ``SeedSequence([seed, run]).generate_state(1, uint64)[0]``."""
        return np.array(
            [np.random.SeedSequence([self.seed, int(r)]).generate_state(1, np.uint64)[0] for r in runs],
            dtype=np.uint64,
        )

    def draw(self, j: int) -> tuple:
        """Draw j's values, one per [random] entry (the same at every grid point and repeat)."""
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.seed, j], spawn_key=(1,))))
        return tuple(d.draw(rng) for _, d in self.random)

    def _group_values(self, g: int) -> dict[str, Any]:
        """The columns fixed by group g (its string axes' points; zipped labels included)."""
        out: dict[str, Any] = {}
        idx = np.unravel_index(g, [len(a) for a in self.group_axes]) if self.group_axes else ()
        for a, i in zip(self.group_axes, idx):
            if a.label:
                out[a.name] = int(i)
            out.update(zip(a.columns, a.points[int(i)]))
        return out

    def group_base(self, g: int) -> Scenario:
        """The base scenario of group g (the string axes' values set). Raises ScenarioError."""
        s = self.base
        labels = {a.name for a in self.group_axes if a.label}
        for column, value in self._group_values(g).items():
            if column not in labels:
                s = s.with_value(column, value)
        return s

    def scenario(self, run: int) -> Scenario:
        """Run ``run``'s scenario, computable alone (to rerun it with ``lfsmc.simulate``).

        Raises
        ------
        ScenarioError
            The run is out of range, or its scenario breaks a rule (its row says "invalid").
        """
        run = _count("run", run, 0, self.n_runs - 1)
        inputs = _Inputs(self, run, run + 1)
        s = self.group_base(inputs.group)
        for j, key in enumerate(inputs.keys):
            value = inputs.values[0, j]
            s = s.with_value(key, int(value) if _column_type(self, key) == "int" else float(value))
        return s.with_value("sim.seed", int(inputs.seeds[0]))


def _column_type(spec: SweepSpec, column: str) -> str:
    for a in spec.axes:
        if column in a.columns:
            return a.types[a.columns.index(column)]
    for c, d in spec.random:
        if c == column:
            return "int" if d.kind == "integers" else "float"
    return "float"


def load_sweep(path: str | os.PathLike) -> SweepSpec:
    """Reads and validates a sweep file (format: ``docs/studies.md``)."""
    return SweepSpec.from_toml(path)


def _as_spec(spec: SweepSpec | str | os.PathLike | Mapping[str, Any]) -> SweepSpec:
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, Mapping):
        return SweepSpec.from_dict(spec)
    return SweepSpec.from_toml(spec)


# ----------------------------------------------------------------------- a chunk's inputs


class _Inputs:
    """Everything about runs a..b-1 (one group) the engine and the table need."""

    def __init__(self, spec: SweepSpec, a: int, b: int) -> None:
        per = spec.runs_per_group
        self.group = a // per
        if (b - 1) // per != self.group:
            raise ValueError("a chunk must lie inside one group")  # the planner's invariant
        runs = np.arange(a, b, dtype=np.int64)
        self.runs = runs
        self.seeds = spec.run_seeds(runs)
        inner = runs - self.group * per
        draw = (inner // spec.repeats) % spec.samples
        point = inner // (spec.repeats * spec.samples)
        self.columns: dict[str, np.ndarray] = {}
        num = spec.numeric_axes
        idx = np.unravel_index(point, [len(ax) for ax in num]) if num else ()
        for ax, i in zip(num, idx):
            if ax.label:
                self.columns[ax.name] = i.astype(np.int64)
            pts = np.array(ax.points, dtype=np.float64)  # (points, columns)
            for c, (col, typ) in enumerate(zip(ax.columns, ax.types)):
                v = pts[i, c]
                self.columns[col] = v.astype(np.int64) if typ == "int" else v
        if spec.random:
            draws = {j: spec.draw(int(j)) for j in np.unique(draw)}
            table = [draws[int(j)] for j in draw]
            fixed = spec._group_values(self.group)
            for c, (col, dist) in enumerate(spec.random):
                v = np.array([row[c] for row in table], dtype=np.int64 if dist.kind == "integers" else np.float64)
                if dist.relative_to is not None:  # an offset: add the reference's value in this run
                    ref = dist.relative_to
                    v = v + (self.columns[ref] if ref in self.columns else float(fixed.get(ref, spec.base.get(ref))))
                self.columns[col] = v
        self.keys = list(spec.batch_keys)
        n = b - a
        self.values = np.empty((n, len(self.keys)), dtype=np.float64)
        for j, key in enumerate(self.keys):
            self.values[:, j] = self.columns[key]
        self.fixed = spec._group_values(self.group)


# ---------------------------------------------------------------------------- the table


def _frame(spec: SweepSpec, inputs: _Inputs, base: Scenario | None, n: int, metrics: np.ndarray,
           kinds: list[str], messages: list[str]) -> pd.DataFrame:
    """The table's rows of the first n runs of a chunk."""
    cols = {k: v[:n] for k, v in inputs.columns.items()}
    ref = base if base is not None else spec.base

    def value(key: str) -> np.ndarray:
        if key in cols:
            return cols[key].astype(np.float64)
        return np.full(n, float(ref.get(key)))

    data: dict[str, Any] = {"seed": inputs.seeds[:n]}
    for c in spec.columns:
        if c in cols:
            data[c] = cols[c]
        else:  # fixed by the group
            v = inputs.fixed[c]
            data[c] = np.full(n, v, dtype=object if isinstance(v, str) else (np.int64 if isinstance(v, int) else np.float64))
    l = value("robot.l")
    leader, follower = (np.stack([value(f"{who}.pose[{i}]") for i in range(3)], axis=-1) for who in ("leader", "follower"))
    data["d0"], data["alpha0"] = relative_state(leader, follower, l)
    m = {name: metrics[:n, i].astype(np.float64) for i, name in enumerate(METRIC_NAMES)}
    data.update(m)
    status = []
    for kind, conv in zip(kinds[:n], m["converged"]):
        if kind == "":
            status.append("converged" if conv == 1.0 else "not-converged")
        else:
            status.append(_KINDS_TO_STATUS.get(kind, "error"))
    data["status"] = np.array(status, dtype=object)
    data["singular_engaged"] = m["singular_samples"] > 0
    data["collision"] = m["min_d"] < l
    wheel = np.maximum(m["peak_wheel_speed_leader"], m["peak_wheel_speed_follower"])
    data["saturated"] = wheel > value("plant.free_speed")
    data["message"] = np.array(list(messages[:n]), dtype=object)
    import pandas as pd

    return pd.DataFrame(data, index=pd.Index(inputs.runs[:n], name="run"))


def _arrow(frame: pd.DataFrame) -> Any:
    import pyarrow as pa

    return pa.Table.from_pandas(frame, preserve_index=True)


# ------------------------------------------------------------------------------ engine


def run_chunk(base_json: str, keys: list[str], values: np.ndarray, seeds: np.ndarray,
              threads: int = 1) -> tuple[np.ndarray, list[str], list[str]]:
    """One chunk on the Rust batch engine: the task an executor runs (top-level, picklable).

    Returns ``(metrics[runs, len(METRIC_NAMES)], kinds, messages)`` as ``run_batch`` does.
    """
    metrics, kinds, messages, interrupted = _lfsmc.run_batch(
        base_json, list(keys), np.ascontiguousarray(values, dtype=np.float64),
        np.ascontiguousarray(seeds, dtype=np.uint64), threads,
    )
    if interrupted:
        raise KeyboardInterrupt
    return metrics, list(kinds), list(messages)


def _plan(spec: SweepSpec, done: list[tuple[int, int]], chunk: int) -> list[tuple[int, int]]:
    """The chunks still to run: the runs not in ``done``, in run order, inside one group each."""
    per = spec.runs_per_group
    done = sorted(done)
    out = []
    for g in range(spec.n_groups):
        lo, hi = g * per, (g + 1) * per
        gaps, at = [], lo
        for a, b in done:
            if b <= at or a >= hi:
                continue
            if a > at:
                gaps.append((at, a))
            at = max(at, b)
        if at < hi:
            gaps.append((at, hi))
        for a0, b0 in gaps:
            out += [(a, min(a + chunk, b0)) for a in range(a0, b0, chunk)]
    return out


class _Bases:
    """Each group's base scenario (JSON), or the reason it is invalid; cached."""

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.cache: dict[int, tuple[Scenario | None, str, str]] = {}

    def __call__(self, g: int) -> tuple[Scenario | None, str, str]:
        if g not in self.cache:
            try:
                s = self.spec.group_base(g)
                self.cache[g] = (s, s.to_json(), "")
            except ScenarioError as exc:
                self.cache[g] = (None, "", str(exc))
        return self.cache[g]


def _invalid(n: int, message: str) -> tuple[np.ndarray, list[str], list[str]]:
    return np.full((n, len(METRIC_NAMES)), np.nan), ["invalid"] * n, [message] * n


def _execute(spec: SweepSpec, sink: Any, *, workers: int | None, chunk_size: int | None,
             executor: Any, progress: bool) -> int:
    """Runs every chunk not yet in ``sink``; returns the number of runs computed."""
    from tqdm import tqdm

    done = sink.done()
    n_done = sum(b - a for a, b in done)
    in_flight = None
    if executor is not None:
        executor, in_flight = _executor(executor, workers)
    if chunk_size:
        chunk = chunk_size
    elif executor is None:
        chunk = _default_chunk(spec.n_runs, workers)
    else:  # about four chunks per task slot in flight, so the workers stay busy to the end
        chunk = max(1, min(math.ceil(spec.n_runs / (4 * in_flight)), 10_000))
    plan = _plan(spec, done, chunk)
    bases = _Bases(spec)
    bar = tqdm(total=spec.n_runs, initial=n_done, unit="runs", disable=not progress, file=sys.stderr,
               dynamic_ncols=True, smoothing=0.05, mininterval=0.25)
    computed = 0

    def finish(a: int, inputs: _Inputs, result: tuple) -> None:
        nonlocal computed
        metrics, kinds, messages = result
        n = len(kinds)
        if n:
            sink.write(a, a + n, _frame(spec, inputs, bases(inputs.group)[0], n, metrics, kinds, messages))
            computed += n
            bar.update(n)

    try:
        if executor is None:
            threads = workers or 0
            for a, b in plan:
                inputs = _Inputs(spec, a, b)
                base, base_json, error = bases(inputs.group)
                if base is None:
                    finish(a, inputs, _invalid(b - a, error))
                    continue
                metrics, kinds, messages, interrupted = _lfsmc.run_batch(
                    base_json, inputs.keys, inputs.values, inputs.seeds, threads
                )
                finish(a, inputs, (metrics, kinds, messages))
                if interrupted:
                    raise KeyboardInterrupt
        else:
            todo = iter(plan)
            pending: dict[Any, tuple[int, _Inputs]] = {}

            def submit() -> None:
                while len(pending) < in_flight:
                    job = next(todo, None)
                    if job is None:
                        return
                    a, b = job
                    inputs = _Inputs(spec, a, b)
                    base, base_json, error = bases(inputs.group)
                    if base is None:
                        finish(a, inputs, _invalid(b - a, error))
                        continue
                    f = executor.submit(run_chunk, base_json, inputs.keys, inputs.values, inputs.seeds, 1)
                    pending[f] = (a, inputs)

            try:
                submit()
                while pending:
                    ready, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
                    for f in ready:
                        a, inputs = pending.pop(f)
                        finish(a, inputs, f.result())
                    submit()
            finally:
                for f in pending:
                    f.cancel()
    finally:
        bar.close()
    return computed


def _default_chunk(n_runs: int, threads: int | None) -> int:
    """Local runs per chunk: about 1/200 of the sweep, at least 128 a thread (below that the
    per-chunk table and file work is a large part of a chunk of short runs), at most 10,000."""
    width = threads or os.cpu_count() or 1
    return max(1, min(max(math.ceil(n_runs / 200), 128 * width), 10_000))


def _executor(executor: Any, workers: int | None) -> tuple[Any, int]:
    """A concurrent.futures-style executor and the number of chunks to keep in flight."""
    if hasattr(executor, "get_executor") and hasattr(executor, "nthreads"):  # dask.distributed.Client
        slots = sum(executor.nthreads().values()) or 1
        return executor.get_executor(), workers or 2 * slots
    if not hasattr(executor, "submit"):
        raise ScenarioError(
            f"executor: must be a concurrent.futures.Executor or a dask.distributed.Client (got {type(executor).__name__})"
        )
    slots = getattr(executor, "_max_workers", None) or os.cpu_count() or 1
    return executor, workers or 2 * slots


# ------------------------------------------------------------------------------- sinks


class _MemorySink:
    def __init__(self) -> None:
        self.tables: dict[int, Any] = {}

    def done(self) -> list[tuple[int, int]]:
        return []

    def write(self, a: int, b: int, frame: pd.DataFrame) -> None:
        self.tables[a] = _arrow(frame)

    def frame(self, spec: SweepSpec) -> pd.DataFrame:
        import pyarrow as pa

        # a sweep has at least one run, so at least one table
        return pa.concat_tables([self.tables[a] for a in sorted(self.tables)]).to_pandas()


def _fsync(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. a folder on Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


class _DiskSink:
    """Chunks as parquet parts in ``OUT.parts/``; the final file assembled from them."""

    def __init__(self, spec: SweepSpec, out: str | os.PathLike, resume: bool) -> None:
        self.spec = spec
        self.out = Path(out)
        suffix = self.out.suffix.lower()
        if suffix not in (".parquet", ".csv"):
            raise ScenarioError(f"out: {_show(os.fspath(out))}: must end in .parquet or .csv")
        self.csv = suffix == ".csv"
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.manifest = self.parts / "manifest.json"
        self.complete = False
        if self.parts.exists():
            if not resume:
                raise ScenarioError(
                    f"{self.parts}: holds the chunks of an unfinished sweep: pass --resume (resume=True) "
                    "to finish it, or remove the folder to start over"
                )
            self._check_manifest()
        else:
            if resume and self._already_complete():
                self.complete = True
                return
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.parts.mkdir()
            tmp = self.parts / "manifest.json.tmp"
            tmp.write_text(json.dumps({"format": FORMAT, "digest": spec.digest, "runs": spec.n_runs,
                                       "lfsmc": _lfsmc.__version__}, indent=1) + "\n")
            _fsync(tmp)
            os.replace(tmp, self.manifest)
            _fsync(self.parts)
        for leftover in self.parts.glob("*.tmp"):
            leftover.unlink()

    def _check_manifest(self) -> None:
        try:
            manifest = json.loads(self.manifest.read_text())
        except (OSError, ValueError):
            raise ScenarioError(f"{self.parts}: not an lfsmc sweep's parts folder (no readable manifest.json)") from None
        if manifest.get("format") != FORMAT or manifest.get("digest") != self.spec.digest:
            raise ScenarioError(
                f"{self.parts}: was made by a different sweep (the sweep file, its base scenario or the "
                "lfsmc version changed): cannot resume; remove the folder to start over"
            )

    def _already_complete(self) -> bool:
        """With --resume and no parts folder: a finished parquet of this very sweep is there."""
        if self.csv or not self.out.exists():
            return False
        try:
            import pyarrow.parquet as pq

            meta = pq.read_schema(self.out).metadata or {}
            info = json.loads(meta.get(b"lfsmc.sweep", b"{}"))
            return info.get("digest") == self.spec.digest and pq.read_metadata(self.out).num_rows == self.spec.n_runs
        except Exception:  # noqa: BLE001 - an unreadable file is simply not "complete"
            return False

    def _part_ranges(self) -> list[tuple[tuple[int, int], Path]]:
        out = []
        for p in self.parts.iterdir():
            m = _PART.fullmatch(p.name)
            if m:
                out.append(((int(m[1]), int(m[2])), p))
        out.sort()
        last = 0
        for (a, b), p in out:
            if a < last or b <= a or b > self.spec.n_runs:
                raise ScenarioError(f"{self.parts}: overlapping or out-of-range part {p.name}: remove the folder")
            last = b
        return out

    def done(self) -> list[tuple[int, int]]:
        if self.complete:
            return [(0, self.spec.n_runs)]
        return [r for r, _ in self._part_ranges()]

    def n_saved(self) -> int:
        return sum(b - a for a, b in self.done()) if self.parts.exists() or self.complete else 0

    def write(self, a: int, b: int, frame: pd.DataFrame) -> None:
        import pyarrow.parquet as pq

        name = f"runs-{a:012d}-{b:012d}.parquet"
        tmp = self.parts / (name + ".tmp")
        pq.write_table(_arrow(frame), tmp)
        _fsync(tmp)
        os.replace(tmp, self.parts / name)
        _fsync(self.parts)

    def finish(self, collect: bool) -> tuple[pd.DataFrame | None, Counter]:
        """Concatenates the parts in run order into the output; returns (frame?, status counts)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        counts: Counter = Counter()
        if self.complete:
            frame = read_results(self.out) if collect else None
            if frame is not None:
                counts.update(frame["status"])
            else:
                counts.update(pq.read_table(self.out, columns=["status"]).column("status").to_pylist())
            return frame, counts
        parts = self._part_ranges()
        covered = sum(b - a for (a, b), _ in parts)
        if covered != self.spec.n_runs:  # pragma: no cover - _execute ran every chunk
            raise LfsmcError(f"{self.parts}: {covered} of {self.spec.n_runs} runs present")
        tmp = self.out.with_name(f".{self.out.name}.tmp")
        tables = []
        writer = None
        try:
            with open(tmp, "wb") as fh:
                for i, (_, p) in enumerate(parts):
                    t = pq.read_table(p)
                    counts.update(t.column("status").to_pylist())
                    if collect:
                        tables.append(t)
                    if self.csv:
                        t.to_pandas().to_csv(fh, header=i == 0)
                    else:
                        if writer is None:
                            meta = dict(t.schema.metadata or {})
                            meta[b"lfsmc.sweep"] = json.dumps(
                                {"format": FORMAT, "digest": self.spec.digest, "sweep": self.spec.to_dict()}
                            ).encode()
                            schema = t.schema.with_metadata(meta)
                            writer = pq.ParquetWriter(fh, schema)
                        writer.write_table(t.replace_schema_metadata(schema.metadata))
                if writer is not None:
                    writer.close()
                    writer = None
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.out)
        finally:
            if writer is not None:  # pragma: no cover - an error while writing
                writer.close()
            if tmp.exists():
                tmp.unlink()
        shutil.rmtree(self.parts)
        frame = pa.concat_tables(tables).to_pandas() if collect else None
        return frame, counts


def results_base(path: str | os.PathLike) -> Scenario | None:
    """The base scenario of a sweep table written by :func:`sweep` (parquet); None if unknown."""
    if Path(path).suffix.lower() != ".parquet":
        return None
    try:
        import pyarrow.parquet as pq

        info = json.loads((pq.read_schema(path).metadata or {}).get(b"lfsmc.sweep", b"{}"))
        return Scenario.from_dict(info["sweep"]["base"])
    except Exception:  # noqa: BLE001 - no metadata (or an older file): unknown
        return None


def read_results(path: str | os.PathLike) -> pd.DataFrame:
    """Reads a sweep's table (.parquet, or .csv) with ``run`` as the index."""
    import pandas as pd

    path = Path(path)
    if not path.exists():
        raise ScenarioError(f"{path}: no such file")
    if path.suffix.lower() == ".csv":
        frame = pd.read_csv(path, index_col="run", dtype={"message": str, "status": str})
        if "message" in frame.columns:  # CSV writes "" and NaN alike; a message is never NaN
            frame["message"] = frame["message"].fillna("")
        return frame
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises many kinds
        raise ScenarioError(f"{path}: cannot read the sweep table ({' '.join(str(exc).split())})") from None


# --------------------------------------------------------------------------------- API


def sweep(
    spec: SweepSpec | str | os.PathLike | Mapping[str, Any],
    *,
    out: str | os.PathLike | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    executor: Any = None,
    resume: bool = False,
    progress: bool | None = None,
) -> pd.DataFrame:
    """Runs a sweep; returns its table (one row per run, index ``run``).

    Parameters
    ----------
    spec : SweepSpec, path to a sweep TOML file, or a dict shaped like one
    out : path, optional
        ``.parquet`` or ``.csv``: write the table there, chunk by chunk (``OUT.parts/``),
        so an interruption keeps every finished run. Without it nothing is written.
    workers : int, optional
        Locally: threads of the batch engine (default: all cores). With ``executor``: chunks
        in flight (default: twice the executor's workers).
    chunk_size : int, optional
        Runs per chunk (default: locally about 1/200 of the sweep, at least 32 per thread;
        with an executor the sweep in four chunks per task in flight; at most 10,000).
        Never changes a result.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Run one task per chunk there instead of locally.
    resume : bool
        With ``out``: keep the chunks already in ``OUT.parts/`` and compute only the rest.
    progress : bool, optional
        Show a progress bar on stderr (default: when stderr is a terminal).

    Raises
    ------
    ScenarioError
        A bad sweep, a bad argument, or a parts folder that cannot be resumed.
    KeyboardInterrupt
        On Ctrl-C, after the finished runs are on disk (with ``out``).
    """
    spec = _as_spec(spec)
    workers = None if workers is None else _count("workers", workers, 1)
    chunk_size = None if chunk_size is None else _count("chunk_size", chunk_size, 1)
    progress = sys.stderr.isatty() if progress is None else progress
    if out is None:
        if resume:
            raise ScenarioError("resume: needs out (the file whose parts folder to resume)")
        sink = _MemorySink()
        _execute(spec, sink, workers=workers, chunk_size=chunk_size, executor=executor, progress=progress)
        return sink.frame(spec)
    disk = _DiskSink(spec, out, resume)
    _execute(spec, disk, workers=workers, chunk_size=chunk_size, executor=executor, progress=progress)
    frame, _ = disk.finish(collect=True)
    return frame
