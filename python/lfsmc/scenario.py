"""The scenario: every parameter of one run, one immutable object checked by the core.

A :class:`Scenario` holds the core's own scenario (``lfsmc._lfsmc.Scenario``): it is built and
checked once, by the core, from whatever it is given (section objects, a dict, a TOML file),
and every run, sweep and controller takes it as it is. The keys, their defaults, units and
rules are the core's schema, stated once in ``rust/core/scenario/sections.rs``; the section
classes (:class:`Robot`, :class:`Leader`, ...) are generated from it (``lfsmc._sections``, by
``scripts/scenario-docs``, which also writes ``docs/scenario.md``'s tables). A value is refused
with the core's one line, naming the full dotted key (``follower.beta[1]: must be > 0 (got
-1.0)``), whether it comes from a constructor, a dict, a TOML file, a dotted key or a sweep.
``Scenario()`` is the paper's scenario.

Values are normalised on construction: ints given for floats become floats, lists (or 1-D
arrays) given for vectors become tuples of float, so two equal scenarios compare equal
however they were written. The TOML key ``lambda`` is the Python field ``lambda_``
(``lambda`` is a keyword); files, dicts, dotted keys and messages all say ``lambda``.

Units: lengths in metres, angles in radians, times in seconds.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

import tomli_w

from . import _lfsmc, _toml
from ._section import Section, SectionGroup
from ._sections import (
    Disturbance,
    Disturbances,
    Follower,
    Formation,
    Leader,
    Link,
    Measurement,
    MetricsConfig,
    Plant,
    Reference,
    Robot,
    Safety,
    ScenarioSections,
    Sensor,
    Sim,
)
from .errors import ScenarioError

__all__ = [
    "COINCIDENT_DISTANCE",
    "CONTROLLERS",
    "DISTURBANCE_KINDS",
    "LAWS",
    "MAX_HEADING",
    "MAX_METRICS_SAMPLES",
    "MAX_RECORD_SAMPLES",
    "MAX_ROBOTS",
    "MAX_SUBSTEPS",
    "PLANT_KINDS",
    "REFERENCE_KINDS",
    "Disturbance",
    "Disturbances",
    "Follower",
    "Formation",
    "Leader",
    "Link",
    "Measurement",
    "MetricsConfig",
    "Plant",
    "Reference",
    "Robot",
    "RobotSpec",
    "Safety",
    "Scenario",
    "Sensor",
    "Sim",
]

#: Every key of the core's schema by its dotted name (``"follower.beta"``), in file order.
_SCHEMA: dict[str, _lfsmc._SchemaKey] = {k["key"]: k for k in _lfsmc.SCHEMA}

MAX_RECORD_SAMPLES: int = _lfsmc.MAX_RECORD_SAMPLES
"""Most samples of a full record (``simulate``); checked by the core when a run is recorded."""

MAX_METRICS_SAMPLES: int = _lfsmc.MAX_RUN_SAMPLES
"""Most samples of any run (metrics-only runs, sweeps); a rule of ``[sim]``."""

MAX_SUBSTEPS: int = _lfsmc.MAX_SUBSTEPS
"""Most RK4 substeps per sample (``sim.substeps``)."""

MAX_ROBOTS: int = _lfsmc.MAX_ROBOTS
"""Most robots of a formation (``[[robots]]``)."""

COINCIDENT_DISTANCE: float = _lfsmc.COINCIDENT_DISTANCE
"""Front points closer than this [m] at t = 0 are refused: (d, alpha) is undefined there."""

MAX_HEADING: float = _lfsmc.MAX_HEADING
"""Largest |theta| [rad] of a pose at t = 0 (``leader.pose[2]``, ``follower.pose[2]``,
``robots.NAME.pose[2]``; the core's schema, rule ``Pose``). Headings are integrated unwrapped
(the records keep them so): at 1e16 rad a turn of a sample is below the heading's rounding,
so it would never change; the core's sin and cos are accurate to 1.6e6 rad
(rust/core/math.rs). Sweep files' draws are checked against it too."""


def _choices(key: str) -> tuple[str, ...]:
    """A choice key's choices, from the core's schema."""
    choices = _SCHEMA[key]["choices"]
    assert choices is not None  # the schema gives every "choice" key its choices (None: the other kinds)
    return choices


REFERENCE_KINDS: tuple[str, ...] = _choices("reference.kind")
LAWS: tuple[str, ...] = _choices("leader.law")
PLANT_KINDS: tuple[str, ...] = _choices("plant.kind")
DISTURBANCE_KINDS: tuple[str, ...] = _choices("disturbance.leader.kind")
CONTROLLERS: tuple[str, ...] = _choices("leader.controller")

# tomli_w writes every array one item a line; a vector of numbers reads better on one
# line, as in docs/scenario.md. Only arrays whose items are all plain numbers match.
_NUMBER_ARRAY = re.compile(r"\[\n((?: +-?[0-9][0-9.e+-]*,\n)+)\]")


def _one_line(text: str) -> str:
    """Collapse every run of whitespace (newlines included) into one space."""
    return " ".join(text.split())


def _fail(key: str, rule: str, value: Any) -> NoReturn:
    raise ScenarioError(f"{key}: must be {rule} (got {_lfsmc.show(value)})")


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """One robot of a formation: a table of ``[[robots]]`` (docs/formations.md).

    Attributes
    ----------
    name : str
        Unique in the scenario, one or more of ``A-Z a-z 0-9 _ -``.
    pose : tuple of 3 float
        x [m], y [m], theta [rad] of the axle midpoint at t = 0.
    leader : str or None
        The robot whose front point this one keeps at (d*, alpha*); ``None`` for the root,
        which tracks ``[reference]``.
    d_star, alpha_star : float or None
        A follower's target [m], [rad]; ``None`` takes ``[formation]``'s.
    params : tuple of (key, value)
        Keys of ``[leader]`` (the root) or ``[follower]`` (a follower) this robot sets for
        itself (``beta``, ``lambda``, ``law``, ``controller``, ``k1``, ...); a dict is
        accepted. The others come from that section when the run starts.
    disturbance : tuple of (key, value)
        Keys of ``[disturbance.NAME]``, over ``[disturbance.leader]`` (the root) or
        ``[disturbance.follower]``; a dict is accepted.
    measurement : tuple of (key, value)
        Keys of ``[measurement.NAME]`` (how its pose is measured: noise, resolution, latency),
        over ``[measurement]``;
        a dict is accepted.
    link : tuple of (key, value)
        Keys of ``[link.NAME]`` (what it receives from its leader), over ``[link]``; a dict
        is accepted.
    sensor : tuple of (key, value)
        Keys of ``[sensor.NAME]`` (how it measures its leader), over ``[sensor]``; a dict is
        accepted.

    A robot is checked as part of its :class:`Scenario` (its role depends on the others).
    """

    name: str
    pose: tuple[float, float, float]
    leader: str | None = None
    d_star: float | None = None
    alpha_star: float | None = None
    params: tuple[tuple[str, Any], ...] = ()
    disturbance: tuple[tuple[str, Any], ...] = ()
    measurement: tuple[tuple[str, Any], ...] = ()
    link: tuple[tuple[str, Any], ...] = ()
    sensor: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        for name in ("params", *OWN_TABLES):
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, tuple(value.items()))

    @property
    def root(self) -> bool:
        """Whether the robot is the root (it has no leader)."""
        return self.leader is None

    def param(self, key: str, default: Any = None) -> Any:
        """The value this robot's table gives for ``key`` (``default`` where it gives none).

        Parameters
        ----------
        key : str
            A key of ``[leader]`` or ``[follower]`` (``"lambda"``, ``"law"``).
        default : optional
            What to return where the robot does not set ``key``.

        Returns
        -------
        object
            The robot's own value (not the section's, which applies where it gives none).
        """
        return dict(self.params).get(key, default)

    def to_table(self) -> dict[str, Any]:
        """The robot's table in ``[[robots]]`` (only the keys it gives).

        Returns
        -------
        dict
            ``name``, ``leader`` (a follower's), ``pose``, ``d_star`` and ``alpha_star`` where
            set, then its :attr:`params` (tuples as lists); its own tables of other sections
            are not in it (they are ``[disturbance.NAME]``, ``[measurement.NAME]``,
            ``[link.NAME]``, ``[sensor.NAME]``).
        """
        table: dict[str, Any] = {"name": self.name}
        if self.leader is not None:
            table["leader"] = self.leader
        table["pose"] = list(self.pose)
        for key in ("d_star", "alpha_star"):
            if getattr(self, key) is not None:
                table[key] = getattr(self, key)
        table.update((k, list(v) if isinstance(v, tuple) else v) for k, v in self.params)
        return table

    @classmethod
    def from_table(cls, table: Mapping[str, Any], **own: Mapping[str, Any] | None) -> RobotSpec:
        """A robot from its table as the core normalised it (and its own tables of other
        sections).

        Parameters
        ----------
        table : mapping
            A table of ``[[robots]]``: ``name``, ``pose``, optionally ``leader``, ``d_star``,
            ``alpha_star``; every other key is one of its :attr:`params`.
        **own : mapping, optional
            ``disturbance``, ``measurement``, ``link``, ``sensor``: its own tables of those
            sections (``[disturbance.NAME]``, ...).

        Returns
        -------
        RobotSpec
            The robot (not checked: a robot is checked as part of its :class:`Scenario`).
        """
        keys = {"name", "leader", "pose", "d_star", "alpha_star"}
        return cls(
            name=table["name"],
            pose=tuple(table["pose"]),
            leader=table.get("leader"),
            d_star=table.get("d_star"),
            alpha_star=table.get("alpha_star"),
            params=tuple((k, v) for k, v in table.items() if k not in keys),
            **{name: tuple((own.get(name) or {}).items()) for name in OWN_TABLES},
        )


