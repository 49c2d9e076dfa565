"""The sweep's table: a chunk's rows from the engine's results (the status and the flags
included), and reading a written table back."""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _lfsmc
from .._files import show_path
from ..errors import ScenarioError
from ..scenario import Scenario
from ..simulate import METRIC_NAMES, ROBOT_METRIC_NAMES, robot_metric_names

if TYPE_CHECKING:  # pragma: no cover - pandas and pyarrow are imported where a table is made
    import pandas as pd
    import pyarrow as pa

    from .engine import ChunkInputs, ChunkResult
    from .spec import SweepSpec

STATUSES = ("converged", "not-converged", "invalid", "coincident", "diverged", "error")
"""The values of the ``status`` column."""

#: Columns besides the swept keys; a zipped axis may not take one of these names.
FIXED_COLUMNS: tuple[str, ...] = (
    "run",
    "seed",
    "d0",
    "alpha0",
    *METRIC_NAMES,
    "status",
    "singular_engaged",
    "front_points_close",
    "saturated",
    "message",
)

_KINDS_TO_STATUS = {"invalid": "invalid", "coincident": "coincident", "non-finite": "diverged"}


class TableBuilder:
    """Each chunk's rows as an Arrow table, built from whole columns (no work per run in
    Python). The schema, with pandas' metadata so that the parts and the output read back
    as :func:`sweep`'s DataFrame (index ``run``), comes once from a one-row pandas frame.

    Called as ``builder(inputs, base, result)`` with a chunk's :class:`ChunkInputs`, its
    group's base scenario (None: the sweep's) and the engine's ``ChunkResult``, it returns
    the ``pyarrow.Table`` of the runs the engine finished (``len(result.kinds)`` of them).

    Parameters
    ----------
    spec : SweepSpec
        The sweep whose table it builds (its swept columns, its base scenario).
    """

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.schema: pa.Schema | None = None

    def __call__(self, inputs: ChunkInputs, base: Scenario | None, result: ChunkResult) -> pa.Table:
        """The rows of the chunk's runs the engine finished (``len(result.kinds)`` of them)."""
        import pyarrow as pa

        columns = _columns(self.spec, inputs, base, result)
        if self.schema is None:
            self.schema = _pandas_schema(columns)
        # from_pandas: NaN is stored as null, as pandas' own conversion does (runs that never
        # started have NaN metrics; other readers of the parquet see them as missing)
        arrays = [v if isinstance(v, pa.Array) else pa.array(v, from_pandas=True) for v in columns.values()]
        # an older pandas may name a string type differently from the arrays built here
        arrays = [a if a.type == f.type else a.cast(f.type) for a, f in zip(arrays, self.schema)]
        return pa.Table.from_arrays(arrays, schema=self.schema)


def _columns(spec: SweepSpec, inputs: ChunkInputs, base: Scenario | None, result: ChunkResult) -> dict[str, Any]:
    """Every column of the table for the chunk's finished runs, in order, ``run`` last (the
    index): numpy arrays, and Arrow arrays for the strings."""
    import pyarrow as pa

    metrics, kinds, messages, robot_metrics = result
    n = len(kinds)
    cols = {k: v[:n] for k, v in inputs.columns.items()}
    ref = base if base is not None else spec.base

    def value(key: str) -> np.ndarray:
        if key in cols:
            return cols[key].astype(np.float64)
        return np.full(n, float(ref.get(key)))

    data: dict[str, Any] = {"seed": inputs.seeds[:n]}
    for c in spec.columns:
        data[c] = cols[c] if c in cols else _constant(inputs.fixed[c], n)  # else fixed by the group
    l = value("robot.l")
    root, first = _first_pair(ref)
    leader, follower = (np.stack([value(f"{who}.pose[{i}]") for i in range(3)], axis=-1) for who in (root, first))
    # the core's relative state, as its loop computes sample 0: d0, alpha0 are each run's d[0], alpha[0]
    data["d0"], data["alpha0"] = _lfsmc.relative_states(leader, follower, l)
    by_metric = np.array(metrics[:n].T, dtype=np.float64, order="C")
    m = dict(zip(METRIC_NAMES, by_metric))
    data.update(m)
    data.update(_robot_columns(ref, robot_metrics[:n]))
    data["status"] = _statuses(kinds, m["converged"])
    data["singular_engaged"] = m["singular_samples"] > 0
    data["front_points_close"] = m["min_d"] < l
    wheel = np.maximum(m["peak_wheel_speed_leader"], m["peak_wheel_speed_follower"])
    data["saturated"] = wheel > value("plant.free_speed")
    data["message"] = pa.array(messages, type=pa.large_string())
    data["run"] = inputs.runs[:n]
    return data


def _first_pair(scenario: Scenario) -> tuple[str, str]:
    """The key prefixes of the poses of d0 and alpha0: the leader and the follower, or a
    formation's root and its first follower in the scenario's order."""
    if not scenario.robots:
        return "leader", "follower"
    root = next(r for r in scenario.robots if r.root)
    first = next(r for r in scenario.robots if not r.root)
    return f"robots.{root.name}", f"robots.{first.name}"


def _robot_columns(scenario: Scenario, robot_metrics: np.ndarray) -> dict[str, np.ndarray]:
    """A formation's per-robot columns ``METRIC.ROBOT``: each robot's metrics of its role,
    robots in the scenario's order (none for the pair: its robots' are the run's)."""
    out: dict[str, np.ndarray] = {}
    for i, robot in enumerate(scenario.robots):
        for name in robot_metric_names(robot.root):
            values = robot_metrics[:, i, ROBOT_METRIC_NAMES.index(name)].astype(np.float64)
            out[f"{name}.{robot.name}"] = values
    return out


