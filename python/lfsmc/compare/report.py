"""What ``lfsmc compare`` writes into its folder: ``comparison.csv`` and ``comparison.md``
(the table), ``history.csv`` (every tuning's cost per generation), ``tuned/NAME.toml`` (each
controller's scenario), and two figures: the error against the chattering per condition
with the Pareto front, and box plots of the tail error."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import make_folder, write_bytes, write_text
from ..tune.report import cost_terms, fmt, markdown_table, tuned_toml
from ..tune.search import FAILED_STATUSES

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from .run import CompareResult

#: The files of the output folder (besides ``tuned/NAME.toml``, one per controller).
FILES = ("comparison.csv", "comparison.md", "history.csv", "error_vs_chattering.png", "tail_error_box.png")

_DPI = 100  # the figures hold many panels: a palette of 128 colours keeps the PNGs small


# Every public function here takes the CompareResult, and each carries its own numpydoc
# (tests/test_docstrings.py), as tune/report.py's do: their Parameters/Returns blocks repeat
# by design.
def write_comparison(result: CompareResult, directory: str | Path) -> list[Path]:
    """Writes every file of :data:`FILES` and the tuned scenarios (each aside, then renamed
    into place): ``tuned/NAME.toml`` is :func:`lfsmc.tune.report.tuned_toml`'s for a tuned
    controller, its scenario's TOML for one given its gains.

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.
    directory : path
        The output folder (created if needed, with ``tuned/``).

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    FileError
        The folder or a file in it cannot be written.
    """
    directory = make_folder(directory)
    make_folder(directory / "tuned")
    written = [directory / "comparison.csv", directory / "comparison.md", directory / "history.csv"]
    write_text(written[0], result.table.to_csv(index=False))
    write_text(written[1], comparison_markdown(result))
    write_text(written[2], history(result).to_csv(index=False))
    written.append(plot_pareto(result, directory / "error_vs_chattering.png"))
    written.append(plot_boxes(result, directory / "tail_error_box.png"))
    for row in result.spec.rows:
        path = directory / "tuned" / f"{row.name}.toml"
        tuned = result.tuned[row.name]
        write_text(path, result.scenario(row).to_toml() if tuned is None else tuned_toml(tuned))
        written.append(path)
    return written


def history(result: CompareResult) -> pd.DataFrame:
    """Every tuned controller's cost per generation (:attr:`TuneResult.history` without the
    per-key columns), one block per controller.

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.

    Returns
    -------
    pandas.DataFrame
        Columns ``controller``, ``generation``, ``best``, ``median``, ``worst``,
        ``best_so_far``, ``sigma`` (no rows where no controller is tuned).
    """
    import pandas as pd

    frames = [t.history.iloc[:, :6].assign(controller=name) for name, t in result.tuned.items() if t is not None]
    columns = ["controller", "generation", "best", "median", "worst", "best_so_far", "sigma"]
    return pd.concat(frames)[columns] if frames else pd.DataFrame(columns=columns)


# ------------------------------------------------------------------------- markdown


def matrix(result: CompareResult, column: str, best: str | None = "min") -> pd.DataFrame:
    """``column`` as a controller x condition table; the best of each condition in bold.

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.
    column : str
        A column of ``result.table`` (``rms_e_d_median``, ``cost``).
    best : {"min", "max"} or None
        Which value of a condition is the best (None: none in bold).

    Returns
    -------
    pandas.DataFrame
        A ``controller`` column, then one column of formatted cells per condition, rows and
        columns in the file's order.
    """
    t = result.table.pivot(index="controller", columns="condition", values=column)
    t = t.loc[[r.name for r in result.spec.rows], [c.name for c in result.spec.conditions]]
    cells = t.map(fmt)
    if best is not None:
        for c in t.columns:
            winner = t[c].idxmin() if best == "min" else t[c].idxmax()
            if isinstance(winner, str):  # NaN everywhere has no winner
                cells.loc[winner, c] = f"**{cells.loc[winner, c]}**"
    return cells.reset_index()


def gains_table(result: CompareResult) -> pd.DataFrame:
    """Per controller: its scenario values, its tuned values and its training cost.

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.

    Returns
    -------
    pandas.DataFrame
        Columns ``controller``, ``set`` (the values it sets on the base), ``tuned`` (its
        tuned values, or ``(given)``), ``training cost`` (start -> tuned, ``-`` if not tuned).
    """
    import pandas as pd

    rows = []
    for row in result.spec.rows:
        tuned = result.tuned[row.name]
        given = ", ".join(f"{k} = {_value(v)}" for k, v in row.values)
        values = ", ".join(f"{k} = {v:.4g}" for k, v in result.values(row)) or "(given)"
        cost = "-" if tuned is None else f"{tuned.start_cost:.4g} -> {tuned.cost:.4g}"
        rows.append({"controller": row.name, "set": given or "(the base's)", "tuned": values, "training cost": cost})
    return pd.DataFrame(rows)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, tuple):
        return "[" + ", ".join(fmt(float(x)) for x in v) + "]"
    return fmt(v)


def comparison_markdown(result: CompareResult) -> str:
    """The table as markdown: the setup, the gains, the matrices of the headline numbers,
    then every column of comparison.csv.

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.

    Returns
    -------
    str
        ``comparison.md``'s text.
    """
    spec = result.spec
    b, held = spec.budget, spec.budget.heldout(spec.training)
    e, c = spec.error, spec.chattering
    parts = [
        "# Controller comparison\n",
        f"Each controller tuned by CMA-ES, {b.generations} generations x {b.population} candidates (seed {b.seed}), "
        f"on the same {spec.training.n_runs} training runs (sweep seed {spec.training.seed}); every controller then "
        f"runs the same {held.n_runs} held-out runs (seed {held.seed}) under each condition. Cost: mean over the "
        f"runs + {spec.cost.worst:g} x the worst; {cost_terms(spec.cost)}. "
        "Medians over the runs that completed; the best of each condition in bold.\n",
        "## Controllers\n",
        markdown_table(gains_table(result)),
        "## Conditions\n",
        markdown_table(_conditions(result)),
        f"## Median {e}\n",
        markdown_table(matrix(result, f"{e}_median")),
        f"## 90th percentile of {e}\n",
        markdown_table(matrix(result, f"{e}_p90")),
        f"## Median {c}\n",
        markdown_table(matrix(result, f"{c}_median")),
        "## Converged share\n",
        markdown_table(matrix(result, "converged", best="max")),
        "## Cost on the held-out runs\n",
        markdown_table(matrix(result, "cost")),
        "## Every number\n",
        markdown_table(result.table),
    ]
    return "\n".join(parts)


def _conditions(result: CompareResult) -> pd.DataFrame:
    import pandas as pd

    return pd.DataFrame(
        [
            {
                "condition": c.name,
                "set": ", ".join(f"{k} = {_value(v)}" for k, v in c.values) or "(the held-out runs as drawn)",
            }
            for c in result.spec.conditions
        ]
    )


# -------------------------------------------------------------------------- figures


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both x and y (lower is better),
    in increasing x.

    Parameters
    ----------
    x, y : numpy.ndarray
        The points' coordinates (finite, same length).

    Returns
    -------
    numpy.ndarray
        int indices into ``x`` and ``y``: in order of increasing x (then y), each point
        whose y is below that of every point before it.
    """
    order = np.lexsort((y, x))
    front, best = [], math.inf
    for i in order:
        if y[i] < best:
            front.append(i)
            best = y[i]
    return np.array(front, dtype=int)


