"""Sweep files: parsing and validation into a :class:`SweepSpec`, the run numbering, each
draw's values and each run's seed (the format: ``docs/studies.md``)."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import numbers
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt

from .. import _lfsmc, _toml
from ..errors import ScenarioError
from ..scenario import MAX_HEADING, Scenario, read_toml_text
from .engine import ChunkInputs
from .table import FIXED_COLUMNS

FORMAT = "lfsmc-sweep-1"
"""The version of the sweep's files (digest, manifest, parquet metadata)."""

MAX_RUNS = 100_000_000
"""Most runs of one sweep: the table (about 300 bytes a row) must fit its output."""

MAX_PARAMETER = 1e300
"""Largest |parameter| of a continuous distribution: every draw (uniform's high - low, a
normal's mean + std z) stays a finite float."""

MAX_INTEGER = 2**53
"""Largest |bound| of an ``integers`` distribution: the engine takes values as floats, which
hold every integer up to 2**53 exactly."""

MAX_WORKERS = 1024
"""Most ``workers`` (threads locally, tasks in flight on an executor)."""

MAX_INDEX_DIGITS = 9
"""Most digits of a component index in a key (``pose[2]``, leading zeros counted): no vector
is that long."""

DISTRIBUTIONS = ("uniform", "normal", "loguniform", "integers")
"""The distributions of ``[random]`` entries: ``{ NAME = [a, b] }``."""

BUILTIN_SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "paper": Scenario.paper,
    "experiment": Scenario.experiment,
}
"""The scenarios a name stands for, in a sweep's ``base`` and on the command line."""

_SECTIONS = ("sweep", "grid", "random")
_SWEEP_KEYS = ("base", "seed", "samples", "repeats")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")
_INDEXED = re.compile(r"(?P<path>.*)\[(?P<index>-?\d+)\]")
_SCENARIO_SECTIONS = frozenset(k.split(".")[0] for k in Scenario.keys())  # noqa: SIM118 - a classmethod


# --------------------------------------------------------------------------- messages


def show(value: Any) -> str:
    """A user's value in a message: one line, bounded, strings in double quotes.

    Parameters
    ----------
    value : object
        The value as the file or the caller gave it.

    Returns
    -------
    str
        A string as JSON, anything else its ``repr``; every run of whitespace one space, at
        most 80 characters (a longer one cut to 77 and ``...``).
    """
    text = json.dumps(value) if isinstance(value, str) else repr(value)
    text = " ".join(text.split())
    return text if len(text) <= 80 else text[:77] + "..."


def check_count(where: str, value: Any, low: int, high: int | None = None) -> int:
    """An integer count in [low, high] (bool and float refused).

    Parameters
    ----------
    where : str
        The key in the message (``"sweep.repeats"``).
    value : object
        The value to check.
    low : int
        The smallest value allowed.
    high : int, optional
        The largest value allowed (None: no bound).

    Returns
    -------
    int
        ``value`` as an int.

    Raises
    ------
    ScenarioError
        ``value`` is not an integer (a bool, a float) or lies outside [low, high].
    """
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Integral)
        or value < low
        or (high is not None and int(value) > high)  # exact for an Integral, which has no > (typeshed)
    ):
        rule = f"an integer >= {low}" + ("" if high is None else f" and < {high + 1}")
        raise ScenarioError(f"{where}: must be {rule} (got {show(value)})")
    return int(value)


