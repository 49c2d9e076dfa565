"""The scenario: every parameter of one run, as nested, immutable, validated dataclasses.

The file format (TOML), every key, its default and its rule are in ``docs/scenario.md``;
this module is its executable form. ``Scenario()`` is the paper's scenario.

Every class validates itself in ``__post_init__`` and raises
:class:`~lfsmc.errors.ScenarioError` with one line that names the full dotted key
(``follower.beta[1]: must be > 0 (got -1.0)``). Values are normalised on construction:
ints given for floats become floats, lists (or 1-D arrays) given for vectors become tuples
of float, so two equal scenarios compare equal however they were written.

The TOML key ``lambda`` is the Python field ``lambda_`` (``lambda`` is a keyword); files,
dicts, dotted keys and messages all say ``lambda``.

Units: lengths in metres, angles in radians, times in seconds.

This module must not import the compiled core (``lfsmc._lfsmc``): it is usable, and
tested, without it.
"""

import json
import keyword
import math
import numbers
import os
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import KW_ONLY, InitVar, dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, NoReturn

import tomli_w

from lfsmc.errors import ScenarioError

__all__ = [
    "DISTURBANCE_KINDS",
    "LAWS",
    "MAX_METRICS_SAMPLES",
    "MAX_RECORD_SAMPLES",
    "PLANT_KINDS",
    "REFERENCE_KINDS",
    "Disturbance",
    "Disturbances",
    "Follower",
    "Formation",
    "Leader",
    "Measurement",
    "MetricsConfig",
    "Plant",
    "Reference",
    "Robot",
    "Scenario",
    "Sim",
]

MAX_RECORD_SAMPLES = 10_000_000
"""Most samples of a full record (``simulate``); checked by ``simulate``, not here."""

MAX_METRICS_SAMPLES = 1_000_000_000
"""Most samples of any run (metrics-only runs, sweeps); checked by :class:`Sim`."""

REFERENCE_KINDS = ("circle", "figure-eight")
LAWS = ("paper", "limit", "anti-windup", "governor", "crossing", "robust")
PLANT_KINDS = ("kinematic", "wheels")
DISTURBANCE_KINDS = ("none", "constant", "sine", "bounded-random")

# Below this distance [m] between the front points the relative state (d, alpha) is
# numerically meaningless, so a scenario starting there is refused.
_MIN_FRONT_DISTANCE = 1e-9

_PAPER_HEADING = 1.5707963267948966  # pi / 2, written out as in docs/scenario.md

# tomli_w writes every array one item a line; a vector of numbers reads better on one
# line, as in docs/scenario.md. Only arrays whose items are all plain numbers match.
_NUMBER_ARRAY = re.compile(r"\[\n((?: +-?[0-9][0-9.e+-]*,\n)+)\]")


# --------------------------------------------------------------------------- messages


def _one_line(text: str) -> str:
    """Collapse every run of whitespace (newlines included) into one space."""
    return " ".join(text.split())


def _show(value: Any) -> str:
    """Render a user's value for a message: one line, bounded, strings in double quotes."""
    text = json.dumps(value, ensure_ascii=False) if isinstance(value, str) else repr(value)
    text = _one_line(text)
    return text if len(text) <= 80 else text[:77] + "..."


def _fail(key: str, rule: str, value: Any) -> NoReturn:
    raise ScenarioError(f"{key}: must be {rule} (got {_show(value)})")


def _round_half_away(x: float) -> int:
    """Round a finite x >= 0 to the nearest int, halves away from zero (Rust's ``f64::round``)."""
    whole = math.floor(x)
    return whole + (x - whole >= 0.5)  # x - whole is exact: no double rounding at the half


# ------------------------------------------------------------------------------ rules
# A rule takes (dotted key, value), returns the normalised value or raises ScenarioError.

Rule = Callable[[str, Any], Any]


