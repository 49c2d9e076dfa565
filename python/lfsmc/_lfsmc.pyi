"""Type stubs of the compiled core ``lfsmc._lfsmc`` (rust/lfsmc-py/src/lib.rs).

Scenarios cross the boundary as JSON with the TOML file's structure (``Scenario.to_json()``).
Poses are (x [m], y [m], theta [rad]); inputs (v [m/s], omega [rad/s]); matrices are 2x2
row-major numpy arrays.
"""

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

__all__ = [
    "BUILD",
    "MAX_RECORD_SAMPLES",
    "METRIC_NAMES",
    "RECORD_FIELDS",
    "__version__",
    "a_l",
    "a_l_inv",
    "a_matrix",
    "b_inverse",
    "b_matrix",
    "damped_b_inverse",
    "det_b",
    "front_point",
    "relative_rate",
    "relative_state",
    "run_batch",
    "run_metrics",
    "set_simd_path",
    "simd_path",
    "simulate",
    "step_lanes",
    "validate",
    "wrap_angle",
]

__version__: str
#: every metric's name, in the order of run_batch's table columns
METRIC_NAMES: list[str]
#: the record's fields: (name, column offset, width) in simulate's (N, ROW) table
RECORD_FIELDS: list[tuple[str, int, int]]
MAX_RECORD_SAMPLES: int
#: what the numbers of this build depend on: version and numerics revision (docs/determinism.md)
BUILD: str

# None for a completed run, else (kind, message): kind "coincident" or "non-finite"
_Stop = tuple[str, str] | None

def validate(scenario_json: str) -> None:
    """Raises ScenarioError naming the first key that breaks a rule."""

def simulate(scenario_json: str) -> tuple[npt.NDArray[np.float64], dict[str, float | int | bool], _Stop]:
    """One run with its full record: ((N, ROW) table, metrics, stop); the GIL is released."""

def run_metrics(scenario_json: str) -> tuple[dict[str, float | int | bool], _Stop]:
    """One run to its metrics only: (metrics, stop)."""

def run_batch(
    base_json: str,
    keys: Sequence[str],
    values: npt.NDArray[np.float64],
    seeds: npt.NDArray[np.uint64],
    threads: int = 0,
) -> tuple[npt.NDArray[np.float64], list[str], list[str], bool]:
    """Runs (runs, keys) values on the base scenario: (metrics table, kinds, messages,
    interrupted). kinds: "" completed, "invalid", "coincident", "non-finite"."""

def simd_path() -> str:
    """The instruction-set path runs take: "avx2" or "baseline" (never changes a result)."""

def set_simd_path(name: str) -> None:
    """Makes later runs take path "avx2" or "baseline"; ScenarioError if the CPU cannot."""

def step_lanes(
    role: str, scenario_jsons: Sequence[str], states: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """One controller step of four runs in lanes and alone: two (4, 13) arrays (see the
    binding's docstring); the property tests compare them bit for bit."""

def front_point(pose_xyt: Sequence[float], l: float) -> npt.NDArray[np.float64]:
    """Eq. (3): (x + l cos theta, y + l sin theta) [m]."""

def relative_state(leader_pose: Sequence[float], follower_pose: Sequence[float], l: float) -> tuple[float, float]:
    """Eqs. (7)-(8): (d [m], alpha [rad]); raises CoincidentFrontPointsError."""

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