def check_keys(where: str, table: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    """Every key of a file's table is one of ``allowed`` (a typo never falls back to a default).

    Parameters
    ----------
    where : str
        The table in the message (``"sweep"``).
    table : mapping
        The file's table.
    allowed : tuple of str
        The keys it may have.

    Raises
    ------
    ScenarioError
        A key that is not in ``allowed`` (the message lists them).
    """
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{where}: unknown key {show(key)} (one of {', '.join(allowed)})")


def check_number(where: str, value: Any) -> float:
    """A finite real number (bool refused).

    Parameters
    ----------
    where : str
        The key in the message.
    value : object
        The value to check.

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    ScenarioError
        ``value`` is not a real number (a bool, a string) or not finite.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ScenarioError(f"{where}: must be a finite number (got {show(value)})")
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
        Distribution).

        Parameters
        ----------
        where : str
            The entry in messages (``random: "follower.pose[0]"``).
        spec : mapping or Distribution
            The entry as the file has it.

        Returns
        -------
        Distribution
            ``relative_to`` as written (:meth:`SweepSpec.from_dict` resolves it to a column).

        Raises
        ------
        ScenarioError
            Not one distribution of :data:`DISTRIBUTIONS` with two numbers, a parameter beyond
            :data:`MAX_PARAMETER` (an integers bound beyond :data:`MAX_INTEGER`), low > high,
            a std < 0, a loguniform low <= 0, a ``relative_to`` that is not a string, or one
            on an integers distribution.
        """
        if isinstance(spec, Distribution):
            spec = spec.to_dict()
        names = " | ".join(DISTRIBUTIONS)
        relative_to = None
        if isinstance(spec, Mapping) and "relative_to" in spec:
            spec = dict(spec)
            relative_to = spec.pop("relative_to")
            if not isinstance(relative_to, str):
                raise ScenarioError(f"{where}: relative_to must be a dotted scenario key (got {show(relative_to)})")
        if not isinstance(spec, Mapping) or len(spec) != 1:
            raise ScenarioError(
                f'{where}: must be one of {{ {names} = [a, b] }}, optionally with relative_to = "KEY" (got {show(spec)})'
            )
        ((kind, pair),) = spec.items()
        if kind not in DISTRIBUTIONS:
            raise ScenarioError(f"{where}: unknown distribution {show(kind)} (one of {names})")
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ScenarioError(f"{where}: {kind} takes a list of 2 numbers (got {show(pair)})")
        a: float  # an int for integers
        b: float
        if kind == "integers":
            a, b = (check_count(f"{where}: integers", v, -MAX_INTEGER, MAX_INTEGER) for v in pair)
        else:
            a, b = (check_number(f"{where}: {kind}", v) for v in pair)
            for v in (a, b):
                if abs(v) > MAX_PARAMETER:
                    raise ScenarioError(
                        f"{where}: {kind}: parameters must be within +-{MAX_PARAMETER:g}, so that every draw "
                        f"is a finite number (got {show(v)})"
                    )
        if kind == "normal":
            if b < 0:
                raise ScenarioError(f"{where}: normal = [mean, std]: std must be >= 0 (got {b!r})")
        elif a > b:
            raise ScenarioError(f"{where}: {kind} = [low, high]: low must be <= high (got {show(list(pair))})")
        if kind == "loguniform" and a <= 0:
            raise ScenarioError(f"{where}: loguniform = [low, high]: low must be > 0 (got {a!r})")
        if relative_to is not None and kind == "integers":
            raise ScenarioError(f"{where}: relative_to takes a continuous distribution, not integers")
        return cls(kind, a, b, relative_to)

    def draw(self, rng: np.random.Generator) -> float | int:
        """One value.

        Parameters
        ----------
        rng : numpy.random.Generator
            The draw's generator (one per draw j: :meth:`SweepSpec.draw`).

        Returns
        -------
        float or int
            A float, or an int for ``integers`` (within [a, b], inclusive). An offset's
            reference value is not added here.
        """
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.kind == "normal":
            return float(rng.normal(self.a, self.b))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.a), math.log(self.b))))
        # ints from parse (check_count); numpy would truncate float bounds as int() does
        return int(rng.integers(int(self.a), int(self.b), endpoint=True))

    def to_dict(self) -> dict[str, Any]:
        """The entry as a sweep file writes it.

        Returns
        -------
        dict
            ``{kind: [a, b]}``, with ``relative_to`` for an offset.
        """
        out: dict[str, Any] = {self.kind: [self.a, self.b]}
        if self.relative_to is not None:
            out["relative_to"] = self.relative_to
        return out


# ------------------------------------------------------------------------------- axes


