"""The search: CMA-ES (the ``cma`` package) over the tuned keys' log values, one generation
a batch, then the start and the tuned gains side by side on the training and held-out sets.

Determinism: CMA-ES draws its candidates from a numpy Generator seeded by ``tune.seed``
alone (handed to ``cma`` as its ``randn``, so nothing else in the process touches that
stream, and ``cma`` never reads the global numpy state or the clock); the engine's metrics
are the same bits on any number of threads; every reduction below is over arrays whose
shape and order the file fixes. So the same file gives the same result whatever the
workers, and a search resumed from a checkpoint (:mod:`lfsmc.tune.checkpoint`: its
generations replayed through CMA-ES without running them) gives the uninterrupted one's.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._signals import held
from ..errors import MissingExtraError, ScenarioError
from ..simulate import METRIC_NAMES
from ..sweep.spec import check_count
from .evaluate import Evaluation, Evaluator
from .spec import TuneSpec

if TYPE_CHECKING:  # pragma: no cover
    import os

    import pandas as pd

    from ..scenario import Scenario
    from ..sweep.spec import SweepSpec
    from .checkpoint import Checkpoint

#: Metrics the start-against-tuned table always shows (besides the weighted ones).
REPORT_METRICS = ("rms_e_d", "rms_e_alpha", "rms_e_leader")

#: The statuses of runs that did not complete.
FAILED_STATUSES = ("invalid", "coincident", "diverged", "error")


class TuneInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`tune`; ``result`` holds the best gains found so far (its
    ``stop`` is ``"interrupted"`` and it has no start-against-tuned table).

    Parameters
    ----------
    result : TuneResult
        The search's result when it was interrupted.
    """

    def __init__(self, result: TuneResult) -> None:
        super().__init__("interrupted")
        self.result = result


@dataclass(frozen=True, eq=False)
class TuneResult:
    """What :func:`tune` found.

    Attributes
    ----------
    spec : TuneSpec
    values : tuple of float
        The tuned value of each key of ``spec.gains``, in their units.
    cost : float
        Its cost on the training set (NaN when no generation finished).
    start_cost : float
        The start values' cost on the training set (NaN when no generation finished).
    generations : int
        Generations done.
    stop : str
        Why the search ended: ``"budget"`` (every generation ran), ``"interrupted"``
        (Ctrl-C), or ``"cma: REASON"`` (CMA-ES converged early, e.g. ``tolx``).
    history : pandas.DataFrame
        One row per generation: ``generation`` (1, 2, ...), ``best``, ``median``, ``worst``
        (the generation's candidate costs), ``best_so_far`` (the start included), ``sigma``
        (CMA-ES's step, in units of the log ranges), and the best-so-far value of each key.
    table : pandas.DataFrame or None
        The start and the tuned values on the training and the held-out set (rows
        ``set`` x ``gains``; :func:`summary_row`'s columns); None when interrupted.
    """

    spec: TuneSpec
    values: tuple[float, ...]
    cost: float
    start_cost: float
    generations: int
    stop: str
    history: pd.DataFrame
    table: pd.DataFrame | None

    @property
    def interrupted(self) -> bool:
        """Whether Ctrl-C ended the search (``stop == "interrupted"``)."""
        return self.stop == "interrupted"

    @property
    def keys(self) -> tuple[str, ...]:
        """The tuned keys, in the order of :attr:`values`."""
        return tuple(g.key for g in self.spec.gains)

    @property
    def start(self) -> tuple[float, ...]:
        """Each key's start value, where the search began."""
        return tuple(g.start for g in self.spec.gains)

    @property
    def scenario(self) -> Scenario:
        """The training set's base scenario with the tuned values."""
        s = self.spec.training.base
        for key, value in zip(self.keys, self.values):
            s = s.with_value(key, value)
        return s


# ------------------------------------------------------------------------------ search


def to_values(spec: TuneSpec, unit: np.ndarray) -> np.ndarray:
    """Candidates in [0, 1]^n (CMA-ES's space: each key's log range) to the keys' values:
    0 and 1 are the bounds exactly, and nothing lies past them (exp of a log can round a
    last bit either way).

    Parameters
    ----------
    spec : TuneSpec
        The tuning file (its gains' bounds).
    unit : array_like
        (..., n) positions in [0, 1] on each key's log range (values outside are clipped).

    Returns
    -------
    numpy.ndarray
        (..., n) the keys' values, in their units, within [low, high].
    """
    low = np.array([g.low for g in spec.gains])
    high = np.array([g.high for g in spec.gains])
    unit = np.asarray(unit, dtype=np.float64)
    values = np.clip(np.exp(np.log(low) + unit * (np.log(high) - np.log(low))), low, high)
    return np.where(unit >= 1.0, high, np.where(unit <= 0.0, low, values))


