"""Figures of a run: the analogues of the paper's Figs. 3-7 (:func:`plot_run`), and for a
formation of ``[[robots]]`` its trajectories, errors and inputs (:data:`FORMATION_FIGURES`).

matplotlib's non-interactive Agg backend is selected inside every function (never
``pyplot.show``), so plotting works on a machine without a display.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._files import figure_format, make_folder, save_figure
from .errors import ScenarioError
from .physics import achieved_velocity, singular_bearing, singular_distance, wheel_setpoints
from .sweep.table import read_results, results_base

if TYPE_CHECKING:  # pragma: no cover
    from .simulate import SimulationResult

#: The file names :func:`plot_run` writes, in the paper's order (Figs. 3-7).
RUN_FIGURES: tuple[str, ...] = (
    "fig3_trajectories.png",
    "fig4_leader_error.png",
    "fig5_leader_inputs.png",
    "fig6_formation.png",
    "fig7_follower_inputs.png",
)

#: The file names :func:`plot_run` writes for a formation of ``[[robots]]``.
FORMATION_FIGURES: tuple[str, ...] = (
    "formation_trajectories.png",
    "formation_errors.png",
    "formation_inputs.png",
)

#: The instants at which the formation's trajectories show its links (fractions of the run).
LINK_INSTANTS: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)

_DPI = 130
_LEADER = "tab:blue"
_FOLLOWER = "tab:red"
_DESIRED = "black"


def _pyplot() -> Any:
    """pyplot with the Agg backend (selected here, not at import)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _title(result: SimulationResult) -> str:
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


def _plane(ax: Any, title: str) -> None:
    """The trajectory figures' axes: x, y in metres to scale, a grid, the legend outside."""
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), framealpha=0.9)


def _save(fig: Any, path: Path) -> Path:
    """Writes the figure atomically (aside, then renamed) in the format of its suffix."""
    import matplotlib.pyplot as plt

    try:
        return save_figure(fig, path, dpi=_DPI)
    finally:
        plt.close(fig)


def plot_run(result: SimulationResult, out_dir: str | Path) -> list[Path]:
    """Draws the paper's Figs. 3-7 for one run into ``out_dir`` (created if needed).

    Returns the written PNG paths, in the order of :data:`RUN_FIGURES`:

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
    :data:`FORMATION_FIGURES` instead (see :func:`_plot_formation`): every robot's
    trajectory with the leader-follower links at the instants of :data:`LINK_INSTANTS`;
    every follower's e_d and e_alpha and the root's tracking error; every robot's inputs.

    Raises
    ------
    ScenarioError
        The run has no sample (it stopped at t = 0): there is nothing to draw.
    """
    if len(result.t) == 0:
        why = f": {result.stop[1]}" if result.stop else ""
        raise ScenarioError(f"the run has no samples (it stopped at t = 0{why}): nothing to plot")
    out = make_folder(out_dir, "--out")
    # a run that stopped on a non-finite value has inputs near overflow: drawn as they are
    with np.errstate(all="ignore"):
        if result.scenario.robots:
            return _plot_formation(result, out)
        return _plot_run(result, out)


def robot_colors(n: int) -> list[Any]:
    """One color a robot: tab10's, then tab20's, then a sampled colormap for many robots."""
    import matplotlib

    if n <= 10:
        return [matplotlib.colormaps["tab10"](i) for i in range(n)]
    if n <= 20:
        return [matplotlib.colormaps["tab20"](i) for i in range(n)]
    return [matplotlib.colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n)]