@dataclass(frozen=True)
class Axis:
    """One grid axis: one key (maybe a whole vector), or a zipped table of keys."""

    name: str  # the key as written, or the zipped table's name
    label: bool  # a zipped table: column `name` holds the set number
    keys: tuple[str, ...]  # the keys as written (for to_dict)
    values: tuple[tuple[Any, ...], ...]  # per key, its normalised values (for to_dict)
    columns: tuple[str, ...]  # component columns
    types: tuple[str, ...]  # per column: "float" | "int" | "bool" | "str"
    points: tuple[tuple[float | int | bool | str, ...], ...]  # per point, one value per column

    @property
    def group(self) -> bool:
        """Whether it holds a string or a boolean value: its points are separate base
        scenarios (the batch engine takes numbers only, so such values go in the base)."""
        return "str" in self.types or "bool" in self.types

    def __len__(self) -> int:
        return len(self.points)


def _canonical(key: str) -> str:
    """``a.b[01]`` -> ``a.b[1]`` (the column name of a component)."""
    m = _INDEXED.fullmatch(key)
    if not m:
        return key
    if len(m["index"].lstrip("-")) > MAX_INDEX_DIGITS:  # the scenario layer takes "[000...0]" as 0
        raise ScenarioError(f"{show(key)}: component index out of range (at most {MAX_INDEX_DIGITS} digits)")
    return f"{m['path']}[{int(m['index'])}]"


def _resolve(base: Scenario, key: Any, where: str) -> list[tuple[str, str]]:
    """The (column, type) pairs a dotted key sets, checked by the scenario layer."""
    if not isinstance(key, str):
        raise ScenarioError(f"{where}: keys must be strings (got {show(key)})")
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
    if isinstance(value, bool):  # before Integral: a bool is an int to Python, not to the scenario
        return [(key, "bool")]
    if isinstance(value, numbers.Integral):
        return [(key, "int")]
    return [(key, "float")]


def _grid_values(base: Scenario, key: str, values: Any, where: str) -> list[Any]:
    """A key's grid values, each checked alone on the base scenario, in normal form."""
    if not isinstance(values, (list, tuple)) or not values:
        raise ScenarioError(f"{where} {show(key)}: must be a non-empty list of values (got {show(values)})")
    out = []
    for v in values:
        if hasattr(v, "tolist"):
            v = v.tolist()
        try:
            out.append(base.with_value(key, v).get(key))
        except ScenarioError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
    return out


def _parse_axis(base: Scenario, name: Any, entry: Any) -> Axis:
    if isinstance(entry, Mapping):  # a zipped table
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise ScenarioError(f'grid: a table\'s name must be a plain name like "gains" (got {show(name)})')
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
            got = ", ".join(f"{len(v)} for {show(k)}" for k, v in zip(keys, lists))
            raise ScenarioError(f"{where}: every key must have the same number of values (got {got})")
        points = tuple(tuple(itertools.chain.from_iterable(_flat(v[i]) for v in lists)) for i in range(len(lists[0])))
        return Axis(name, True, tuple(keys), tuple(tuple(v) for v in lists), tuple(columns), tuple(types), points)
    cols = _resolve(base, name, "grid")
    values = _grid_values(base, name, entry, "grid")
    points = tuple(tuple(_flat(v)) for v in values)
    return Axis(name, False, (name,), (tuple(values),), tuple(c for c, _ in cols), tuple(t for _, t in cols), points)


def _flat(value: Any) -> tuple[Any, ...]:
    return tuple(value) if isinstance(value, tuple) else (value,)


def _check_relative(base: Scenario, key: str, dist: Distribution) -> Distribution:
    """An offset distribution's reference, resolved to its column: one float component."""
    where = f"random: {show(key)}: relative_to"
    cols = _resolve(base, dist.relative_to, where)
    if len(cols) != 1 or cols[0][1] != "float":
        raise ScenarioError(f"{where}: must name one number of the scenario (got {show(dist.relative_to)})")
    reference = cols[0][0]
    if reference == _canonical(key):
        raise ScenarioError(f"{where}: cannot be the key itself")
    return Distribution(dist.kind, dist.a, dist.b, reference)


#: A normal draw's reach in standard deviations, for the bounds on its draws (a draw beyond
#: it has a probability below 1e-23).
NORMAL_REACH = 10.0

_HEADINGS = ("leader.pose[2]", "follower.pose[2]")


def _reach(dist: Distribution) -> float:
    """The largest |value| a distribution draws (a normal's: mean + NORMAL_REACH std)."""
    if dist.kind == "normal":
        return abs(dist.a) + NORMAL_REACH * dist.b
    return max(abs(dist.a), abs(dist.b))