#: The narrowest a comparison's figure is [inches]: 1,050 pixels at its resolution, however
#: few the conditions.
_MIN_WIDTH = 10.5


def _grid(plt: Any, n: int, width: float = 3.6, height: float = 3.0) -> tuple[Any, np.ndarray]:
    """A figure of n panels, at most 4 a row, at least :data:`_MIN_WIDTH` wide; the unused
    ones hidden."""
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(max(width * cols, _MIN_WIDTH), height * rows + 1.2), squeeze=False, layout="constrained"
    )  # + the title's and the legend's height
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


#: Each panel's log axis spans at most this factor below its largest value; smaller values
#: (an exact cancellation leaves 1e-15 m) are drawn on the floor, a dotted line, so they do
#: not squash every other controller into one corner.
DYNAMIC_RANGE = 1e6

_MARKERS = "osD^v<>ph*X"


def _styles(plt: Any, names: list[str]) -> dict[str, tuple[Any, str]]:
    """A (colour, marker) per controller, no two alike."""
    cmap = plt.get_cmap("tab10")
    return {n: (cmap(i % 10), _MARKERS[i % len(_MARKERS)]) for i, n in enumerate(names)}


def _floor(ax: Any, values: np.ndarray, largest: float) -> float:
    """The panel's floor, :data:`DYNAMIC_RANGE` below ``largest``; drawn dotted where some
    of ``values`` lie below it."""
    floor = largest / DYNAMIC_RANGE
    if (values < floor).any():
        ax.axhline(floor, color="0.6", lw=0.6, ls=":", zorder=1)
    return floor