def reference_path(result: SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """The reference's path to draw: the whole circle of a circular reference, else
    chi*(t_k) over the run."""
    s = result.scenario
    if s.reference.kind == "circle":
        phi = np.linspace(0.0, 2.0 * math.pi, 721)
        cx, cy = s.reference.center
        return cx + s.reference.radius * np.cos(phi), cy + s.reference.radius * np.sin(phi)
    ref = np.asarray(result.reference)
    return ref[:, 0], ref[:, 1]


def _link_samples(n: int) -> list[int]:
    """The samples of :data:`LINK_INSTANTS` in a run of n samples (distinct, in order)."""
    return sorted({round(f * (n - 1)) for f in LINK_INSTANTS})


def _plot_formation(result: SimulationResult, out: Path) -> list[Path]:
    """The figures of :data:`FORMATION_FIGURES` for a formation of R robots."""
    plt = _pyplot()
    s = result.scenario
    r = result.robots
    t = np.asarray(r.t)
    run = _title(result)
    colors = robot_colors(len(r.names))
    roles = ["root" if p < 0 else f"follows {r.names[p]}" for p in r.leader_index]
    paths: list[Path] = []

    # ---- the trajectories of the front points, the links at a few instants
    fig, ax = plt.subplots(figsize=(8.6, 6.0), layout="constrained")
    for i, name in enumerate(r.names):
        ax.plot(r.fronts[:, i, 0], r.fronts[:, i, 1], color=colors[i], lw=1.3, label=f"{name} ({roles[i]})")
        ax.plot(r.poses[:, i, 0], r.poses[:, i, 1], ":", color=colors[i], lw=0.8, alpha=0.6)
    rx, ry = reference_path(result)
    ax.plot(rx, ry, "--", color=_DESIRED, lw=1.3, zorder=5,
            label=f"reference $\\chi^*$ ({s.reference.kind}, r = {s.reference.radius:g} m)")
    samples = _link_samples(len(t))
    for j, k in enumerate(samples):
        for i in r.followers:
            p = int(r.leader_index[i])
            ax.plot([r.fronts[k, p, 0], r.fronts[k, i, 0]], [r.fronts[k, p, 1], r.fronts[k, i, 1]], "-",
                    color="tab:gray", lw=1.0, alpha=0.8, zorder=6,
                    label=f"leader-follower links at t = {', '.join(f'{t[m]:.3g}' for m in samples)} s"
                    if j == 0 and i == r.followers[0] else None)
        ax.scatter(r.fronts[k, :, 0], r.fronts[k, :, 1], c=colors, s=22, zorder=7,
                   marker="o" if k == 0 else ("s" if k == len(t) - 1 else "D"))
    ax.plot([], [], "o", color="tab:gray", label="front points at t = 0 (o), between (D), at the end (s)")
    ax.plot([], [], ":", color="tab:gray", label="axle midpoints")
    _plane(ax, f"A formation of {len(r.names)} robots: trajectories in the plane\n{run}")
    paths.append(_save(fig, out / FORMATION_FIGURES[0]))

    # ---- every follower's errors, the root's tracking error
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.4), sharex=True, layout="constrained")
    bands = (s.metrics.band_d, s.metrics.band_alpha)
    for c, (ax, unit, sym) in enumerate(zip(axes[:2], ("m", "rad"), ("e_d", "e_\\alpha"))):
        for i in r.followers:
            ax.plot(t, r.e_eta[:, i, c], color=colors[i], lw=1.1, label=f"{r.names[i]}")
        ax.axhline(0.0, ls="--", color=_DESIRED, lw=1.0, label="desired (0)")
        for sign in (1.0, -1.0):
            ax.axhline(sign * bands[c], ls="--", color="tab:gray", lw=1.0,
                       label=f"metrics band ($\\pm${bands[c]:g} {unit})" if sign > 0 else None)
        ax.set_ylabel(f"${sym}$ [{unit}]")
    root = int(np.flatnonzero(r.leader_index < 0)[0])
    err = r.reference - r.fronts[:, root]
    norm = np.hypot(err[:, 0], err[:, 1])
    positive = norm[norm > 0]
    floor = max(1e-9, 0.5 * float(positive.min())) if positive.size else 1e-9
    ax = axes[2]
    ax.semilogy(t, np.maximum(norm, floor), color=colors[root], lw=1.1,
                label=f"{r.names[root]} (root): $\\|\\chi^* - \\chi\\|$")
    ax.axhline(s.metrics.band_leader, ls="--", color="tab:gray", lw=1.0,
               label=f"metrics band ({s.metrics.band_leader:g} m)")
    ax.set_ylim(bottom=floor)
    ax.set_ylabel("$\\|\\chi^* - \\chi_{root}\\|$ [m]")
    ax.set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    axes[0].set_title(f"Every follower's error to its own leader, (d - d*, alpha - alpha*)\n{run}", fontsize=10)
    paths.append(_save(fig, out / FORMATION_FIGURES[1]))

    # ---- every robot's inputs
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True, layout="constrained")
    for c, (ax, label) in enumerate(zip(axes, ("$v$ [m/s]", "$\\omega$ [rad/s]"))):
        for i, name in enumerate(r.names):
            ax.step(t, r.u[:, i, c], where="post", color=colors[i], lw=1.0, label=name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    axes[1].set_xlabel("t [s]")
    axes[0].set_title(f"Every robot's control inputs (held over each sample)\n{run}", fontsize=10)
    paths.append(_save(fig, out / FORMATION_FIGURES[2]))
    return paths


def _plot_run(result: SimulationResult, out: Path) -> list[Path]:
    plt = _pyplot()
    s = result.scenario
    t = np.asarray(result.t)
    run = _title(result)
    paths: list[Path] = []

    # ---- Fig. 3: trajectories in the plane
    fig, ax = plt.subplots(figsize=(8.6, 6.0), layout="constrained")
    ref = np.asarray(result.reference)
    leader, follower = np.asarray(result.leader), np.asarray(result.follower)
    lf, ff = np.asarray(result.leader_front), np.asarray(result.follower_front)
    ax.plot(lf[:, 0], lf[:, 1], color=_LEADER, lw=1.6, label="leader front point $\\chi_L$")
    ax.plot(ff[:, 0], ff[:, 1], color=_FOLLOWER, lw=1.4, label="follower front point $\\chi_F$")
    ax.plot(leader[:, 0], leader[:, 1], ":", color=_LEADER, lw=1.0, alpha=0.7,
            label="leader axle midpoint")
    ax.plot(follower[:, 0], follower[:, 1], ":", color=_FOLLOWER, lw=1.0, alpha=0.7,
            label="follower axle midpoint")
    if s.reference.kind == "circle":
        phi = np.linspace(0.0, 2.0 * math.pi, 721)
        cx, cy = s.reference.center
        rx, ry = cx + s.reference.radius * np.cos(phi), cy + s.reference.radius * np.sin(phi)
    else:
        rx, ry = ref[:, 0], ref[:, 1]
    # drawn last, so the desired path stays visible on top of a leader that tracks it
    ax.plot(rx, ry, "--", color=_DESIRED, lw=1.3, zorder=5,
            label=f"reference $\\chi^*$ ({s.reference.kind}, r = {s.reference.radius:g} m)")
    ax.plot(lf[0, 0], lf[0, 1], "o", color=_LEADER, ms=7, zorder=6, label="start (t = 0)")
    ax.plot(ff[0, 0], ff[0, 1], "o", color=_FOLLOWER, ms=7, zorder=6)
    ax.plot(lf[-1, 0], lf[-1, 1], "s", color=_LEADER, ms=7, zorder=6,
            label=f"end (t = {float(t[-1]):g} s)")
    ax.plot(ff[-1, 0], ff[-1, 1], "s", color=_FOLLOWER, ms=7, zorder=6)
    _plane(ax, f"Fig. 3: trajectories in the plane\n{run}")
    paths.append(_save(fig, out / RUN_FIGURES[0]))

    # ---- Fig. 4: the leader's position error
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.6), sharex=True, layout="constrained")
    err = ref - lf
    norm = np.hypot(err[:, 0], err[:, 1])
    band = s.metrics.band_leader
    for ax, y, label in zip(axes, (err[:, 0], err[:, 1]),
                            ("$\\chi^*_x - \\chi_{xL}$ [m]", "$\\chi^*_y - \\chi_{yL}$ [m]")):
        ax.plot(t, y, color=_LEADER, lw=1.1, label=label.split(" [")[0])
        ax.axhline(0.0, ls="--", color=_DESIRED, lw=1.0, label="desired (0)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    ax = axes[2]
    positive = norm[norm > 0]
    floor = max(1e-9, 0.5 * float(positive.min())) if positive.size else 1e-9
    ax.semilogy(t, np.maximum(norm, floor), color=_LEADER, lw=1.1,
                label="$\\|\\chi^* - \\chi_L\\|$")
    ax.axhline(band, ls="--", color="tab:gray", lw=1.0, label=f"metrics band ({band:g} m)")
    ax.set_ylim(bottom=floor)
    ax.set_ylabel("$\\|\\chi^* - \\chi_L\\|$ [m]")
    ax.set_xlabel("t [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    axes[0].set_title(f"Fig. 4: the leader's front-point error\n{run}", fontsize=10)
    paths.append(_save(fig, out / RUN_FIGURES[1]))

    # ---- Fig. 5: the leader's inputs
    paths.append(_save(_inputs_figure(plt, result, "leader", _LEADER,
                                      f"Fig. 5: the leader's control inputs\n{run}"),
                       out / RUN_FIGURES[2]))

    # ---- Fig. 6: d and alpha against d* and alpha*
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 5.4), sharex=True, layout="constrained")
    axes[0].plot(t, result.d, color=_FOLLOWER, lw=1.2, label="$d$")
    axes[0].axhline(s.formation.d_star, ls="--", color=_DESIRED, lw=1.2,
                    label=f"$d^*$ = {s.formation.d_star:g} m")
    axes[0].set_ylabel("d [m]")
    alpha_star = math.remainder(s.formation.alpha_star, 2.0 * math.pi)
    axes[1].plot(t, result.alpha, color=_FOLLOWER, lw=1.2, label="$\\alpha$")
    axes[1].axhline(alpha_star, ls="--", color=_DESIRED, lw=1.2,
                    label=f"$\\alpha^*$ = {alpha_star:.4g} rad")
    # where B is singular (docs/model.md), on alpha*'s side
    side = -1.0 if alpha_star < 0 else 1.0
    axes[1].plot(t, side * singular_bearing(result.d, s.robot.l), ":", color="tab:gray", lw=1.2,
                 label="singular bearing of B: $\\cos\\alpha = -l/d$")
    axes[1].set_ylabel("$\\alpha$ [rad]")
    axes[1].set_xlabel("t [s]")
    for ax, where in zip(axes, ("upper right", "lower right")):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc=where)
    axes[0].set_title(f"Fig. 6: distance and heading angle against $d^*$, $\\alpha^*$\n{run}",
                      fontsize=10)
    paths.append(_save(fig, out / RUN_FIGURES[3]))

    # ---- Fig. 7: the follower's inputs
    paths.append(_save(_inputs_figure(plt, result, "follower", _FOLLOWER,
                                      f"Fig. 7: the follower's control inputs\n{run}"),
                       out / RUN_FIGURES[4]))
    return paths