def _check_heading_draws(base: Scenario, axes: tuple[Axis, ...], random: list[tuple[str, Distribution]]) -> None:
    """[random] headings at t = 0 stay within MAX_HEADING (the scenario's rule, which grid
    values meet by being checked on the base scenario), offsets with their reference."""
    reach: dict[str, float] = {}
    for column, dist in random:
        extent = _reach(dist)
        if dist.relative_to is not None:
            ref = dist.relative_to
            grid = [max(abs(float(p[a.columns.index(ref)])) for p in a.points) for a in axes if ref in a.columns]
            extent += reach[ref] if ref in reach else grid[0] if grid else abs(float(base.get(ref)))
        reach[column] = extent
        if column in _HEADINGS and extent > MAX_HEADING:
            raise ScenarioError(
                f"random: {show(column)}: draws could reach |theta| = {extent:g} rad: a heading at t = 0 must stay "
                f"within {MAX_HEADING:g} rad (headings are not wrapped; a normal counts to {NORMAL_REACH:g} std)"
            )


# ------------------------------------------------------------------------------- spec


def _load_base(value: Any, base_dir: Path) -> Scenario:
    if isinstance(value, Scenario):
        return value
    if not isinstance(value, (str, os.PathLike)):
        raise ScenarioError(f'sweep.base: must be "paper", "experiment" or a scenario TOML path (got {show(value)})')
    path = base_dir / os.fspath(value)
    if isinstance(value, str) and value in BUILTIN_SCENARIOS and not path.exists():
        return BUILTIN_SCENARIOS[value]()
    if not path.exists():
        raise ScenarioError(
            f"sweep.base: {show(os.fspath(value))}: no such scenario file (relative to {os.fspath(base_dir) or '.'}), "
            'and not "paper" or "experiment"'
        )
    return Scenario.from_toml(path)


Spec = TypeVar("Spec", bound="TomlFile")


class TomlFile:
    """Reading a study file (a sweep, tuning or comparison file) whose class builds itself
    from the file's table with ``from_dict(table, base_dir=)``: paths in it (``sweep.base``)
    are relative to the file's folder."""

    # each constructor documents its arguments in full, as SweepSpec's, TuneSpec's and
    # CompareSpec's own do: every public method carries its own numpydoc
    # (tests/test_docstrings.py), so the Parameters/Returns/Raises blocks repeat by design
    @classmethod
    def from_dict(cls: type[Spec], table: Mapping[str, Any], *, base_dir: str | os.PathLike[str] = ".") -> Spec:
        """From a dict shaped like the file (each class defines it).

        Parameters
        ----------
        table : mapping
            The file's sections.
        base_dir : path
            The folder a relative ``sweep.base`` path is resolved against.

        Returns
        -------
        Spec
            An instance of the class.
        """
        raise NotImplementedError  # pragma: no cover

    @classmethod
    def from_toml_string(
        cls: type[Spec], text: str, *, base_dir: str | os.PathLike[str] = ".", source: str = "<string>"
    ) -> Spec:
        """Parses the file's TOML text.

        Parameters
        ----------
        text : str
            The file's text.
        base_dir : path
            The folder a relative ``sweep.base`` path is resolved against.
        source : str
            What names the text in the message of a syntax error.

        Returns
        -------
        Spec
            An instance of the class.

        Raises
        ------
        ScenarioError
            ``SOURCE: invalid TOML: ...``, or a key that breaks a rule.
        """
        return cls.from_dict(_toml.loads(text, source), base_dir=base_dir)

    @classmethod
    def from_toml(cls: type[Spec], path: str | os.PathLike[str]) -> Spec:
        """Reads the file; ``sweep.base`` paths are relative to its folder.

        Parameters
        ----------
        path : path
            The file (TOML).

        Returns
        -------
        Spec
            An instance of the class.

        Raises
        ------
        ScenarioError
            The file is missing, unreadable or not TOML, or breaks a rule (one line naming
            the file or the key).
        """
        name, text = read_toml_text(path)
        return cls.from_toml_string(text, base_dir=Path(path).parent, source=name)

    @classmethod
    def of(cls: type[Spec], spec: Spec | str | os.PathLike[str] | Mapping[str, Any]) -> Spec:
        """An instance, a file's path or a dict shaped like the file, as an instance.

        Parameters
        ----------
        spec : Spec, path or mapping
            An instance (returned as is), a file (:meth:`from_toml`) or a dict
            (:meth:`from_dict`, paths relative to the working folder).

        Returns
        -------
        Spec
            An instance of the class.

        Raises
        ------
        ScenarioError
            As :meth:`from_toml` or :meth:`from_dict`.
        """
        if isinstance(spec, cls):
            return spec
        if isinstance(spec, Mapping):
            return cls.from_dict(spec)
        # not a Spec (the first check: every Spec is a cls), not a Mapping: a path
        return cls.from_toml(cast("str | os.PathLike[str]", spec))


