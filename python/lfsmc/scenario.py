"""The scenario: every parameter of one run, as nested, immutable, validated dataclasses.

The keys, their defaults, units and rules, and the rules across keys are the core's schema,
stated once in ``rust/core/scenario.rs`` and exported by the compiled core
(``lfsmc._lfsmc.SCHEMA``); ``docs/scenario.md`` shows it (its tables are generated from it,
see ``scripts/scenario-docs``). This module gives the schema its Python form: the dataclass
defaults are read from it and every check is the core's, so a value is refused with the same
one line, naming the full dotted key (``follower.beta[1]: must be > 0 (got -1.0)``), whether it
comes from a constructor, a dict, a TOML file or a sweep. ``Scenario()`` is the paper's
scenario.

Every class checks itself in ``__post_init__`` and raises
:class:`~lfsmc.errors.ScenarioError`. Values are normalised on construction: ints given for
floats become floats, lists (or 1-D arrays) given for vectors become tuples of float, so two
equal scenarios compare equal however they were written.

The TOML key ``lambda`` is the Python field ``lambda_`` (``lambda`` is a keyword); files,
dicts, dotted keys and messages all say ``lambda``.

Units: lengths in metres, angles in radians, times in seconds.
"""

import json
import keyword
import os
import re
from collections.abc import Mapping
from dataclasses import KW_ONLY, InitVar, dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, NoReturn

import tomli_w

from lfsmc import _lfsmc, _toml
from lfsmc.errors import ScenarioError

__all__ = [
    "COINCIDENT_DISTANCE",
    "CONTROLLERS",
    "DISTURBANCE_KINDS",
    "MAX_ROBOTS",
    "LAWS",
    "MAX_METRICS_SAMPLES",
    "MAX_RECORD_SAMPLES",
    "MAX_HEADING",
    "MAX_SUBSTEPS",
    "PLANT_KINDS",
    "REFERENCE_KINDS",
    "Disturbance",
    "Disturbances",
    "Follower",
    "Formation",
    "Leader",
    "Measurement",
    "Safety",
    "MetricsConfig",
    "Plant",
    "Reference",
    "RobotSpec",
    "Robot",
    "Scenario",
    "Sim",
]

#: Every key of the core's schema by its dotted name (``"follower.beta"``), in file order.
_SCHEMA: dict[str, dict[str, Any]] = {k["key"]: k for k in _lfsmc.SCHEMA}

MAX_RECORD_SAMPLES: int = _lfsmc.MAX_RECORD_SAMPLES
"""Most samples of a full record (``simulate``); checked by ``simulate``, not here."""

MAX_METRICS_SAMPLES: int = _lfsmc.MAX_RUN_SAMPLES
"""Most samples of any run (metrics-only runs, sweeps); checked by :class:`Sim`."""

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

REFERENCE_KINDS: tuple[str, ...] = _SCHEMA["reference.kind"]["choices"]
LAWS: tuple[str, ...] = _SCHEMA["leader.law"]["choices"]
PLANT_KINDS: tuple[str, ...] = _SCHEMA["plant.kind"]["choices"]
DISTURBANCE_KINDS: tuple[str, ...] = _SCHEMA["disturbance.leader.kind"]["choices"]
CONTROLLERS: tuple[str, ...] = _SCHEMA["leader.controller"]["choices"]

# tomli_w writes every array one item a line; a vector of numbers reads better on one
# line, as in docs/scenario.md. Only arrays whose items are all plain numbers match.
# A robot's keys: robots.NAME.KEY[i], and disturbance.NAME.KEY[i] for a robot's own table.
_ROBOT_KEY = re.compile(r"(?P<table>robots|disturbance)\.(?P<name>[^.\[\]]+)\.(?P<key>[^.\[\]]+)(?:\[(?P<index>[^\]]*)\])?")
_NUMBER_ARRAY = re.compile(r"\[\n((?: +-?[0-9][0-9.e+-]*,\n)+)\]")


# --------------------------------------------------------------------------- messages


def _one_line(text: str) -> str:
    """Collapse every run of whitespace (newlines included) into one space."""
    return " ".join(text.split())


