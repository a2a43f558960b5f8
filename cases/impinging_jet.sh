#!/usr/bin/env bash
# The impinging jet (cases/impinging_jet.toml) with each scheme at one resolution, as one
# `asphodel sweep` (sweep.csv with P(0)/ρU² and its error against Taylor's value), then the
# averaged plate pressure of all of them against Taylor's solution in one figure, the stagnation
# history, the p/(ρU²) map of each at t_end and the Table 2 stations (asphodel report). Works from
# any folder; completed runs are kept and interrupted ones continued. Exits non-zero when a run
# fails.
#   usage: cases/impinging_jet.sh [DX [OUT]]   default DX = 0.1 (H/Δ = 10), OUT = out/impinging_jet_<DX>
#   env:   KINDS="explicit iips-acs iips-mls"  the schemes, in order
#          ASPHODEL                            the binary (see cases/lib.sh)
#          EXTRA="--set time.t_end=0.1"        more options for the sweep
#          THREADS, JOBS                       threads per run, runs side by side
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
. "$here/lib.sh"
dx=${1:-0.1}
out=${2:-out/impinging_jet_$dx}
kinds=${KINDS:-explicit iips-acs iips-mls}
# shellcheck disable=SC2086
"$bin" sweep "$here/impinging_jet.toml" --resume --out "$out" --jobs "${JOBS:-1}" ${THREADS:+--threads "$THREADS"} \
  --set resolution.dx="$dx" --vary "shifting.kind=$(commas "$kinds")" ${EXTRA:-}
dirs=()
for k in $kinds; do
  d="$out/runs/shifting.kind=$k"
  "$bin" plot "$d"
  "$bin" report "$d" > "$d/report.txt"
  dirs+=("$d")
done
"$bin" plot "${dirs[@]}" --out "$out/plate.png"