@dataclass(frozen=True, eq=False)
class SweepSpec(TomlFile):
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
    axes: tuple[Axis, ...]
    random: tuple[tuple[str, Distribution], ...]
    seed: int
    samples: int
    repeats: int

    # -------------------------------------------------------------- constructors

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], *, base_dir: str | os.PathLike[str] = ".") -> SweepSpec:
        """From a dict shaped like the file (``{"sweep": {...}, "grid": {...}, "random": {...}}``).

        ``sweep.base`` may also be a :class:`Scenario`; a path is relative to ``base_dir``.

        Parameters
        ----------
        table : mapping
            ``[sweep]`` (``base``, ``seed``, ``samples``, ``repeats``), ``[grid]`` and
            ``[random]``, each optional.
        base_dir : path
            The folder a relative ``sweep.base`` path is resolved against.

        Returns
        -------
        SweepSpec

        Raises
        ------
        ScenarioError
            One line naming the section and key that break a rule.
        """
        if not isinstance(table, Mapping):
            raise ScenarioError(f"sweep file: must be a table (got {show(table)})")
        for name, section in table.items():
            if name not in _SECTIONS:
                raise ScenarioError(f"unknown section {show(name)} (a sweep file has [sweep], [grid], [random])")
            if not isinstance(section, Mapping):
                raise ScenarioError(f"{name}: must be a table (got {show(section)})")
        head = table.get("sweep", {})
        check_keys("sweep", head, _SWEEP_KEYS)
        base = _load_base(head.get("base", "paper"), Path(base_dir))
        seed = check_count("sweep.seed", head.get("seed", 0), 0, 2**64 - 1)
        repeats = check_count("sweep.repeats", head.get("repeats", 1), 1)
        samples = head.get("samples")
        if samples is not None:
            samples = check_count("sweep.samples", samples, 1)

        axes = tuple(_parse_axis(base, name, entry) for name, entry in table.get("grid", {}).items())
        random = []
        for key, spec in table.get("random", {}).items():
            cols = _resolve(base, key, "random")
            if len(cols) > 1:
                raise ScenarioError(f"random: {show(key)}: is a vector: pick a component with [i]")
            ((column, kind),) = cols
            if kind == "str":
                raise ScenarioError(f"random: {show(key)}: takes strings; put it in [grid]")
            if kind == "bool":
                raise ScenarioError(f"random: {show(key)}: takes true or false; put it in [grid]")
            dist = Distribution.parse(f"random: {show(key)}", spec)
            if kind == "int" and dist.kind != "integers":
                raise ScenarioError(f"random: {show(key)}: is an integer; draw it with {{ integers = [low, high] }}")
            if dist.relative_to is not None:
                dist = _check_relative(base, key, dist)
            random.append((column, dist))
        columns = [c for c, _ in random]
        for i, (column, dist) in enumerate(random):
            if dist.relative_to in columns[i:]:
                raise ScenarioError(
                    f"random: {show(column)}: relative_to {show(dist.relative_to)}: must come before it in [random]"
                )
        if random and samples is None:
            raise ScenarioError("sweep.samples: required when [random] has entries (the number of draws)")
        _check_heading_draws(base, axes, random)
        return cls.create(base, axes, tuple(random), seed, samples if random else 1, repeats)

    @classmethod
    def create(
        cls,
        base: Scenario,
        axes: tuple[Axis, ...],
        random: tuple[tuple[str, Distribution], ...],
        seed: int,
        samples: int,
        repeats: int,
    ) -> SweepSpec:
        """Checks the cross-section rules (no column swept twice, the size) and builds.

        Parameters
        ----------
        base : Scenario
            The base scenario.
        axes : tuple of Axis
            The grid axes, each checked on ``base``.
        random : tuple of (str, Distribution)
            The ``[random]`` columns and their distributions, offsets resolved.
        seed : int
            The sweep's seed, 0 <= seed < 2**64.
        samples : int
            Draws per grid point (1 without ``random``).
        repeats : int
            Runs (seeds) per draw.

        Returns
        -------
        SweepSpec

        Raises
        ------
        ScenarioError
            A column swept twice, draws that cannot be made (tried on draw 0), or more than
            :data:`MAX_RUNS` runs.
        """
        seen: dict[str, str] = {}
        for where, columns in [("grid", a.columns + ((a.name,) if a.label else ())) for a in axes] + [
            ("random", (c,)) for c, _ in random
        ]:
            for c in columns:
                if c in seen:
                    raise ScenarioError(f"{where}: {show(c)}: swept twice (also in [{seen[c]}])")
                seen[c] = where
        spec = cls(base, axes, random, seed, samples, repeats)
        if random:
            try:  # the draws' code on the first draw, before any file is written
                spec.draw(0)
            except (ValueError, OverflowError, ArithmeticError) as exc:
                raise ScenarioError(f"random: cannot draw ({' '.join(str(exc).split())})") from None
        if spec.n_runs > MAX_RUNS:
            sizes = " x ".join(str(len(a)) for a in axes) or "1"
            raise ScenarioError(
                f"sweep: {spec.n_runs} runs (grid {sizes} x samples {samples} x repeats {repeats}), "
                f"more than {MAX_RUNS}: the table would not fit its output; split the sweep"
            )
        return spec

    # ------------------------------------------------------------------ shape

    @property
    def group_axes(self) -> tuple[Axis, ...]:
        """The axes of string or boolean values (each point a separate base scenario)."""
        return tuple(a for a in self.axes if a.group)

    @property
    def numeric_axes(self) -> tuple[Axis, ...]:
        """The axes of numbers (the batch engine's columns)."""
        return tuple(a for a in self.axes if not a.group)

    @property
    def n_points(self) -> int:
        """Grid points: the product of every axis's length (1 without a grid)."""
        return math.prod(len(a) for a in self.axes)

    @property
    def n_groups(self) -> int:
        """Base scenarios: combinations of the string-valued axes."""
        return math.prod(len(a) for a in self.group_axes)

    @property
    def runs_per_group(self) -> int:
        """Runs of one base scenario: numeric grid points x samples x repeats."""
        return math.prod(len(a) for a in self.numeric_axes) * self.samples * self.repeats

    @property
    def n_runs(self) -> int:
        """Runs of the sweep: grid points x samples x repeats."""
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
        """The resolved sweep, JSON-able (the base scenario in full); the digest's input.

        Returns
        -------
        dict
            ``base`` (the scenario's table), ``seed``, ``samples``, ``repeats``, ``grid``
            (per axis ``[name, values]``, a zipped table ``[name, [[key, values], ...]]``) and
            ``random`` (``[column, distribution]`` pairs).
        """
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
        """SHA-256 of the resolved sweep and the build that computes it (``_lfsmc.BUILD``:
        the version and what the numerics depend on; what --resume compares)."""
        payload = json.dumps(
            {"format": FORMAT, "lfsmc": _lfsmc.__version__, "build": _lfsmc.BUILD, "sweep": self.to_dict()}
        )
        return hashlib.sha256(payload.encode()).hexdigest()

    # ------------------------------------------------------------------- runs

    def run_seeds(self, runs: np.ndarray) -> np.ndarray:
        """Each run's scenario seed: ``SeedSequence([seed, run]).generate_state(1, uint64)[0]``.

        Parameters
        ----------
        runs : numpy.ndarray
            Run indices (integers >= 0).

        Returns
        -------
        numpy.ndarray
            uint64 ``sim.seed`` per run, of the shape of ``runs`` (:func:`run_seeds`).
        """
        return run_seeds(self.seed, runs)

    def draw(self, j: int) -> tuple[float | int, ...]:
        """Draw j's values, one per [random] entry (the same at every grid point and repeat).

        Parameters
        ----------
        j : int
            The draw, 0 <= j < samples.

        Returns
        -------
        tuple
            One value per [random] entry in file order, from
            ``Generator(PCG64(SeedSequence([seed, j], spawn_key=(1,))))``; an offset's
            reference value not added.
        """
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.seed, j], spawn_key=(1,))))
        return tuple(d.draw(rng) for _, d in self.random)

    def group_values(self, g: int) -> dict[str, Any]:
        """The columns fixed by group g (its string axes' points; zipped labels included).

        Parameters
        ----------
        g : int
            The group, 0 <= g < :attr:`n_groups` (C order over the group axes).

        Returns
        -------
        dict
            Column to value (a zipped table's name to its set number).
        """
        out: dict[str, Any] = {}
        idx = np.unravel_index(g, [len(a) for a in self.group_axes]) if self.group_axes else ()
        for a, i in zip(self.group_axes, idx):
            if a.label:
                out[a.name] = int(i)
            out.update(zip(a.columns, a.points[int(i)]))
        return out

    def group_base(self, g: int) -> Scenario:
        """The base scenario of group g (the string axes' values set).

        Parameters
        ----------
        g : int
            The group.

        Returns
        -------
        Scenario
            :attr:`base` with the group's values set.

        Raises
        ------
        ScenarioError
            The group's values together break a rule (its runs are ``invalid``).
        """
        s = self.base
        labels = {a.name for a in self.group_axes if a.label}
        for column, value in self.group_values(g).items():
            if column not in labels:
                s = s.with_value(column, value)
        return s

    def scenario(self, run: int) -> Scenario:
        """Run ``run``'s scenario, computable alone (to rerun it with ``lfsmc.simulate``).

        Parameters
        ----------
        run : int
            The run, 0 <= run < :attr:`n_runs` (the table's index).

        Returns
        -------
        Scenario
            The base with the run's group, grid and drawn values and its ``sim.seed`` set.

        Raises
        ------
        ScenarioError
            The run is out of range, or its scenario breaks a rule (its row says "invalid").
        """
        run = check_count("run", run, 0, self.n_runs - 1)
        inputs = ChunkInputs(self, run, run + 1)
        s = self.group_base(inputs.group)
        for j, key in enumerate(inputs.keys):
            value = inputs.values[0, j]
            s = s.with_value(key, int(value) if self.column_type(key) == "int" else float(value))
        return s.with_value("sim.seed", int(inputs.seeds[0]))

    def column_type(self, column: str) -> str:
        """A swept column's type: "float", "int", "bool" or "str".

        Parameters
        ----------
        column : str
            A column of :attr:`columns`.

        Returns
        -------
        str
            Its type (a ``[random]`` column's ``"int"`` for ``integers``); ``"float"`` for a
            column the sweep does not have.
        """
        for a in self.axes:
            if column in a.columns:
                return a.types[a.columns.index(column)]
        for c, d in self.random:
            if c == column:
                return "int" if d.kind == "integers" else "float"
        return "float"