def _show(value: Any) -> str:
    """A user's value as the core's messages show it: one line, bounded, numbers as ``repr``,
    strings in double quotes."""
    return _lfsmc.show(value)


def _fail(key: str, rule: str, value: Any) -> NoReturn:
    raise ScenarioError(f"{key}: must be {rule} (got {_show(value)})")


# ------------------------------------------------------------- names and validation


def _param(key: str) -> Any:
    """A scenario parameter: its default is the core schema's for dotted ``key``."""
    return field(default=_SCHEMA[key]["default"], metadata={"key": key})


def _toml_name(attr: str) -> str:
    """The file's name of a field: ``lambda_`` -> ``lambda``."""
    return attr[:-1] if attr.endswith("_") and keyword.iskeyword(attr[:-1]) else attr


def _attr_name(name: str) -> str:
    """The field's name of a file key: ``lambda`` -> ``lambda_``."""
    return name + "_" if keyword.iskeyword(name) else name


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _check(obj: Any, section: str, path: str | None = None) -> None:
    """Have the core check section ``obj`` (schema section ``section``, messages naming its
    keys under ``path``), then store the normal forms it returns."""
    table = {_toml_name(f.name): getattr(obj, f.name) for f in fields(obj)}
    normal = _lfsmc.check_section(section, table, path)
    for f in fields(obj):
        # Frozen dataclass: normalisation in __post_init__ has to bypass __setattr__.
        object.__setattr__(obj, f.name, normal[_toml_name(f.name)])


def _is_section(f: Any) -> bool:
    """Whether dataclass field ``f`` holds a nested section (its annotation is a dataclass)."""
    return isinstance(f.type, type) and is_dataclass(f.type)


def _check_sections(obj: Any, path: str) -> None:
    """Every section field of a container (Scenario, Disturbances) must hold its class."""
    for f in fields(obj):
        if not _is_section(f):
            continue
        value = getattr(obj, f.name)
        if not isinstance(value, f.type):
            _fail(_join(path, f.name), f"a {f.type.__name__}", value)


def _build(cls: type, table: Mapping[str, Any]) -> Any:
    """Section ``cls`` from a table the core has checked and normalised (no second check)."""
    obj = object.__new__(cls)
    for f in fields(cls):
        if f.name == "robots":
            object.__setattr__(obj, f.name, _robots_of(table))
            continue
        value = table[_toml_name(f.name)]
        object.__setattr__(obj, f.name, _build(f.type, value) if _is_section(f) else value)
    return obj


# --------------------------------------------------------------------------- sections


