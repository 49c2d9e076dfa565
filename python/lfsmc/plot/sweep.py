"""Figures of a sweep's table (``lfsmc plot-sweep``; the table is :mod:`lfsmc.sweep`'s, see
docs/studies.md): a heatmap of a metric over two columns, or box plots over one
(:func:`plot_sweep`, :func:`plot_sweep_file`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .._files import figure_format
from ..errors import ScenarioError
from ..physics import singular_distance
from ..sweep.table import read_results, results_base
from ._common import pyplot, save
from .labels import column_label

#: A numeric column with more distinct values than this is binned (e.g. d0, random draws).
SWEEP_MAX_LEVELS = 24

#: Bins of a binned column.
SWEEP_BINS = 20


def _swept_columns(frame: Any) -> list[str]:
    """The swept columns: those between ``seed`` and ``d0``."""
    cols = list(frame.columns)
    if "seed" in cols and "d0" in cols:
        return cols[cols.index("seed") + 1 : cols.index("d0")]
    return []


def _axis_label(frame: Any, column: str) -> str:
    """An axis's label: the column with its unit, or, for the set-number column of a zipped
    grid table (a swept column that is no scenario key, such as ``gains``), that it is one."""
    if column in _swept_columns(frame) and "." not in column and "[" not in column:
        return f"{column} [set number]"
    return column_label(column)


def _name(text: Any) -> str:
    """A column or metric name in a message: quoted, one line, at most 80 characters."""
    shown = " ".join(repr(text).split())
    return shown if len(shown) <= 80 else shown[:77] + "..."


def sweep_metric(frame: Any, metric: str) -> tuple[np.ndarray, str, bool]:
    """A plot metric of a sweep table: (one value per run, its label, whether it is a rate).

    ``"success"`` is 1 for a converged run, else 0 (its mean is the success rate); a boolean
    column (``collision``, ``saturated``, ``singular_engaged``) is a rate too, and so is
    ``"COLUMN=VALUE"`` (e.g. ``"status=diverged"``); any numeric column is itself.

    Parameters
    ----------
    frame : pandas.DataFrame
        A sweep's table (:func:`lfsmc.sweep.read_results`).
    metric : str
        ``"success"``, a column of the table (``rms_e_d``, ``collision``), or
        ``"COLUMN=VALUE"``.

    Returns
    -------
    values : numpy.ndarray
        One float per run (1.0 / 0.0 for a rate; NaN where a run has none).
    label : str
        The axis label, with its unit (``[share of runs]`` for a rate).
    rate : bool
        Whether the values are a rate (averaged, on [0, 1]) rather than a quantity (a median).

    Raises
    ------
    ScenarioError
        The metric names no column, a column that is not numeric, or one without a finite
        value.
    """
    if metric == "success":
        return (frame["status"].to_numpy() == "converged").astype(float), "converged (success) [share of runs]", True
    if "=" in metric and metric.split("=", 1)[0] in frame.columns:
        column, value = metric.split("=", 1)
        hit = frame[column].astype(str).to_numpy() == value
        return hit.astype(float), f"{column} = {value} [share of runs]", True
    if metric not in frame.columns:
        raise ScenarioError(
            f'metric {_name(metric)}: not a column of the table (use "success", a metric such as '
            "rms_e_d, a boolean column such as collision, or COLUMN=VALUE such as status=diverged)"
        )
    values = frame[metric]
    if values.dtype == bool:
        return values.to_numpy().astype(float), f"{metric} [share of runs]", True
    if metric == "converged":
        return values.to_numpy().astype(float), "converged [share of runs]", True
    try:
        numbers = values.to_numpy(dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"metric {_name(metric)}: is not numeric; try {metric}=VALUE for a rate") from None
    if not np.isfinite(numbers).any():
        raise ScenarioError(
            f"metric {_name(metric)}: no run of the table has a finite value ({len(numbers)} runs; "
            "runs that never started or stopped early have none): nothing to plot"
        )
    return numbers, column_label(metric), False


def _fmt(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return f"{value:.3g}"
    return str(value)


def _levels(frame: Any, column: str, kind: str) -> tuple[np.ndarray, list[str], np.ndarray | None]:
    """(level code per run, level labels, bin edges or None) of an axis column."""
    if column not in frame.columns:
        swept = ", ".join(_swept_columns(frame)) or "none"
        raise ScenarioError(f"{kind} {_name(column)}: not a column of the table (swept: {swept}; also d0, alpha0)")
    values = frame[column]
    numeric = values.dtype.kind in "fiu"
    uniques = values.dropna().unique()
    if not len(uniques):
        raise ScenarioError(f"{kind} {_name(column)}: the column holds no value: nothing to plot")
    if numeric and len(uniques) > SWEEP_MAX_LEVELS:
        v = values.to_numpy(dtype=float)
        finite = v[np.isfinite(v)]
        if not len(finite):
            raise ScenarioError(f"{kind} {_name(column)}: the column holds no finite value: nothing to plot")
        lo, hi = float(finite.min()), float(finite.max())
        if hi == lo:
            hi = lo + 1.0
        edges = np.linspace(lo, hi, SWEEP_BINS + 1)
        codes = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, SWEEP_BINS - 1)
        codes = np.where(np.isfinite(v), codes, -1)
        centres = 0.5 * (edges[:-1] + edges[1:])
        return codes, [f"{c:.3g}" for c in centres], edges
    levels = sorted(uniques.tolist()) if numeric else sorted(map(str, uniques))
    index = {lv: i for i, lv in enumerate(levels)}
    key = values.tolist() if numeric else values.astype(str).tolist()
    codes = np.array([index.get(k, -1) for k in key])
    return codes, [_fmt(lv) for lv in levels], None


def _facets(frame: Any, used: set[str]) -> list[tuple[str, np.ndarray]]:
    """One (title, row mask) per combination of the string- or bool-valued swept columns not on an axis.

    A column that the axes' columns already determine (swept together with one of them in a
    zipped table, such as leader.law with follower.law) makes no panels of its own.
    """
    axes = [c for c in used if c in frame.columns and frame[c].dtype.kind != "f"]  # categorical axes
    columns = [
        c
        for c in _swept_columns(frame)
        if c not in used
        and frame[c].dtype.kind not in "fiu"
        and frame[c].nunique() > 1
        and not (axes and (frame.groupby(axes)[c].nunique() <= 1).all())
    ]
    if not columns:
        return [("", np.ones(len(frame), dtype=bool))]
    groups = frame.groupby(columns, sort=True).indices
    if len(groups) > 8:
        raise ScenarioError(
            f"{len(groups)} panels (one per value of {', '.join(columns)}): too many; put one on an axis"
        )
    out = []
    for values, rows in groups.items():
        values = values if isinstance(values, tuple) else (values,)
        mask = np.zeros(len(frame), dtype=bool)
        mask[rows] = True
        out.append((", ".join(f"{c} = {v}" for c, v in zip(columns, values)), mask))
    return out


def _ticks(ax: Any, axis: str, labels: list[str], edges: np.ndarray | None) -> None:
    if edges is not None:
        return  # real coordinates
    step = max(1, math.ceil(len(labels) / 12))
    ticks = list(range(0, len(labels), step))
    if axis == "x":
        ax.set_xticks(ticks, [labels[i] for i in ticks], rotation=45 if max(map(len, labels)) > 5 else 0)
    else:
        ax.set_yticks(ticks, [labels[i] for i in ticks])


def _singular_overlay(ax: Any, x: str, y: str, l: float | None, xe: Any, ye: Any) -> Any:
    """On an (alpha0, d0) map: the singular bearings cos(alpha) = -l/d (docs/model.md); the
    dashed line, for the legend (None where there is none)."""
    if l is None or xe is None or ye is None or {x, y} != {"alpha0", "d0"}:
        return None
    alpha = np.linspace(-np.pi, np.pi, 721)
    d = singular_distance(alpha, l)
    d = np.where(d <= (ye if y == "d0" else xe)[-1], d, np.nan)
    xs, ys = (alpha, d) if x == "alpha0" else (d, alpha)
    ax.plot(xs, ys, color="white", lw=2.4)
    (line,) = ax.plot(xs, ys, color="black", lw=1.1, ls="--", label=f"det B = 0 (cos alpha = -l/d, l = {l:g} m)")
    return line


#: The colours of a heatmap's cells without a value: no run fell in the cell; runs fell in
#: it but none has a finite value of the metric (they stopped before it was defined).
NO_RUN_COLOR, NO_VALUE_COLOR = "#e4e4e4", "#a8a8a8"


def _empty_cells(ax: Any, gx: np.ndarray, gy: np.ndarray, grid: np.ndarray, count: np.ndarray) -> set[str]:
    """Draws the cells without a value in grey, one shade per reason; returns the reasons
    drawn (keys of :func:`_empty_legend`)."""
    import matplotlib.colors as mcolors

    reason = np.full(grid.shape, np.nan)
    reason[count == 0] = 0.0
    reason[(count > 0) & ~np.isfinite(grid)] = 1.0
    if np.isnan(reason).all():
        return set()
    ax.pcolormesh(
        gx,
        gy,
        np.ma.masked_invalid(reason),
        cmap=mcolors.ListedColormap([NO_RUN_COLOR, NO_VALUE_COLOR]),
        norm=mcolors.Normalize(0.0, 1.0),
        shading="flat",
    )
    return {"no run" if r == 0 else "no value" for r in np.unique(reason[np.isfinite(reason)])}


def _empty_legend(reasons: set[str], metric: str) -> list[Any]:
    """The legend's patches of the grey cells."""
    from matplotlib.patches import Patch

    out = []
    if "no run" in reasons:
        out.append(Patch(facecolor=NO_RUN_COLOR, edgecolor="0.5", label="no run in this cell"))
    if "no value" in reasons:
        out.append(
            Patch(
                facecolor=NO_VALUE_COLOR,
                edgecolor="0.5",
                label=f"runs, but none with a finite {metric} (stopped early)",
            )
        )
    return out