def _inputs_figure(plt: Any, result: SimulationResult, who: str, color: str, title: str) -> Any:
    """v [m/s] and omega [rad/s] held over each sample (step plot) with the achieved body
    velocity, and the wheel-speed set points against the no-load speed."""
    s = result.scenario
    t = np.asarray(result.t)
    u = np.asarray(result[f"u_{who}"])
    got = achieved_velocity(result, who)
    wheels = wheel_setpoints(result, who)
    sub = "L" if who == "leader" else "F"
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.0), sharex=True, layout="constrained")
    for ax, i, name, unit in ((axes[0], 0, f"v_{sub}", "m/s"), (axes[1], 1, f"\\omega_{sub}", "rad/s")):
        ax.step(t, u[:, i], where="post", color=color, lw=1.2, label=f"${name}$ commanded")
        ax.plot(t, got[:, i], color="tab:gray", lw=0.8, alpha=0.9,
                label=f"${name}$ achieved (from the true poses)")
        ax.set_ylabel(f"${name}$ [{unit}]")
    ax = axes[2]
    ax.step(t, wheels[:, 0], where="post", color=color, lw=1.0, label="right wheel set point")
    ax.step(t, wheels[:, 1], where="post", color=color, lw=1.0, ls="-.", alpha=0.7,
            label="left wheel set point")
    limit = s.plant.free_speed
    for sign in (1.0, -1.0):
        ax.axhline(sign * limit, ls="--", color=_DESIRED, lw=1.0,
                   label=f"$\\pm$ no-load speed at {s.plant.voltage:g} V" if sign > 0 else None)
    ax.set_ylabel("wheel speed [rad/s]")
    ax.set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[0].set_title(title, fontsize=10)
    return fig