def require_cma() -> Any:
    """The ``cma`` module, or the one-line refusal that names its extra.

    The command line asks it before a checkpoint is made, so that a missing extra leaves
    nothing beside the output.

    Returns
    -------
    module
        ``cma``.

    Raises
    ------
    MissingExtraError
        ``cma`` is not installed (``pip install ".[tune]"``).
    """
    try:
        import cma
    except ImportError:
        raise MissingExtraError.of("tune", "the cma package", "tune") from None
    return cma


def _strategy(spec: TuneSpec) -> Any:
    """A CMA-ES in [0, 1]^n from the start values, its normal draws from tune.seed alone."""
    cma = require_cma()
    b = spec.budget
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(b.seed)))
    options = {
        "bounds": [0.0, 1.0],
        "popsize": b.population,
        "seed": math.nan,  # "do nothing" to numpy's global state: the draws come from randn
        "randn": lambda *shape: rng.standard_normal(shape),
        "maxiter": b.generations,
        "tolflatfitness": b.generations,  # a generation that the penalties flatten is no reason to stop
        "verbose": -9,
        "verb_disp": 0,
        "verb_log": 0,  # no outcmaes/ files
    }
    if len(spec.gains) == 1:
        # cma 4.x caps a coordinate's step at a share of the bounds through a diagonal
        # scaling it cannot set in one dimension (ValueError "not yet initialized" once the
        # step outgrows the cap): in 1-D the bounds alone keep the candidates in [0, 1]
        options["maxstd"] = math.inf
    x0 = [g.to_unit(g.start) for g in spec.gains]
    return cma.CMAEvolutionStrategy(x0, b.sigma, options)


class _Search:
    """CMA-ES's state, the best values so far and the history, generation by generation;
    with a checkpoint, each finished generation recorded there under ``name``."""

    def __init__(
        self, spec: TuneSpec, training: Evaluator, checkpoint: Checkpoint | None = None, name: str = "tune"
    ) -> None:
        self.spec = spec
        self.training = training
        self.checkpoint, self.name = checkpoint, name
        with held():  # cma's bare ``except:`` would swallow a Ctrl-C inside it
            self.es = _strategy(spec)
        self.start = np.array([g.start for g in spec.gains])
        self.best = self.start
        self.best_cost = math.nan
        self.start_cost = math.nan
        self.rows: list[dict[str, Any]] = []
        self.stop = ""

    def generation(self, threads: int) -> None:
        """Asks for a population, runs it as one batch (the start values too, the first
        time), tells CMA-ES the costs and keeps the best; records it in the checkpoint."""
        unit = self._ask()
        values = to_values(self.spec, unit)
        first = not self.rows
        batch = np.vstack([values, self.start[None, :]]) if first else values
        costs = self.training(batch, threads).costs
        start_cost = None
        if first:
            start_cost, costs = float(costs[-1]), costs[:-1]
        if self.checkpoint is not None:
            self.checkpoint.add_generation(self.name, len(self.rows) + 1, unit, costs, start_cost)
        self._told(unit, values, costs, start_cost)

    def replay(self) -> None:
        """The checkpoint's recorded generations, told to CMA-ES without running them (it
        asks for the recorded candidates again: checked bit for bit)."""
        if self.checkpoint is None:
            return
        for record in self.checkpoint.recorded(self.name)[: self.spec.budget.generations]:
            unit = self._ask()
            recorded = np.array(record["candidates"], dtype=np.float64)
            if recorded.shape != unit.shape or not np.array_equal(recorded, unit):
                raise ScenarioError(
                    f"{self.checkpoint.folder}: generation {record['generation']} of {self.name} holds other "
                    "candidates than CMA-ES asks for now (another cma or numpy?): cannot resume; remove the folder "
                    "to start over"
                )
            start = record.get("start_cost") if not self.rows else None
            self._told(
                unit,
                to_values(self.spec, unit),
                np.array(record["costs"], dtype=np.float64),
                None if start is None else float(start),
            )
            if self.stop:
                break

    def _ask(self) -> np.ndarray:
        """CMA-ES's next population, in the unit cube (one row a candidate)."""
        with held():  # cma's bare ``except:`` would swallow a Ctrl-C inside it
            return np.array(self.es.ask())

    def _told(self, unit: np.ndarray, values: np.ndarray, costs: np.ndarray, start_cost: float | None) -> None:
        """A generation's costs told to CMA-ES; the best so far and the history updated."""
        if start_cost is not None:
            self.start_cost = self.best_cost = start_cost
        with held():  # cma's bare ``except:`` would swallow a Ctrl-C inside it
            self.es.tell(list(unit), costs.tolist())
            reasons = [k for k in self.es.stop() if k != "maxiter"]
        i = int(np.argmin(costs))  # the first of equal costs: a fixed order
        if costs[i] < self.best_cost:
            self.best, self.best_cost = values[i], float(costs[i])
        self.rows.append(
            {
                "generation": len(self.rows) + 1,
                "best": float(costs.min()),
                "median": float(np.median(costs)),
                "worst": float(costs.max()),
                "best_so_far": self.best_cost,
                "sigma": float(self.es.sigma),
                **{g.key: float(v) for g, v in zip(self.spec.gains, self.best)},
            }
        )
        if reasons and len(self.rows) < self.spec.budget.generations:
            self.stop = "cma: " + ", ".join(sorted(reasons))

    def result(self, stop: str, table: pd.DataFrame | None) -> TuneResult:
        import pandas as pd

        columns = ["generation", "best", "median", "worst", "best_so_far", "sigma"] + [g.key for g in self.spec.gains]
        return TuneResult(
            self.spec,
            tuple(float(v) for v in self.best),
            self.best_cost,
            self.start_cost,
            len(self.rows),
            stop,
            pd.DataFrame(self.rows, columns=columns),
            table,
        )