def _constant(value: Any, n: int) -> Any:
    """A column of n copies of a group's value (str, bool, int or float)."""
    import pyarrow as pa

    if isinstance(value, str):
        return pa.repeat(pa.scalar(value, type=pa.large_string()), n)
    if isinstance(value, bool):
        return np.full(n, value, dtype=bool)
    return np.full(n, value, dtype=np.int64 if isinstance(value, int) else np.float64)


def _statuses(kinds: list[str], converged: np.ndarray) -> pa.Array:
    """The status column from the engine's kinds ("" for a completed run) and ``converged``."""
    import pyarrow as pa

    kind = np.asarray(kinds, dtype=str)
    code = np.full(len(kind), STATUSES.index("error"), dtype=np.int8)  # a kind no one knows
    completed = kind == ""
    code[completed] = np.where(
        converged[completed] == 1.0, STATUSES.index("converged"), STATUSES.index("not-converged")
    )
    for name, status in _KINDS_TO_STATUS.items():
        code[kind == name] = STATUSES.index(status)
    return pa.array(STATUSES, type=pa.large_string()).take(pa.array(code))


def _pandas_schema(columns: dict[str, Any]) -> pa.Schema:
    """The Arrow schema pandas gives these columns with ``run`` as the index (from the first row)."""
    import pandas as pd
    import pyarrow as pa

    first = {
        k: np.array(v[:1].to_pylist(), dtype=object) if isinstance(v, pa.Array) else v[:1]
        for k, v in columns.items()
        if k != "run"
    }
    frame = pd.DataFrame(first, index=pd.Index(columns["run"][:1], name="run"))
    return pa.Table.from_pandas(frame, preserve_index=True).schema


def status_counts(table: pa.Table) -> Counter[str]:
    """How many rows of an Arrow table have each status.

    Parameters
    ----------
    table : pyarrow.Table
        Rows of a sweep table (a chunk's, or a whole one's), with a ``status`` column.

    Returns
    -------
    collections.Counter
        Rows by status (one of :data:`STATUSES`); a status no row has is absent.
    """
    import pyarrow.compute as pc

    return Counter({row["values"]: row["counts"] for row in pc.value_counts(table.column("status")).to_pylist()})


def results_base(path: str | os.PathLike[str]) -> Scenario | None:
    """The base scenario of a sweep table written by :func:`sweep` (parquet); None if unknown.

    Parameters
    ----------
    path : path
        The table's file.

    Returns
    -------
    Scenario or None
        The sweep's base scenario, from the parquet's ``lfsmc.sweep`` metadata; None for a
        CSV, or a file that cannot be read or does not hold it (never an error).
    """
    if Path(path).suffix.lower() != ".parquet":
        return None
    try:
        import pyarrow.parquet as pq

        info = json.loads((pq.read_schema(path).metadata or {}).get(b"lfsmc.sweep", b"{}"))
        return Scenario.from_dict(info["sweep"]["base"])
    except Exception:
        return None


def read_results(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Reads a sweep's table (.parquet, or .csv) with ``run`` as the index.

    Parameters
    ----------
    path : path
        The table: ``.csv`` is read as CSV, any other name as parquet.

    Returns
    -------
    pandas.DataFrame
        The table as :func:`sweep` returned it (a CSV's empty messages as ``""``).

    Raises
    ------
    ScenarioError
        One line naming the file and the rule: missing, unreadable, empty, or not a sweep's
        table (no ``run``, ``seed``, ``d0``, ``alpha0`` or ``status`` column, runs that are
        not distinct integers >= 0, a status that is none of :data:`STATUSES`).
    """
    import pandas as pd

    name = show_path(path)
    path = Path(path)
    if not path.exists():
        raise ScenarioError(f"{name}: no such file")
    if path.is_dir():
        raise ScenarioError(f"{name}: is a folder, not a sweep table")
    try:
        if path.suffix.lower() == ".csv":
            frame = pd.read_csv(path, dtype={"message": str, "status": str})
            if "run" in frame.columns:
                frame = frame.set_index("run")
            if "message" in frame.columns:  # CSV writes "" and NaN alike; a message is never NaN
                frame["message"] = frame["message"].fillna("")
        else:
            frame = pd.read_parquet(path)
    except pd.errors.EmptyDataError:
        raise ScenarioError(f"{name}: is empty, not a sweep table") from None
    except Exception as exc:
        raise ScenarioError(f"{name}: cannot read the sweep table ({' '.join(str(exc).split())[:200]})") from None
    _check_table(name, frame)
    return frame


def _check_table(name: str, frame: pd.DataFrame) -> None:
    """The rules every sweep table keeps (see :func:`read_results`)."""
    if frame.index.name != "run":
        raise ScenarioError(f"{name}: not a sweep table of lfsmc (no run column)")
    for column in ("seed", "d0", "alpha0", "status"):
        if column not in frame.columns:
            raise ScenarioError(f"{name}: not a sweep table of lfsmc (no {column} column)")
    if len(frame) == 0:
        raise ScenarioError(f"{name}: holds no runs")
    runs = frame.index
    if runs.dtype.kind not in "iu" or runs.min() < 0 or not runs.is_unique:
        raise ScenarioError(f"{name}: run: must hold distinct integers >= 0")
    bad = ~frame["status"].isin(STATUSES)
    if bad.any():
        raise ScenarioError(
            f"{name}: status: must be one of {', '.join(STATUSES)} (got {show_value(frame['status'][bad].iloc[0])})"
        )


def show_value(value: Any) -> str:
    """A cell's value in a message: one line, bounded.

    Parameters
    ----------
    value : object
        The value.

    Returns
    -------
    str
        Its ``repr`` with every run of whitespace one space, at most 60 characters (a longer
        one cut to 57 and ``...``).
    """
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."