@dataclass(frozen=True, slots=True)
class Robot:
    """The geometry of every robot (they are identical).

    Attributes
    ----------
    l : float
        Distance from the axle midpoint to the controlled front point [m], > 0.
    wheel_radius : float
        Wheel radius [m], > 0.
    wheelbase : float
        Distance between the wheels [m], > 0 (not given by the paper: an assumption).
    body_radius : float
        Radius of a robot's body around its axle midpoint [m], > 0: two robots closer than
        twice it collide (the ``collision`` metric).
    """

    l: float = _param("robot.l")
    wheel_radius: float = _param("robot.wheel_radius")
    wheelbase: float = _param("robot.wheelbase")
    body_radius: float = _param("robot.body_radius")

    def __post_init__(self) -> None:
        _check(self, "robot")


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
        Centre of the path [m], finite.
    omega : float
        Angular rate of the parameter [rad/s], any finite value (not given by the paper).
    """

    kind: str = _param("reference.kind")
    radius: float = _param("reference.radius")
    center: tuple[float, float] = _param("reference.center")
    omega: float = _param("reference.omega")

    def __post_init__(self) -> None:
        _check(self, "reference")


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

    d_star: float = _param("formation.d_star")
    alpha_star: float = _param("formation.alpha_star")

    def __post_init__(self) -> None:
        _check(self, "formation")


@dataclass(frozen=True, slots=True)
class Leader:
    """The leader's initial pose and controller.

    Attributes
    ----------
    pose : tuple of 3 float
        x [m], y [m], theta [rad] of the axle midpoint at t = 0, finite, heading |theta| <= 1e+06.
    beta : tuple of 2 float
        Integral gains [1/s], > 0.
    lambda_ : tuple of 2 float
        Proportional gains [1/s], > 0 (TOML key ``lambda``).
    m : tuple of 2 float
        Sliding-mode (nu) gains [m/s^2] resp. [rad/s^2], >= 0.
    law : str
        Control law, one of :data:`LAWS` (docs/robustness.md): ``"paper"`` (exactly the
        paper's), ``"limit"``, ``"anti-windup"``, ``"governor"`` and ``"crossing"`` (for the
        leader: the paper's) or ``"robust"`` (for the leader: limit and anti-windup).
    speed_margin : float
        The fraction of ``plant.free_speed`` the law variants may ask of a wheel, > 0 and
        <= 1 (unused by ``"paper"`` and ``"governor"``).
    controller : str
        Controller family (docs/comparison.md): ``"paper"`` (the paper's second-order
        sliding mode, with beta, lambda and m), ``"super-twisting"`` (k1, k2),
        ``"first-order-smc"`` (k, k_sw, boundary_layer) or ``"proportional"`` (k); the other
        families' keys are accepted and unused.
    k1 : tuple of 2 float
        Super-twisting: the gain of |s|^(1/2) sign(s) [m^(1/2)/s], > 0.
    k2 : tuple of 2 float
        Super-twisting: the gain of the integrated sign(s) [m/s^2], > 0.
    k : tuple of 2 float
        First-order SMC and proportional: the linear gain [1/s], > 0.
    k_sw : tuple of 2 float
        First-order SMC: the switching gain [m/s], >= 0.
    boundary_layer : tuple of 2 float
        First-order SMC: the width of the boundary layer [m], > 0.
    feedforward : bool
        Add A_l^-1 chi*'(t_k), the reference velocity, to u (``true | false``).
    safety : str
        The safety filter on the command (docs/safety.md): ``"on"``, ``"off"`` or
        ``"auto"`` (on with ``law = "robust"``).
    """

    pose: tuple[float, float, float] = _param("leader.pose")
    beta: tuple[float, float] = _param("leader.beta")
    lambda_: tuple[float, float] = _param("leader.lambda")
    m: tuple[float, float] = _param("leader.m")
    law: str = _param("leader.law")
    speed_margin: float = _param("leader.speed_margin")
    controller: str = _param("leader.controller")
    k1: tuple[float, float] = _param("leader.k1")
    k2: tuple[float, float] = _param("leader.k2")
    k: tuple[float, float] = _param("leader.k")
    k_sw: tuple[float, float] = _param("leader.k_sw")
    boundary_layer: tuple[float, float] = _param("leader.boundary_layer")
    feedforward: bool = _param("leader.feedforward")
    safety: str = _param("leader.safety")

    def __post_init__(self) -> None:
        _check(self, "leader")


@dataclass(frozen=True, slots=True)
class Follower:
    """The follower's initial pose and formation controller.

    Attributes
    ----------
    pose : tuple of 3 float
        x [m], y [m], theta [rad] of the axle midpoint at t = 0, finite, heading |theta| <= 1e+06.
    beta : tuple of 2 float
        Integral gains [1/s], > 0.
    lambda_ : tuple of 2 float
        Proportional gains [1/s], > 0 (TOML key ``lambda``).
    m : tuple of 2 float
        Sliding-mode (nu) gains [m/s^2] resp. [rad/s^2], >= 0.
    law : str
        Control law, one of :data:`LAWS` (docs/robustness.md): ``"paper"`` (exactly the
        paper's), ``"limit"``, ``"anti-windup"``, ``"governor"``, ``"crossing"`` or
        ``"robust"`` (all four).
    singular_threshold : float
        |det B| below which the singularity policy acts [dimensionless], > 0 and < 1.
    speed_margin : float
        The fraction of ``plant.free_speed`` the law variants may ask of a wheel, > 0 and
        <= 1 (unused by ``"paper"`` and ``"governor"``).
    controller : str
        Controller family (docs/comparison.md): ``"paper"`` (the paper's second-order
        sliding mode, with beta, lambda and m), ``"super-twisting"`` (k1, k2),
        ``"first-order-smc"`` (k, k_sw, boundary_layer) or ``"proportional"`` (k); the other
        families' keys are accepted and unused.
    k1 : tuple of 2 float
        Super-twisting: the gain of |s|^(1/2) sign(s) [m^(1/2)/s] resp. [rad^(1/2)/s], > 0.
    k2 : tuple of 2 float
        Super-twisting: the gain of the integrated sign(s) [m/s^2] resp. [rad/s^2], > 0.
    k : tuple of 2 float
        First-order SMC and proportional: the linear gain [1/s], > 0.
    k_sw : tuple of 2 float
        First-order SMC: the switching gain [m/s] resp. [rad/s], >= 0.
    boundary_layer : tuple of 2 float
        First-order SMC: the width of the boundary layer [m] resp. [rad], > 0.
    feedforward : bool
        Add A(phi, d) u_L, the leader's input of the same sample (communicated), to w (``true | false``).
    safety : str
        The safety filter on the command (docs/safety.md): ``"on"``, ``"off"`` or
        ``"auto"`` (on with ``law = "robust"``).
    """

    pose: tuple[float, float, float] = _param("follower.pose")
    beta: tuple[float, float] = _param("follower.beta")
    lambda_: tuple[float, float] = _param("follower.lambda")
    m: tuple[float, float] = _param("follower.m")
    law: str = _param("follower.law")
    singular_threshold: float = _param("follower.singular_threshold")
    speed_margin: float = _param("follower.speed_margin")
    controller: str = _param("follower.controller")
    k1: tuple[float, float] = _param("follower.k1")
    k2: tuple[float, float] = _param("follower.k2")
    k: tuple[float, float] = _param("follower.k")
    k_sw: tuple[float, float] = _param("follower.k_sw")
    boundary_layer: tuple[float, float] = _param("follower.boundary_layer")
    feedforward: bool = _param("follower.feedforward")
    safety: str = _param("follower.safety")

    def __post_init__(self) -> None:
        _check(self, "follower")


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
        Seed of every random stream of the run, integer >= 0 and < 2**64.
    """

    ts: float = _param("sim.ts")
    substeps: int = _param("sim.substeps")
    t_final: float = _param("sim.t_final")
    seed: int = _param("sim.seed")

    def __post_init__(self) -> None:
        _check(self, "sim")  # with the sample-count rule: at most MAX_METRICS_SAMPLES

    def n_samples(self) -> int:
        """Number of samples of the run, ``round(t_final / ts) + 1`` (k = 0 .. round(t_final / ts)).

        The core counts them: halves round away from zero (Rust's ``f64::round``), not to
        even as Python's ``round`` does: ts = 0.5, t_final = 1.25 gives 4 samples.
        """
        return _lfsmc.n_samples(self.ts, self.t_final)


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
    spectrum : bool
        Compute ``chatter_hf_*``, the share of the tail's input power above 20 Hz (an FFT
        of the tail, about as costly as a 60 s run; NaN when false) (``true | false``).
    """

    tail_fraction: float = _param("metrics.tail_fraction")
    band_d: float = _param("metrics.band_d")
    band_alpha: float = _param("metrics.band_alpha")
    band_leader: float = _param("metrics.band_leader")
    spectrum: bool = _param("metrics.spectrum")

    def __post_init__(self) -> None:
        _check(self, "metrics")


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
        Encoder counts per motor revolution, integer >= 1 and < 2**32.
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

    kind: str = _param("plant.kind")
    kp: float = _param("plant.kp")
    ki: float = _param("plant.ki")
    tt: float = _param("plant.tt")
    voltage: float = _param("plant.voltage")
    gear_ratio: float = _param("plant.gear_ratio")
    encoder_cpr: int = _param("plant.encoder_cpr")
    stall_torque: float = _param("plant.stall_torque")
    stall_current: float = _param("plant.stall_current")
    free_speed: float = _param("plant.free_speed")
    free_current: float = _param("plant.free_current")
    wheel_inertia: float = _param("plant.wheel_inertia")

    def __post_init__(self) -> None:
        _check(self, "plant")  # with the rules across its keys (the motor constants)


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

    position_resolution: float = _param("measurement.position_resolution")
    heading_resolution: float = _param("measurement.heading_resolution")
    position_noise: float = _param("measurement.position_noise")
    heading_noise: float = _param("measurement.heading_noise")

    def __post_init__(self) -> None:
        _check(self, "measurement")


@dataclass(frozen=True, slots=True)
class Safety:
    """The safety filter of every robot that has it on (docs/safety.md).

    Attributes
    ----------
    margin : float
        The filter keeps axle midpoints ``2 robot.body_radius + margin`` apart [m], >= 0.
    gamma : float
        Decay rate of the barrier h = |p_i - p_j|^2 - (2 body_radius + margin)^2: the filter
        keeps h' >= -gamma h [1/s], > 0.
    turn : float
        Deadlock resolution: a robot the filter slows turns away from the neighbour that
        slows it at ``turn`` x the speed taken away (rad/s per m/s) [1/m], >= 0; 0: the
        closest command alone.
    """

    margin: float = _param("safety.margin")
    gamma: float = _param("safety.gamma")
    turn: float = _param("safety.turn")

    def __post_init__(self) -> None:
        _check(self, "safety")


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

    kind: str = _param("disturbance.leader.kind")
    amplitude: tuple[float, float] = _param("disturbance.leader.amplitude")
    frequency: tuple[float, float] = _param("disturbance.leader.frequency")
    phase: tuple[float, float] = _param("disturbance.leader.phase")
    hold: float = _param("disturbance.leader.hold")
    _: KW_ONLY
    _section: InitVar[str] = "disturbance"

    def __post_init__(self, _section: str) -> None:
        _check(self, "disturbance.leader", _section)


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

    A robot is checked as part of its :class:`Scenario` (its role depends on the others).
    """

    name: str
    pose: tuple[float, float, float]
    leader: str | None = None
    d_star: float | None = None
    alpha_star: float | None = None
    params: tuple[tuple[str, Any], ...] = ()
    disturbance: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        for name in ("params", "disturbance"):
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, tuple(value.items()))

    @property
    def root(self) -> bool:
        """Whether the robot is the root (it has no leader)."""
        return self.leader is None

    def param(self, key: str, default: Any = None) -> Any:
        """The value this robot's table gives for ``key`` (``default`` where it gives none)."""
        return dict(self.params).get(key, default)

    def to_table(self) -> dict[str, Any]:
        """The robot's table in ``[[robots]]`` (only the keys it gives)."""
        table: dict[str, Any] = {"name": self.name}
        if self.leader is not None:
            table["leader"] = self.leader
        table["pose"] = list(self.pose)
        for key in ("d_star", "alpha_star"):
            if getattr(self, key) is not None:
                table[key] = getattr(self, key)
        table.update((k, _to_plain(v)) for k, v in self.params)
        return table

    @classmethod
    def from_table(cls, table: Mapping[str, Any], disturbance: Mapping[str, Any] | None = None) -> "RobotSpec":
        """A robot from its table as the core normalised it (and its ``[disturbance.NAME]``)."""
        own = {"name", "leader", "pose", "d_star", "alpha_star"}
        return cls(
            name=table["name"],
            pose=tuple(table["pose"]),
            leader=table.get("leader"),
            d_star=table.get("d_star"),
            alpha_star=table.get("alpha_star"),
            params=tuple((k, v) for k, v in table.items() if k not in own),
            disturbance=tuple((disturbance or {}).items()),
        )


