"""The sweep's table: a chunk's rows from the engine's results (the status and the flags
included), and reading a written table back."""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ScenarioError
from ..physics import relative_state
from ..scenario import Scenario
from ..simulate import METRIC_NAMES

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
    "collision",
    "saturated",
    "message",
)

_KINDS_TO_STATUS = {"invalid": "invalid", "coincident": "coincident", "non-finite": "diverged"}


def chunk_frame(spec: SweepSpec, inputs: ChunkInputs, base: Scenario | None, result: ChunkResult) -> pd.DataFrame:
    """The table's rows of the runs of a chunk that the engine finished."""
    metrics, kinds, messages = result
    n = len(kinds)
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


def to_arrow(frame: pd.DataFrame) -> pa.Table:
    """A chunk's rows as an Arrow table (how sinks keep and write them)."""
    import pyarrow as pa

    return pa.Table.from_pandas(frame, preserve_index=True)


def status_counts(table: pa.Table) -> Counter:
    """How many rows of an Arrow table have each status."""
    return Counter(table.column("status").to_pylist())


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
