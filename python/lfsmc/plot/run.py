"""The paper's Figs. 3-7 for a run of the pair (:func:`run_figures`), and :func:`plot_run`,
which writes them, or a formation's figures (:mod:`lfsmc.plot.formation`) for a run of
``[[robots]]``."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import make_folder
from ..errors import ScenarioError
from ..physics import achieved_velocity, singular_bearing, wheel_setpoints
from . import _common
from ._common import (
    DESIRED,
    FOLLOWER,
    LEADER,
    legend_outside,
    log_floor,
    plane,
    pyplot,
    reference_label,
    reference_path,
    run_title,
)
from .formation import formation_figures

if TYPE_CHECKING:  # pragma: no cover
    from ..simulate import SimulationResult

#: The file names :func:`plot_run` writes, in the paper's order (Figs. 3-7).
RUN_FIGURES: tuple[str, ...] = (
    "fig3_trajectories.png",
    "fig4_leader_error.png",
    "fig5_leader_inputs.png",
    "fig6_formation.png",
    "fig7_follower_inputs.png",
)


def plot_run(result: SimulationResult, out_dir: str | Path) -> list[Path]:
    """Draws the paper's Figs. 3-7 for one run into ``out_dir`` (created if needed).

    - Fig. 3: the front points and axle midpoints of both robots in the plane, with the
      reference trajectory chi*(t) dashed;
    - Fig. 4: the leader's front-point error chi* - chi_L per component [m] and its norm
      (log scale) against the metrics band;
    - Fig. 5: the leader's inputs v_L [m/s] and omega_L [rad/s] (commanded, and achieved
      from the true poses), and the wheel-speed set points [rad/s] against the motors'
      no-load speed;
    - Fig. 6: d [m] and alpha [rad] against d* and alpha* (dashed);
    - Fig. 7: the follower's inputs, as Fig. 5.

    A formation of ``[[robots]]`` (any number of robots) gets the figures of
    :data:`~lfsmc.plot.formation.FORMATION_FIGURES` instead
    (:func:`~lfsmc.plot.formation.formation_figures`).

    Parameters
    ----------
    result : SimulationResult
        The run (any plant, any length, completed or stopped early).
    out_dir : str or path-like
        The folder of the figures; created with its parents if needed.

    Returns
    -------
    list of Path
        The written PNG files, in the order of :data:`RUN_FIGURES` (or of
        ``FORMATION_FIGURES``).

    Raises
    ------
    ScenarioError
        The run has no sample (it stopped at t = 0): there is nothing to draw.
    FileError
        The folder or a figure cannot be written.
    """
    if len(result.t) == 0:
        why = f": {result.stop[1]}" if result.stop else ""
        raise ScenarioError(f"the run has no samples (it stopped at t = 0{why}): nothing to plot")
    out = make_folder(out_dir, "--out")
    figures = formation_figures(result) if result.scenario.robots else run_figures(result)
    # a run that stopped on a non-finite value has inputs near overflow: drawn as they are
    with np.errstate(all="ignore"):
        return [_common.save(fig, out / name) for name, fig in figures]


def run_figures(result: SimulationResult) -> Iterator[tuple[str, Any]]:
    """The paper's Figs. 3-7 of a run of the pair (see :func:`plot_run`), one at a time.

    Parameters
    ----------
    result : SimulationResult
        A run with at least one sample.

    Returns
    -------
    iterator of (str, matplotlib.figure.Figure)
        The file name of :data:`RUN_FIGURES` and its open figure; the caller closes it.
    """
    plt = pyplot()
    run = run_title(result)
    yield RUN_FIGURES[0], _trajectories(plt, result, f"Fig. 3: trajectories in the plane\n{run}")
    yield RUN_FIGURES[1], _leader_error(plt, result, f"Fig. 4: the leader's front-point error\n{run}")
    yield RUN_FIGURES[2], _inputs(plt, result, "leader", LEADER, f"Fig. 5: the leader's control inputs\n{run}")
    yield (
        RUN_FIGURES[3],
        _formation(plt, result, f"Fig. 6: distance and heading angle against $d^*$, $\\alpha^*$\n{run}"),
    )
    yield RUN_FIGURES[4], _inputs(plt, result, "follower", FOLLOWER, f"Fig. 7: the follower's control inputs\n{run}")


def _trajectories(plt: Any, result: SimulationResult, title: str) -> Any:
    """Fig. 3: both robots' front points and axle midpoints, the reference dashed."""
    t = np.asarray(result.t)
    fig, ax = plt.subplots(figsize=(8.6, 6.0), layout="constrained")
    leader, follower = np.asarray(result.leader), np.asarray(result.follower)
    lf, ff = np.asarray(result.leader_front), np.asarray(result.follower_front)
    ax.plot(lf[:, 0], lf[:, 1], color=LEADER, lw=1.6, label="leader front point $\\chi_L$")
    ax.plot(ff[:, 0], ff[:, 1], color=FOLLOWER, lw=1.4, label="follower front point $\\chi_F$")
    ax.plot(leader[:, 0], leader[:, 1], ":", color=LEADER, lw=1.0, alpha=0.7, label="leader axle midpoint")
    ax.plot(follower[:, 0], follower[:, 1], ":", color=FOLLOWER, lw=1.0, alpha=0.7, label="follower axle midpoint")
    rx, ry = reference_path(result)
    # drawn last, so the desired path stays visible on top of a leader that tracks it
    ax.plot(rx, ry, "--", color=DESIRED, lw=1.3, zorder=5, label=reference_label(result))
    ax.plot(lf[0, 0], lf[0, 1], "o", color=LEADER, ms=7, zorder=6, label="start (t = 0)")
    ax.plot(ff[0, 0], ff[0, 1], "o", color=FOLLOWER, ms=7, zorder=6)
    ax.plot(lf[-1, 0], lf[-1, 1], "s", color=LEADER, ms=7, zorder=6, label=f"end (t = {float(t[-1]):g} s)")
    ax.plot(ff[-1, 0], ff[-1, 1], "s", color=FOLLOWER, ms=7, zorder=6)
    plane(ax, title)
    return fig


