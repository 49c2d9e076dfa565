"""``lfsmc reproduce``: the paper's experiment (section 4) as a scenario, end to end.

:func:`reproduce` runs :meth:`Scenario.experiment` (wheel-level plant with PI loops, DC
motors and encoders; 0.5 mm motion-capture quantisation; the paper's gains; the documented
assumptions of docs/experiment.md for everything the paper leaves open) and writes into one
folder:

- ``scenario.toml``: the exact scenario of the run (``lfsmc simulate scenario.toml`` gives
  the same record, bit for bit);
- ``run.npz``: the full record (:meth:`SimulationResult.load` reads it back);
- ``metrics.json``: the run's metrics (docs/metrics.md) plus the wheel-saturation figures of
  :func:`experiment_metrics`; a settling time that never happened is ``null``;
- ``fig3_trajectories.png`` ... ``fig7_follower_inputs.png``: the analogues of the paper's
  Figs. 3-7 (:func:`lfsmc.plot.plot_run`);

and prints a short summary table.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from ._files import make_folder, write_text
from .physics import wheel_setpoints
from .plot import plot_run
from .scenario import Scenario
from .simulate import METRIC_NAMES, SimulationResult, simulate

#: Every file :func:`reproduce` writes, besides the figures of :data:`lfsmc.plot.RUN_FIGURES`.
DATA_FILES: tuple[str, ...] = ("scenario.toml", "run.npz", "metrics.json")


def experiment_metrics(result: SimulationResult) -> dict[str, Any]:
    """The metrics written to ``metrics.json``: every core metric (docs/metrics.md), in
    :data:`METRIC_NAMES` order, then, for the leader and the follower:

    - ``tail_mean_e_d`` [m], ``tail_mean_e_alpha`` [rad]: the mean formation error over the
      tail window (a bias; the rms metrics also count the ripple around it); the tail window
      is the core's (docs/metrics.md), so a run that stopped before it has none (null);
    - ``peak_wheel_setpoint_<robot>`` [rad/s]: the largest |wheel-speed set point| of the
      commanded (v, omega);
    - ``saturated_samples_<robot>``: samples whose set point exceeds the motors' no-load
      speed (``plant.free_speed``), i.e. that the wheels cannot follow even at full voltage.

    Infinite values (a settling time that never happened) and NaN (a tail metric of a run
    that stopped before its tail window) become ``None`` (``null``).

    Parameters
    ----------
    result : SimulationResult
        A run of the pair (the experiment's).

    Returns
    -------
    dict
        Metric name to value (float, int, bool, or None for a non-finite value).
    """
    core = result.metrics()
    out: dict[str, Any] = {name: core[name] for name in METRIC_NAMES if name in core}
    out.update({k: v for k, v in core.items() if k not in out})
    n = len(result.t)
    # the core's tail window: from the scenario's sample count, not the samples run
    k0 = math.floor((1.0 - result.scenario.metrics.tail_fraction) * (result.scenario.n_samples() - 1))
    tail = result.e_eta[k0:]
    out["tail_mean_e_d"] = float(np.mean(tail[:, 0])) if len(tail) else math.nan
    out["tail_mean_e_alpha"] = float(np.mean(tail[:, 1])) if len(tail) else math.nan
    limit = result.scenario.plant.free_speed
    for who in ("leader", "follower"):
        w = np.abs(wheel_setpoints(result, who)).max(axis=1) if n else np.zeros(0)
        out[f"peak_wheel_setpoint_{who}"] = float(w.max()) if n else 0.0
        out[f"saturated_samples_{who}"] = int(np.count_nonzero(w > limit))
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


def _fmt(value: Any, digits: int = 3, none: str = "never") -> str:
    if value is None:
        return none
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}g}"


def summary_table(metrics: dict[str, Any], scenario: Scenario) -> str:
    """A short plain-text table of the experiment's headline numbers.

    Parameters
    ----------
    metrics : dict
        The metrics of :func:`experiment_metrics`.
    scenario : Scenario
        The run's scenario (its metrics bands, tail window, no-load speed and singularity
        threshold name the criteria).

    Returns
    -------
    str
        The table: quantity, value, unit, criterion, one row a line (no final newline).
    """
    m, b = metrics, scenario.metrics
    tail_s = b.tail_fraction * scenario.sim.t_final
    no_tail = "none (stopped before the tail)"
    rows = [
        ("quantity", "value", "unit", "criterion"),
        (
            "rms e_d (tail)",
            _fmt(m["rms_e_d"], none=no_tail),
            "m",
            f"max |e_d| in tail {_fmt(m['max_abs_e_d_tail'], none=no_tail)} < {b.band_d:g}",
        ),
        (
            "rms e_alpha (tail)",
            _fmt(m["rms_e_alpha"], none=no_tail),
            "rad",
            f"max |e_alpha| in tail {_fmt(m['max_abs_e_alpha_tail'], none=no_tail)} < {b.band_alpha:g}",
        ),
        (
            "rms |e_L| (tail)",
            _fmt(m["rms_e_leader"], none=no_tail),
            "m",
            f"max |e_L| in tail {_fmt(m['max_e_leader_tail'], none=no_tail)} < {b.band_leader:g}",
        ),
        ("settling time d", _fmt(m["settling_time_d"]), "s", f"|e_d| < {b.band_d:g} m from then on"),
        ("settling time alpha", _fmt(m["settling_time_alpha"]), "s", f"|e_alpha| < {b.band_alpha:g} rad"),
        ("settling time leader", _fmt(m["settling_time_leader"]), "s", f"|e_L| < {b.band_leader:g} m"),
        ("peak v_L, omega_L", f"{_fmt(m['peak_v_leader'])}, {_fmt(m['peak_omega_leader'])}", "m/s, rad/s", "commanded"),
        (
            "peak v_F, omega_F",
            f"{_fmt(m['peak_v_follower'])}, {_fmt(m['peak_omega_follower'])}",
            "m/s, rad/s",
            "commanded",
        ),
        (
            "peak wheel set point L, F",
            f"{_fmt(m['peak_wheel_setpoint_leader'])}, {_fmt(m['peak_wheel_setpoint_follower'])}",
            "rad/s",
            f"no-load speed {scenario.plant.free_speed:g} rad/s",
        ),
        (
            "saturated samples L, F",
            f"{m['saturated_samples_leader']}, {m['saturated_samples_follower']}",
            "count",
            "set point > no-load speed",
        ),
        (
            "min |det B|",
            _fmt(m["min_abs_det_b"]),
            "-",
            f"singularity policy below {scenario.follower.singular_threshold:g} ({m['singular_samples']} samples)",
        ),
        ("converged", _fmt(m["converged"]), "", f"all errors in their bands over the last {tail_s:g} s"),
    ]
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def reproduce(out_dir: str | Path) -> SimulationResult:
    """Runs the paper's experiment and writes its files into ``out_dir`` (created if needed).

    One that stopped early (``result.stop``) has its files written too. Every file is
    written aside and renamed into place (a failure leaves the previous one). Prints the
    summary table (:func:`summary_table`) and the files written on stdout.

    Parameters
    ----------
    out_dir : path
        The folder for :data:`DATA_FILES` and the figures.

    Returns
    -------
    SimulationResult
        The run.

    Raises
    ------
    FileError
        ``out_dir`` or a file in it cannot be written.
    """
    out = make_folder(out_dir, "--out")
    start = time.perf_counter()
    scenario = Scenario.experiment()
    result = simulate(scenario)
    scenario.write_toml(out / "scenario.toml")
    result.save(out / "run.npz")
    metrics = experiment_metrics(result)
    write_text(out / "metrics.json", json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    figures = plot_run(result, out)
    elapsed = time.perf_counter() - start

    s = scenario
    print(
        f"lfsmc reproduce: the paper's experiment ({s.plant.kind} plant, Ts = {s.sim.ts:g} s, "
        f"{s.sim.t_final:g} s, poses quantised to {s.measurement.position_resolution:g} m, "
        f"seed {s.sim.seed})"
    )
    print(summary_table(metrics, scenario))
    print(
        f"wrote {len(DATA_FILES) + len(figures)} files to {out} in {elapsed:.1f} s: "
        + ", ".join([*DATA_FILES, *(p.name for p in figures)])
    )
    return result