# --------------------------------------------------------------------- dict conversion


def _robots_of(table: Mapping[str, Any]) -> tuple[RobotSpec, ...]:
    """The robots of a scenario table the core normalised, each with its
    ``[disturbance.NAME]``."""
    disturbances = table.get("disturbance", {})
    return tuple(RobotSpec.from_table(r, disturbances.get(r["name"])) for r in table.get("robots", ()))


def _to_plain(value: Any) -> Any:
    """A stored value in TOML/JSON form: sections become dicts, tuples become lists."""
    if isinstance(value, Scenario):
        plain = {_toml_name(f.name): _to_plain(getattr(value, f.name)) for f in fields(value) if f.name != "robots"}
        if value.robots:
            # robots ride at the end (TOML writes arrays of tables after the tables)
            plain["robots"] = [r.to_table() for r in value.robots]
            plain["disturbance"].update((r.name, _to_plain(dict(r.disturbance))) for r in value.robots if r.disturbance)
        return plain
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if is_dataclass(value):
        return {_toml_name(f.name): _to_plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, tuple):
        return list(value)
    return value


# ----------------------------------------------------------------------- dotted keys


def _parse_key(key: Any) -> tuple[list[str], int | None]:
    """Split ``"a.b[i]"`` into (["a", "b"], i) after the core has checked that it names a
    scenario field (and a component in range)."""
    if not isinstance(key, str):
        raise ScenarioError(f"scenario key: must be a str (got {_show(key)})")
    path, index = _lfsmc.lookup_key(key)
    return path.split("."), index


