"""The figures of a formation of ``[[robots]]`` (:func:`formation_figures`): every robot's
trajectory with the leader-follower links at a few instants, every follower's errors and
the root's tracking error, every robot's inputs. :func:`lfsmc.plot.plot_run` writes them
for a run of ``[[robots]]``."""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

# the helpers shared with plot/run.py, which imports the same list: the names repeat, no code
from ._common import (
    DESIRED,
    legend_outside,
    log_floor,
    plane,
    pyplot,
    reference_label,
    reference_path,
    robot_colors,
    run_title,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..simulate import SimulationResult

#: The file names :func:`lfsmc.plot.plot_run` writes for a formation of ``[[robots]]``.
FORMATION_FIGURES: tuple[str, ...] = (
    "formation_trajectories.png",
    "formation_errors.png",
    "formation_inputs.png",
)

#: The instants at which the formation's trajectories show its links (fractions of the run).
LINK_INSTANTS: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)

#: The markers of the front points at the first, the middle and the last link instants.
_START, _BETWEEN, _END = "o", "D", "s"


def link_samples(n: int) -> list[int]:
    """The samples of :data:`LINK_INSTANTS` in a run of ``n`` samples (distinct, in order).

    Parameters
    ----------
    n : int
        The run's number of samples N (at least 1).

    Returns
    -------
    list of int
        The sample indices k, each fraction f of the run rounded to ``round(f (n - 1))``.
    """
    return sorted({round(f * (n - 1)) for f in LINK_INSTANTS})


def formation_figures(result: SimulationResult) -> Iterator[tuple[str, Any]]:
    """The figures of :data:`FORMATION_FIGURES` for a formation of R robots, one at a time.

    - ``formation_trajectories.png``: every robot's front point (solid) and axle midpoint
      (dotted) in the plane, the reference dashed, and the leader-follower links with the
      front points at the samples of :data:`LINK_INSTANTS`;
    - ``formation_errors.png``: every follower's e_d [m] and e_alpha [rad] against the
      metrics bands, and the root's |chi* - chi| [m] on a log axis;
    - ``formation_inputs.png``: every robot's v [m/s] and omega [rad/s].

    Parameters
    ----------
    result : SimulationResult
        A run of ``[[robots]]`` with at least one sample.

    Returns
    -------
    iterator of (str, matplotlib.figure.Figure)
        The file name and its open figure; the caller closes it.
    """
    plt = pyplot()
    yield FORMATION_FIGURES[0], _trajectories(plt, result)
    yield FORMATION_FIGURES[1], _errors(plt, result)
    yield FORMATION_FIGURES[2], _inputs(plt, result)


def _trajectories(plt: Any, result: SimulationResult) -> Any:
    r = result.robots
    t = np.asarray(r.t)
    colors = robot_colors(len(r.names))
    roles = ["root" if p < 0 else f"follows {r.names[p]}" for p in r.leader_index]
    fig, ax = plt.subplots(figsize=(8.6, 6.0), layout="constrained")
    for i, name in enumerate(r.names):
        ax.plot(r.fronts[:, i, 0], r.fronts[:, i, 1], color=colors[i], lw=1.3, label=f"{name} ({roles[i]})")
        ax.plot(r.poses[:, i, 0], r.poses[:, i, 1], ":", color=colors[i], lw=0.8, alpha=0.6)
    rx, ry = reference_path(result)
    ax.plot(rx, ry, "--", color=DESIRED, lw=1.3, zorder=5, label=reference_label(result))
    samples = link_samples(len(t))
    for j, k in enumerate(samples):
        for i in r.followers:
            p = int(r.leader_index[i])
            ax.plot(
                [r.fronts[k, p, 0], r.fronts[k, i, 0]],
                [r.fronts[k, p, 1], r.fronts[k, i, 1]],
                "-",
                color="tab:gray",
                lw=1.0,
                alpha=0.8,
                zorder=6,
                label=f"leader-follower links at t = {', '.join(f'{t[m]:.3g}' for m in samples)} s"
                if j == 0 and i == r.followers[0]
                else None,
            )
        marker = _START if k == 0 else (_END if k == len(t) - 1 else _BETWEEN)
        ax.scatter(r.fronts[k, :, 0], r.fronts[k, :, 1], c=colors, s=22, zorder=7, marker=marker)
    # the markers' meaning, each its own legend entry (in grey: every robot has its colour)
    ax.plot([], [], _START, color="tab:gray", label="front points at t = 0")
    if len(samples) > 2:
        ax.plot([], [], _BETWEEN, color="tab:gray", label="front points at the links between")
    if len(samples) > 1:
        ax.plot([], [], _END, color="tab:gray", label=f"front points at the end (t = {t[-1]:.3g} s)")
    ax.plot([], [], ":", color="tab:gray", label="axle midpoints")
    plane(ax, f"A formation of {len(r.names)} robots: trajectories in the plane\n{run_title(result)}")
    return fig