#: The sections of which a robot of ``[[robots]]`` may give its own table
#: (``[disturbance.NAME]``, ``[measurement.NAME]``, ``[link.NAME]``, ``[sensor.NAME]``): the fields of
#: :class:`RobotSpec` of the same names.
OWN_TABLES = ("disturbance", "measurement", "link", "sensor")


def _own_table(section: Any, name: str) -> Any:
    """Robot ``name``'s table in a section's table the core wrote (None where it has none)."""
    table = section.get(name) if isinstance(section, Mapping) else None
    return table if isinstance(table, Mapping) else None


def _robots_of(table: Mapping[str, Any]) -> tuple[RobotSpec, ...]:
    """The robots of a scenario table the core wrote, each with its own tables."""
    return tuple(
        RobotSpec.from_table(r, **{t: _own_table(table.get(t), r["name"]) for t in OWN_TABLES})
        for r in table.get("robots", ())
    )


def _one_line_array(match: re.Match[str]) -> str:
    """``[\\n    1.0,\\n    2.0,\\n]`` -> ``[1.0, 2.0]`` (a match of ``_NUMBER_ARRAY``)."""
    return "[" + ", ".join(item.strip().rstrip(",") for item in match[1].splitlines()) + "]"


def read_toml_text(path: str | os.PathLike[str]) -> tuple[str, str]:
    """``(name, text)`` of a TOML file, with every read failure as one-line ScenarioError
    (``PATH: no such file``, ``PATH: invalid TOML: not UTF-8 ...``, ``PATH: cannot read``)."""
    from ._files import read_regular  # a FIFO or a device: refused, never waited on

    name = _one_line(os.fsdecode(path))
    try:
        return name, read_regular(path).decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{name}: no such file") from None
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{name}: invalid TOML: not UTF-8 ({error.reason})") from None
    except OSError as error:
        raise ScenarioError(f"{name}: cannot read ({error.strerror})") from None


