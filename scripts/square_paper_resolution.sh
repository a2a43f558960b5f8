#!/usr/bin/env bash
# The moving square at the paper's resolution, Δ/L = 0.0125, with IIPS-ACS to t = 5 s, as
# cases/moving_box.toml ships it (313 600 fluid particles, ≈ 8 000 steps; hours on 2 cores), with
# a snapshot every 0.25 s so that it can stop and go on: run the script again and it continues
# from the last snapshot in OUT (if that one was cut short by a kill, delete it and rerun).
#   scripts/square_paper_resolution.sh [OUT] [more asphodel run options, e.g. --threads 2]
# C_D(t) is OUT/forces.csv; docs/validation.md compares its window means with Δ/L = 0.05 and 0.025.
set -euo pipefail
out=${1:-out/square_0.0125_iips_acs}
shift $(( $# > 0 ? 1 : 0 ))
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${ASPHODEL:-$root/target/release/asphodel}
if [ -f "$out/summary.json" ] && grep -q '"status": *"completed"' "$out/summary.json"; then
  echo "$out: already completed"
  exit 0
fi
args=(run "$root/cases/moving_box.toml" --set output.dt=0.25 --out "$out" "$@")
last=$(ls "$out"/snapshots/snap_*.h5 2>/dev/null | sort | tail -1 || true)
if [ -n "$last" ]; then
  echo "continuing from $last"
  args+=(--restart "$last")
fi
exec "$bin" "${args[@]}"
