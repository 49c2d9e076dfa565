"""The adapter to the Rust batch engine (``_lfsmc.run_batch``): a chunk's inputs, and one
call of the engine on them (:func:`run_chunk`, the task an executor runs)."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .. import _lfsmc
from ..errors import ScenarioError
from ..simulate import METRIC_NAMES

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario import Scenario
    from .spec import SweepSpec


class ChunkResult(NamedTuple):
    """What the engine returns for a chunk: ``metrics[runs, len(METRIC_NAMES)]``, per run its
    kind ("" for a completed run, else why it stopped or never started) and message, and a
    formation's ``robot_metrics[runs, R, len(ROBOT_METRIC_NAMES)]`` (R = 0 for the pair)."""

    metrics: np.ndarray
    kinds: list[str]
    messages: list[str]
    robot_metrics: np.ndarray


class ChunkInputs:
    """Everything about runs a..b-1 (one group) the engine and the table need: ``runs``,
    ``seeds``, ``columns`` (every swept column's value per run: grid points, set numbers,
    draws, offsets added), ``keys`` and ``values`` (the engine's (runs, keys) input),
    ``group`` and ``fixed`` (the group's string and boolean values).

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    a, b : int
        The chunk's first run and one past its last (``a < b``), in one group.

    Raises
    ------
    ValueError
        Runs a..b-1 span two groups (the chunk planner never makes such a chunk).
    """

    def __init__(self, spec: SweepSpec, a: int, b: int) -> None:
        per = spec.runs_per_group
        self.group = a // per
        if (b - 1) // per != self.group:
            raise ValueError("a chunk must lie inside one group")  # the planner's invariant
        runs = np.arange(a, b, dtype=np.int64)
        self.runs = runs
        self.seeds = spec.run_seeds(runs)
        inner = runs - self.group * per
        draw = (inner // spec.repeats) % spec.samples
        point = inner // (spec.repeats * spec.samples)
        self.columns: dict[str, np.ndarray] = {}
        num = spec.numeric_axes
        idx = np.unravel_index(point, [len(ax) for ax in num]) if num else ()
        for ax, i in zip(num, idx):
            if ax.label:
                self.columns[ax.name] = i.astype(np.int64)
            pts = np.array(ax.points, dtype=np.float64)  # (points, columns)
            for c, (col, typ) in enumerate(zip(ax.columns, ax.types)):
                v = pts[i, c]
                self.columns[col] = v.astype(np.int64) if typ == "int" else v
        if spec.random:
            # one Generator per draw, not per run: a draw serves every grid point and repeat
            unique, which = np.unique(draw, return_inverse=True)
            draws = [spec.draw(int(j)) for j in unique]
            fixed = spec.group_values(self.group)
            for c, (col, dist) in enumerate(spec.random):
                values = np.array([d[c] for d in draws], dtype=np.int64 if dist.kind == "integers" else np.float64)
                v = values[which]
                if dist.relative_to is not None:  # an offset: add the reference's value in this run
                    ref = dist.relative_to
                    v = v + (self.columns[ref] if ref in self.columns else float(fixed.get(ref, spec.base.get(ref))))
                self.columns[col] = v
        self.keys = list(spec.batch_keys)
        n = b - a
        self.values = np.empty((n, len(self.keys)), dtype=np.float64)
        for j, key in enumerate(self.keys):
            self.values[:, j] = self.columns[key]
        self.fixed = spec.group_values(self.group)


class GroupBases:
    """Each group's base scenario, or the reason it is invalid; cached.

    ``bases(g)`` is ``(scenario, "")`` for group g, or ``(None, message)`` where its base
    scenario breaks a rule (the ScenarioError's one line; its runs are ``invalid``).

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    """

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.cache: dict[int, tuple[Scenario | None, str]] = {}

    def __call__(self, g: int) -> tuple[Scenario | None, str]:
        if g not in self.cache:
            try:
                self.cache[g] = (self.spec.group_base(g), "")
            except ScenarioError as exc:
                self.cache[g] = (None, str(exc))
        return self.cache[g]


# run_chunk takes call_engine's arguments and documents them again: each public function
# carries its own numpydoc (tests/test_docstrings.py), so the Parameters blocks repeat by design
def call_engine(
    base: Scenario, keys: list[str], values: np.ndarray, seeds: np.ndarray, threads: int
) -> tuple[ChunkResult, bool]:
    """One call of the batch engine on the core's scenario of ``base`` (checked once, when it
    was made).

    Parameters
    ----------
    base : Scenario
        The group's base scenario.
    keys : list of str
        The dotted scenario keys set per run (:attr:`SweepSpec.batch_keys`).
    values : numpy.ndarray
        (runs, len(keys)) float64: each run's values of ``keys``.
    seeds : numpy.ndarray
        (runs,) uint64: each run's ``sim.seed``.
    threads : int
        The engine's threads (0: every core).

    Returns
    -------
    result : ChunkResult
        The runs' metrics, kinds, messages and robot metrics; after an interruption only the
        first runs', those that finished.
    interrupted : bool
        Whether Ctrl-C (or ``_lfsmc.request_stop``) stopped the engine.
    """
    metrics, robot_metrics, kinds, messages, interrupted = _lfsmc.run_batch(
        base._core,
        list(keys),
        np.ascontiguousarray(values, dtype=np.float64),
        np.ascontiguousarray(seeds, dtype=np.uint64),
        threads,
    )
    return ChunkResult(metrics, list(kinds), list(messages), robot_metrics), interrupted


def run_chunk(base: Scenario, keys: list[str], values: np.ndarray, seeds: np.ndarray, threads: int = 1) -> ChunkResult:
    """One chunk on the Rust batch engine: the task an executor runs (top-level, picklable;
    the scenario pickles as its table and is checked once where it is unpickled).

    Parameters
    ----------
    base : Scenario
        The group's base scenario.
    keys : list of str
        The dotted scenario keys set per run (:attr:`SweepSpec.batch_keys`).
    values : numpy.ndarray
        (runs, len(keys)) float64: each run's values of ``keys``.
    seeds : numpy.ndarray
        (runs,) uint64: each run's ``sim.seed``.
    threads : int
        The engine's threads (0: every core); 1 by default, an executor's task.

    Returns
    -------
    ChunkResult
        ``(metrics[runs, len(METRIC_NAMES)], kinds, messages, robot_metrics)`` of every run
        of the chunk, as ``run_batch`` returns them.

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C (or ``_lfsmc.request_stop``) stopped the engine before every run finished.
    """
    result, interrupted = call_engine(base, keys, values, seeds, threads)
    if interrupted:
        raise KeyboardInterrupt
    return result


def invalid_result(n: int, message: str) -> ChunkResult:
    """The result of n runs whose group's base scenario breaks a rule: they never started.

    Parameters
    ----------
    n : int
        The number of runs.
    message : str
        Why the base scenario is invalid (the ScenarioError's line), each run's message.

    Returns
    -------
    ChunkResult
        NaN metrics, kind ``"invalid"``, no robot metrics.
    """
    return ChunkResult(
        np.full((n, len(METRIC_NAMES)), np.nan), ["invalid"] * n, [message] * n, np.full((n, 0, 0), np.nan)
    )