def _number(key: str, value: Any) -> float:
    """A finite real number, as float. bool is refused although it is an int subclass."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        _fail(key, "a finite number", value)
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        _fail(key, "a finite number", value)
    if not math.isfinite(number):
        _fail(key, "a finite number", number)
    return number


def _bounded(text: str, test: Callable[[float], bool]) -> Rule:
    """A rule for a finite number that must pass ``test`` (described by ``text``)."""

    def rule(key: str, value: Any) -> float:
        number = _number(key, value)
        if not test(number):
            _fail(key, text, number)
        return number

    return rule


_positive = _bounded("> 0", lambda x: x > 0)
_nonnegative = _bounded(">= 0", lambda x: x >= 0)
_open_unit = _bounded("> 0 and < 1", lambda x: 0 < x < 1)
_fraction = _bounded("> 0 and <= 1", lambda x: 0 < x <= 1)


def _integer(low: int, high: int | None = None, high_text: str = "") -> Rule:
    """A rule for an int in [low, high] (float and bool refused: 2.0 is not a count)."""
    text = f"an integer >= {low}" + (f" and {high_text}" if high is not None else "")

    def rule(key: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            _fail(key, text, value)
        if value < low or (high is not None and value > high):
            _fail(key, text, value)
        return int(value)

    return rule


def _one_of(*choices: str) -> Rule:
    """A rule for a string among ``choices``."""
    text = "one of " + ", ".join(json.dumps(c) for c in choices)

    def rule(key: str, value: Any) -> str:
        if not isinstance(value, str) or value not in choices:
            _fail(key, text, value)
        return value

    return rule


def _vector(length: int, element: Rule) -> Rule:
    """A rule for a list of ``length`` components, each checked by ``element``; gives a tuple."""

    def rule(key: str, value: Any) -> tuple:
        if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
            value = value.tolist()  # a numpy array (or scalar) becomes plain Python
        if not isinstance(value, (list, tuple)):
            _fail(key, f"a list of {length} numbers", value)
        if len(value) != length:
            raise ScenarioError(f"{key}: must have {length} components (got {len(value)})")
        return tuple(element(f"{key}[{i}]", v) for i, v in enumerate(value))

    return rule


def _param(default: Any, rule: Rule) -> Any:
    """A scenario parameter: its default and its rule (kept in the field's metadata)."""
    return field(default=default, metadata={"rule": rule})


# ------------------------------------------------------------- names and validation


def _toml_name(attr: str) -> str:
    """The file's name of a field: ``lambda_`` -> ``lambda``."""
    return attr[:-1] if attr.endswith("_") and keyword.iskeyword(attr[:-1]) else attr


def _attr_name(name: str) -> str:
    """The field's name of a file key: ``lambda`` -> ``lambda_``."""
    return name + "_" if keyword.iskeyword(name) else name


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _validate(obj: Any, path: str) -> None:
    """Apply every field's rule to ``obj`` (section at dotted ``path``), storing normal forms."""
    for f in fields(obj):
        key = _join(path, _toml_name(f.name))
        # Frozen dataclass: normalisation in __post_init__ has to bypass __setattr__.
        object.__setattr__(obj, f.name, f.metadata["rule"](key, getattr(obj, f.name)))


def _is_section(f: Any) -> bool:
    """Whether dataclass field ``f`` holds a nested section (its annotation is a dataclass)."""
    return isinstance(f.type, type) and is_dataclass(f.type)


def _check_sections(obj: Any, path: str) -> None:
    """Every field of a container (Scenario, Disturbances) must hold its section's class."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if not isinstance(value, f.type):
            _fail(_join(path, f.name), f"a {f.type.__name__}", value)


# --------------------------------------------------------------------------- sections


@dataclass(frozen=True, slots=True)
class Robot:
    """The geometry of both robots (they are identical).

    Attributes
    ----------
    l : float
        Distance from the axle midpoint to the controlled front point [m], > 0.
    wheel_radius : float
        Wheel radius [m], > 0.
    wheelbase : float
        Distance between the wheels [m], > 0 (not given by the paper: an assumption).
    """

    l: float = _param(0.11, _positive)  # the paper's name
    wheel_radius: float = _param(0.03, _positive)
    wheelbase: float = _param(0.2, _positive)

    def __post_init__(self) -> None:
        _validate(self, "robot")


@dataclass(frozen=True, slots=True)
class Reference:
    """The leader's desired front-point trajectory chi*(t).

    Circle: chi*(t) = center + radius (cos(omega t), sin(omega t)).
    Figure-eight (lemniscate of Gerono): chi*(t) = center + radius (sin(omega t),
    sin(omega t) cos(omega t)).

    Attributes
    ----------
    kind : str
        ``"circle"`` or ``"figure-eight"``.
    radius : float
        Size of the path [m], > 0.
    center : tuple of 2 float
        Centre of the path [m].
    omega : float
        Angular rate of the parameter [rad/s], any finite value (not given by the paper).
    """

    kind: str = _param("circle", _one_of(*REFERENCE_KINDS))
    radius: float = _param(0.5, _positive)
    center: tuple[float, float] = _param((0.0, 0.0), _vector(2, _number))
    omega: float = _param(0.2, _number)

    def __post_init__(self) -> None:
        _validate(self, "reference")


@dataclass(frozen=True, slots=True)
class Formation:
    """The desired relative position of the follower's front point.

    Attributes
    ----------
    d_star : float
        Desired distance between the front points [m], > 0.
    alpha_star : float
        Desired heading angle [rad], finite; stored as given, wrapped to (-pi, pi] by the
        controller.
    """

    d_star: float = _param(0.3, _positive)
    alpha_star: float = _param(_PAPER_HEADING, _number)

    def __post_init__(self) -> None:
        _validate(self, "formation")


@dataclass(frozen=True, slots=True)
class Leader:
    """The leader's initial pose and controller.

    Attributes
    ----------
    pose : tuple of 3 float
        x [m], y [m], theta [rad] of the axle midpoint at t = 0.
    beta : tuple of 2 float
        Integral gains [1/s], > 0.
    lambda_ : tuple of 2 float
        Proportional gains [1/s], > 0 (TOML key ``lambda``).
    m : tuple of 2 float
        Sliding-mode (nu) gains [m/s^2 resp. rad/s^2], >= 0.
    law : str
        Control law, one of :data:`LAWS` (docs/robustness.md): ``"paper"`` (exactly the
        paper's), ``"limit"``, ``"anti-windup"``, ``"governor"`` and ``"crossing"`` (for the
        leader: the paper's) or ``"robust"`` (for the leader: limit and anti-windup).
    speed_margin : float
        The fraction of ``plant.free_speed`` the law variants may ask of a wheel, > 0 and
        <= 1 (unused by ``"paper"`` and ``"governor"``).
    """

    pose: tuple[float, float, float] = _param((0.5, -0.2, _PAPER_HEADING), _vector(3, _number))
    beta: tuple[float, float] = _param((4.0, 3.0), _vector(2, _positive))
    lambda_: tuple[float, float] = _param((4.0, 3.0), _vector(2, _positive))
    m: tuple[float, float] = _param((0.01, 0.01), _vector(2, _nonnegative))
    law: str = _param("paper", _one_of(*LAWS))
    speed_margin: float = _param(0.9, _fraction)

    def __post_init__(self) -> None:
        _validate(self, "leader")


@dataclass(frozen=True, slots=True)
class Follower:
    """The follower's initial pose and formation controller.

    Attributes
    ----------
    pose : tuple of 3 float
        x [m], y [m], theta [rad] of the axle midpoint at t = 0.
    beta : tuple of 2 float
        Integral gains [1/s], > 0.
    lambda_ : tuple of 2 float
        Proportional gains [1/s], > 0 (TOML key ``lambda``).
    m : tuple of 2 float
        Sliding-mode (nu) gains [m/s^2 resp. rad/s^2], >= 0.
    law : str
        Control law, one of :data:`LAWS` (docs/robustness.md): ``"paper"`` (exactly the
        paper's), ``"limit"``, ``"anti-windup"``, ``"governor"``, ``"crossing"`` or
        ``"robust"`` (all four).
    singular_threshold : float
        |det B| below which the singularity policy acts [dimensionless], > 0 and < 1.
    speed_margin : float
        The fraction of ``plant.free_speed`` the law variants may ask of a wheel, > 0 and
        <= 1 (unused by ``"paper"`` and ``"governor"``).
    """

    pose: tuple[float, float, float] = _param((0.1, -0.4, _PAPER_HEADING), _vector(3, _number))
    beta: tuple[float, float] = _param((2.0, 3.0), _vector(2, _positive))
    lambda_: tuple[float, float] = _param((2.0, 3.0), _vector(2, _positive))
    m: tuple[float, float] = _param((0.01, 0.01), _vector(2, _nonnegative))
    law: str = _param("paper", _one_of(*LAWS))
    singular_threshold: float = _param(0.05, _open_unit)
    speed_margin: float = _param(0.9, _fraction)

    def __post_init__(self) -> None:
        _validate(self, "follower")


@dataclass(frozen=True, slots=True)
class Sim:
    """Time discretisation and randomness of a run.

    Attributes
    ----------
    ts : float
        Controller sampling period [s], > 0.
    substeps : int
        RK4 steps of the plant per sample, integer >= 1 and <= 1000.
    t_final : float
        Duration [s], > 0; the samples are k = 0 .. round(t_final / ts).
    seed : int
        Seed of every random stream of the run, integer in [0, 2**64).
    """

    ts: float = _param(0.005, _positive)
    substeps: int = _param(1, _integer(1, 1000, "<= 1000"))
    t_final: float = _param(60.0, _positive)
    seed: int = _param(0, _integer(0, 2**64 - 1, "< 2**64"))

    def __post_init__(self) -> None:
        _validate(self, "sim")
        ratio = self.t_final / self.ts  # inf when ts is tiny: refused below, never rounded
        samples = _round_half_away(ratio) + 1 if math.isfinite(ratio) else math.inf
        if samples > MAX_METRICS_SAMPLES:
            raise ScenarioError(
                f"sim.t_final, sim.ts: the run would have {samples} samples "
                f"(round(t_final / ts) + 1), more than {MAX_METRICS_SAMPLES}"
            )

    def n_samples(self) -> int:
        """Number of samples of the run, ``round(t_final / ts) + 1`` (k = 0 .. round(t_final / ts)).

        Halves round away from zero, as in the core (Rust's ``f64::round``), not to even
        as Python's ``round`` does: ts = 0.5, t_final = 1.25 gives 4 samples.
        """
        return _round_half_away(self.t_final / self.ts) + 1


@dataclass(frozen=True, slots=True)
class MetricsConfig:
    """How ``metrics()`` judges a run (see docs/metrics.md).

    Attributes
    ----------
    tail_fraction : float
        The tail window is the last ``tail_fraction`` of the samples, > 0 and <= 1.
    band_d : float
        Band on |d - d*| [m], > 0.
    band_alpha : float
        Band on |alpha - alpha*| [rad], > 0.
    band_leader : float
        Band on |chi_L - chi*| [m], > 0.
    """

    tail_fraction: float = _param(0.25, _fraction)
    band_d: float = _param(0.01, _positive)
    band_alpha: float = _param(0.05, _positive)
    band_leader: float = _param(0.01, _positive)

    def __post_init__(self) -> None:
        _validate(self, "metrics")


@dataclass(frozen=True, slots=True)
class Plant:
    """The plant: ideal unicycles, or wheels driven by PI loops, DC motors and encoders.

    The wheel-level values are validated whatever ``kind`` is, so switching ``kind`` to
    ``"wheels"`` never turns a valid scenario into an invalid one.

    Attributes
    ----------
    kind : str
        ``"kinematic"`` (ideal unicycles) or ``"wheels"``.
    kp : float
        PI proportional gain on the rim-speed error r (w* - w) [V s/m], > 0.
    ki : float
        PI integral gain [V/m], > 0.
    tt : float
        Anti-windup back-calculation time constant [s], > 0.
    voltage : float
        Supply voltage; the PI output is saturated to +-voltage [V], > 0.
    gear_ratio : float
        Motor revolutions per wheel revolution [dimensionless], > 0.
    encoder_cpr : int
        Encoder counts per motor revolution, integer >= 1 (and < 2**32).
    stall_torque : float
        Stall torque at the gearbox output [N m], > 0.
    stall_current : float
        Stall current [A], > 0 and > ``free_current``.
    free_speed : float
        No-load speed at the output at ``voltage`` [rad/s], > 0.
    free_current : float
        No-load current [A], > 0.
    wheel_inertia : float
        Inertia reflected to one wheel [kg m^2], > 0.
    """

    kind: str = _param("kinematic", _one_of(*PLANT_KINDS))
    kp: float = _param(6.0, _positive)
    ki: float = _param(60.0, _positive)
    tt: float = _param(0.1, _positive)
    voltage: float = _param(12.0, _positive)
    gear_ratio: float = _param(19.0, _positive)
    # The core stores the count as a u32.
    encoder_cpr: int = _param(64, _integer(1, 2**32 - 1, "< 2**32"))
    stall_torque: float = _param(0.834, _positive)
    stall_current: float = _param(5.5, _positive)
    free_speed: float = _param(55.5, _positive)
    free_current: float = _param(0.2, _positive)
    wheel_inertia: float = _param(6.75e-4, _positive)

    def __post_init__(self) -> None:
        _validate(self, "plant")
        if not self.stall_current > self.free_current:
            raise ScenarioError(
                "plant.stall_current, plant.free_current: stall_current must be > "
                f"free_current (got {self.stall_current!r} <= {self.free_current!r})"
            )
        # docs/scenario.md's back-EMF rule, in the order the core computes the constant,
        # k_e = (voltage - (voltage / stall_current) * free_current) / free_speed. In exact
        # arithmetic it is the rule above, but in floats the product can round up to
        # voltage when the currents are an ulp apart: a zero back-EMF constant.
        if not self.voltage / self.stall_current * self.free_current < self.voltage:
            raise ScenarioError(
                "plant.free_current, plant.stall_current, plant.voltage: the back-EMF "
                "constant would be <= 0 (free_current * voltage / stall_current must be "
                "< voltage)"
            )


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the controllers see of the poses; all zero means exact poses.

    Attributes
    ----------
    position_resolution : float
        Motion-capture quantisation step of x and y [m], >= 0 (0 = none).
    heading_resolution : float
        Quantisation step of theta [rad], >= 0 (0 = none).
    position_noise : float
        Standard deviation of Gaussian noise on x and y [m], >= 0.
    heading_noise : float
        Standard deviation of Gaussian noise on theta [rad], >= 0.
    """

    position_resolution: float = _param(0.0, _nonnegative)
    heading_resolution: float = _param(0.0, _nonnegative)
    position_noise: float = _param(0.0, _nonnegative)
    heading_noise: float = _param(0.0, _nonnegative)

    def __post_init__(self) -> None:
        _validate(self, "measurement")


@dataclass(frozen=True, slots=True)
class Disturbance:
    """An additive disturbance on one robot's (v [m/s], omega [rad/s]).

    The same class serves ``disturbance.leader`` and ``disturbance.follower``, so its
    section path is not a constant: the keyword-only, init-only ``_section`` (not stored,
    not compared) gives it for messages. :meth:`Scenario.from_dict` and the defaults of
    :class:`Disturbances` pass the right one; a bare ``Disturbance(...)`` says
    ``disturbance``.

    Attributes
    ----------
    kind : str
        ``"none"``, ``"constant"``, ``"sine"`` or ``"bounded-random"``.
    amplitude : tuple of 2 float
        Amplitude on v [m/s] and on omega [rad/s], >= 0.
    frequency : tuple of 2 float
        Angular frequency [rad/s] (sine), >= 0.
    phase : tuple of 2 float
        Phase [rad] (sine), finite.
    hold : float
        Time each random value is held [s] (bounded-random), > 0.
    """

    kind: str = _param("none", _one_of(*DISTURBANCE_KINDS))
    amplitude: tuple[float, float] = _param((0.0, 0.0), _vector(2, _nonnegative))
    frequency: tuple[float, float] = _param((0.0, 0.0), _vector(2, _nonnegative))
    phase: tuple[float, float] = _param((0.0, 0.0), _vector(2, _number))
    hold: float = _param(0.1, _positive)
    _: KW_ONLY
    _section: InitVar[str] = "disturbance"

    def __post_init__(self, _section: str) -> None:
        _validate(self, _section)


@dataclass(frozen=True, slots=True)
class Disturbances:
    """The disturbances of both robots.

    Attributes
    ----------
    leader : Disturbance
        On the leader's (v, omega).
    follower : Disturbance
        On the follower's (v, omega).
    """

    leader: Disturbance = field(default_factory=lambda: Disturbance(_section="disturbance.leader"))
    follower: Disturbance = field(
        default_factory=lambda: Disturbance(_section="disturbance.follower")
    )

    def __post_init__(self) -> None:
        _check_sections(self, "disturbance")


# --------------------------------------------------------------------- dict conversion


def _to_plain(value: Any) -> Any:
    """A stored value in TOML/JSON form: sections become dicts, tuples become lists."""
    if is_dataclass(value):
        return {_toml_name(f.name): _to_plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, tuple):
        return list(value)
    return value


def _from_table(cls: type, table: Any, path: str) -> Any:
    """Build section ``cls`` at dotted ``path`` ("" = the scenario) from a TOML-like table."""
    if not isinstance(table, Mapping):
        _fail(path or "scenario", "a table", table)
    by_name = {_toml_name(f.name): f for f in fields(cls)}
    is_container = all(_is_section(f) for f in by_name.values())
    kwargs = {}
    for name, value in table.items():
        f = by_name.get(name) if isinstance(name, str) else None
        if f is None:
            if is_container:
                raise ScenarioError(f"unknown section {_show(_join(path, str(name)))}")
            raise ScenarioError(f"{path}: unknown key {_show(name)}")
        if _is_section(f):
            value = _from_table(f.type, value, _join(path, name))
        kwargs[f.name] = value
    if cls is Disturbance:
        kwargs["_section"] = path
    return cls(**kwargs)


# ----------------------------------------------------------------------- dotted keys

_KEY = re.compile(r"(?P<path>\w+(?:\.\w+)*)(?:\[(?P<index>-?\d+)\])?")


def _parse_key(key: Any) -> tuple[list[str], int | None]:
    """Split ``"a.b[i]"`` into (["a", "b"], i) after checking it names a scenario field."""
    if not isinstance(key, str):
        raise ScenarioError(f"scenario key: must be a str (got {_show(key)})")
    match = _KEY.fullmatch(key)
    if match is None:
        raise ScenarioError(f"{_show(key)}: names no scenario field")
    parts = match["path"].split(".")
    cls: Any = Scenario
    leaf = None
    for i, part in enumerate(parts):
        f = {_toml_name(f.name): f for f in fields(cls)}.get(part)
        is_last = i == len(parts) - 1
        # A key must end exactly at a parameter: not at a section, not past a parameter.
        if f is None or (not _is_section(f) and not is_last):
            raise ScenarioError(f"{_show(key)}: names no scenario field")
        if _is_section(f) and is_last:
            raise ScenarioError(f"{_show(key)}: names a section, not a scenario field")
        cls = f.type
        leaf = f
    index = None if match["index"] is None else int(match["index"])
    if index is not None:
        if not isinstance(leaf.default, tuple):
            raise ScenarioError(
                f"{_show(key)}: {match['path']} is a scalar, it takes no component index"
            )
        if not 0 <= index < len(leaf.default):
            raise ScenarioError(
                f"{_show(key)}: component index out of range (length {len(leaf.default)})"
            )
    return parts, index


def _leaf_keys(cls: type, path: str) -> list[str]:
    """Every dotted key of a scalar or a vector component under section ``cls``."""
    keys = []
    for f in fields(cls):
        key = _join(path, _toml_name(f.name))
        if _is_section(f):
            keys += _leaf_keys(f.type, key)
        elif isinstance(f.default, tuple):
            keys += [f"{key}[{i}]" for i in range(len(f.default))]
        else:
            keys.append(key)
    return keys


def _one_line_array(match: re.Match) -> str:
    """``[\\n    1.0,\\n    2.0,\\n]`` -> ``[1.0, 2.0]`` (a match of ``_NUMBER_ARRAY``)."""
    return "[" + ", ".join(item.strip().rstrip(",") for item in match[1].splitlines()) + "]"


def read_toml_text(path: str | os.PathLike) -> tuple[str, str]:
    """``(name, text)`` of a TOML file, with every read failure as one-line ScenarioError
    (``PATH: no such file``, ``PATH: invalid TOML: not UTF-8 ...``, ``PATH: cannot read``)."""
    name = _one_line(os.fsdecode(path))
    try:
        return name, Path(path).read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{name}: no such file") from None
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{name}: invalid TOML: not UTF-8 ({error.reason})") from None
    except OSError as error:
        raise ScenarioError(f"{name}: cannot read ({error.strerror})") from None


def _front_point(pose: tuple[float, float, float], l: float) -> tuple[float, float]:
    """chi = (x + l cos theta, y + l sin theta) [m]."""
    x, y, theta = pose
    return (x + l * math.cos(theta), y + l * math.sin(theta))


# -------------------------------------------------------------------------- scenario


@dataclass(frozen=True, slots=True)
class Scenario:
    """Every parameter of one run; ``Scenario()`` is the paper's scenario.

    Build one with the section classes, :meth:`from_dict`, :meth:`from_toml` or
    :meth:`from_toml_string`; derive variants with :meth:`with_value` (dotted keys) or
    :meth:`replace`. The file format is ``docs/scenario.md``.

    Attributes
    ----------
    robot : Robot
    reference : Reference
    formation : Formation
    leader : Leader
    follower : Follower
    sim : Sim
    metrics : MetricsConfig
    plant : Plant
    measurement : Measurement
    disturbance : Disturbances
    """

    robot: Robot = field(default_factory=Robot)
    reference: Reference = field(default_factory=Reference)
    formation: Formation = field(default_factory=Formation)
    leader: Leader = field(default_factory=Leader)
    follower: Follower = field(default_factory=Follower)
    sim: Sim = field(default_factory=Sim)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    plant: Plant = field(default_factory=Plant)
    measurement: Measurement = field(default_factory=Measurement)
    disturbance: Disturbances = field(default_factory=Disturbances)

    def __post_init__(self) -> None:
        _check_sections(self, "")
        chi_leader = _front_point(self.leader.pose, self.robot.l)
        chi_follower = _front_point(self.follower.pose, self.robot.l)
        d = math.dist(chi_leader, chi_follower)
        if not math.isfinite(d):
            raise ScenarioError(
                "leader.pose, follower.pose, robot.l: the front points "
                "(x + l cos theta, y + l sin theta) overflow"
            )
        if d < _MIN_FRONT_DISTANCE:
            raise ScenarioError(
                f"leader.pose, follower.pose: the front points coincide (d = {d!r}, must be "
                f">= {_MIN_FRONT_DISTANCE!r}): the relative state (d, alpha) is undefined"
            )

    # ------------------------------------------------------------------ constructors

    @classmethod
    def paper(cls) -> "Scenario":
        """The paper's scenario (every default)."""
        return cls()

    @classmethod
    def experiment(cls) -> "Scenario":
        """The paper's experiment: wheel-level plant, 0.5 mm motion-capture resolution, seed 0."""
        return cls(
            plant=Plant(kind="wheels"),
            measurement=Measurement(position_resolution=0.0005),
            sim=Sim(seed=0),
        )

    @classmethod
    def from_dict(cls, table: Mapping[str, Any]) -> "Scenario":
        """Build from a nested dict shaped like the TOML file (missing keys take defaults).

        Raises
        ------
        ScenarioError
            An unknown section or key, a wrong type, or a broken rule.
        """
        return _from_table(cls, table, "")

    @classmethod
    def from_toml_string(cls, text: str, *, source: str = "<string>") -> "Scenario":
        """Parse TOML text; ``source`` names it in the message of a syntax error."""
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise ScenarioError(
                f"{_one_line(source)}: invalid TOML: {_one_line(str(error))}"
            ) from None
        return cls.from_dict(table)

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> "Scenario":
        """Read a scenario file.

        Raises
        ------
        ScenarioError
            ``PATH: no such file``, ``PATH: invalid TOML: ...``, or a broken rule.
        """
        name, text = read_toml_text(path)
        return cls.from_toml_string(text, source=name)

    # ------------------------------------------------------------------- conversions

    def to_dict(self) -> dict[str, Any]:
        """Nested dict with every section and key (TOML names, lists for vectors)."""
        return _to_plain(self)

    def to_toml(self) -> str:
        """The scenario as TOML text; floats are written as ``repr``, so they read back exactly."""
        header = "# lfsmc scenario (format: docs/scenario.md)\n\n"
        text = tomli_w.dumps(self.to_dict())
        return header + _NUMBER_ARRAY.sub(_one_line_array, text)

    def write_toml(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_toml` to ``path`` (UTF-8)."""
        Path(path).write_text(self.to_toml(), encoding="utf-8")

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON, the form the Rust core takes (same key names as TOML)."""
        return json.dumps(self.to_dict())

    # ------------------------------------------------------------------- dotted keys

    @classmethod
    def keys(cls) -> list[str]:
        """Every dotted key of a scalar or a vector component, e.g. ``"follower.lambda[0]"``."""
        return _leaf_keys(cls, "")

    def get(self, key: str) -> Any:
        """The value at a dotted key (``"sim.ts"``, ``"leader.pose[2]"``, ``"leader.pose"``).

        Raises
        ------
        ScenarioError
            The key names no field, or its component index is wrong.
        """
        parts, index = _parse_key(key)
        value: Any = self
        for part in parts:
            value = getattr(value, _attr_name(part))
        return value if index is None else value[index]

    def with_value(self, key: str, value: Any) -> "Scenario":
        """A new, re-validated scenario with the dotted ``key`` set to ``value``.

        Raises
        ------
        ScenarioError
            The key names no field, or the new value breaks a rule.
        """
        parts, index = _parse_key(key)
        # Going through the dict form re-validates everything (cross-section rules
        # included) and gives every message its full dotted key.
        table = self.to_dict()
        section = table
        for part in parts[:-1]:
            section = section[part]
        if index is None:
            section[parts[-1]] = value
        else:
            section[parts[-1]][index] = value
        return Scenario.from_dict(table)

    def replace(self, **sections: Any) -> "Scenario":
        """A new scenario with whole sections replaced (``dataclasses.replace``)."""
        return replace(self, **sections)

    def n_samples(self) -> int:
        """Number of samples of the run, ``round(t_final / ts) + 1``."""
        return self.sim.n_samples()
