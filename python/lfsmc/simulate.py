"""Run one scenario: :func:`simulate` and its :class:`SimulationResult`.

The closed loop runs in the Rust core (``lfsmc._lfsmc``) with the GIL released; this
module only converts and keeps the result together with the scenario that made it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _lfsmc
from .errors import ScenarioError
from .scenario import MAX_RECORD_SAMPLES, Scenario

#: The record's arrays, in order: one row per sample k (see the README's file formats).
RECORD_FIELDS: tuple[str, ...] = tuple(name for name, _, _ in _lfsmc.RECORD_FIELDS)

#: Every metric's name, in the order of the sweep table's columns.
METRIC_NAMES: tuple[str, ...] = tuple(_lfsmc.METRIC_NAMES)

#: Every robot's metrics (those of its role: :func:`robot_metric_names`), docs/metrics.md.
ROBOT_METRIC_NAMES: tuple[str, ...] = tuple(_lfsmc.ROBOT_METRIC_NAMES)

#: The arrays of :class:`FormationRecord` that hold a value per sample and robot.
ROBOT_RECORD_FIELDS: tuple[str, ...] = tuple(name for name, _, _ in _lfsmc.ROBOT_RECORD_FIELDS)

_NPZ_FORMAT = "lfsmc-run-1"


@dataclass(frozen=True)
class FormationRecord:
    """Every robot of a run, for any number R of robots (the pair too), in the scenario's
    order (the pair: the leader, then the follower).

    ``names`` (R,); ``leader_index`` (R,) the index of each robot's leader, -1 for the root;
    ``depth`` (R,) hops from the root; ``poses`` (N, R, 3) axle midpoints x [m], y [m],
    theta [rad]; ``fronts`` (N, R, 2) front points [m]; ``u`` (N, R, 2) inputs (v [m/s],
    omega [rad/s]); ``d`` [m], ``alpha`` [rad] (N, R) to its leader, NaN for the root;
    ``e_eta`` (N, R, 2) (d - d*, wrap(alpha - alpha*)), NaN for the root; ``det_b`` (N, R),
    NaN for the root; ``reference`` (N, 2) chi*(t_k) [m]; ``t`` (N,) [s].
    """

    names: tuple[str, ...]
    leader_index: np.ndarray
    depth: np.ndarray
    t: np.ndarray
    reference: np.ndarray
    poses: np.ndarray
    fronts: np.ndarray
    u: np.ndarray
    d: np.ndarray
    alpha: np.ndarray
    e_eta: np.ndarray
    det_b: np.ndarray

    @property
    def followers(self) -> list[int]:
        """The indices of the robots that have a leader."""
        return [i for i, p in enumerate(self.leader_index) if p >= 0]

    def index(self, name: str) -> int:
        """The index of robot ``name``."""
        return self.names.index(name)


def _pair_arrays(a: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A pair's (N, 2, k) robot arrays, built from its record's columns."""
    nan = np.full_like(a["d"], np.nan)
    return {
        "poses": np.stack([a["leader"], a["follower"]], axis=1),
        "fronts": np.stack([a["leader_front"], a["follower_front"]], axis=1),
        "u": np.stack([a["u_leader"], a["u_follower"]], axis=1),
        "d": np.stack([nan, a["d"]], axis=1),
        "alpha": np.stack([nan, a["alpha"]], axis=1),
        "e_eta": np.stack([np.full_like(a["e_eta"], np.nan), a["e_eta"]], axis=1),
        "det_b": np.stack([nan, a["det_b"]], axis=1),
    }


def _split_robots(table: np.ndarray) -> dict[str, np.ndarray]:
    """The core's (N, R, ROBOT_ROW) formation record as named (N, R[, k]) views."""
    arrays = {}
    for name, offset, width in _lfsmc.ROBOT_RECORD_FIELDS:
        arrays[name] = table[:, :, offset] if width == 1 else table[:, :, offset : offset + width]
    return arrays


def robot_metric_names(root: bool) -> tuple[str, ...]:
    """The metrics a robot of this role has: the root's tracking error, a follower's (d,
    alpha) errors, both's inputs."""
    return tuple(_lfsmc.ROOT_METRIC_NAMES if root else _lfsmc.FOLLOWER_METRIC_NAMES)


