#!/usr/bin/env bash
# A distributed run stopped on 2 ranks and resumed on 3 agrees with the uninterrupted 2-rank run
# within the contact solver's tolerance: window means of mean_vy, p_bottom and p_top over the
# resumed part within 0.1 % (they differ by ~1e-5), the gas mass drift alike (tools/compare-series).
# flip-small: the packing carries load, so the sweep order matters from the first step.
# Usage: resume_other_ranks.sh MPIEXEC GASGRAIN PYTHON COMPARE_SERIES
set -euo pipefail
mpiexec=$1 gasgrain=$2 python=$3 compare=$4
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
run() { "$mpiexec" -n "$1" --oversubscribe "$gasgrain" run "${@:2}" --threads 1 -q; }
sets=(--set output.snapshot_interval=0 --set output.frame_interval=0 --set output.snapshot_times=[] --set output.series_interval=0.0002)
run 2 flip-small "${sets[@]}" --until 0.004 --out "$d/full"
run 2 flip-small "${sets[@]}" --until 0.002 --out "$d/part"
run 3 --resume "$d/part" --until 0.004
"$python" "$compare" "$d/full" "$d/part" --from 0.002 --to 0.004 --max-rel 1e-3 --max-drift 1e-6