def search(
    spec: TuneSpec,
    *,
    threads: int = 0,
    on_generation: Callable[[float], None] | None = None,
    checkpoint: Checkpoint | None = None,
    name: str = "tune",
) -> TuneResult:
    """CMA-ES on the training set alone: :func:`tune` without the start-against-tuned table
    (``table`` is None). ``threads`` = 0 uses every core; ``on_generation(best_so_far)`` is
    called after each generation. With a ``checkpoint``, the generations it holds for
    ``name`` are replayed (not run) and every new one is recorded there.

    Parameters
    ----------
    spec : TuneSpec
        The tuning file.
    threads : int
        The engine's threads (0: every core).
    on_generation : callable, optional
        ``on_generation(best_so_far)`` after each generation (the replayed ones too), with
        the best cost so far.
    checkpoint : Checkpoint, optional
        Where generations are recorded and replayed from.
    name : str
        The search's name in the checkpoint (``"tune"``; a comparison's row has its own).

    Returns
    -------
    TuneResult
        ``stop`` is ``"budget"`` or ``"cma: REASON"``; ``table`` is None.

    Raises
    ------
    TuneInterrupted
        On Ctrl-C (or SIGTERM), with the best values so far.
    """
    state = _Search(spec, Evaluator(spec.training, tuple(g.key for g in spec.gains), spec.cost), checkpoint, name)
    try:
        state.replay()
        if on_generation is not None:
            for _ in state.rows:
                on_generation(state.best_cost)
        while len(state.rows) < spec.budget.generations and not state.stop:
            state.generation(threads)
            if on_generation is not None:
                on_generation(state.best_cost)
    except KeyboardInterrupt:
        raise TuneInterrupted(state.result("interrupted", None)) from None
    return state.result(state.stop or "budget", None)


def run_options(workers: int | None, progress: bool | None) -> tuple[int, bool]:
    """The engine's threads and whether to show a progress bar, from a call's ``workers``
    and ``progress``.

    Parameters
    ----------
    workers : int or None
        Threads of the batch engine, >= 1; None for every core.
    progress : bool or None
        Show a progress bar; None: when stderr is a terminal.

    Returns
    -------
    threads : int
        ``workers``, or 0 (every core).
    progress : bool
        Whether to show the bar.

    Raises
    ------
    ScenarioError
        ``workers`` is not an integer >= 1.
    """
    threads = 0 if workers is None else check_count("workers", workers, 1)
    return threads, sys.stderr.isatty() if progress is None else progress


