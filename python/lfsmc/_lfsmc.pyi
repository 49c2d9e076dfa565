"""Type stubs of the compiled core ``lfsmc._lfsmc`` (rust/lfsmc-py/src/lib.rs).

A scenario crosses the boundary once, as a Python table shaped like the TOML file, into
:class:`Scenario` (the core's own, checked by every rule); runs, sweeps and controllers take
that object. Section tables are checked alone by :func:`check_section`.
Poses are (x [m], y [m], theta [rad]); inputs (v [m/s], omega [rad/s]); matrices are 2x2
row-major numpy arrays.
"""

from collections.abc import Sequence
from typing import Any, TypedDict, final

import numpy as np
import numpy.typing as npt
from typing_extensions import disjoint_base

__all__ = [
    "BUILD",
    "COINCIDENT_DISTANCE",
    "FOLLOWER_METRIC_NAMES",
    "FollowerController",
    "LeaderController",
    "MAX_DELAY_ENTRIES",
    "MAX_HEADING",
    "MAX_RECORD_SAMPLES",
    "MAX_RECORD_VALUES",
    "MAX_ROBOTS",
    "MAX_RUN_SAMPLES",
    "MAX_SUBSTEPS",
    "METRIC_NAMES",
    "METRIC_UNITS",
    "RECORD_FIELDS",
    "ROBOT_METRIC_NAMES",
    "ROBOT_METRIC_UNITS",
    "ROBOT_RECORD_FIELDS",
    "ROOT_METRIC_NAMES",
    "RULES",
    "SCHEMA",
    "SECTIONS",
    "SafetyFilter",
    "Scenario",
    "__version__",
    "_panic_for_tests",
    "a_l",
    "a_l_inv",
    "a_matrix",
    "advance_unicycles",
    "b_inverse",
    "b_matrix",
    "check_section",
    "damped_b_inverse",
    "det_b",
    "front_point",
    "n_samples",
    "record_metrics",
    "relative_rate",
    "relative_state",
    "relative_states",
    "request_stop",
    "run_batch",
    "run_metrics",
    "set_simd_path",
    "simd_path",
    "simd_paths",
    "show",
    "simulate",
    "step_lanes",
    "wrap_angle",
]

__version__: str
#: every metric's name, in the order of run_batch's table columns
METRIC_NAMES: list[str]
#: (name, unit) of every metric, in METRIC_NAMES' order (docs/metrics.md's units)
METRIC_UNITS: list[tuple[str, str]]
#: the record's fields: (name, column offset, width) in simulate's (N, ROW) table
RECORD_FIELDS: list[tuple[str, int, int]]
#: every robot's metrics, in the order of run_batch's robot_metrics table
ROBOT_METRIC_NAMES: list[str]
#: (name, unit) of every robot metric, in ROBOT_METRIC_NAMES' order
ROBOT_METRIC_UNITS: list[tuple[str, str]]
#: the robot metrics the root has, and those a follower has
ROOT_METRIC_NAMES: list[str]
FOLLOWER_METRIC_NAMES: list[str]
#: a formation record's fields: (name, offset, width) in the (N, R, ROBOT_ROW) array
ROBOT_RECORD_FIELDS: list[tuple[str, int, int]]
#: the most robots of a formation ([[robots]])
MAX_ROBOTS: int
#: the largest |theta| [rad] of a pose at t = 0
MAX_HEADING: float
#: the most samples of a full record (simulate)
MAX_RECORD_SAMPLES: int
#: the most values of a full record: samples x (the pair's row + robots x a robot's row)
MAX_RECORD_VALUES: int
#: what the numbers of this build depend on: version and numerics revision (docs/determinism.md)
BUILD: str
#: the most samples of any run: round(t_final / ts) + 1 <= MAX_RUN_SAMPLES
MAX_RUN_SAMPLES: int
#: the most delay-ring entries: (delay / ts) x robots <= MAX_DELAY_ENTRIES, for each delay
MAX_DELAY_ENTRIES: int
#: the most RK4 substeps per sample (sim.substeps)
MAX_SUBSTEPS: int
#: front points closer than this [m] at t = 0 are refused (the relative state is undefined)
COINCIDENT_DISTANCE: float