def plot_sweep(
    frame: Any, *, x: str, y: str | None = None, metric: str = "success", singular_l: float | None = None
) -> Any:
    """A sweep's figure: a heatmap of ``metric`` over two columns, or box plots over one.

    Heatmap cells hold the rate (``success``, booleans, ``COLUMN=VALUE``) or the median of
    a numeric metric over the runs in the cell; box plots show the distribution per value
    of ``x`` (a bar of the rate for rates). Numeric columns with more than
    ``SWEEP_MAX_LEVELS`` distinct values (``d0``, random draws) are binned into
    ``SWEEP_BINS`` equal bins. Swept string columns that are on no axis (``plant.kind``)
    give one panel per value. With ``singular_l`` (robot.l) an (alpha0, d0) map shows the
    singular bearings cos(alpha) = -l/d.

    Parameters
    ----------
    frame : pandas.DataFrame
        A sweep's table (:func:`lfsmc.sweep.read_results`).
    x : str
        The column on the x axis (a swept column, ``d0``, ``alpha0``).
    y : str, optional
        The column on the y axis: a heatmap; without it, box plots over ``x``.
    metric : str
        What is drawn (:func:`sweep_metric`): ``"success"`` (the default), a metric or
        boolean column, or ``"COLUMN=VALUE"``.
    singular_l : float, optional
        robot.l [m] of the sweep's base scenario: an (alpha0, d0) heatmap whose axes are both
        binned shows the singular bearings.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not saved; :func:`lfsmc.plot.save_figure` writes it).

    Raises
    ------
    ScenarioError
        A column or metric the table does not have, a column without a value, or more than
        8 panels.
    """
    plt = pyplot()
    import matplotlib.colors as mcolors

    values, label, rate = sweep_metric(frame, metric)
    xc, xl, xe = _levels(frame, x, "x")
    facets = _facets(frame, {x} | ({y} if y else set()))
    n = len(facets)
    if y is None:
        fig, axes = plt.subplots(
            1,
            n,
            figsize=(max(7.0, (0.45 * len(xl) + 2.5) * (n if n < 3 else n * 0.7)), 4.4),
            squeeze=False,
            sharey=True,
            layout="constrained",
        )
        for ax, (title, mask) in zip(axes[0], facets):
            _box(ax, values[mask], xc[mask], xl, xe, rate)
            ax.set_xlabel(_axis_label(frame, x))
            ax.set_title(title, fontsize=9)
        axes[0][0].set_ylabel(label)
        fig.suptitle(f"{label} over {x} ({len(frame)} runs)", fontsize=10)
        return fig
    yc, yl, ye = _levels(frame, y, "y")
    grids = []
    for _, mask in facets:
        grid = np.full((len(yl), len(xl)), np.nan)
        count = np.zeros((len(yl), len(xl)), dtype=int)
        ok = mask & (xc >= 0) & (yc >= 0)
        cells: dict[tuple[int, int], list[float]] = {}
        for i, j, v in zip(yc[ok], xc[ok], values[ok]):
            cells.setdefault((int(i), int(j)), []).append(v)
        for (i, j), vs in cells.items():
            arr = np.asarray(vs)
            count[i, j] = len(arr)
            arr = arr[~np.isnan(arr)]
            if len(arr):
                grid[i, j] = arr.mean() if rate else np.median(arr)
        grids.append((grid, count))
    finite = np.concatenate([g[np.isfinite(g)] for g, _ in grids]) if grids else np.array([])
    if rate:
        norm = mcolors.Normalize(0.0, 1.0)
    elif len(finite) and finite.min() > 0 and finite.max() > 50 * finite.min():  # no overflow at 1e300 / 1e-300
        norm = mcolors.LogNorm(finite.min(), finite.max())
    else:
        norm = mcolors.Normalize(*(finite.min(), finite.max()) if len(finite) else (0.0, 1.0))
    cmap = plt.get_cmap("viridis")
    width = 5.2 if xe is not None else max(4.6, 0.5 * len(xl) + 2.2)
    fig, axes = plt.subplots(
        1, n, figsize=(max(width * n + 1.0, 7.5), 5.0), squeeze=False, sharey=True, layout="constrained"
    )
    reasons: set[str] = set()
    overlay = None
    for ax, (title, _), (grid, count) in zip(axes[0], facets, grids):
        gx = xe if xe is not None else np.arange(len(xl) + 1) - 0.5
        gy = ye if ye is not None else np.arange(len(yl) + 1) - 0.5
        mesh = ax.pcolormesh(gx, gy, np.ma.masked_invalid(grid), cmap=cmap, norm=norm, shading="flat")
        reasons |= _empty_cells(ax, gx, gy, grid, count)
        if grid.size <= 144:
            for i in range(grid.shape[0]):
                for j in range(grid.shape[1]):
                    if count[i, j] and np.isfinite(grid[i, j]):
                        cx = 0.5 * (gx[j] + gx[j + 1])
                        cy = 0.5 * (gy[i] + gy[i + 1])
                        shade = norm(grid[i, j])
                        ax.text(
                            cx,
                            cy,
                            f"{grid[i, j]:.2f}" if rate else f"{grid[i, j]:.2g}",
                            ha="center",
                            va="center",
                            fontsize=7,
                            color="black" if shade > 0.6 else "white",
                        )
        _ticks(ax, "x", xl, xe)
        _ticks(ax, "y", yl, ye)
        overlay = _singular_overlay(ax, x, y, singular_l, xe, ye) or overlay
        ax.set_xlabel(_axis_label(frame, x))
        ax.set_title(title, fontsize=9)
    axes[0][0].set_ylabel(_axis_label(frame, y))
    what = label if rate else f"median {label}"
    scale = " (log scale)" if isinstance(norm, mcolors.LogNorm) else ""
    fig.colorbar(mesh, ax=list(axes[0]), label=f"{what} of the runs in a cell{scale}", shrink=0.9)
    handles = ([overlay] if overlay is not None else []) + _empty_legend(reasons, metric)
    if handles:  # below the panels, off the data
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"{what} over {x} and {y} ({len(frame)} runs)", fontsize=10)
    return fig