# ------------------------------------------------------------------------- run seeds
# numpy's SeedSequence (numpy/random/bit_generator.pyx, after M. E. O'Neill's seed_seq)
# written over arrays of runs: one object per run cost more than a run's table row.

_MASK32 = 0xFFFFFFFF
_POOL_SIZE = 4
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875  # hashmix while the pool is filled and mixed
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED  # hashmix of generate_state
_MIX_MULT_L, _MIX_MULT_R = 0xCA01F9DD, 0x4973F715
_XSHIFT = np.uint32(16)  # a uint32, as numpy's stubs need to keep a shift of uint32 words uint32


def _hash_constants(init: int, mult: int, calls: int) -> list[np.uint32]:
    """The multiplier hashmix holds before each of its calls, and after the last: it only
    depends on how many calls came before, never on the data."""
    out, h = [], init
    for _ in range(calls + 1):
        out.append(np.uint32(h))
        h = (h * mult) & _MASK32
    return out


# filling the pool takes one hashmix a word, mixing it one per ordered pair of words
_HASH_A = _hash_constants(_INIT_A, _MULT_A, _POOL_SIZE + _POOL_SIZE * (_POOL_SIZE - 1))
_HASH_B = _hash_constants(_INIT_B, _MULT_B, 2)


def _hashmix(value: npt.NDArray[np.uint32], constants: list[np.uint32], call: int) -> npt.NDArray[np.uint32]:
    value = (value ^ constants[call]) * constants[call + 1]
    return value ^ (value >> _XSHIFT)