# ------------------------------------------------------------------------ sweep figures
# (lfsmc plot-sweep; the table is lfsmc.sweep's, see docs/studies.md)

#: A numeric column with more distinct values than this is binned (e.g. d0, random draws).
SWEEP_MAX_LEVELS = 24

#: Bins of a binned column.
SWEEP_BINS = 20

_SWEEP_UNITS = {
    "rms_e_d": "m", "rms_e_alpha": "rad", "rms_e_leader": "m",
    "max_abs_e_d_tail": "m", "max_abs_e_alpha_tail": "rad", "max_e_leader_tail": "m",
    "settling_time_d": "s", "settling_time_alpha": "s", "settling_time_leader": "s",
    "final_e_d": "m", "final_e_alpha": "rad", "final_e_leader": "m",
    "min_d": "m", "d0": "m", "alpha0": "rad", "t_end": "s",
    "peak_v_leader": "m/s", "peak_omega_leader": "rad/s",
    "peak_v_follower": "m/s", "peak_omega_follower": "rad/s",
    "disturbance.leader.amplitude[0]": "m/s", "disturbance.leader.amplitude[1]": "rad/s",
    "disturbance.follower.amplitude[0]": "m/s", "disturbance.follower.amplitude[1]": "rad/s",
}


def _sweep_swept_columns(frame: Any) -> list[str]:
    """The swept columns: those between ``seed`` and ``d0``."""
    cols = list(frame.columns)
    if "seed" in cols and "d0" in cols:
        return cols[cols.index("seed") + 1 : cols.index("d0")]
    return []