def _leader_error(plt: Any, result: SimulationResult, title: str) -> Any:
    """Fig. 4: chi* - chi_L per component, and its norm on a log axis against the band."""
    t = np.asarray(result.t)
    err = np.asarray(result.reference) - np.asarray(result.leader_front)
    norm = np.hypot(err[:, 0], err[:, 1])
    band = result.scenario.metrics.band_leader
    fig, axes = plt.subplots(3, 1, figsize=(9.0, 6.6), sharex=True, layout="constrained")
    for ax, y, label in zip(
        axes, (err[:, 0], err[:, 1]), ("$\\chi^*_x - \\chi_{xL}$ [m]", "$\\chi^*_y - \\chi_{yL}$ [m]")
    ):
        ax.plot(t, y, color=LEADER, lw=1.1, label=label.split(" [")[0])
        ax.axhline(0.0, ls="--", color=DESIRED, lw=1.0, label="desired (0)")
        ax.set_ylabel(label)
    ax = axes[2]
    floor = log_floor(norm)
    ax.semilogy(t, np.maximum(norm, floor), color=LEADER, lw=1.1, label="$\\|\\chi^* - \\chi_L\\|$")
    ax.axhline(band, ls="--", color="tab:gray", lw=1.0, label=f"metrics band ({band:g} m)")
    ax.set_ylim(bottom=floor)
    ax.set_ylabel("$\\|\\chi^* - \\chi_L\\|$ [m]")
    ax.set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        legend_outside(ax)
    axes[0].set_title(title, fontsize=10)
    return fig


def _formation(plt: Any, result: SimulationResult, title: str) -> Any:
    """Fig. 6: d and alpha against d* and alpha* (dashed), with the singular bearing."""
    s = result.scenario
    t = np.asarray(result.t)
    fig, axes = plt.subplots(2, 1, figsize=(9.0, 5.4), sharex=True, layout="constrained")
    axes[0].plot(t, result.d, color=FOLLOWER, lw=1.2, label="$d$")
    axes[0].axhline(s.formation.d_star, ls="--", color=DESIRED, lw=1.2, label=f"$d^*$ = {s.formation.d_star:g} m")
    axes[0].set_ylabel("d [m]")
    alpha_star = math.remainder(s.formation.alpha_star, 2.0 * math.pi)
    axes[1].plot(t, result.alpha, color=FOLLOWER, lw=1.2, label="$\\alpha$")
    axes[1].axhline(alpha_star, ls="--", color=DESIRED, lw=1.2, label=f"$\\alpha^*$ = {alpha_star:.4g} rad")
    # where B is singular (docs/model.md), on alpha*'s side
    side = -1.0 if alpha_star < 0 else 1.0
    axes[1].plot(
        t,
        side * singular_bearing(result.d, s.robot.l),
        ":",
        color="tab:gray",
        lw=1.2,
        label="singular bearing of B: $\\cos\\alpha = -l/d$",
    )
    axes[1].set_ylabel("$\\alpha$ [rad]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        legend_outside(ax)
    axes[0].set_title(title, fontsize=10)
    return fig


def _inputs(plt: Any, result: SimulationResult, who: str, color: str, title: str) -> Any:
    """Figs. 5 and 7: v [m/s] and omega [rad/s] held over each sample (step plot) with the
    achieved body velocity, and the wheel-speed set points against the no-load speed."""
    s = result.scenario
    t = np.asarray(result.t)
    u = np.asarray(result[f"u_{who}"])
    got = achieved_velocity(result, who)
    wheels = wheel_setpoints(result, who)
    sub = "L" if who == "leader" else "F"
    fig, axes = plt.subplots(3, 1, figsize=(9.4, 7.0), sharex=True, layout="constrained")
    for ax, i, name, unit in ((axes[0], 0, f"v_{sub}", "m/s"), (axes[1], 1, f"\\omega_{sub}", "rad/s")):
        ax.step(t, u[:, i], where="post", color=color, lw=1.2, label=f"${name}$ commanded")
        ax.plot(t, got[:, i], color="tab:gray", lw=0.8, alpha=0.9, label=f"${name}$ achieved (from the true poses)")
        ax.set_ylabel(f"${name}$ [{unit}]")
    ax = axes[2]
    ax.step(t, wheels[:, 0], where="post", color=color, lw=1.0, label="right wheel set point")
    ax.step(t, wheels[:, 1], where="post", color=color, lw=1.0, ls="-.", alpha=0.7, label="left wheel set point")
    limit = s.plant.free_speed
    for sign in (1.0, -1.0):
        ax.axhline(
            sign * limit,
            ls="--",
            color=DESIRED,
            lw=1.0,
            label=f"$\\pm$ no-load speed at {s.plant.voltage:g} V" if sign > 0 else None,
        )
    ax.set_ylabel("wheel speed [rad/s]")
    ax.set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        legend_outside(ax)
    axes[0].set_title(title, fontsize=10)
    return fig