class _SchemaKey(TypedDict):
    """One key of the scenario schema (rust/core/scenario/), in file order."""

    key: str  # dotted: "follower.beta"
    section: str  # "follower", "disturbance.leader"
    name: str  # "beta"
    kind: str  # "float", "vector", "int" or "choice"
    length: int | None  # a vector's length
    default: float | int | str | tuple[float, ...]
    unit: str  # "m", "rad/s", "" where there is none
    rule: str  # in the docs' words: "> 0", "finite", '"a" | "b"', "integer >= 1 and <= 1000"
    must_be: str  # in a message's words: "must be {must_be} (got ...)"
    doc: str
    choices: tuple[str, ...] | None
    min: int | None  # an integer key's range
    max: int | None

class _SchemaRule(TypedDict):
    """A rule across keys: scope "" is the whole scenario (the front points at t = 0)."""

    scope: str
    keys: tuple[str, ...]
    doc: str

#: every key of the scenario
SCHEMA: list[_SchemaKey]
#: every section's dotted path and meaning, in file order
SECTIONS: list[tuple[str, str]]
#: the rules across keys, in the order they are checked
RULES: list[_SchemaRule]

# None for a completed run, else (kind, message): kind "coincident" or "non-finite"
_Stop = tuple[str, str] | None

@final
class Scenario:
    """The core's scenario, checked by every rule (the start included) and immutable."""

    @staticmethod
    def from_table(table: Any) -> Scenario:
        """The scenario of a table shaped like the file; raises ScenarioError."""

    def to_table(self) -> dict[str, Any]:
        """Every section and key as the file's tables (vectors as lists)."""

    def get(self, key: Any) -> Any:
        """The value at a dotted key (vectors as tuples); raises ScenarioError."""

    def with_value(self, key: Any, value: Any) -> Scenario:
        """A new scenario with the dotted key set; raises ScenarioError."""

    def n_samples(self) -> int:
        """round(t_final / ts) + 1."""

    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]: ...

def check_section(section: str, table: Any, path: str | None = None) -> dict[str, Any]:
    """One section's table checked (its keys, its rules across keys) and normalised; messages
    name the keys under ``path`` (default ``section``); raises ScenarioError."""

def n_samples(ts: float, t_final: float) -> int:
    """round(t_final / ts) + 1, halves away from zero."""

def show(value: Any) -> str:
    """A value as the core's messages show it (numbers as repr, strings in double quotes)."""

class _Formation(TypedDict):
    """A run's robots: names, leader indices (-1 for the root), depths, each robot's metrics
    (those of its role), and a formation's (N, R, ROBOT_ROW) record (None for the pair)."""

    names: list[str]
    leader_index: list[int]
    depth: list[int]
    robot_metrics: list[dict[str, float | int | bool]]
    robots: npt.NDArray[np.float64] | None

def simulate(
    scenario: Scenario,
) -> tuple[npt.NDArray[np.float64], dict[str, float | int | bool], _Stop, _Formation]:
    """One run with its full record: ((N, ROW) table, metrics, stop, formation); the GIL is
    released."""

def run_metrics(scenario: Scenario) -> tuple[dict[str, float | int | bool], _Stop, _Formation]:
    """One run to its metrics only: (metrics, stop, formation)."""

def run_batch(
    base: Scenario,
    keys: Sequence[str],
    values: npt.NDArray[np.float64],
    seeds: npt.NDArray[np.uint64],
    threads: int = 0,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], list[str], list[str], bool]:
    """Runs (runs, keys) values on the base scenario: (metrics table, robot metrics (runs, R,
    len(ROBOT_METRIC_NAMES)), R = 0 for the pair, kinds, messages, interrupted). kinds: ""
    completed, "invalid", "coincident", "non-finite". interrupted: Ctrl-C or request_stop()
    stopped it (only the first rows are there). Raises PanicException when the engine's
    threads lost runs."""

def request_stop() -> None:
    """Asks every running batch to stop at its next poll, as Ctrl-C does (for a SIGINT
    handler that records the signal instead of raising)."""