def _sweep_label(column: str) -> str:
    unit = _SWEEP_UNITS.get(column)
    if unit is None and ("pose[2]" in column or column.endswith("alpha_star")):
        unit = "rad"
    elif unit is None and ("pose[" in column or column.endswith("d_star")):
        unit = "m"
    return f"{column} [{unit}]" if unit else column


def _name(text: Any) -> str:
    """A column or metric name in a message: quoted, one line, at most 80 characters."""
    shown = " ".join(repr(text).split())
    return shown if len(shown) <= 80 else shown[:77] + "..."


def sweep_metric(frame: Any, metric: str) -> tuple[np.ndarray, str, bool]:
    """A plot metric of a sweep table: (one value per run, its label, whether it is a rate).

    ``"success"`` is 1 for a converged run, else 0 (its mean is the success rate); a boolean
    column (``collision``, ``saturated``, ``singular_engaged``) is a rate too, and so is
    ``"COLUMN=VALUE"`` (e.g. ``"status=diverged"``); any numeric column is itself.

    Raises
    ------
    ScenarioError
        The metric names no column.
    """
    if metric == "success":
        return (frame["status"].to_numpy() == "converged").astype(float), "success rate (converged)", True
    if "=" in metric and metric.split("=", 1)[0] in frame.columns:
        column, value = metric.split("=", 1)
        hit = frame[column].astype(str).to_numpy() == value
        return hit.astype(float), f"rate of {column} = {value}", True
    if metric not in frame.columns:
        raise ScenarioError(
            f"metric {_name(metric)}: not a column of the table (use \"success\", a metric such as "
            "rms_e_d, a boolean column such as collision, or COLUMN=VALUE such as status=diverged)"
        )
    values = frame[metric]
    if values.dtype == bool:
        return values.to_numpy().astype(float), f"rate of {metric}", True
    if metric == "converged":
        return values.to_numpy().astype(float), "rate of converged", True
    try:
        numbers = values.to_numpy(dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"metric {_name(metric)}: is not numeric; try {metric}=VALUE for a rate") from None
    if not np.isfinite(numbers).any():
        raise ScenarioError(
            f"metric {_name(metric)}: no run of the table has a finite value ({len(numbers)} runs; "
            "runs that never started or stopped early have none): nothing to plot"
        )
    return numbers, _sweep_label(metric), False