def _mix(x: npt.NDArray[np.uint32], y: npt.NDArray[np.uint32]) -> npt.NDArray[np.uint32]:
    result: npt.NDArray[np.uint32] = np.uint32(_MIX_MULT_L) * x - np.uint32(_MIX_MULT_R) * y  # numpy's stubs: Any
    return result ^ (result >> _XSHIFT)


def _words(value: int) -> list[int]:
    """A non-negative integer as SeedSequence reads it: 32-bit words, lowest first."""
    words = [value & _MASK32]
    while value > _MASK32:
        value >>= 32
        words.append(value & _MASK32)
    return words


def run_seeds(seed: int, runs: np.ndarray) -> np.ndarray:
    """``SeedSequence([seed, run]).generate_state(1, np.uint64)[0]`` for every run at once,
    bit for bit (0 <= seed < 2**64, runs non-negative integers < 2**64).

    Parameters
    ----------
    seed : int
        The sweep's seed.
    runs : array_like
        Run indices.

    Returns
    -------
    numpy.ndarray
        uint64 seeds, of the shape of ``runs``.

    Raises
    ------
    ValueError
        ``seed`` is outside [0, 2**64), or a run is negative.
    """
    if not 0 <= seed <= 2**64 - 1:
        raise ValueError(f"seed: must be in [0, 2**64) (got {seed})")
    runs = np.asarray(runs)
    if runs.size and runs.min() < 0:
        raise ValueError("runs: must be >= 0")
    runs = runs.astype(np.uint64)
    # The entropy is seed's words then run's, at most 4 (the pool's size, so numpy's loop
    # over extra words never runs); a run below 2**32 has one word, and a missing word
    # hashes exactly like a word 0, so the run's high word can always stand.
    entropy = [np.full(runs.shape, w, dtype=np.uint32) for w in _words(seed)]
    entropy += [(runs & np.uint64(_MASK32)).astype(np.uint32), (runs >> np.uint64(32)).astype(np.uint32)]
    zero = np.zeros(runs.shape, dtype=np.uint32)
    pool = [_hashmix(entropy[i] if i < len(entropy) else zero, _HASH_A, i) for i in range(_POOL_SIZE)]
    call = _POOL_SIZE
    for src in range(_POOL_SIZE):
        for dst in range(_POOL_SIZE):
            if src != dst:
                pool[dst] = _mix(pool[dst], _hashmix(pool[src], _HASH_A, call))
                call += 1
    # generate_state(1, uint64): two 32-bit words from the pool, the first the low half
    low, high = (_hashmix(pool[i], _HASH_B, i).astype(np.uint64) for i in range(2))
    return low | (high << np.uint64(32))


# load_sweep, load_tune and load_compare: one public entry point a kind of file, each one call of
# its class's from_toml with its own numpydoc; the shape repeats by design
def load_sweep(path: str | os.PathLike[str]) -> SweepSpec:
    """Reads and validates a sweep file (format: ``docs/studies.md``).

    Parameters
    ----------
    path : path
        The sweep file (TOML); a relative ``sweep.base`` is relative to its folder.

    Returns
    -------
    SweepSpec

    Raises
    ------
    ScenarioError
        The file cannot be read, is not TOML, or breaks a rule (one line naming the key).
    """
    return SweepSpec.from_toml(path)


def as_spec(spec: SweepSpec | str | os.PathLike[str] | Mapping[str, Any]) -> SweepSpec:
    """A SweepSpec, a sweep file's path or a dict shaped like one, as a SweepSpec.

    Parameters
    ----------
    spec : SweepSpec, path or mapping
        The sweep (:meth:`SweepSpec.of`).

    Returns
    -------
    SweepSpec

    Raises
    ------
    ScenarioError
        As :func:`load_sweep` or :meth:`SweepSpec.from_dict`.
    """
    return SweepSpec.of(spec)
