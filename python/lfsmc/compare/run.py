"""Running a comparison: each controller tuned by the same CMA-ES budget on the same
training set (or taken as given), then every controller under every condition on the same
held-out runs, one engine call per (controller, condition)."""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..simulate import METRIC_NAMES
from ..tune.evaluate import Evaluation, Evaluator
from ..tune.search import FAILED_STATUSES, TuneResult, run_options, search, summary_row
from .spec import CompareSpec, Row

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from ..scenario import Scenario
    from ..tune.checkpoint import Checkpoint

#: The metrics of the comparison table besides the error, the chattering and the cost's,
#: each as its median over the completed runs.
TABLE_METRICS = (
    "rms_e_d",
    "rms_e_alpha",
    "ripple_e_d",
    "ripple_e_alpha",
    "chatter_tv_follower",
    "chatter_hf_follower",
    "chatter_tv_wheels_follower",
    "effort_follower",
    "peak_v_follower",
)


@dataclass(frozen=True, eq=False)
class CompareResult:
    """What :func:`compare` found.

    Attributes
    ----------
    spec : CompareSpec
    tuned : dict
        By controller name: its :class:`~lfsmc.tune.TuneResult` (None for one given its gains).
    evaluations : dict
        By (controller, condition): the held-out runs' :class:`~lfsmc.tune.evaluate.Evaluation`.
    table : pandas.DataFrame
        One row per (condition, controller), in the file's order: :func:`comparison_table`.
    """

    spec: CompareSpec
    tuned: dict[str, TuneResult | None]
    evaluations: dict[tuple[str, str], Evaluation]
    table: pd.DataFrame

    # CompareResult's methods carry their own numpydoc (tests/test_docstrings.py), as SweepSpec's
    # do: the blocks of one argument in, one value out repeat by design
    def values(self, row: Row) -> tuple[tuple[str, float], ...]:
        """A controller's tuned (key, value) pairs (none for one given its gains).

        Parameters
        ----------
        row : Row
            The controller (one of ``spec.rows``).

        Returns
        -------
        tuple of (str, float)
            Each tuned key with its tuned value, in its unit.
        """
        result = self.tuned[row.name]
        return () if result is None else tuple(zip(result.keys, result.values))

    def scenario(self, row: Row) -> Scenario:
        """A controller's scenario: the training base with its values and tuned gains.

        Parameters
        ----------
        row : Row
            The controller.

        Returns
        -------
        Scenario
            The training set's base scenario with the row's values, then its tuned values, set.
        """
        s = row.apply(self.spec.training.base)
        for key, value in self.values(row):
            s = s.with_value(key, value)
        return s


