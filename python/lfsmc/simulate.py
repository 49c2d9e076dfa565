"""Run one scenario: :func:`simulate` and its :class:`SimulationResult`.

The closed loop runs in the Rust core (``lfsmc._lfsmc``) with the GIL released; this
module only converts and keeps the result together with the scenario that made it.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _json, _lfsmc
from ._files import atomic_write, open_regular, show_path
from .errors import ScenarioError
from .scenario import MAX_RECORD_SAMPLES, MAX_ROBOTS, Scenario

#: The record's arrays, in order: one row per sample k (see the README's file formats).
RECORD_FIELDS: tuple[str, ...] = tuple(name for name, _, _ in _lfsmc.RECORD_FIELDS)

#: Every metric's name, in the order of the sweep table's columns.
METRIC_NAMES: tuple[str, ...] = tuple(_lfsmc.METRIC_NAMES)

#: Every robot's metrics (those of its role: :func:`robot_metric_names`), docs/metrics.md.
ROBOT_METRIC_NAMES: tuple[str, ...] = tuple(_lfsmc.ROBOT_METRIC_NAMES)

#: The arrays of :class:`FormationRecord` that hold a value per sample and robot.
ROBOT_RECORD_FIELDS: tuple[str, ...] = tuple(name for name, _, _ in _lfsmc.ROBOT_RECORD_FIELDS)

_NPZ_FORMAT = "lfsmc-run-1"

#: The record's flags (bool arrays; the core records them as 0.0 / 1.0).
_FLAGS = ("singular", "safety_active", "safety_infeasible", "link_received", "measurement_valid")

#: Arrays a run file written before the safety filter lacks: there it never acted (False).
_SINCE_SAFETY = ("safety_active", "safety_infeasible")

#: Arrays a run file written before ``[link]`` lacks: its links were ideal, so they are
#: rebuilt from the leader's input and each follower's ``feedforward`` (:func:`_ideal_links`).
_SINCE_LINK = ("u_leader_received", "link_received")
_ROBOT_SINCE_LINK = ("u_received", "link_received")

#: Arrays a run file written before ``[sensor]`` lacks: its laws took (d, alpha) from the
#: measured poses at every sample, which it did not record (NaN; every sample valid).
_SINCE_SENSOR = ("measured_d", "measured_alpha", "measurement_valid")


def _before_sensor(arrays: dict[str, np.ndarray], shape: tuple[int, ...], prefix: str = "") -> None:
    """Fills in the arrays of :data:`_SINCE_SENSOR` of a file written before ``[sensor]``,
    which lacks all three (``prefix``: ``"robots."`` for a formation's); one that lacks some
    of them only is damaged."""
    missing = [key for key in _SINCE_SENSOR if f"{prefix}{key}" not in arrays]
    if missing and len(missing) < len(_SINCE_SENSOR):
        raise _BadRun(f"{prefix}{missing[0]}: missing")
    arrays.setdefault(f"{prefix}measured_d", np.full(shape, np.nan))
    arrays.setdefault(f"{prefix}measured_alpha", np.full(shape, np.nan))
    arrays.setdefault(f"{prefix}measurement_valid", np.ones(shape, dtype=bool))


@dataclass(frozen=True)
class FormationRecord:
    """Every robot of a run, for any number R of robots (the pair too), in the scenario's
    order (the pair: the leader, then the follower).

    ``names`` (R,); ``leader_index`` (R,) the index of each robot's leader, -1 for the root;
    ``depth`` (R,) hops from the root; ``poses`` (N, R, 3) axle midpoints x [m], y [m],
    theta [rad]; ``fronts`` (N, R, 2) front points [m]; ``u`` (N, R, 2) inputs (v [m/s],
    omega [rad/s]); ``d`` [m], ``alpha`` [rad] (N, R) to its leader, NaN for the root;
    ``e_eta`` (N, R, 2) (d - d*, wrap(alpha - alpha*)), NaN for the root; ``det_b`` (N, R),
    NaN for the root; ``safety_active``, ``safety_infeasible`` (N, R) bool: where the robot's
    safety filter changed its command, and where it found no safe one and braked
    (docs/safety.md); ``u_received`` (N, R, 2) its leader's input (v [m/s], omega [rad/s])
    as its feed-forward used it (through ``[link]``: received, held or extrapolated; zero
    for the root and without feed-forward); ``link_received`` (N, R) bool: where a message
    of its leader arrived; ``measured_d`` [m], ``measured_alpha`` [rad] (N, R): the (d,
    alpha) its law used (from the measured poses, or its onboard sensor's, held between
    measurements: ``[sensor]``), NaN for the root; ``measurement_valid`` (N, R) bool: where
    a new measurement reached its law (every sample with motion capture); ``reference``
    (N, 2) chi*(t_k) [m]; ``t`` (N,) [s].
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
    safety_active: np.ndarray
    safety_infeasible: np.ndarray
    u_received: np.ndarray
    link_received: np.ndarray
    measured_d: np.ndarray
    measured_alpha: np.ndarray
    measurement_valid: np.ndarray

    @property
    def followers(self) -> list[int]:
        """The indices of the robots that have a leader."""
        return [i for i, p in enumerate(self.leader_index) if p >= 0]

    def index(self, name: str) -> int:
        """The index of robot ``name``.

        Parameters
        ----------
        name : str
            A robot's name (the pair's: ``"leader"``, ``"follower"``).

        Returns
        -------
        int
            Its position in :attr:`names`, the second axis of the (N, R, ...) arrays.

        Raises
        ------
        ValueError
            No robot has that name.
        """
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
        "safety_active": a["safety_active"],
        "safety_infeasible": a["safety_infeasible"],
        "u_received": np.stack([np.zeros_like(a["u_leader_received"]), a["u_leader_received"]], axis=1),
        "link_received": np.stack([np.zeros_like(a["link_received"]), a["link_received"]], axis=1),
        "measured_d": np.stack([nan, a["measured_d"]], axis=1),
        "measured_alpha": np.stack([nan, a["measured_alpha"]], axis=1),
        "measurement_valid": np.stack([np.ones_like(a["measurement_valid"]), a["measurement_valid"]], axis=1),
    }