def tune(
    spec: TuneSpec | str | os.PathLike[str] | Mapping[str, Any],
    *,
    workers: int | None = None,
    progress: bool | None = None,
    checkpoint: Checkpoint | None = None,
) -> TuneResult:
    """Tunes the keys of a tuning file by CMA-ES on its training set (``docs/comparison.md``).

    Parameters
    ----------
    spec : TuneSpec, path to a tuning TOML file, or a dict shaped like one
    workers : int, optional
        Threads of the batch engine (default: every core). Never changes the result.
    progress : bool, optional
        A progress bar on stderr, one step a generation (default: when stderr is a terminal).
    checkpoint : Checkpoint, optional
        Where every finished generation is recorded, and from which the generations it
        already holds are replayed (``lfsmc tune --resume``; :mod:`lfsmc.tune.checkpoint`).

    Returns
    -------
    TuneResult
        With the start-against-tuned table on the training and held-out sets.

    Raises
    ------
    ScenarioError
        A bad tuning file or argument (one line naming the key).
    TuneInterrupted
        On Ctrl-C: its ``result`` holds the best values so far.
    """
    from tqdm import tqdm

    spec = TuneSpec.of(spec)
    threads, progress = run_options(workers, progress)
    with tqdm(
        total=spec.budget.generations,
        unit="gen",
        disable=not progress,
        file=sys.stderr,
        dynamic_ncols=True,
        desc="tune",
    ) as bar:

        def step(best: float) -> None:
            bar.update(1)
            bar.set_postfix(best=f"{best:.4g}")

        result = search(spec, threads=threads, on_generation=step, checkpoint=checkpoint)
        try:
            table = start_and_tuned(spec, np.array(result.values), threads)
        except KeyboardInterrupt:
            raise TuneInterrupted(dataclasses.replace(result, stop="interrupted")) from None
    return dataclasses.replace(result, table=table)


# ---------------------------------------------------------------- start against tuned


def start_and_tuned(spec: TuneSpec, tuned: np.ndarray, threads: int) -> pd.DataFrame:
    """The start and the tuned values on the training and the held-out set: one engine
    call (both candidates) per set, one row per (set, gains).

    Parameters
    ----------
    spec : TuneSpec
        The tuning file (its training and held-out sets, gains and cost).
    tuned : numpy.ndarray
        (len(gains),) the tuned values.
    threads : int
        The engine's threads (0: every core).

    Returns
    -------
    pandas.DataFrame
        Rows (training, start), (training, tuned), (held-out, start), (held-out, tuned):
        ``set``, ``gains``, :func:`summary_row`'s columns, then the mean over the completed
        runs of each weighted metric and of :data:`REPORT_METRICS`.

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C during an engine call.
    """
    import pandas as pd

    keys = tuple(g.key for g in spec.gains)
    candidates = np.vstack([[g.start for g in spec.gains], tuned])
    shown = tuple(m for m in METRIC_NAMES if m in spec.cost.metrics or m in REPORT_METRICS)
    rows = []
    sets: tuple[tuple[str, SweepSpec], ...] = (("training", spec.training), ("held-out", spec.heldout))
    for name, runs in sets:
        evaluation = Evaluator(runs, keys, spec.cost)(candidates, threads)
        for c, gains in enumerate(("start", "tuned")):
            row = {"set": name, "gains": gains, **summary_row(evaluation, c)}
            completed = ~np.isin(evaluation.status[c], FAILED_STATUSES)
            for m in shown:  # the mean over the runs that completed, as the cost takes it
                row[m] = nan_mean(evaluation.metric(m)[c][completed])
            rows.append(row)
    return pd.DataFrame(rows)


def summary_row(evaluation: Evaluation, c: int) -> dict[str, Any]:
    """Candidate c on its runs: ``runs``, ``cost``, ``mean_run_cost``, ``worst_run_cost``,
    ``converged`` (the share of runs), ``failed`` (runs that did not complete) and
    ``collisions`` (runs with two robots closer than 2 robot.body_radius).

    Parameters
    ----------
    evaluation : Evaluation
        The candidates on a set of runs.
    c : int
        The candidate's row.

    Returns
    -------
    dict
        The columns above, by name.
    """
    status = evaluation.status[c]
    return {
        "runs": int(status.size),
        "cost": float(evaluation.costs[c]),
        "mean_run_cost": float(evaluation.run_costs[c].mean()),
        "worst_run_cost": float(evaluation.run_costs[c].max()),
        "converged": float(np.mean(status == "converged")),
        "failed": int(np.isin(status, FAILED_STATUSES).sum()),
        "collisions": int(evaluation.collision[c].sum()),
    }


def nan_mean(values: np.ndarray) -> float:
    """The mean of the finite values (NaN when there are none).

    Parameters
    ----------
    values : numpy.ndarray
        The values.

    Returns
    -------
    float
        Their finite values' mean, or NaN.
    """
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan
