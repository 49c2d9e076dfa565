#!/usr/bin/env bash
# The sweeps behind docs/studies.md: runs them into DIR (default studies/results/sweeps under
# the working directory; never a tracked file), draws their six figures there, and writes
# DIR/summary.txt, every number the page quotes (studies/summarize.py). Run it where lfsmc is
# installed (pip install .); scripts/docs-figures copies the figures into docs/figures/studies.
#
#   studies/run.sh [--out DIR]
set -euo pipefail
studies=$(cd "$(dirname "$0")" && pwd)
out=studies/results/sweeps
while [ $# -gt 0 ]; do
    case "$1" in
        --out) [ $# -ge 2 ] || { echo "studies/run.sh: --out needs a folder" >&2; exit 2; }; out=$2; shift 2 ;;
        --out=*) out=${1#--out=}; shift ;;
        *) echo "studies/run.sh: unknown argument $1 (usage: studies/run.sh [--out DIR])" >&2; exit 2 ;;
    esac
done
mkdir -p "$out"

lfsmc sweep "$studies/region_of_attraction.toml" --out "$out/region_of_attraction.parquet"
lfsmc plot-sweep "$out/region_of_attraction.parquet" --x alpha0 --y d0 --metric success --out "$out/roa_success.png"
lfsmc plot-sweep "$out/region_of_attraction.parquet" --x alpha0 --y d0 --metric singular_samples --out "$out/roa_singular_samples.png"

lfsmc sweep "$studies/singular_threshold.toml" --out "$out/singular_threshold.parquet"
lfsmc plot-sweep "$out/singular_threshold.parquet" --x follower.singular_threshold --y plant.kind --metric success --out "$out/threshold_success.png"
lfsmc plot-sweep "$out/singular_threshold.parquet" --x follower.singular_threshold --metric peak_v_follower --out "$out/threshold_peak_v.png"

lfsmc sweep "$studies/disturbance_gains.toml" --out "$out/disturbance_gains.parquet"
lfsmc plot-sweep "$out/disturbance_gains.parquet" --x "disturbance.follower.amplitude[0]" --y gains --metric rms_e_d --out "$out/disturbance_rms_e_d.png"
lfsmc plot-sweep "$out/disturbance_gains.parquet" --x "disturbance.follower.amplitude[0]" --y gains --metric success --out "$out/disturbance_success.png"

python "$studies/summarize.py" "$out" > "$out/summary.txt.tmp"
mv "$out/summary.txt.tmp" "$out/summary.txt"
cat "$out/summary.txt"