def _split_robots(table: np.ndarray) -> dict[str, np.ndarray]:
    """The core's (N, R, ROBOT_ROW) formation record as named (N, R[, k]) views."""
    arrays = {}
    for name, offset, width in _lfsmc.ROBOT_RECORD_FIELDS:
        arrays[name] = table[:, :, offset] if width == 1 else table[:, :, offset : offset + width]
    for name in (*_SINCE_SAFETY, "link_received", "measurement_valid"):
        arrays[name] = arrays[name].astype(bool)
    return arrays


def robot_metric_names(root: bool) -> tuple[str, ...]:
    """The metrics a robot of this role has: the root's tracking error, a follower's (d,
    alpha) errors, both's inputs.

    Parameters
    ----------
    root : bool
        The robot is the root (it tracks chi*(t)), else a follower.

    Returns
    -------
    tuple of str
        The metric names (docs/metrics.md), the core's order.
    """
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
    singularity policy acted; ``u_leader_received`` (N, 2) the leader's input as the
    follower's feed-forward used it (through ``[link]``; zero without feed-forward) and
    ``link_received`` (N, bool) where a message of it arrived (docs/model.md, "Latency and
    links"); ``measured_d`` [m], ``measured_alpha`` [rad] (N) the follower's (d, alpha) as
    its law used them and ``measurement_valid`` (N, bool) where a new measurement reached it
    (``[sensor]``: every sample with motion capture). Access them as attributes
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

    def __post_init__(self) -> None:
        if not self._formation:  # made by hand: the robots of its scenario, no robot metrics
            object.__setattr__(self, "_formation", _tree_of(self.scenario))

    def __getattr__(self, name: str) -> np.ndarray:
        arrays: dict[str, np.ndarray] = object.__getattribute__(self, "arrays")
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
        each robot's).

        Returns
        -------
        dict
            Metric name to value (float, int or bool) of every name of :data:`METRIC_NAMES`;
            NaN where undefined (an empty tail window), +inf for a settling time never reached.
        """
        return dict(self._metrics)

    def robot_metrics(self) -> dict[str, dict[str, Any]]:
        """Every robot's metrics by name (copies): the root's tracking error, each follower's
        errors to its own leader (``amplification``: its max tail |e_d| over its leader's),
        each robot's inputs.

        Returns
        -------
        dict
            Robot name to its metrics (:func:`robot_metric_names` of its role), in the
            scenario's order; empty dicts for a result made by hand or read from a file
            written before formations.
        """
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

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the run to ``.npz``: every array, plus ``scenario_toml``, ``metrics_json``,
        ``stop_json`` and ``build`` as text, so :meth:`load` gives the same result back.

        The file is written aside and renamed into place: a failure (a full disk, Ctrl-C)
        leaves the previous file at ``path`` as it was and raises FileError naming it.

        Parameters
        ----------
        path : path
            The file, written as given (no ``.npz`` appended).

        Raises
        ------
        FileError
            The file cannot be written (the message names it and the reason).
        """
        # through a file object, so numpy writes exactly `path` (it appends .npz to names)
        with atomic_write(path) as file:
            self._write_npz(file)

    def _write_npz(self, file: Any) -> None:
        np.savez_compressed(
            file,
            format=np.array(_NPZ_FORMAT),
            scenario_toml=np.array(self.scenario.to_toml()),
            metrics_json=np.array(json.dumps(_json_safe(self._metrics))),
            stop_json=np.array(json.dumps(self.stop)),
            build=np.array(self.build),
            robot_metrics_json=np.array(json.dumps([_json_safe(m) for m in self._formation["robot_metrics"]])),
            # numpy's default, named: no array's name can then be taken for it (numpy's stub)
            allow_pickle=True,
            # a formation's record holds its robots.* arrays already: one copy of each
            **(self.arrays | self._robot_file_arrays()),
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
    def load(cls, path: str | os.PathLike[str]) -> SimulationResult:
        """Reads a run written by :meth:`save`.

        Parameters
        ----------
        path : path
            The run file (``.npz``); a file written before the safety filter or formations
            reads with those arrays filled in (never active; the pair's robots).

        Returns
        -------
        SimulationResult
            The run as it was saved: its scenario, arrays, metrics, ``stop`` and ``build``.

        Raises
        ------
        ScenarioError
            One line naming the file and what is wrong: not a run file (empty, truncated,
            corrupt, another format), an array missing or of the wrong type or shape, a
            record that disagrees with its scenario (its length, its times) or its metrics.
        """
        name = show_path(path)
        try:
            with open_regular(path) as fh:  # a FIFO or a device: refused, never waited on
                _check_headers(fh)
                fh.seek(0)
                with np.load(fh, allow_pickle=False) as npz:
                    arrays, texts, formation = _read_npz(npz)
        except _BadRun as exc:
            raise ScenarioError(f"{name}: {exc}") from None
        except FileNotFoundError:
            raise ScenarioError(f"{name}: no such file") from None
        except Exception as exc:
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise ScenarioError(f"{name}: cannot read the run file ({reason[:200]})") from None
        scenario_toml, metrics_json, stop_json, build = texts
        try:
            scenario = Scenario.from_toml_string(scenario_toml, source="scenario_toml")
        except ScenarioError as exc:
            raise ScenarioError(f"{name}: {exc}") from None
        _ideal_links(arrays, formation, scenario)
        try:
            metrics = _read_metrics(metrics_json)
            stop = _read_stop(stop_json)
            _check_record(arrays, scenario, metrics, stop)
            formation = _check_formation(formation, scenario, len(arrays["t"]))
        except _BadRun as exc:
            raise ScenarioError(f"{name}: {exc}") from None
        arrays |= formation.pop("arrays")
        return cls(scenario, arrays, metrics, stop, build, formation)


def _read_npz(npz: Any) -> tuple[dict[str, np.ndarray], tuple[str, str, str, str], dict[str, Any]]:
    """A run file's record arrays, its texts (scenario, metrics, stop, build) and its
    robots, read after :func:`_check_headers` has bounded every entry."""
    files = set(npz.files)
    if "format" not in files or _text(npz, "format") != _NPZ_FORMAT:
        raise _BadRun(f"not an lfsmc run file (no format {_NPZ_FORMAT})")
    for key in (*RECORD_FIELDS, "scenario_toml", "metrics_json", "stop_json"):
        if key not in files and key not in (*_SINCE_SAFETY, *_SINCE_LINK, *_SINCE_SENSOR):
            raise _BadRun(f"{key}: missing")
    arrays = {key: npz[key] for key in RECORD_FIELDS if key in files}
    for key in _SINCE_SAFETY:
        arrays.setdefault(key, np.zeros((len(arrays["t"]), 2), dtype=bool))
    _before_sensor(arrays, (len(arrays["t"]),))
    texts = (
        _text(npz, "scenario_toml"),
        _text(npz, "metrics_json"),
        _text(npz, "stop_json"),
        _text(npz, "build") if "build" in files else "",
    )
    return arrays, texts, _read_formation(npz, files)


class _BadRun(Exception):
    """A rule a run file breaks (the message, without the file's name)."""


#: The widths of the record's arrays (1: one value a sample, shape (N,)).
_WIDTHS: dict[str, int] = {name: width for name, _, width in _lfsmc.RECORD_FIELDS}

#: The widths of a formation's ``robots.*`` arrays (1: shape (N, R)).
_ROBOT_WIDTHS: dict[str, int] = {name: width for name, _, width in _lfsmc.ROBOT_RECORD_FIELDS}

#: The tree of a run file's robots: ``robots.names``, ``robots.leader_index``, ``robots.depth``.
_TREE_FIELDS = ("names", "leader_index", "depth")

#: How a saved run can have stopped early (the kinds of SimulationResult.stop).
_STOP_KINDS = ("coincident", "non-finite", "error")

#: How metrics_json writes the values JSON has no number for (+inf: null, as before).
_NON_FINITE = {"nan": math.nan, "-inf": -math.inf, "inf": math.inf}


#: The text entries of a run file (0-d unicode arrays).
_TEXTS = ("format", "scenario_toml", "metrics_json", "stop_json", "build", "robot_metrics_json")

#: The most characters a text entry may hold (a 1,024-robot scenario is about 200,000).
MAX_TEXT_CHARS = 1 << 24

#: The most characters of a robot's name in ``robots.names``.
MAX_NAME_CHARS = 1024

#: The record's values per sample, and per sample and robot of a formation (the core's
#: bound on a record, MAX_RECORD_VALUES, is stated in these).
_ROW = sum(width for _, _, width in _lfsmc.RECORD_FIELDS)
_ROBOT_ROW = sum(width for _, _, width in _lfsmc.ROBOT_RECORD_FIELDS)


def _array_header(archive: zipfile.ZipFile, member: str) -> tuple[tuple[int, ...], np.dtype]:
    """An .npy member's shape and type from its header (nothing after it is read)."""
    with archive.open(member) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
    return tuple(shape), dtype


def _check_headers(file: Any) -> None:
    """Every entry's shape and type from its header, before any entry is read: a forged
    shape (of the record, of a ``robots.*`` array, of a text) must not allocate or loop over
    gigabytes."""
    known = {*RECORD_FIELDS, *_TEXTS, *(f"robots.{k}" for k in (*ROBOT_RECORD_FIELDS, *_TREE_FIELDS))}
    with zipfile.ZipFile(file) as archive:
        headers = {m[:-4]: _array_header(archive, m) for m in archive.namelist() if m[:-4] in known}
    for key, (shape, dtype) in headers.items():
        if key in _WIDTHS:
            _check_array(key, shape, dtype)
        elif key in _TEXTS:
            if shape != () or dtype.kind != "U" or dtype.itemsize // 4 > MAX_TEXT_CHARS:
                raise _BadRun(
                    f"{key}: must be a text of at most {MAX_TEXT_CHARS} characters "
                    f"(got an array of {dtype}, shape {shape})"
                )
        else:
            _check_robot_array(key.removeprefix("robots."), shape, dtype)


def _check_robot_array(key: str, shape: tuple[int, ...], dtype: np.dtype) -> None:
    """A ``robots.*`` entry's header: R <= MAX_ROBOTS robots, the record's N samples, and no
    more values than a record holds (the core's MAX_RECORD_VALUES)."""
    name = f"robots.{key}"
    if key in _TREE_FIELDS:
        kind_ok = dtype.kind == "U" and dtype.itemsize // 4 <= MAX_NAME_CHARS if key == "names" else dtype.kind == "i"
        if not kind_ok or len(shape) != 1 or shape[0] > MAX_ROBOTS:
            what = f"names of at most {MAX_NAME_CHARS} characters" if key == "names" else "integers"
            raise _BadRun(f"{name}: must be (R,) {what}, R <= {MAX_ROBOTS} (got {dtype}, shape {shape})")
        return
    width = _ROBOT_WIDTHS[key]
    expected = np.dtype(bool) if key in _FLAGS else np.dtype(np.float64)
    want = 2 if width == 1 else 3
    if dtype != expected or len(shape) != want or (width > 1 and shape[2] != width):
        form = "(N, R)" if width == 1 else f"(N, R, {width})"
        raise _BadRun(f"{name}: must be a {expected} array of shape {form} (got {dtype}, shape {shape})")
    n, r = shape[0], shape[1]
    if r > MAX_ROBOTS or n > MAX_RECORD_SAMPLES or n * (_ROW + r * _ROBOT_ROW) > _lfsmc.MAX_RECORD_VALUES:
        raise _BadRun(
            f"{name}: {n} samples of {r} robots, more than a record holds "
            f"({_lfsmc.MAX_RECORD_VALUES} values, at most {MAX_ROBOTS} robots)"
        )


def _check_array(key: str, shape: tuple[int, ...], dtype: np.dtype) -> None:
    width = _WIDTHS[key]
    expected = np.dtype(bool) if key in _FLAGS else np.dtype(np.float64)
    if dtype != expected:
        raise _BadRun(f"{key}: must hold {expected} values (got {dtype})")
    want = "(N,)" if width == 1 else f"(N, {width})"
    if len(shape) != (1 if width == 1 else 2) or (width > 1 and shape[1] != width):
        raise _BadRun(f"{key}: must have shape {want} (got {tuple(shape)})")
    if shape[0] > MAX_RECORD_SAMPLES:
        raise _BadRun(f"{key}: {shape[0]} samples, more than a record holds ({MAX_RECORD_SAMPLES})")


def _text(npz: Any, key: str) -> str:
    """A text entry of the file (a 0-d unicode array)."""
    value = npz[key]
    if value.shape != () or value.dtype.kind != "U":
        raise _BadRun(f"{key}: must be a text (got an array of {value.dtype}, shape {value.shape})")
    return str(value)


def _read_metrics(text: str) -> dict[str, Any]:
    try:
        raw = _json.loads(text)
    except ValueError as exc:
        raise _BadRun(f"metrics_json: not JSON ({exc})") from None
    if not isinstance(raw, dict):
        raise _BadRun("metrics_json: must be a JSON object of the metrics")
    for key in ("samples", "converged"):
        if key not in raw:
            raise _BadRun(f"metrics_json: {key}: missing")
    return _metric_values(raw, METRIC_NAMES, "metrics_json")


def _metric_values(raw: dict[str, Any], names: tuple[str, ...], where: str) -> dict[str, Any]:
    """A JSON object of metrics checked (every key one of ``names``, flags true or false,
    the rest numbers, null or "nan", "inf", "-inf") and read back (:func:`_from_json_safe`)."""
    for key, value in raw.items():
        if key not in names:
            raise _BadRun(f"{where}: {str(key)[:40]!r}: not a metric")
        if key in ("converged", "collision"):
            if not isinstance(value, bool):
                raise _BadRun(f"{where}: {key} must be true or false (got {str(value)[:40]})")
        elif isinstance(value, str):
            if value not in _NON_FINITE:
                raise _BadRun(f"{where}: {key} must be a number (got {value[:40]!r})")
        elif value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise _BadRun(f"{where}: {key} must be a number (got {str(value)[:40]})")
    return _from_json_safe(raw)


def _read_stop(text: str) -> tuple[str, str] | None:
    try:
        stop = _json.loads(text)
    except ValueError as exc:
        raise _BadRun(f"stop_json: not JSON ({exc})") from None
    if stop is None:
        return None
    if not (isinstance(stop, list) and len(stop) == 2 and all(isinstance(v, str) for v in stop)):
        raise _BadRun("stop_json: must be null or [kind, message]")
    if stop[0] not in _STOP_KINDS:
        raise _BadRun(f"stop_json: the kind must be one of {', '.join(_STOP_KINDS)} (got {stop[0][:40]!r})")
    return (stop[0], stop[1])


def _check_record(
    arrays: dict[str, np.ndarray], scenario: Scenario, metrics: dict[str, Any], stop: tuple[str, str] | None
) -> None:
    """The arrays agree with each other, with the scenario and with the metrics."""
    n = len(arrays["t"])
    for key, value in arrays.items():
        _check_array(key, value.shape, value.dtype)
        if len(value) != n:
            raise _BadRun(f"{key}: {len(value)} samples, but t has {n}")
    full = scenario.n_samples()
    if stop is None and n != full:
        raise _BadRun(f"t: {n} samples, but the scenario's run has {full} and stop_json says it completed")
    if stop is not None and n >= full:
        raise _BadRun(f"t: {n} samples, but a run that stopped early has fewer than its scenario's {full}")
    if not np.array_equal(arrays["t"], np.arange(n, dtype=np.float64) * scenario.sim.ts):
        raise _BadRun(f"t: must be k * sim.ts for k = 0 .. {n - 1}")
    if "samples" in metrics and metrics["samples"] != n:
        raise _BadRun(f"metrics_json: samples = {metrics['samples']}, but the record has {n}")


def _read_formation(npz: Any, files: set[str]) -> dict[str, Any]:
    """A run file's robots: names, leader indices, depths, metrics and a formation's arrays
    (files written before formations have none: the pair's come from its row)."""
    if "robots.names" not in files:
        return {}
    out: dict[str, Any] = {k: npz[f"robots.{k}"] for k in ("names", "leader_index", "depth")}
    if "robot_metrics_json" in files:
        out["robot_metrics"] = _text(npz, "robot_metrics_json")
    out["arrays"] = {f"robots.{k}": npz[f"robots.{k}"] for k in ROBOT_RECORD_FIELDS if f"robots.{k}" in files}
    if "robots.poses" in out["arrays"]:
        shape = out["arrays"]["robots.poses"].shape[:2]
        for key in _SINCE_SAFETY:
            out["arrays"].setdefault(f"robots.{key}", np.zeros(shape, dtype=bool))
        _before_sensor(out["arrays"], shape, "robots.")
    return out


def _ideal_links(arrays: dict[str, np.ndarray], formation: dict[str, Any], scenario: Scenario) -> None:
    """Fills in what a file written before ``[link]`` lacks, as its ideal links gave it: a
    follower with feed-forward received its leader's input at every sample, one without
    used none (zero, never received). Arrays the file has are left as they are."""
    if any(key not in arrays for key in _SINCE_LINK) and all(k in arrays for k in ("t", "u_leader")):
        fed = bool(scenario.follower.feedforward)
        arrays.setdefault("u_leader_received", arrays["u_leader"] if fed else np.zeros_like(arrays["u_leader"]))
        arrays.setdefault("link_received", np.full(len(arrays["t"]), fed))
    robots = formation.get("arrays", {})
    if "robots.u" not in robots or all(f"robots.{key}" in robots for key in _ROBOT_SINCE_LINK):
        return
    u, index = robots["robots.u"], formation.get("leader_index")
    if not isinstance(index, np.ndarray) or index.ndim != 1 or index.dtype.kind != "i" or u.ndim != 3:
        return  # the formation's own checks name what is wrong
    if u.shape[1] != len(index) or len(scenario.robots) != len(index) or not np.all(index < len(index)):
        return
    leaders = index.tolist()
    received, fresh = np.zeros_like(u), np.zeros(u.shape[:2], dtype=bool)
    for i, (spec, p) in enumerate(zip(scenario.robots, leaders)):
        if p >= 0 and dict(spec.params).get("feedforward", scenario.follower.feedforward):
            received[:, i], fresh[:, i] = u[:, p], True
    robots.setdefault("robots.u_received", received)
    robots.setdefault("robots.link_received", fresh)


def _tree_of(scenario: Scenario) -> dict[str, Any]:
    """The names, leader indices and depths of a scenario's robots (no metrics)."""
    if not scenario.robots:
        return {"names": ["leader", "follower"], "leader_index": [-1, 0], "depth": [0, 1], "robot_metrics": [{}, {}]}
    names = [r.name for r in scenario.robots]
    index = {name: i for i, name in enumerate(names)}
    # -1 for the root (RobotSpec.root: no leader)
    leaders = [-1 if r.leader is None else index[r.leader] for r in scenario.robots]
    return {
        "names": names,
        "leader_index": leaders,
        "depth": tree_depths(leaders),
        "robot_metrics": [{} for _ in names],
    }


def tree_depths(leaders: list[int]) -> list[int]:
    """Every robot's hops from the root, from each one's leader index (-1 for the root),
    walked without recursion (a 1,024-robot column is 1,023 deep).

    Parameters
    ----------
    leaders : list of int
        Robot i's leader's index, -1 for the root (a tree: the scenario checked it).

    Returns
    -------
    list of int
        Each robot's depth: 0 for the root, its leader's depth + 1 for a follower.
    """
    depths = [-1] * len(leaders)
    for i in range(len(leaders)):
        chain: list[int] = []
        j = i
        while depths[j] < 0 and leaders[j] >= 0 and len(chain) <= len(leaders):
            chain.append(j)
            j = leaders[j]
        base = depths[j] if depths[j] >= 0 else 0  # j: the root, or a robot already walked
        depths[j] = base
        for hop, k in enumerate(reversed(chain), 1):
            depths[k] = base + hop
    return depths


def _check_formation(raw: dict[str, Any], scenario: Scenario, n: int) -> dict[str, Any]:
    """The robots of a run file, checked against its scenario (names, tree, array shapes)."""
    plan = _tree_of(scenario)
    if not raw:  # a file written before formations
        return {**plan, "arrays": {}}
    names = [str(x) for x in raw["names"].tolist()] if raw["names"].ndim == 1 else None
    if names is None or names != plan["names"] or raw["leader_index"].tolist() != plan["leader_index"]:
        raise _BadRun("robots.names, robots.leader_index: must be the scenario's robots")
    arrays = raw["arrays"] if scenario.robots else {}
    widths = {name: width for name, _, width in _lfsmc.ROBOT_RECORD_FIELDS}
    for key, width in widths.items():
        value = arrays.get(f"robots.{key}")
        if not scenario.robots:
            continue
        want = (n, len(names)) + ((width,) if width > 1 else ())
        dtype = np.dtype(bool) if key in _FLAGS else np.dtype(np.float64)
        if value is None or value.shape != want or value.dtype != dtype:
            raise _BadRun(f"robots.{key}: must be a {dtype} array of shape {want}")
    try:
        listed = _json.loads(raw.get("robot_metrics", "[]"))
    except ValueError as exc:
        raise _BadRun(f"robot_metrics_json: not a JSON list of the robots' metrics ({exc})") from None
    if not isinstance(listed, list) or not all(isinstance(m, dict) for m in listed):
        raise _BadRun("robot_metrics_json: must be a JSON list of one object of metrics a robot")
    metrics = [_metric_values(m, ROBOT_METRIC_NAMES, "robot_metrics_json") for m in listed]
    if len(metrics) != len(names):
        metrics = [{} for _ in names]
    return {**plan, "robot_metrics": metrics, "arrays": arrays}


def _json_safe(metrics: dict[str, Any]) -> dict[str, Any]:
    """JSON has no infinity and no NaN: a settling time of +inf (never settled) is written as
    null, a NaN (an empty tail window) as "nan", -inf as "-inf"."""

    def safe(v: Any) -> Any:
        if not isinstance(v, float) or math.isfinite(v):
            return v
        return None if v > 0 else "-inf" if v < 0 else "nan"

    return {k: safe(v) for k, v in metrics.items()}


def _from_json_safe(metrics: dict[str, Any]) -> dict[str, Any]:
    def value(v: Any) -> Any:
        if v is None:
            return math.inf
        return _NON_FINITE[v] if isinstance(v, str) else v

    return _canonical_nan({k: value(v) for k, v in metrics.items()})


def _canonical_nan(metrics: dict[str, Any]) -> dict[str, Any]:
    """Every NaN metric as the one object ``math.nan``: two metrics dicts with NaN at the same
    places compare equal (NaN != NaN, but a dict compares the same object as equal)."""
    return {k: (math.nan if isinstance(v, float) and v != v else v) for k, v in metrics.items()}


def simulate(scenario: Scenario | str | os.PathLike[str] | None = None) -> SimulationResult:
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
    table, metrics, stop, core_formation = _lfsmc.simulate(scenario._core)
    arrays = _split_record(table)
    robots = core_formation["robots"]
    formation: dict[str, Any] = {k: v for k, v in core_formation.items() if k != "robots"}
    if robots is not None:
        arrays |= {f"robots.{n}": v for n, v in _split_robots(robots).items()}
    formation["robot_metrics"] = [_canonical_nan(m) for m in formation["robot_metrics"]]
    return SimulationResult(scenario, arrays, _canonical_nan(metrics), stop, _formation=formation)


def _split_record(table: np.ndarray) -> dict[str, np.ndarray]:
    """The core's (N, ROW) record as named arrays: views of its columns (no copies)."""
    arrays = {}
    for name, offset, width in _lfsmc.RECORD_FIELDS:
        arrays[name] = table[:, offset] if width == 1 else table[:, offset : offset + width]
    for name in _FLAGS:
        arrays[name] = arrays[name].astype(bool)
    return arrays


def run_metrics(scenario: Scenario) -> tuple[dict[str, Any], tuple[str, str] | None]:
    """Runs a scenario to its metrics only (no record, constant memory, up to 1e9 samples).

    Parameters
    ----------
    scenario : Scenario
        The run.

    Returns
    -------
    metrics : dict
        As :meth:`SimulationResult.metrics` has them.
    stop : tuple of (str, str) or None
        As :attr:`SimulationResult.stop`: None for a run that completed, else (kind, message).
    """
    metrics, stop, _ = _lfsmc.run_metrics(scenario._core)
    return _canonical_nan(metrics), stop
