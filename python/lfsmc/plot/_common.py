"""What every figure of :mod:`lfsmc.plot` shares: pyplot on the Agg backend, the resolution,
atomic saving, the colours of robots, a run's title line and the reference path.

matplotlib's non-interactive Agg backend is selected inside :func:`pyplot` (never at import,
never ``pyplot.show``), so plotting works on a machine without a display.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import save_figure

if TYPE_CHECKING:  # pragma: no cover
    from ..simulate import SimulationResult

#: Dots per inch of every figure lfsmc writes: the narrowest figure (7 inches) is then
#: 1,050 pixels wide.
DPI = 150

LEADER = "tab:blue"
FOLLOWER = "tab:red"
DESIRED = "black"


def pyplot() -> Any:
    """pyplot with the Agg backend (selected here, not at import).

    Returns
    -------
    module
        ``matplotlib.pyplot``, its backend Agg.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


# save's Returns and Raises are every figure writer's (plot_sweep_file, tune's plot_history):
# each public writer carries its own numpydoc, so the blocks repeat by design.
def save(fig: Any, path: Path) -> Path:
    """Writes the figure atomically (aside, then renamed) at :data:`DPI` in the format of
    its suffix, and closes it (whether or not the write succeeded).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : path
        The file; its suffix names the format (``.png``, ``.pdf``, ``.svg``, ...).

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    FileError
        The suffix is not a format matplotlib writes, or the file cannot be written.
    """
    import matplotlib.pyplot as plt

    try:
        return save_figure(fig, path, dpi=DPI)
    finally:
        plt.close(fig)


def run_title(result: SimulationResult) -> str:
    """One line naming the run: plant, sampling, sensing, disturbances."""
    s = result.scenario
    parts = [f"{s.plant.kind} plant", f"Ts = {s.sim.ts * 1e3:g} ms"]
    m = s.measurement
    if m.position_resolution > 0 or m.heading_resolution > 0:
        parts.append("quantised poses")
    if m.position_noise > 0 or m.heading_noise > 0:
        parts.append("noisy poses")
    for who in ("leader", "follower"):
        kind = getattr(s.disturbance, who).kind
        if kind != "none":
            parts.append(f"{kind} disturbance on the {who}")
    if not result.completed:
        parts.append(f"STOPPED at t = {float(result.t[-1]):.3g} s")
    return ", ".join(parts)


def plane(ax: Any, title: str) -> None:
    """The trajectory figures' axes: x, y in metres to scale, a grid, the legend outside."""
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    legend_outside(ax)


def legend_outside(ax: Any, fontsize: float = 8, **kwargs: Any) -> Any:
    """The axes' legend to the right of it, off the data (constrained layout makes room).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes whose labelled artists the legend lists.
    fontsize : float
        The legend's font size [pt].
    **kwargs
        Passed on to ``ax.legend``.

    Returns
    -------
    matplotlib.legend.Legend
        The legend.
    """
    return ax.legend(
        fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, framealpha=0.9, **kwargs
    )


def log_floor(values: np.ndarray) -> float:
    """The lower limit of a log axis of non-negative ``values``: half the smallest positive
    one (zeros are drawn on it), at least 1e-9."""
    positive = values[values > 0]
    return max(1e-9, 0.5 * float(positive.min())) if positive.size else 1e-9


def robot_colors(n: int) -> list[Any]:
    """One color a robot: tab10's, then tab20's, then a sampled colormap for many robots.

    Parameters
    ----------
    n : int
        The number of robots R.

    Returns
    -------
    list
        ``n`` RGBA colours, robot i's at index i: tab10's for up to 10 robots, tab20's for up
        to 20, else evenly sampled from turbo.
    """
    import matplotlib

    if n <= 10:
        return [matplotlib.colormaps["tab10"](i) for i in range(n)]
    if n <= 20:
        return [matplotlib.colormaps["tab20"](i) for i in range(n)]
    return [matplotlib.colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n)]


def reference_path(result: SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """The reference's path to draw: the whole circle of a circular reference, else
    chi*(t_k) over the run.

    Parameters
    ----------
    result : SimulationResult
        The run.

    Returns
    -------
    x, y : numpy.ndarray
        The path's coordinates [m].
    """
    s = result.scenario
    if s.reference.kind == "circle":
        phi = np.linspace(0.0, 2.0 * math.pi, 721)
        cx, cy = s.reference.center
        return cx + s.reference.radius * np.cos(phi), cy + s.reference.radius * np.sin(phi)
    ref = np.asarray(result.reference)
    return ref[:, 0], ref[:, 1]


def reference_label(result: SimulationResult) -> str:
    """The legend entry of the reference path."""
    ref = result.scenario.reference
    return f"reference $\\chi^*$ ({ref.kind}, r = {ref.radius:g} m)"