# Each plot has a public writer (plot_pareto, plot_boxes) and a figure (pareto_figure,
# boxes_figure), each with its own numpydoc: the shapes repeat by design.
def plot_pareto(result: CompareResult, path: Path) -> Path:
    """Writes :func:`pareto_figure` to ``path``.

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.
    path : pathlib.Path
        The file; always written as PNG (a 128-colour palette), whatever its suffix.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    return _save_small(pareto_figure(result), path)


def pareto_figure(result: CompareResult) -> Any:
    """Per condition: each controller's median chattering (x) against its median error (y),
    log-log, with the Pareto front (no controller better in both; computed on the true
    values, drawn above the floor).

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per condition, at most 4 a row.
    """
    import matplotlib.ticker as mticker

    from ..plot._common import pyplot
    from ..plot.labels import column_label

    plt = pyplot()
    spec, t = result.spec, result.table
    e, c = f"{spec.error}_median", f"{spec.chattering}_median"
    names = [r.name for r in spec.rows]
    styles = _styles(plt, names)
    fig, axes = _grid(plt, len(spec.conditions))
    for ax, condition in zip(axes, spec.conditions):
        rows = t[t["condition"] == condition.name]
        x, y = rows[c].to_numpy(), rows[e].to_numpy()
        ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
        if ok.any():
            floor = _floor(ax, y[ok], y[ok].max())
            shown = np.maximum(y, floor)
            for name, xi, yi, good in zip(rows["controller"], x, shown, ok):
                if good:
                    color, marker = styles[name]
                    ax.scatter(xi, yi, color=color, marker=marker, s=30, zorder=3)
            front = pareto_front(x[ok], y[ok])
            ax.step(x[ok][front], shown[ok][front], where="post", color="0.4", lw=0.8, ls="--", zorder=2)
            ax.set_xscale("log")
            ax.set_yscale("log")
            for axis in (ax.xaxis, ax.yaxis):  # the decades only: minor labels overlap on a short range
                axis.set_minor_formatter(mticker.NullFormatter())
        ax.set_title(condition.name, fontsize=10)
        ax.tick_params(labelsize=8)
    for ax in axes[:: min(4, len(spec.conditions))]:
        ax.set_ylabel(column_label(spec.error, "median "), fontsize=9)
    for ax in axes[len(spec.conditions) - min(4, len(spec.conditions)) : len(spec.conditions)]:
        ax.set_xlabel(column_label(spec.chattering, "median "), fontsize=9)
    handles = [plt.Line2D([], [], ls="", marker=styles[n][1], color=styles[n][0]) for n in names]
    fig.legend(handles, names, loc="outside lower center", ncol=min(6, len(names)), fontsize=9, frameon=False)
    fig.suptitle(
        "median error against median chattering per condition (dashed: the Pareto front)\n"
        f"dotted: {1 / DYNAMIC_RANGE:g} x the largest error, smaller ones drawn on it",
        fontsize=10,
    )
    return fig


def plot_boxes(result: CompareResult, path: Path) -> Path:
    """Writes :func:`boxes_figure` to ``path``.

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.
    path : pathlib.Path
        The file; always written as PNG (a 128-colour palette), whatever its suffix.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    return _save_small(boxes_figure(result), path)


def boxes_figure(result: CompareResult) -> Any:
    """Per condition: box plots of each controller's tail error over the held-out runs that
    completed (log scale; whiskers at the 5th and 95th percentiles).

    Parameters
    ----------
    result : CompareResult
        What :func:`lfsmc.compare.compare` found.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per condition, at most 4 a row.
    """
    import matplotlib.ticker as mticker

    from ..plot._common import pyplot
    from ..plot.labels import column_label

    plt = pyplot()
    spec = result.spec
    fig, axes = _grid(plt, len(spec.conditions), height=3.4)
    names = [r.name for r in spec.rows]
    for ax, condition in zip(axes, spec.conditions):
        data = []
        for name in names:
            evaluation = result.evaluations[name, condition.name]
            values = evaluation.metric(spec.error)[0][~np.isin(evaluation.status[0], FAILED_STATUSES)]
            data.append(values[np.isfinite(values) & (values > 0)])
        largest = max((float(np.percentile(v, 95)) for v in data if v.size), default=math.nan)
        if math.isfinite(largest):
            floor = _floor(ax, np.concatenate(data), largest)
            data = [np.maximum(v, floor) if v.size else np.array([np.nan]) for v in data]
            ax.set_yscale("log")
            ax.yaxis.set_minor_formatter(mticker.NullFormatter())
        ax.boxplot(data, whis=(5, 95), showfliers=False)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=60, ha="right", fontsize=8)
        ax.set_title(condition.name, fontsize=10)
        ax.tick_params(axis="y", labelsize=8)
    for ax in axes[:: min(4, len(spec.conditions))]:
        ax.set_ylabel(column_label(spec.error), fontsize=9)
    fig.suptitle(
        f"{spec.error} over the held-out runs (boxes: quartiles; whiskers: 5th-95th percentile)\n"
        f"dotted: {1 / DYNAMIC_RANGE:g} x the largest 95th percentile, smaller values drawn on it",
        fontsize=10,
    )
    return fig


def _save_small(fig: Any, path: Path) -> Path:
    """Saves at :data:`_DPI` with an adaptive palette of 128 colours (the panels hold a few
    flat colours: a third of the RGBA file's size, nothing visible lost)."""
    import io

    import matplotlib.pyplot as plt
    from PIL import Image

    fh = io.BytesIO()
    fig.savefig(fh, dpi=_DPI, format="png")
    plt.close(fig)
    fh.seek(0)
    small = io.BytesIO()
    with Image.open(fh) as image:
        image.convert("RGB").quantize(colors=128).save(small, format="PNG", optimize=True)
    write_bytes(path, small.getvalue())
    return path