def _box(ax: Any, values: np.ndarray, codes: np.ndarray, labels: list[str], edges: Any, rate: bool) -> None:
    positions = np.arange(len(labels))
    per = [values[(codes == k) & ~np.isnan(values)] for k in positions]
    if rate:
        means = [v.mean() if len(v) else np.nan for v in per]
        ax.bar(positions, means, color="tab:blue", alpha=0.8)
        for p, m, v in zip(positions, means, per):
            if len(v):
                ax.text(p, m + 0.01, f"{m:.2f}", ha="center", va="bottom", fontsize=7)
        ax.set_ylim(0, 1.08)
    else:
        finite = [v[np.isfinite(v)] for v in per]
        keep = [i for i, v in enumerate(finite) if len(v)]
        ax.boxplot(
            [finite[i] for i in keep],
            positions=[positions[i] for i in keep],
            widths=0.6,
            flierprops={"markersize": 2, "alpha": 0.4},
        )
        allv = np.concatenate(finite) if finite else np.array([])
        if len(allv) and allv.min() > 0 and allv.max() > 100 * allv.min():  # no overflow at 1e300 / 1e-300
            ax.set_yscale("log")
    step = max(1, math.ceil(len(labels) / 14))
    ticks = list(range(0, len(labels), step))
    ax.set_xticks(ticks, [labels[i] for i in ticks], rotation=45 if max(map(len, labels)) > 5 else 0)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.grid(True, axis="y", alpha=0.3)