@dataclass(frozen=True)
class SimulationResult:
    """One simulated run: the scenario, every recorded array, the metrics, how it ended.

    Arrays have one row per sample k (t_k = k ts): ``t`` [s] (N); ``leader``, ``follower``
    (N, 3) axle-midpoint poses x [m], y [m], theta [rad] (unwrapped); ``reference``,
    ``leader_front``, ``follower_front`` (N, 2) [m]; ``d`` [m], ``alpha`` [rad] (N);
    ``e_leader`` [m], ``e_eta`` [m, rad] (N, 2); ``u_leader``, ``u_follower`` (N, 2) held
    inputs (v [m/s], omega [rad/s]) over [t_k, t_k+1); ``sigma_*``, ``nu_*`` (N, 2) the
    controllers' sliding variables and nu_k; ``det_b`` (N); ``singular`` (N, bool) where the
    singularity policy acted; ``measured_leader``, ``measured_follower`` (N, 3) the poses the
    controllers saw (the true ones with exact sensing). Access them as attributes
    (``result.d``) or ``result["d"]``.
    """

    scenario: Scenario
    arrays: dict[str, np.ndarray] = field(repr=False)
    _metrics: dict[str, Any] = field(repr=False)
    #: ``None`` for a run that completed, else ``(kind, message)``: kind is "coincident"
    #: (the front points met) or "non-finite".
    stop: tuple[str, str] | None = None
    #: the build that computed it (``lfsmc._lfsmc.BUILD``: version and numerics revision,
    #: docs/determinism.md); "" for a file written before builds were recorded
    build: str = _lfsmc.BUILD
    #: the robots' names, leader indices and depths, their arrays (``robots.poses``, ...)
    #: and metrics (``robot_metrics``): see :attr:`robots` and :meth:`robot_metrics`
    _formation: dict[str, Any] = field(default_factory=dict, repr=False)

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = object.__getattribute__(self, "arrays")
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"{type(self).__name__!r} has no attribute {name!r}")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    @property
    def completed(self) -> bool:
        """True when every sample of the scenario was run."""
        return self.stop is None

    def metrics(self) -> dict[str, Any]:
        """The run's metrics (a copy); names, units and criteria in docs/metrics.md. For a
        formation the follower metrics are the worst follower's (:meth:`robot_metrics` has
        each robot's)."""
        return dict(self._metrics)

    def robot_metrics(self) -> dict[str, dict[str, Any]]:
        """Every robot's metrics by name (copies): the root's tracking error, each follower's
        errors to its own leader (``amplification``: its max tail |e_d| over its leader's),
        each robot's inputs."""
        f = self._formation
        return {name: dict(m) for name, m in zip(f["names"], f["robot_metrics"])}

    @property
    def robots(self) -> FormationRecord:
        """Every robot's arrays, for any number of robots (:class:`FormationRecord`)."""
        f = self._formation
        a = self.arrays
        robot_arrays = {n: a[f"robots.{n}"] for n in ROBOT_RECORD_FIELDS} if "robots.poses" in a else _pair_arrays(a)
        return FormationRecord(
            names=tuple(f["names"]),
            leader_index=np.asarray(f["leader_index"], dtype=np.int64),
            depth=np.asarray(f["depth"], dtype=np.int64),
            t=a["t"],
            reference=a["reference"],
            **robot_arrays,
        )

    def save(self, path: str | os.PathLike) -> None:
        """Writes the run to ``.npz``: every array, plus ``scenario_toml``, ``metrics_json``,
        ``stop_json`` and ``build`` as text, so :meth:`load` gives the same result back."""
        # through a file object, so numpy writes exactly `path` (it appends .npz to names)
        with open(path, "wb") as file:
            self._write_npz(file)

    def _write_npz(self, file: Any) -> None:
        np.savez_compressed(
            file,
            format=np.array(_NPZ_FORMAT),
            scenario_toml=np.array(self.scenario.to_toml()),
            # Python's JSON extension keeps inf (never settled) apart from NaN (undefined)
            metrics_json=np.array(json.dumps(self._metrics, allow_nan=True)),
            stop_json=np.array(json.dumps(self.stop)),
            build=np.array(self.build),
            robot_metrics_json=np.array(json.dumps(self._formation.get("robot_metrics", []), allow_nan=True)),
            **self.arrays,
            **self._robot_file_arrays(),
        )

    def _robot_file_arrays(self) -> dict[str, np.ndarray]:
        """The formation's arrays as the file holds them: ``robots.names`` (R,),
        ``robots.leader_index``, ``robots.depth``, ``robots.poses`` (N, R, 3), ... (for the
        pair too, beside its row's arrays)."""
        r = self.robots
        arrays = {n: getattr(r, n) for n in ROBOT_RECORD_FIELDS}
        arrays |= {"names": np.array(r.names), "leader_index": r.leader_index, "depth": r.depth}
        return {f"robots.{n}": v for n, v in arrays.items()}

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Reads a run written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as npz:
                if "format" not in npz.files or str(npz["format"]) != _NPZ_FORMAT:
                    raise ScenarioError(f"{os.fspath(path)}: not an lfsmc run file")
                arrays = {name: npz[name] for name in RECORD_FIELDS}
                scenario = Scenario.from_toml_string(str(npz["scenario_toml"]), source=os.fspath(path))
                metrics = _from_json_safe(json.loads(str(npz["metrics_json"])))
                stop = json.loads(str(npz["stop_json"]))
                build = str(npz["build"]) if "build" in npz.files else ""
                formation = _formation_of_file(npz, scenario, arrays)
        except (OSError, ValueError, KeyError) as exc:
            if isinstance(exc, ScenarioError):
                raise
            raise ScenarioError(f"{os.fspath(path)}: cannot read the run file ({exc})") from None
        return cls(scenario, arrays, metrics, tuple(stop) if stop else None, build, formation)