def _panic_for_tests(message: str) -> None:
    """Panics with message (tests of the panic hook: one line, PanicException)."""

def simd_path() -> str:
    """The instruction-set path runs take: "avx512", "avx2" or "baseline" (never changes a result)."""

def simd_paths() -> list[str]:
    """The paths this CPU can run, narrowest first."""

def set_simd_path(name: str) -> None:
    """Makes later runs take path "avx512", "avx2" or "baseline"; ScenarioError if the CPU cannot."""

def step_lanes(
    role: str, scenarios: Sequence[Scenario], states: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """One controller step of four runs in lanes and alone: two (4, 13) arrays (see the
    binding's docstring); the property tests compare them bit for bit."""

def front_point(pose_xyt: Sequence[float], l: float) -> npt.NDArray[np.float64]:
    """Eq. (3): (x + l cos theta, y + l sin theta) [m]."""

def relative_state(leader_pose: Sequence[float], follower_pose: Sequence[float], l: float) -> tuple[float, float]:
    """Eqs. (7)-(8): (d [m], alpha [rad]); raises CoincidentFrontPointsError."""

def relative_states(
    leader: npt.NDArray[np.float64], follower: npt.NDArray[np.float64], l: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Eqs. (7)-(8) for n pairs of poses (n, 3) and l (n,): (d, alpha), each (n,), the bits of a
    record's sample 0 (d = 0 where the front points coincide); raises ScenarioError for other
    shapes."""

def relative_rate(
    leader_pose: Sequence[float],
    follower_pose: Sequence[float],
    u_leader: Sequence[float],
    u_follower: Sequence[float],
    l: float,
) -> npt.NDArray[np.float64]:
    """Eq. (13): (d' [m/s], alpha' [rad/s]) = A u_L - B u_F."""

def wrap_angle(a: float) -> float:
    """The angle in (-pi, pi]."""

def a_l(theta: float, l: float) -> npt.NDArray[np.float64]:
    """Eq. (5): A_l(theta)."""

def a_l_inv(theta: float, l: float) -> npt.NDArray[np.float64]:
    """A_l(theta)^-1."""

def a_matrix(phi: float, d: float, l: float) -> npt.NDArray[np.float64]:
    """Eq. (13)'s A(phi, d), phi = alpha - theta_F + theta_L."""

def b_matrix(alpha: float, d: float, l: float) -> npt.NDArray[np.float64]:
    """Eq. (13)'s B(alpha, d)."""

def det_b(alpha: float, d: float, l: float) -> float:
    """det B = -(cos alpha + l/d)."""

def b_inverse(alpha: float, d: float, l: float) -> npt.NDArray[np.float64] | None:
    """The exact B^-1, or None on the singular set."""

def damped_b_inverse(alpha: float, d: float, l: float, threshold: float) -> tuple[npt.NDArray[np.float64], float, bool]:
    """The singularity policy's B^-1: (matrix, det B, engaged) (docs/singularity.md)."""

# ----------------------------------------------------------- the step API (control.rs)

@final
class SafetyFilter:
    """A robot's safety filter of a scenario (``lfsmc.control.SafetyFilter``)."""

    def __new__(cls, scenario: Scenario, robot: int) -> SafetyFilter:
        """Robot ``robot``'s filter (an index in the scenario's order)."""
    @property
    def enabled(self) -> bool:
        """Whether the scenario turns the robot's filter on."""
    def filter(self, pose: Any, u: Any, others: Any) -> tuple[npt.NDArray[np.float64], bool, bool]:
        """(u, active, infeasible) against the (M, 3) poses of the other robots."""

@disjoint_base
class LeaderController:
    """The leader's controller of a scenario, stepped from outside (``lfsmc.control.Leader``)."""

    def __new__(cls, scenario: Scenario, robot: int | None = None) -> LeaderController:
        """The pair's leader, or robot ``robot`` (the root; an index in the scenario's order)."""
    def step(
        self, t: float, pose: Any, dt: float | None = None, others: Any = None, commit: bool = True
    ) -> npt.NDArray[np.float64]:
        """u_k = (v, omega) from the measured pose at t (through the safety filter against
        ``others`` where the scenario turns it on); then z, nu advance by dt (default Ts).
        A command or integrators that would not be finite: refused, nothing changed. With
        ``commit=False`` the step is held until commit_step()."""
    def commit_step(self) -> None:
        """Makes the step held by step(..., commit=False)."""
    def discard_step(self) -> None:
        """Drops the step held by step(..., commit=False), if any."""
    def reference(self, t: float) -> npt.NDArray[np.float64]:
        """chi*(t) [m]."""
    def reset(self) -> None:
        """z = nu = 0, no last step."""
    def get_state(self) -> dict[str, Any]:
        """{"z": (2,), "nu": (2,)}."""
    def set_state(self, state: Any) -> None:
        """Sets the integrators from a dict as get_state returns."""
    def last_step(self) -> dict[str, Any] | None:
        """What the last step computed (t, dt, e, sigma, nu, u, reference, front)."""
    def wheel_speeds(self, u: Any) -> npt.NDArray[np.float64]:
        """(right, left) wheel speeds [rad/s] of (v, omega)."""
    @property
    def ts(self) -> float:
        """The scenario's Ts [s]."""
    @property
    def feedforward(self) -> bool:
        """leader.feedforward."""

@disjoint_base
class FollowerController:
    """The follower's controller of a scenario, stepped from outside (``lfsmc.control.Follower``)."""

    def __new__(cls, scenario: Scenario, robot: int | None = None) -> FollowerController:
        """The pair's follower, or robot ``robot`` (a follower; an index in the scenario's order)."""
    # the stubs state each method's signature as the bindings define it: step and step_relative
    # share their trailing arguments by design
    def step(
        self,
        t: float,
        follower_pose: Any,
        leader_pose: Any,
        dt: float | None = None,
        u_leader: Any = None,
        others: Any = None,
        commit: bool = True,
    ) -> npt.NDArray[np.float64]:
        """u_k from the measured poses at t (through the safety filter against ``others``,
        default the leader's pose, where the scenario turns it on); then the integrators
        advance by dt (default Ts). Refused, nothing changed, where the command or the
        integrators would not be finite; held until commit_step() with ``commit=False``."""
    def step_relative(
        self,
        t: float,
        d: float,
        alpha: float,
        dt: float | None = None,
        leader_term: Any = None,
        commit: bool = True,
    ) -> npt.NDArray[np.float64]:
        """u_k from a measured (d, alpha); then the integrators advance by dt."""
    def commit_step(self) -> None:
        """Makes the step held by step(..., commit=False)."""
    def discard_step(self) -> None:
        """Drops the step held by step(..., commit=False), if any."""
    def reset(self) -> None:
        """z = nu = 0, the governor direct, no last step."""
    def get_state(self) -> dict[str, Any]:
        """{"z": (2,), "nu": (2,)} and, under a governor, "mode"."""
    def set_state(self, state: Any) -> None:
        """Sets the integrators (and the governor's mode) from a dict as get_state returns."""
    def last_step(self) -> dict[str, Any] | None:
        """What the last step computed (t, dt, d, alpha, e, sigma, nu, u, det_b, singular, fronts)."""
    def formation_error(self, d: float, alpha: float) -> npt.NDArray[np.float64]:
        """(d - d*, wrap(alpha - alpha*))."""
    def wheel_speeds(self, u: Any) -> npt.NDArray[np.float64]:
        """(right, left) wheel speeds [rad/s] of (v, omega)."""
    @property
    def ts(self) -> float:
        """The scenario's Ts [s]."""
    @property
    def feedforward(self) -> bool:
        """follower.feedforward: step needs u_leader."""

def advance_unicycles(
    poses: npt.NDArray[np.float64], inputs: npt.NDArray[np.float64], ts: float, substeps: int = 1
) -> npt.NDArray[np.float64]:
    """lfsmc's kinematic plant over one sample: (n, 3) poses with (n, 2) inputs held -> (n, 3)."""

def record_metrics(
    scenario: Scenario, table: npt.NDArray[np.float64], completed: bool
) -> dict[str, float | int | bool]:
    """The core's metrics of an (N, ROW) record made outside lfsmc's loop."""