# -------------------------------------------------------------------------- scenario


class Scenario(ScenarioSections):
    """Every parameter of one run; ``Scenario()`` is the paper's scenario.

    Build one from section objects (``Scenario(plant=Plant(kind="wheels"))``, any section
    left out takes its defaults), :meth:`from_dict`, :meth:`from_toml` or
    :meth:`from_toml_string`; derive variants with :meth:`with_value` (dotted keys) or
    :meth:`replace` (whole sections). It is immutable and hashable; the file format is
    ``docs/scenario.md``.

    Parameters
    ----------
    robot, reference, formation, leader, follower, sim, metrics, plant, measurement, link, sensor, safety : Section, optional
        The sections, each an instance of its class (:class:`Robot`, :class:`Reference`,
        ..., :class:`MetricsConfig` for ``metrics``); the attributes of the same names.
    disturbance : Disturbances, optional
        The disturbances of the pair's robots (``[disturbance.leader]``,
        ``[disturbance.follower]``).
    robots : sequence of RobotSpec, optional
        ``[[robots]]``: a formation of any size (docs/formations.md); empty for the pair of
        ``[leader]`` and ``[follower]``.

    Raises
    ------
    ScenarioError
        A section of the wrong class, or a scenario that breaks a rule (the core's one line).
    """

    __slots__ = ("_core", "_cache")
    _core: Any
    _cache: dict[str, Any]

    def _build(self, sections: dict[str, object], robots: Sequence[RobotSpec]) -> None:
        table: dict[str, Any] = {}
        for name, value in sections.items():
            if value is None:
                continue
            cls = self.SECTION_CLASSES[name]
            if not isinstance(value, cls):
                _fail(name, f"a {cls.__name__}", value)
            assert isinstance(value, (Section, SectionGroup))
            table[name] = value.to_table()
        if not isinstance(robots, (tuple, list)) or not all(isinstance(r, RobotSpec) for r in robots):
            _fail("robots", "a tuple of RobotSpec", robots)
        if robots:
            table["robots"] = [r.to_table() for r in robots]
            for section in OWN_TABLES:
                own = {r.name: dict(getattr(r, section)) for r in robots if getattr(r, section)}
                if own:
                    table.setdefault(section, {}).update(own)
        self._hold(_lfsmc.Scenario.from_table(table))

    def _hold(self, core: Any) -> None:
        object.__setattr__(self, "_core", core)
        object.__setattr__(self, "_cache", {})

    @classmethod
    def _of(cls, core: Any) -> Scenario:
        """The scenario of a core scenario (checked already)."""
        s = object.__new__(cls)
        s._hold(core)
        return s

    def _table(self) -> dict[str, Any]:
        """The core's table with vectors as tuples (the views' form), made once."""
        if "table" not in self._cache:
            self._cache["table"] = self._core.to_table()
        return self._cache["table"]  # type: ignore[no-any-return]

    def _section(self, path: str) -> object:
        if path not in self._cache:
            cls = self.SECTION_CLASSES[path]
            self._cache[path] = cls._view(_tuples(self._table()[path]))  # type: ignore[attr-defined]
        return self._cache[path]

    @property
    def core(self) -> Any:
        """The core's scenario (``lfsmc._lfsmc.Scenario``), checked: what the compiled
        functions (``lfsmc._lfsmc.run_batch``, the controllers) take."""
        return self._core

    @property
    def robots(self) -> tuple[RobotSpec, ...]:
        """``[[robots]]``: every robot of a formation, in the scenario's order (empty for the pair)."""
        if "robots" not in self._cache:
            table = self._table()
            self._cache["robots"] = _robots_of(_tuples({k: table[k] for k in ("robots", *OWN_TABLES) if k in table}))
        return self._cache["robots"]  # type: ignore[no-any-return]

    def __setattr__(self, name: str, value: Any) -> None:
        raise dataclasses.FrozenInstanceError(
            f"cannot assign to field {name!r}: a Scenario is immutable (with_value, replace)"
        )

    def __delattr__(self, name: str) -> None:
        raise dataclasses.FrozenInstanceError(f"cannot delete field {name!r}: a Scenario is immutable")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Scenario) and bool(self._core == other._core)

    def __hash__(self) -> int:
        return int(hash(self._core))

    def __repr__(self) -> str:
        return f"Scenario.from_dict({self.to_dict()!r})"

    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]:
        return (Scenario.from_dict, (self.to_dict(),))

    # ------------------------------------------------------------------ constructors

    @classmethod
    def paper(cls) -> Scenario:
        """The paper's scenario (every default).

        Returns
        -------
        Scenario
            The kinematic pair of the paper's simulation: its gains, Ts, reference and
            initial poses (docs/scenario.md has every default).
        """
        return cls()

    @classmethod
    def experiment(cls) -> Scenario:
        """The paper's experiment: wheel-level plant, 0.5 mm motion-capture resolution, seed 0.

        Returns
        -------
        Scenario
            :meth:`paper` with ``plant.kind = "wheels"``,
            ``measurement.position_resolution = 0.0005`` [m] and ``sim.seed = 0``
            (docs/experiment.md).
        """
        return cls(plant=Plant(kind="wheels"), measurement=Measurement(position_resolution=0.0005), sim=Sim(seed=0))

    # Every constructor and with_* method returns a checked Scenario or raises the core's one
    # line, and each carries its own numpydoc (tests/test_docstrings.py; the API reference shows
    # them apart): their Returns/Raises blocks repeat by design.
    @classmethod
    def from_dict(cls, table: Mapping[str, Any]) -> Scenario:
        """Build from a nested dict shaped like the TOML file (missing keys take defaults).

        Parameters
        ----------
        table : mapping
            Sections by name, each a mapping of keys; ``robots`` a list of robot tables.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            An unknown section or key, a wrong type, or a broken rule.
        """
        return cls._of(_lfsmc.Scenario.from_table(table))

    @classmethod
    def from_toml_string(cls, text: str, *, source: str = "<string>") -> Scenario:
        """Parse TOML text.

        Parameters
        ----------
        text : str
            The scenario file's text.
        source : str, optional
            What names the text in the message of a syntax error.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            ``SOURCE: invalid TOML: ...``, or a broken rule.
        """
        return cls.from_dict(_toml.loads(text, source))

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Scenario:
        """Read a scenario file.

        Parameters
        ----------
        path : str or os.PathLike[str]
            The scenario file.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            ``PATH: no such file``, ``PATH: invalid TOML: ...``, or a broken rule.
        """
        name, text = read_toml_text(path)
        return cls.from_toml_string(text, source=name)

    # ------------------------------------------------------------------- conversions

    def to_dict(self) -> dict[str, Any]:
        """Nested dict with every section and key (TOML names, lists for vectors).

        Returns
        -------
        dict
            The core's table of the scenario: ``Scenario.from_dict`` of it is this scenario.
        """
        return self._core.to_table()  # type: ignore[no-any-return]

    def to_toml(self) -> str:
        """The scenario as TOML text; floats are written as ``repr``, so they read back exactly.

        Returns
        -------
        str
        """
        header = "# lfsmc scenario (format: docs/scenario.md)\n\n"
        text = tomli_w.dumps(self.to_dict())
        return header + _NUMBER_ARRAY.sub(_one_line_array, text)

    def write_toml(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`to_toml` to ``path`` (UTF-8), atomically: written aside and renamed,
        so a failure leaves the previous file as it was.

        Parameters
        ----------
        path : str or os.PathLike[str]
            The file to write.

        Raises
        ------
        FileError
            The file cannot be written (the line names it).
        """
        from ._files import write_text

        write_text(path, self.to_toml())

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON (the same key names as TOML).

        Returns
        -------
        str
        """
        return json.dumps(self.to_dict())

    # ------------------------------------------------------------------- dotted keys

    @classmethod
    def keys(cls) -> list[str]:
        """Every dotted key of a scalar or a vector component, e.g. ``"follower.lambda[0]"``.

        Returns
        -------
        list of str
            In file order.
        """
        keys: list[str] = []
        for k in _SCHEMA.values():
            if k["kind"] == "vector":
                length = k["length"]
                assert length is not None  # the schema gives every vector its length (None: the other kinds)
                keys += [f"{k['key']}[{i}]" for i in range(length)]
            else:
                keys += [k["key"]]
        return keys

    def get(self, key: str) -> Any:
        """The value at a dotted key.

        Parameters
        ----------
        key : str
            A section's key (``"sim.ts"``, ``"leader.pose[2]"``, ``"leader.pose"``) or a robot's
            (``"robots.f1.d_star"``, ``"robots.f1.lambda[0]"``, ``"disturbance.f1.kind"``): the
            value its run uses, its own, else its role's section's.

        Returns
        -------
        float, int, str, bool or tuple of float

        Raises
        ------
        ScenarioError
            The key names no field, or its component index is wrong.
        """
        return self._core.get(key)

    def with_value(self, key: str, value: Any) -> Scenario:
        """A new scenario with a dotted key set to ``value``, checked by every rule.

        Parameters
        ----------
        key : str
            As :meth:`get`; a robot's key becomes its own (``robots.f1.lambda[0]`` sets
            ``lambda`` in f1's table).
        value : number, str, bool or sequence of numbers
            The new value, as a file would give it.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            The key names no field, or the new value breaks a rule.
        """
        return Scenario._of(self._core.with_value(key, value))

    def robot_by_name(self, name: str) -> RobotSpec:
        """The robot of ``[[robots]]`` named ``name``.

        Parameters
        ----------
        name : str

        Returns
        -------
        RobotSpec

        Raises
        ------
        ScenarioError
            No robot has the name.
        """
        for r in self.robots:
            if r.name == name:
                return r
        raise ScenarioError(f"robots.{name}: names no robot ({_lfsmc.show(name)})")

    def replace(self, **sections: Any) -> Scenario:
        """A new scenario with whole sections (or ``robots``) replaced.

        Parameters
        ----------
        **sections
            Section objects by name, as the constructor takes them.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            As the constructor.
        """
        unknown = set(sections) - set(self.SECTION_CLASSES) - {"robots"}
        if unknown:
            raise TypeError(f"replace() got an unexpected keyword argument {sorted(unknown)[0]!r}")
        given: dict[str, Any] = {name: sections.get(name, getattr(self, name)) for name in self.SECTION_CLASSES}
        robots = sections.get("robots", self.robots)
        if "robots" in sections and "disturbance" not in sections:
            # the robots' own disturbance tables come with the robots given
            given["disturbance"] = self.disturbance
        return Scenario(**given, robots=robots)

    def n_samples(self) -> int:
        """Number of samples of the run, ``round(t_final / ts) + 1``.

        Returns
        -------
        int
        """
        return int(self._core.n_samples())


#: The keys of docs/model.md's "Latency and links" that are not 0 where the loop has a
#: delay or a link that is not ideal (the link's other keys matter only with these).
DELAY_KEYS = (
    "measurement.latency",
    "robot.input_delay",
    "link.latency",
    "link.jitter",
    "link.loss",
    "link.p_good_bad",
    "link.rate",
)


def delays_of(s: Scenario) -> dict[str, float]:
    """The delay keys of ``s`` that are not 0 (empty: the laws see the present, instantly).

    Parameters
    ----------
    s : Scenario

    Returns
    -------
    dict of str to float
        Each of :data:`DELAY_KEYS` that ``s`` sets to a value other than 0, with the value,
        then each that a robot's own table sets so (``link.f1.latency``).
    """
    found = {key: float(s.get(key)) for key in DELAY_KEYS if s.get(key) != 0.0}
    for robot in s.robots:
        for key in DELAY_KEYS:
            section, name = key.split(".")
            value = dict(getattr(robot, section)).get(name, 0.0) if section in OWN_TABLES else 0.0
            if value != 0.0:
                found[f"{section}.{robot.name}.{name}"] = float(value)
    return found


def _tuples(value: Any) -> Any:
    """Lists of a table as tuples (how vectors read as values), tables kept as dicts."""
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value
