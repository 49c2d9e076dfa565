"""What ``lfsmc tune`` writes: the tuned scenario (a normal scenario file, with a few comment
lines saying how it was made) and the report folder (the cost per generation as a table and
a figure; the start and the tuned values on the training and held-out sets as CSV and
markdown)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import _lfsmc
from .._files import make_folder, write_text

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from .search import TuneResult
    from .spec import Cost

#: The files of a report folder (``report.csv`` and ``report.md`` only when not interrupted).
REPORT_FILES = ("history.csv", "cost.png", "report.csv", "report.md")


def fmt(value: Any) -> str:
    """A table cell: floats to 4 significant digits, the rest as is.

    Parameters
    ----------
    value : object
        The cell's value.

    Returns
    -------
    str
        A float to 4 significant digits (NaN as ``-``), anything else ``str(value)``.
    """
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def markdown_table(frame: pd.DataFrame) -> str:
    """A pipe table of a DataFrame's columns (no index).

    Parameters
    ----------
    frame : pandas.DataFrame
        The table; its cells are formatted by :func:`fmt`.

    Returns
    -------
    str
        The markdown table, ending with a newline.
    """
    lines = ["| " + " | ".join(map(str, frame.columns)) + " |", "|" + " --- |" * len(frame.columns)]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(fmt(v) for v in row) + " |")
    return "\n".join(lines) + "\n"


def cost_terms(cost: Cost) -> str:
    """What one run costs, as the reports say it (``report.md`` here, ``comparison.md`` in
    :mod:`lfsmc.compare.report`).

    Parameters
    ----------
    cost : Cost
        The cost of a tuning or a comparison file.

    Returns
    -------
    str
        ``a run costs W x METRIC, ..., + N if not converged, + C on a collision, F if it did
        not complete`` (the weights > 0 in the file's order; no final full stop).
    """
    weights = ", ".join(f"{w:g} x {m}" for m, w in cost.weights if w > 0)
    return (
        f"a run costs {weights}, + {cost.not_converged:g} if not converged, + {cost.collision:g} on a collision, "
        f"{cost.failed:g} if it did not complete"
    )


# Most functions from here on take the TuneResult, and each carries its own numpydoc
# (tests/test_docstrings.py), as compare/report.py's do: their Parameters/Returns blocks repeat
# by design.
def tuned_toml(result: TuneResult) -> str:
    """The tuned scenario's TOML, after comment lines naming the keys, the budget, the
    training cost and why the search stopped (nothing that changes from run to run).

    Parameters
    ----------
    result : TuneResult
        What :func:`lfsmc.tune.tune` found.

    Returns
    -------
    str
        The header comments, then the tuned scenario's TOML (the tuned values set in the
        training set's base scenario).
    """
    spec, b = result.spec, result.spec.budget
    stop = result.stop
    if result.interrupted:
        stop = f"interrupted after {result.generations} of {b.generations} generations: the best values so far"
    header = [
        f"# lfsmc tune (lfsmc {_lfsmc.__version__}): {', '.join(result.keys)}",
        f"# CMA-ES, {b.generations} generations x {b.population} candidates, seed {b.seed}, "
        f"on {spec.training.n_runs} training runs; stop: {stop}",
        f"# training cost: start {result.start_cost:.6g} -> tuned {result.cost:.6g}",
    ]
    return "\n".join(header) + "\n" + result.scenario.to_toml()


def write_tuned(result: TuneResult, out: str | Path) -> Path:
    """Writes :func:`tuned_toml` to ``out`` (aside, then renamed into place).

    Parameters
    ----------
    result : TuneResult
        What :func:`lfsmc.tune.tune` found.
    out : path
        The tuned scenario's file.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    FileError
        The file cannot be written (the previous one, if any, is unchanged).
    """
    out = Path(out)
    write_text(out, tuned_toml(result))
    return out


def report_dir(out: str | Path) -> Path:
    """The default report folder of a tuned scenario file: ``NAME-report`` beside it.

    Parameters
    ----------
    out : path
        The tuned scenario's file (``tuned.toml``).

    Returns
    -------
    pathlib.Path
        Its folder's ``STEM-report`` (``tuned-report``).
    """
    out = Path(out)
    return out.with_name(out.stem + "-report")


def write_report(result: TuneResult, directory: str | Path) -> list[Path]:
    """Writes the report folder (created if needed): :data:`REPORT_FILES`, ``report.csv``
    and ``report.md`` only when the search was not interrupted.

    Parameters
    ----------
    result : TuneResult
        What :func:`lfsmc.tune.tune` found.
    directory : path
        The report folder.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    FileError
        The folder or a file in it cannot be written.
    """
    directory = make_folder(directory, "--report")
    written = [directory / "history.csv"]
    write_text(written[0], result.history.to_csv(index=False))
    written.append(plot_history(result, directory / "cost.png"))
    if result.table is not None:
        written.append(directory / "report.csv")
        write_text(written[-1], result.table.to_csv(index=False))
        written.append(directory / "report.md")
        write_text(written[-1], report_markdown(result))
    return written


def report_markdown(result: TuneResult) -> str:
    """The report's markdown: how it was tuned, the values, the start-against-tuned table.

    Parameters
    ----------
    result : TuneResult
        What :func:`lfsmc.tune.tune` found, not interrupted (it has a ``table``).

    Returns
    -------
    str
        ``report.md``'s text.
    """
    import pandas as pd

    assert result.table is not None  # an interrupted search has no table to report

    spec = result.spec
    values = pd.DataFrame(
        {
            "key": result.keys,
            "low": [g.low for g in spec.gains],
            "high": [g.high for g in spec.gains],
            "start": result.start,
            "tuned": result.values,
        }
    )
    held = spec.heldout
    return (
        "# Tuning report\n\n"
        f"CMA-ES over the log values, {result.generations} of {spec.budget.generations} generations x "
        f"{spec.budget.population} candidates (seed {spec.budget.seed}; stop: {result.stop}), on "
        f"{spec.training.n_runs} training runs (sweep seed {spec.training.seed}); held out: {held.n_runs} runs "
        f"(seed {held.seed}).\n\n"
        f"Cost: mean over the runs + {spec.cost.worst:g} x the worst run; {cost_terms(spec.cost)}. "
        "Metrics: means over the completed runs.\n\n" + markdown_table(values) + "\n" + markdown_table(result.table)
    )


# plot_history's Returns and Raises are every figure writer's (plot._common.save,
# plot_sweep_file): each public writer carries its own numpydoc, so the blocks repeat by design.
def plot_history(result: TuneResult, path: Path) -> Path:
    """Writes :func:`history_figure` to ``path``.

    Parameters
    ----------
    result : TuneResult
        What :func:`lfsmc.tune.tune` found.
    path : pathlib.Path
        The figure's file; its suffix names the format.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    FileError
        The suffix is not a figure format, or the file cannot be written (the previous one, if any, is unchanged).
    """
    from ..plot._common import save

    return save(history_figure(result), path)


def history_figure(result: TuneResult) -> Any:
    """Cost per generation: the generation's best and median, the best so far, the start.

    Parameters
    ----------
    result : TuneResult
        What :func:`lfsmc.tune.tune` found.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (a log cost axis where every cost is > 0).
    """
    from ..plot._common import legend_outside, pyplot

    plt = pyplot()
    h = result.history
    fig, ax = plt.subplots(figsize=(8.0, 4.0), layout="constrained")
    ax.plot(h["generation"], h["median"], color="0.6", ls="--", label="generation median")
    ax.plot(h["generation"], h["best"], "o", color="tab:blue", ms=3, label="generation best")
    ax.step(h["generation"], h["best_so_far"], where="post", color="tab:red", label="best so far")
    if math.isfinite(result.start_cost):
        ax.axhline(result.start_cost, color="black", lw=0.8, ls=":", label="start")
    costs = h[["median", "best", "best_so_far"]].to_numpy()
    if len(h) and (costs > 0).all():
        ax.set_yscale("log")
    ax.set_xlabel("CMA-ES generation [count]")
    ax.set_ylabel("training cost (weighted metrics) [-]")
    ax.set_title(f"lfsmc tune: {len(result.keys)} keys, population {result.spec.budget.population}", fontsize=9)
    legend_outside(ax)
    return fig