def _formation_of_file(npz: Any, scenario: Scenario, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """The formation's facts of a run file; a formation's arrays go into ``arrays``. Files
    written before formations have none: a pair's come from its row."""
    if "robots.names" not in npz.files:
        return _pair_formation()
    if scenario.robots:
        arrays |= {f"robots.{n}": npz[f"robots.{n}"] for n in ROBOT_RECORD_FIELDS}
    return {
        "names": [str(n) for n in npz["robots.names"]],
        "leader_index": npz["robots.leader_index"].tolist(),
        "depth": npz["robots.depth"].tolist(),
        "robot_metrics": [_from_json_safe(m) for m in json.loads(str(npz["robot_metrics_json"]))],
    }


def _pair_formation() -> dict[str, Any]:
    """The pair's formation facts (for files written before formations; no robot metrics)."""
    return {"names": ["leader", "follower"], "leader_index": [-1, 0], "depth": [0, 1], "robot_metrics": [{}, {}]}


def _from_json_safe(metrics: dict[str, Any]) -> dict[str, Any]:
    """Files of lfsmc 0.1 wrote a settling time of +inf as null."""
    return {k: (float("inf") if v is None else v) for k, v in metrics.items()}


def simulate(scenario: Scenario | str | os.PathLike | None = None) -> SimulationResult:
    """Simulates one scenario with its full record.

    Parameters
    ----------
    scenario : Scenario, or path to a scenario TOML file, optional
        The run; ``None`` is :meth:`Scenario.paper`.

    Returns
    -------
    SimulationResult
        A run that met coincident front points or a non-finite value stops there: its
        ``stop`` says why and its arrays hold every sample before it.

    Raises
    ------
    ScenarioError
        For an invalid scenario, or one whose record would exceed
        ``MAX_RECORD_SAMPLES`` samples (use :func:`lfsmc.sweep` for metrics only).
    """
    if scenario is None:
        scenario = Scenario.paper()
    elif not isinstance(scenario, Scenario):
        scenario = Scenario.from_toml(scenario)
    n = scenario.n_samples()
    if n > MAX_RECORD_SAMPLES:
        raise ScenarioError(
            f"sim.t_final: a full record of {n} samples would not fit in memory "
            f"(at most {MAX_RECORD_SAMPLES}); sweeps compute metrics only"
        )
    table, metrics, stop, formation = _lfsmc.simulate(scenario.to_json())
    arrays = _split_record(table)
    robots = formation.pop("robots")
    if robots is not None:
        arrays |= {f"robots.{n}": v for n, v in _split_robots(robots).items()}
    return SimulationResult(scenario, arrays, metrics, stop, _formation=formation)


def _split_record(table: np.ndarray) -> dict[str, np.ndarray]:
    """The core's (N, ROW) record as named arrays: views of its columns (no copies)."""
    arrays = {}
    for name, offset, width in _lfsmc.RECORD_FIELDS:
        arrays[name] = table[:, offset] if width == 1 else table[:, offset : offset + width]
    arrays["singular"] = arrays["singular"].astype(bool)
    return arrays


def run_metrics(scenario: Scenario) -> tuple[dict[str, Any], tuple[str, str] | None]:
    """Runs a scenario to its metrics only (no record, constant memory, up to 1e9 samples).

    Returns ``(metrics, stop)`` as :func:`simulate`'s result has them.
    """
    metrics, stop, _ = _lfsmc.run_metrics(scenario.to_json())
    return metrics, stop