def plot_sweep_file(
    results_path: str | Path, *, x: str, y: str | None = None, metric: str = "success", out: str | Path
) -> Path:
    """Reads a sweep's table (.parquet or .csv), draws :func:`plot_sweep`, writes ``out``.

    On a parquet written by ``lfsmc sweep`` the base scenario's robot.l is known, so an
    (alpha0, d0) map shows the singular bearings. ``out``'s suffix names the format (.png,
    .pdf, .svg, ...); the file is written aside and renamed into place.

    Parameters
    ----------
    results_path : path
        The sweep's table, ``.parquet`` or ``.csv``.
    x : str
        The column on the x axis.
    y : str, optional
        The column on the y axis (a heatmap); without it, box plots over ``x``.
    metric : str
        What is drawn (:func:`sweep_metric`).
    out : path
        The figure's file.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ScenarioError
        A table that cannot be read or is not a sweep's, a column or metric it does not
        have, nothing to draw.
    FileError
        ``out`` has no suffix matplotlib writes, or cannot be written.
    """
    figure_format(out, "out")
    frame = read_results(results_path)
    base = results_base(results_path)
    singular_l = None if base is None or "robot.l" in frame.columns else base.robot.l
    fig = plot_sweep(frame, x=x, y=y, metric=metric, singular_l=singular_l)
    return save(fig, Path(out))