def _leaf_keys() -> list[str]:
    """Every dotted key of a scalar or a vector component, in file order."""
    keys = []
    for k in _SCHEMA.values():
        if k["kind"] == "vector":
            keys += [f"{k['key']}[{i}]" for i in range(k["length"])]
        else:
            keys.append(k["key"])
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
    safety : Safety
    disturbance : Disturbances
    robots : tuple of RobotSpec
        ``[[robots]]``: a formation of any size (docs/formations.md); empty for the pair of
        ``[leader]`` and ``[follower]``.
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
    safety: Safety = field(default_factory=Safety)
    disturbance: Disturbances = field(default_factory=Disturbances)
    robots: tuple[RobotSpec, ...] = ()

    def __post_init__(self) -> None:
        _check_sections(self, "")
        robots = self.robots
        if not isinstance(robots, (tuple, list)) or not all(isinstance(r, RobotSpec) for r in robots):
            _fail("robots", "a tuple of RobotSpec", robots)
        # The sections have checked themselves: what is left are the robots and the rules on
        # the whole scenario (the front points at t = 0), checked by the core with the rest.
        normal = _lfsmc.check_scenario(self.to_dict())
        object.__setattr__(self, "robots", _robots_of(normal))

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
        return _build(cls, _lfsmc.check_scenario(table))

    @classmethod
    def from_toml_string(cls, text: str, *, source: str = "<string>") -> "Scenario":
        """Parse TOML text; ``source`` names it in the message of a syntax error."""
        return cls.from_dict(_toml.loads(text, source))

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
        """Write :meth:`to_toml` to ``path`` (UTF-8), atomically: written aside and renamed,
        so a failure leaves the previous file as it was (FileError names it)."""
        from lfsmc._files import write_text

        write_text(path, self.to_toml())

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON, the form the Rust core takes (same key names as TOML)."""
        return json.dumps(self.to_dict())

    # ------------------------------------------------------------------- dotted keys

    @classmethod
    def keys(cls) -> list[str]:
        """Every dotted key of a scalar or a vector component, e.g. ``"follower.lambda[0]"``."""
        return _leaf_keys()

    def get(self, key: str) -> Any:
        """The value at a dotted key (``"sim.ts"``, ``"leader.pose[2]"``, ``"leader.pose"``); a
        robot's (``"robots.f1.d_star"``, ``"robots.f1.lambda[0]"``, ``"disturbance.f1.kind"``)
        is the value its run uses: its own, else its role's section's.

        Raises
        ------
        ScenarioError
            The key names no field, or its component index is wrong.
        """
        robot = self._robot_key(key)
        if robot is not None:
            value, index = self._robot_value(*robot)
            return value if index is None else value[index]
        parts, index = _parse_key(key)
        value: Any = self
        for part in parts:
            value = getattr(value, _attr_name(part))
        return value if index is None else value[index]

    def with_value(self, key: str, value: Any) -> "Scenario":
        """A new, re-validated scenario with the dotted ``key`` set to ``value`` (a robot's key
        becomes its own: ``robots.f1.lambda[0]`` sets ``lambda`` in f1's table).

        Raises
        ------
        ScenarioError
            The key names no field, or the new value breaks a rule.
        """
        # Going through the dict form re-validates everything (cross-section rules
        # included) and gives every message its full dotted key.
        table = self.to_dict()
        robot = self._robot_key(key)
        if robot is not None:
            current, index = self._robot_value(*robot)
            where, name, field_name, _ = robot
            if where == "robots":
                section = next(r for r in table["robots"] if r["name"] == name)
            else:
                section = table["disturbance"].setdefault(name, {})
            if index is not None:
                value = [*current[:index], value, *current[index + 1 :]]
            section[field_name] = value
            return Scenario.from_dict(table)
        parts, index = _parse_key(key)
        section = table
        for part in parts[:-1]:
            section = section[part]
        if index is None:
            section[parts[-1]] = value
        else:
            section[parts[-1]][index] = value
        return Scenario.from_dict(table)

    def robot_by_name(self, name: str) -> RobotSpec:
        """The robot of ``[[robots]]`` named ``name``.

        Raises
        ------
        ScenarioError
            No robot has the name.
        """
        for r in self.robots:
            if r.name == name:
                return r
        raise ScenarioError(f"robots.{name}: names no robot ({_show(name)})")

    def _robot_key(self, key: Any) -> tuple[str, str, str, str | None] | None:
        """``(table, name, key, index text)`` of a robot's key, None for any other key."""
        m = _ROBOT_KEY.fullmatch(key) if isinstance(key, str) else None
        if m is None or (m["table"] == "disturbance" and m["name"] in ("leader", "follower")):
            return None
        return m["table"], m["name"], m["key"], m["index"]

    def _robot_value(self, where: str, name: str, key: str, index: str | None) -> tuple[Any, int | None]:
        """The value a robot's key has in its run, and the component index checked."""
        dotted = f"{where}.{name}.{key}" + ("" if index is None else f"[{index}]")
        if where == "disturbance" and not any(r.name == name for r in self.robots):
            raise ScenarioError(f"{_show(dotted)}: names no scenario field")
        robot = self.robot_by_name(name)
        role = "leader" if robot.root else "follower"
        if where == "disturbance":
            schema_key = f"disturbance.{role}.{key}"
            own = dict(robot.disturbance)
            fallback = getattr(getattr(self.disturbance, role), key, None)
        elif key == "pose":
            schema_key, own, fallback = f"{role}.pose", {"pose": robot.pose}, None
        elif key in ("d_star", "alpha_star"):
            if robot.root:
                raise ScenarioError(f"{dotted}: the root (no leader) has no formation target")
            schema_key, own = f"formation.{key}", {key: getattr(robot, key)}
            fallback = getattr(self.formation, key)
        else:
            schema_key, own = f"{role}.{key}", dict(robot.params)
            fallback = getattr(getattr(self, role), _attr_name(key), None)
        if schema_key not in _SCHEMA:
            raise ScenarioError(f"{dotted}: names no key of this robot")
        value = own.get(key)
        value = fallback if value is None else value
        if index is None:
            return value, None
        length = _SCHEMA[schema_key]["length"]
        if length is None:
            raise ScenarioError(f"{dotted}: {where}.{name}.{key} is a scalar, it takes no component index")
        if not re.fullmatch(r"-?[0-9]+", index):
            raise ScenarioError(f"{dotted}: names no scenario field")
        if not 0 <= int(index) < length:
            raise ScenarioError(f"{dotted}: component index out of range (length {length})")
        return value, int(index)

    def replace(self, **sections: Any) -> "Scenario":
        """A new scenario with whole sections replaced (``dataclasses.replace``)."""
        return replace(self, **sections)

    def n_samples(self) -> int:
        """Number of samples of the run, ``round(t_final / ts) + 1``."""
        return self.sim.n_samples()
