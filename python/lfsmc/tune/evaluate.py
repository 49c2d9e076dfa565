"""Candidate gains on a set of runs, through the lock-step batch engine.

Every candidate runs on the same runs with the same seeds (common random numbers: two
candidates differ only by their gains, never by their luck), and all the candidates of one
call go to the engine together: the tuned keys are just more columns of the batch's value
matrix, so a generation is one engine call per base scenario of the set (one call when the
set has no string or boolean grid axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ScenarioError
from ..scenario import Scenario
from ..simulate import METRIC_NAMES
from ..sweep.engine import ChunkInputs, call_engine
from ..sweep.spec import SweepSpec
from ..sweep.table import _statuses
from .spec import Cost

_CONVERGED = METRIC_NAMES.index("converged")
_COLLISION = METRIC_NAMES.index("collision")


@dataclass(frozen=True)
class Evaluation:
    """What C candidates did on R runs.

    Attributes
    ----------
    costs : (C,) float
        Each candidate's cost: the mean of its run costs plus ``worst`` times the largest.
    run_costs : (C, R) float
        Each run's cost (:class:`~lfsmc.tune.spec.Cost`).
    metrics : (C, R, len(METRIC_NAMES)) float
        The engine's metrics (NaN where a run never started).
    status : (C, R) str
        The sweep table's status of each run (``converged``, ``not-converged``, ...).
    collision : (C, R) bool
        Two robots came closer than ``2 robot.body_radius`` (the ``collision`` metric).
    """

    costs: np.ndarray
    run_costs: np.ndarray
    metrics: np.ndarray
    status: np.ndarray
    collision: np.ndarray

    def metric(self, name: str) -> np.ndarray:
        """(C, R) values of one metric.

        Parameters
        ----------
        name : str
            A metric of :data:`~lfsmc.simulate.METRIC_NAMES`.

        Returns
        -------
        numpy.ndarray
            Each candidate's value on each run (a view of :attr:`metrics`).
        """
        return self.metrics[..., METRIC_NAMES.index(name)]


class _Group:
    """One base scenario of the set: its runs' inputs (computed once, reused by every
    call), and the base scenario (or why it is invalid)."""

    def __init__(self, runs: SweepSpec, g: int, spectrum: bool) -> None:
        per = runs.runs_per_group
        self.inputs = ChunkInputs(runs, g * per, (g + 1) * per)
        self.base: Scenario | None = None
        self.error = ""
        try:
            base = runs.group_base(g)
            if spectrum:  # a weighted chatter_hf_* needs the tail's FFT, off by default
                base = base.with_value("metrics.spectrum", True)
            self.base = base
        except ScenarioError as exc:
            self.error = str(exc)


class Evaluator:
    """Runs candidates' values of ``keys`` on every run of ``runs`` and costs them.

    Parameters
    ----------
    runs : SweepSpec
        The set of runs (a training or held-out set).
    keys : tuple of str
        The tuned keys: the columns each candidate gives a value of.
    cost : Cost
        How a run and a candidate are costed (its ``chatter_hf_*`` weights turn
        ``metrics.spectrum`` on in every base scenario).

    Called as ``evaluator(candidates, threads)`` it returns the candidates'
    :class:`Evaluation` (:meth:`run`, then :meth:`evaluation`).
    """

    def __init__(self, runs: SweepSpec, keys: tuple[str, ...], cost: Cost) -> None:
        self.keys = tuple(keys)
        self.cost = cost
        self.groups = [_Group(runs, g, cost.needs_spectrum) for g in range(runs.n_groups)]

    @property
    def n_runs(self) -> int:
        """R, the runs of the set (every group's)."""
        return sum(len(g.inputs.runs) for g in self.groups)

    def __call__(self, candidates: np.ndarray, threads: int) -> Evaluation:
        """Every candidate (a row of the (C, len(keys)) ``candidates``: a value per key, in
        the keys' units) on every run; ``threads`` = 0 uses every core.

        Raises
        ------
        KeyboardInterrupt
            Ctrl-C during the engine call (the engine stops within about 0.1 s).
        """
        return self.evaluation(*self.run(candidates, threads))

    def run(self, candidates: np.ndarray, threads: int) -> tuple[np.ndarray, np.ndarray]:
        """The engine's output for every candidate on every run, as :meth:`__call__` uses it.

        Parameters
        ----------
        candidates : array_like
            (C, len(keys)): each candidate's value of each key, in the keys' units.
        threads : int
            The engine's threads (0: every core).

        Returns
        -------
        metrics : numpy.ndarray
            (C, R, len(METRIC_NAMES)) float (NaN where a run never started).
        kinds : numpy.ndarray
            (C, R) str: ``""`` where the run completed, else how it ended (``"invalid"``,
            ``"coincident"``, ``"non-finite"``).

        Raises
        ------
        ValueError
            ``candidates`` is not (C, len(keys)).
        KeyboardInterrupt
            Ctrl-C during the engine call.
        """
        candidates = np.asarray(candidates, dtype=np.float64)
        if candidates.ndim != 2 or candidates.shape[1] != len(self.keys):
            raise ValueError(f"candidates: must be (candidates, {len(self.keys)}) (got {candidates.shape})")
        parts = [self._group(g, candidates, threads) for g in self.groups]
        return np.concatenate([p[0] for p in parts], axis=1), np.concatenate([p[1] for p in parts], axis=1)

    def evaluation(self, metrics: np.ndarray, kinds: np.ndarray) -> Evaluation:
        """The :class:`Evaluation` of the engine's output (:meth:`run`'s, or a checkpoint's).

        Parameters
        ----------
        metrics : numpy.ndarray
            (C, R, len(METRIC_NAMES)) float.
        kinds : numpy.ndarray
            (C, R) str, ``""`` for a completed run.

        Returns
        -------
        Evaluation
        """
        n_candidates = metrics.shape[0]
        completed = kinds == ""
        status = np.asarray(_statuses(kinds.ravel().tolist(), metrics[..., _CONVERGED].ravel()).to_pylist())
        collision = metrics[..., _COLLISION] == 1.0  # NaN (never started) compares False
        run_costs = run_cost(self.cost, metrics, completed, collision)
        return Evaluation(
            candidate_cost(self.cost, run_costs),
            run_costs,
            metrics,
            status.reshape(n_candidates, -1),
            collision,
        )

    def _group(self, group: _Group, candidates: np.ndarray, threads: int) -> tuple[np.ndarray, np.ndarray]:
        """(metrics (C, R_g, M), kinds (C, R_g)) of one group's runs."""
        n_candidates, n_runs = candidates.shape[0], len(group.inputs.runs)
        if group.base is None:  # its base breaks a rule: no run started
            return (
                np.full((n_candidates, n_runs, len(METRIC_NAMES)), np.nan),
                np.full((n_candidates, n_runs), "invalid", dtype=object),
            )
        # candidate-major rows: candidate c's runs are rows c R .. (c + 1) R - 1, each with
        # the run's own values and seed (the same for every candidate) and c's gains
        values = np.hstack([np.tile(group.inputs.values, (n_candidates, 1)), np.repeat(candidates, n_runs, axis=0)])
        seeds = np.tile(group.inputs.seeds, n_candidates)
        result, interrupted = call_engine(group.base, list(group.inputs.keys) + list(self.keys), values, seeds, threads)
        if interrupted:
            raise KeyboardInterrupt
        kinds = np.asarray(result.kinds, dtype=object).reshape(n_candidates, n_runs)
        return result.metrics.reshape(n_candidates, n_runs, -1), kinds


def run_cost(cost: Cost, metrics: np.ndarray, completed: np.ndarray, collision: np.ndarray) -> np.ndarray:
    """Each run's cost (the rules of :class:`~lfsmc.tune.spec.Cost`), same shape as ``completed``.

    Parameters
    ----------
    cost : Cost
        The weights and penalties.
    metrics : numpy.ndarray
        (..., len(METRIC_NAMES)) the runs' metrics.
    completed : numpy.ndarray
        (...) bool: the run completed.
    collision : numpy.ndarray
        (...) bool: the run's ``collision`` metric is 1.

    Returns
    -------
    numpy.ndarray
        (...) float: the weighted metrics plus the penalties, at most ``cost.failed``;
        ``cost.failed`` where the run did not complete or its weighted metrics are not finite.
    """
    names = cost.metrics  # weights of 0 are left out: 0 x inf would be NaN
    weights = np.array([w for m, w in cost.weights if w > 0])
    weighted = metrics[..., [METRIC_NAMES.index(m) for m in names]] @ weights
    converged = metrics[..., _CONVERGED] == 1.0
    # a run that completed but did worse than a failure costs what a failure costs: one
    # run with an error of 1e30 m must not outweigh everything the others say
    penalised = np.minimum(weighted + cost.not_converged * ~converged + cost.collision * collision, cost.failed)
    return np.where(completed & np.isfinite(weighted), penalised, cost.failed)


def candidate_cost(cost: Cost, run_costs: np.ndarray) -> np.ndarray:
    """Each candidate's cost from its (runs,) run costs: mean + worst x max.

    Parameters
    ----------
    cost : Cost
        Its ``worst`` weighs the largest run cost.
    run_costs : numpy.ndarray
        (..., R) run costs (:func:`run_cost`).

    Returns
    -------
    numpy.ndarray
        (...) the mean over the last axis plus ``cost.worst`` times its max.
    """
    costs: np.ndarray = run_costs.mean(axis=-1) + cost.worst * run_costs.max(axis=-1)  # numpy's stubs: Any
    return costs
