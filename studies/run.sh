#!/usr/bin/env bash
# Reruns the sweeps behind docs/studies.md and redraws its figures (about 2 minutes on 2
# cores), then prints the numbers the page quotes. Run it from an environment where lfsmc
# is installed (pip install .). The tables go to studies/results/ (not tracked).
set -euo pipefail
cd "$(dirname "$0")/.."
R=studies/results
F=docs/figures/studies
mkdir -p "$R" "$F"

lfsmc sweep studies/region_of_attraction.toml --out "$R/region_of_attraction.parquet"
lfsmc plot-sweep "$R/region_of_attraction.parquet" --x alpha0 --y d0 --metric success --out "$F/roa_success.png"
lfsmc plot-sweep "$R/region_of_attraction.parquet" --x alpha0 --y d0 --metric singular_samples --out "$F/roa_singular_samples.png"

lfsmc sweep studies/singular_threshold.toml --out "$R/singular_threshold.parquet"
lfsmc plot-sweep "$R/singular_threshold.parquet" --x follower.singular_threshold --y plant.kind --metric success --out "$F/threshold_success.png"
lfsmc plot-sweep "$R/singular_threshold.parquet" --x follower.singular_threshold --metric peak_v_follower --out "$F/threshold_peak_v.png"

lfsmc sweep studies/disturbance_gains.toml --out "$R/disturbance_gains.parquet"
lfsmc plot-sweep "$R/disturbance_gains.parquet" --x "disturbance.follower.amplitude[0]" --y gains --metric rms_e_d --out "$F/disturbance_rms_e_d.png"
lfsmc plot-sweep "$R/disturbance_gains.parquet" --x "disturbance.follower.amplitude[0]" --y gains --metric success --out "$F/disturbance_success.png"

python studies/summarize.py "$R"