# compare takes tune()'s keywords (workers, progress, checkpoint) and documents them again, in
# its own numpydoc (the API reference shows the two apart): by design
def compare(
    spec: CompareSpec | str | os.PathLike[str] | Mapping[str, Any],
    *,
    workers: int | None = None,
    progress: bool | None = None,
    checkpoint: Checkpoint | None = None,
) -> CompareResult:
    """Runs a comparison file (``docs/comparison.md``).

    Parameters
    ----------
    spec : CompareSpec, path to a comparison TOML file, or a dict shaped like one
    workers : int, optional
        Threads of the batch engine (default: every core). Never changes the result.
    progress : bool, optional
        A progress bar on stderr: one step a generation of each tuning and one a
        (controller, condition) (default: when stderr is a terminal).
    checkpoint : Checkpoint, optional
        Where every finished generation of each tuning and every finished held-out
        evaluation is recorded, and from which what it holds is taken instead of run
        (``lfsmc compare --resume``; :mod:`lfsmc.tune.checkpoint`).

    Returns
    -------
    CompareResult
        Every controller's tuning and its held-out evaluation under every condition, with
        the comparison table.

    Raises
    ------
    ScenarioError
        A bad comparison file or argument (one line naming the key).
    KeyboardInterrupt
        On Ctrl-C.
    """
    from tqdm import tqdm

    spec = CompareSpec.of(spec)
    threads, progress = run_options(workers, progress)
    generations = spec.budget.generations
    steps = sum(generations for r in spec.rows if r.gains) + len(spec.rows) * len(spec.conditions)
    with tqdm(total=steps, unit="step", disable=not progress, file=sys.stderr, dynamic_ncols=True) as bar:
        tuned: dict[str, TuneResult | None] = {}
        for row in spec.rows:
            tuned[row.name] = None
            if row.gains:
                bar.set_description(f"tune {row.name}")
                tuned[row.name] = result = search(
                    spec.tune_spec(row),
                    threads=threads,
                    on_generation=lambda _: bar.update(1),
                    checkpoint=checkpoint,
                    name=row.name,
                )
                bar.update(generations - result.generations)  # CMA-ES may converge early
        evaluations: dict[tuple[str, str], Evaluation] = {}
        for row in spec.rows:
            row_result = tuned[row.name]
            keys = tuple(g.key for g in row.gains)
            values = np.array([row_result.values if row_result is not None else ()], dtype=np.float64)
            for condition in spec.conditions:
                bar.set_description(f"{row.name}, {condition.name}")
                evaluate = Evaluator(spec.heldout(row, condition), keys, spec.cost)
                stored = (
                    None
                    if checkpoint is None
                    else checkpoint.cell(row.name, condition.name, evaluate.n_runs, len(METRIC_NAMES))
                )
                if stored is None:
                    metrics, kinds = evaluate.run(values, threads)
                    if checkpoint is not None:
                        checkpoint.add_cell(len(evaluations), row.name, condition.name, metrics, kinds)
                    stored = metrics, kinds
                evaluations[row.name, condition.name] = evaluate.evaluation(*stored)
                bar.update(1)
    return CompareResult(spec, tuned, evaluations, comparison_table(spec, evaluations))


def table_metrics(spec: CompareSpec) -> tuple[str, ...]:
    """The metrics of the table, each once: the error, the chattering, the cost's, the rest.

    Parameters
    ----------
    spec : CompareSpec
        The comparison (its ``error``, ``chattering`` and cost's weighted metrics).

    Returns
    -------
    tuple of str
        Metric names, first occurrences kept, then those of :data:`TABLE_METRICS`.
    """
    return tuple(dict.fromkeys((spec.error, spec.chattering, *spec.cost.metrics, *TABLE_METRICS)))


def comparison_table(spec: CompareSpec, evaluations: Mapping[tuple[str, str], Evaluation]) -> pd.DataFrame:
    """One row per (condition, controller): :func:`~lfsmc.tune.search.summary_row`'s columns
    (runs, cost, converged share, failed, collisions), ``ERROR_p90`` and ``METRIC_median`` for
    each of :func:`table_metrics`, over the runs that completed.

    Parameters
    ----------
    spec : CompareSpec
        The comparison.
    evaluations : mapping
        (controller, condition) to the held-out runs' :class:`~lfsmc.tune.evaluate.Evaluation`
        (one candidate each).

    Returns
    -------
    pandas.DataFrame
        Columns ``condition``, ``controller``, the summary's, then the metrics' (NaN where
        no completed run has a finite value); conditions, then controllers, in the file's
        order.
    """
    import pandas as pd

    rows = []
    for condition in spec.conditions:
        for row in spec.rows:
            evaluation = evaluations[row.name, condition.name]
            completed = ~np.isin(evaluation.status[0], FAILED_STATUSES)
            out = {"condition": condition.name, "controller": row.name, **summary_row(evaluation, 0)}
            for m in table_metrics(spec):
                values = evaluation.metric(m)[0][completed]
                values = values[np.isfinite(values)]
                out[f"{m}_median"] = float(np.median(values)) if values.size else float("nan")
                if m == spec.error:
                    out[f"{m}_p90"] = float(np.quantile(values, 0.9)) if values.size else float("nan")
            rows.append(out)
    return pd.DataFrame(rows)
