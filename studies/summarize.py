"""Prints the numbers docs/studies.md quotes, from the tables studies/run.sh writes (which
keeps them as summary.txt beside the tables).

    python studies/summarize.py studies/results/sweeps

"Stuck" is a run that spent more than half of its samples inside the singularity policy's
band (|det B| < follower.singular_threshold): singular_samples > samples / 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from lfsmc import read_results


def rate(mask: pd.Series) -> float:
    return float(np.mean(mask)) if len(mask) else float("nan")


def region(folder: Path) -> None:
    df = read_results(folder / "region_of_attraction.parquet")
    df["stuck"] = df["singular_samples"] > df["samples"] / 2
    band = df["alpha0"].between(-2.094, -1.571)  # (-120, -90] degrees
    print("## region of attraction (5,000 starts per plant)")
    print(
        "plant      success  success(alpha0 in (-120,-90] deg)  success(elsewhere)  engaged  stuck  "
        "stuck|failed  front_points_close  saturated  median peak v_F [m/s]"
    )
    for kind, g in df.groupby("plant.kind"):
        b = band[g.index]
        failed = g["status"] != "converged"
        print(
            f"{kind:10} {rate(~failed):7.3f}  {rate(~failed[b]):33.3f}  {rate(~failed[~b]):18.3f}  "
            f"{rate(g['singular_engaged']):7.3f}  {rate(g['stuck']):5.3f}  {rate(g['stuck'][failed]):12.3f}  "
            f"{rate(g['front_points_close']):18.3f}  {rate(g['saturated']):9.3f}  {g['peak_v_follower'].median():10.3g}"
        )
    for kind, g in df.groupby("plant.kind"):
        ok = g[g["status"] == "converged"]
        print(
            f"{kind}: converged runs: median rms_e_d {ok['rms_e_d'].median():.2e} m, "
            f"median settling_time_d {ok['settling_time_d'].median():.1f} s"
        )
    sectors = pd.cut(df["alpha0"], np.linspace(-np.pi, np.pi, 13))
    table = (df["status"] == "converged").groupby([df["plant.kind"], sectors], observed=False).mean().unstack(0)
    print("success by alpha0 sector [rad]:\n" + table.round(2).to_string())


def threshold(folder: Path) -> None:
    df = read_results(folder / "singular_threshold.parquet")
    df["stuck"] = df["singular_samples"] > df["samples"] / 2
    print("\n## singularity threshold (2,000 starts per plant and threshold)")
    g = df.groupby(["plant.kind", "follower.singular_threshold"])
    out = pd.DataFrame(
        {
            "success": g["status"].apply(lambda s: rate(s == "converged")),
            "engaged": g["singular_engaged"].mean(),
            "stuck": g["stuck"].mean(),
            "stuck|failed": g.apply(lambda x: rate(x["stuck"][x["status"] != "converged"])),
            "median peak v_F": g["peak_v_follower"].median(),
            "median peak omega_F": g["peak_omega_follower"].median(),
            "front_points_close": g["front_points_close"].mean(),
        }
    )
    print(out.round(3).to_string())


def disturbance(folder: Path) -> None:
    df = read_results(folder / "disturbance_gains.parquet")
    print("\n## disturbance amplitude x gain set (20 seeds per cell)")
    key = "disturbance.follower.amplitude[0]"
    for metric in ("rms_e_d", "rms_e_alpha"):
        print(f"median {metric}:")
        print(df.groupby(["gains", key])[metric].median().unstack().to_string(float_format=lambda v: f"{v:.2g}"))
    print("success rate:")
    print(df.groupby(["gains", key])["status"].apply(lambda s: rate(s == "converged")).unstack().round(2).to_string())


if __name__ == "__main__":
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "studies/results/sweeps")
    region(folder)
    threshold(folder)
    disturbance(folder)