def _sweep_fmt(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return f"{value:.3g}"
    return str(value)


def _sweep_levels(frame: Any, column: str, kind: str) -> tuple[np.ndarray, list[str], np.ndarray | None]:
    """(level code per run, level labels, bin edges or None) of an axis column."""
    if column not in frame.columns:
        swept = ", ".join(_sweep_swept_columns(frame)) or "none"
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
    return codes, [_sweep_fmt(lv) for lv in levels], None


def _sweep_facets(frame: Any, used: set[str]) -> list[tuple[str, np.ndarray]]:
    """One (title, row mask) per combination of the string- or bool-valued swept columns not on an axis.

    A column that the axes' columns already determine (swept together with one of them in a
    zipped table, such as leader.law with follower.law) makes no panels of its own.
    """
    axes = [c for c in used if c in frame.columns and frame[c].dtype.kind != "f"]  # categorical axes
    columns = [
        c for c in _sweep_swept_columns(frame)
        if c not in used and frame[c].dtype.kind not in "fiu" and frame[c].nunique() > 1
        and not (axes and (frame.groupby(axes)[c].nunique() <= 1).all())
    ]
    if not columns:
        return [("", np.ones(len(frame), dtype=bool))]
    groups = frame.groupby(columns, sort=True).indices
    if len(groups) > 8:
        raise ScenarioError(f"{len(groups)} panels (one per value of {', '.join(columns)}): too many; put one on an axis")
    out = []
    for values, rows in groups.items():
        values = values if isinstance(values, tuple) else (values,)
        mask = np.zeros(len(frame), dtype=bool)
        mask[rows] = True
        out.append((", ".join(f"{c} = {v}" for c, v in zip(columns, values)), mask))
    return out


def _sweep_ticks(ax: Any, axis: str, labels: list[str], edges: np.ndarray | None) -> None:
    if edges is not None:
        return  # real coordinates
    step = max(1, math.ceil(len(labels) / 12))
    ticks = list(range(0, len(labels), step))
    if axis == "x":
        ax.set_xticks(ticks, [labels[i] for i in ticks], rotation=45 if max(map(len, labels)) > 5 else 0)
    else:
        ax.set_yticks(ticks, [labels[i] for i in ticks])


def _sweep_singular_overlay(ax: Any, x: str, y: str, l: float | None, xe: Any, ye: Any) -> None:
    """On an (alpha0, d0) map: the singular bearings cos(alpha) = -l/d (docs/model.md)."""
    if l is None or xe is None or ye is None or {x, y} != {"alpha0", "d0"}:
        return
    alpha = np.linspace(-np.pi, np.pi, 721)
    d = singular_distance(alpha, l)
    d = np.where(d <= (ye if y == "d0" else xe)[-1], d, np.nan)
    xs, ys = (alpha, d) if x == "alpha0" else (d, alpha)
    ax.plot(xs, ys, color="white", lw=2.4)
    ax.plot(xs, ys, color="black", lw=1.1, ls="--", label=f"det B = 0 (cos alpha = -l/d, l = {l:g} m)")
    ax.legend(fontsize=7, loc="lower center", framealpha=0.85)


def plot_sweep(frame: Any, *, x: str, y: str | None = None, metric: str = "success",
               singular_l: float | None = None) -> Any:
    """A sweep's figure: a heatmap of ``metric`` over two columns, or box plots over one.

    Heatmap cells hold the rate (``success``, booleans, ``COLUMN=VALUE``) or the median of
    a numeric metric over the runs in the cell; box plots show the distribution per value
    of ``x`` (a bar of the rate for rates). Numeric columns with more than
    ``SWEEP_MAX_LEVELS`` distinct values (``d0``, random draws) are binned into
    ``SWEEP_BINS`` equal bins. Swept string columns that are on no axis (``plant.kind``)
    give one panel per value. With ``singular_l`` (robot.l) an (alpha0, d0) map shows the
    singular bearings cos(alpha) = -l/d.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ScenarioError
        A column or metric the table does not have.
    """
    plt = _pyplot()
    import matplotlib.colors as mcolors

    values, label, rate = sweep_metric(frame, metric)
    xc, xl, xe = _sweep_levels(frame, x, "x")
    facets = _sweep_facets(frame, {x} | ({y} if y else set()))
    n = len(facets)
    if y is None:
        fig, axes = plt.subplots(1, n, figsize=(max(5.5, 0.45 * len(xl) + 2.5) * (n if n < 3 else n * 0.7), 4.4),
                                 squeeze=False, sharey=True, layout="constrained")
        for ax, (title, mask) in zip(axes[0], facets):
            _sweep_box(ax, values[mask], xc[mask], xl, xe, rate)
            ax.set_xlabel(_sweep_label(x))
            ax.set_title(title, fontsize=9)
        axes[0][0].set_ylabel(label)
        fig.suptitle(f"{label} over {x} ({len(frame)} runs)", fontsize=10)
        return fig
    yc, yl, ye = _sweep_levels(frame, y, "y")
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
    elif len(finite) and finite.min() > 0 and finite.max() / finite.min() > 50:
        norm = mcolors.LogNorm(finite.min(), finite.max())
    else:
        norm = mcolors.Normalize(*(finite.min(), finite.max()) if len(finite) else (0.0, 1.0))
    cmap = plt.get_cmap("viridis").with_extremes(bad="#dddddd")  # grey: a cell with no value
    width = 5.2 if xe is not None else max(4.6, 0.5 * len(xl) + 2.2)
    fig, axes = plt.subplots(1, n, figsize=(max(width * n + 1.0, 7.5), 4.6), squeeze=False, sharey=True,
                             layout="constrained")
    for ax, (title, _), (grid, count) in zip(axes[0], facets, grids):
        gx = xe if xe is not None else np.arange(len(xl) + 1) - 0.5
        gy = ye if ye is not None else np.arange(len(yl) + 1) - 0.5
        mesh = ax.pcolormesh(gx, gy, np.ma.masked_invalid(grid), cmap=cmap, norm=norm, shading="flat")
        if grid.size <= 144:
            for i in range(grid.shape[0]):
                for j in range(grid.shape[1]):
                    if count[i, j] and np.isfinite(grid[i, j]):
                        cx = 0.5 * (gx[j] + gx[j + 1])
                        cy = 0.5 * (gy[i] + gy[i + 1])
                        shade = norm(grid[i, j])
                        ax.text(cx, cy, f"{grid[i, j]:.2f}" if rate else f"{grid[i, j]:.2g}", ha="center",
                                va="center", fontsize=7, color="black" if shade > 0.6 else "white")
        _sweep_ticks(ax, "x", xl, xe)
        _sweep_ticks(ax, "y", yl, ye)
        _sweep_singular_overlay(ax, x, y, singular_l, xe, ye)
        ax.set_xlabel(_sweep_label(x))
        ax.set_title(title, fontsize=9)
    axes[0][0].set_ylabel(_sweep_label(y))
    what = label if rate else f"median {label}"
    fig.colorbar(mesh, ax=list(axes[0]), label=what, shrink=0.9)
    fig.suptitle(f"{what} over {x} and {y} ({len(frame)} runs)", fontsize=10)
    return fig


def _sweep_box(ax: Any, values: np.ndarray, codes: np.ndarray, labels: list[str], edges: Any, rate: bool) -> None:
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
        ax.boxplot([finite[i] for i in keep], positions=[positions[i] for i in keep], widths=0.6,
                   flierprops={"markersize": 2, "alpha": 0.4})
        allv = np.concatenate(finite) if finite else np.array([])
        if len(allv) and allv.min() > 0 and allv.max() / allv.min() > 100:
            ax.set_yscale("log")
    step = max(1, math.ceil(len(labels) / 14))
    ticks = list(range(0, len(labels), step))
    ax.set_xticks(ticks, [labels[i] for i in ticks], rotation=45 if max(map(len, labels)) > 5 else 0)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.grid(True, axis="y", alpha=0.3)


def plot_sweep_file(results_path: str | Path, *, x: str, y: str | None = None, metric: str = "success",
                    out: str | Path) -> Path:
    """Reads a sweep's table (.parquet or .csv), draws :func:`plot_sweep`, writes ``out``.

    On a parquet written by ``lfsmc sweep`` the base scenario's robot.l is known, so an
    (alpha0, d0) map shows the singular bearings. ``out``'s suffix names the format (.png,
    .pdf, .svg, ...); the file is written aside and renamed into place.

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
    return _save(fig, Path(out))