def _errors(plt: Any, result: SimulationResult) -> Any:
    s = result.scenario
    r = result.robots
    t = np.asarray(r.t)
    colors = robot_colors(len(r.names))
    fig, axes = plt.subplots(3, 1, figsize=(9.0, 7.4), sharex=True, layout="constrained")
    bands = (s.metrics.band_d, s.metrics.band_alpha)
    for c, (ax, unit, sym) in enumerate(zip(axes[:2], ("m", "rad"), ("e_d", "e_\\alpha"))):
        for i in r.followers:
            ax.plot(t, r.e_eta[:, i, c], color=colors[i], lw=1.1, label=f"{r.names[i]}")
        ax.axhline(0.0, ls="--", color=DESIRED, lw=1.0, label="desired (0)")
        for sign in (1.0, -1.0):
            ax.axhline(
                sign * bands[c],
                ls="--",
                color="tab:gray",
                lw=1.0,
                label=f"metrics band ($\\pm${bands[c]:g} {unit})" if sign > 0 else None,
            )
        ax.set_ylabel(f"${sym}$ [{unit}]")
    root = int(np.flatnonzero(r.leader_index < 0)[0])
    err = r.reference - r.fronts[:, root]
    norm = np.hypot(err[:, 0], err[:, 1])
    floor = log_floor(norm)
    ax = axes[2]
    ax.semilogy(
        t, np.maximum(norm, floor), color=colors[root], lw=1.1, label=f"{r.names[root]} (root): $\\|\\chi^* - \\chi\\|$"
    )
    ax.axhline(
        s.metrics.band_leader, ls="--", color="tab:gray", lw=1.0, label=f"metrics band ({s.metrics.band_leader:g} m)"
    )
    ax.set_ylim(bottom=floor)
    ax.set_ylabel("$\\|\\chi^* - \\chi_{root}\\|$ [m]")
    ax.set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        legend_outside(ax, ncol=1 if len(r.followers) <= 12 else 2)
    axes[0].set_title(
        f"Every follower's error to its own leader, (d - d*, alpha - alpha*)\n{run_title(result)}", fontsize=10
    )
    return fig


def _inputs(plt: Any, result: SimulationResult) -> Any:
    r = result.robots
    t = np.asarray(r.t)
    colors = robot_colors(len(r.names))
    fig, axes = plt.subplots(2, 1, figsize=(8.6, 5.6), sharex=True, layout="constrained")
    for c, (ax, label) in enumerate(zip(axes, ("$v$ [m/s]", "$\\omega$ [rad/s]"))):
        for i, name in enumerate(r.names):
            ax.step(t, r.u[:, i, c], where="post", color=colors[i], lw=1.0, label=name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        legend_outside(ax, ncol=1 if len(r.names) <= 12 else 2)
    axes[1].set_xlabel("t [s]")
    axes[0].set_title(f"Every robot's control inputs (held over each sample)\n{run_title(result)}", fontsize=10)
    return fig
