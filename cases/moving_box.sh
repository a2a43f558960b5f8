#!/usr/bin/env bash
# The moving square (SPHERIC test 6, cases/moving_box.toml) with each scheme at one resolution,
# as one `asphodel sweep` (sweep.csv with the C_D window means and peaks), then C_D(t) of all the
# schemes in one figure and the |v|/U map of each at t_end. Works from any folder; completed runs
# are kept and interrupted ones continued. Exits non-zero when a run fails.
#   usage: cases/moving_box.sh [DX [OUT]]      default DX = 0.05, OUT = out/moving_box_<DX>
#   env:   KINDS="explicit iips-acs iips-mls"  the schemes, in order
#          ASPHODEL                            the binary (see cases/lib.sh)
#          EXTRA="--set time.t_end=2.0"        more options for the sweep
#          THREADS, JOBS                       threads per run, runs side by side
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
. "$here/lib.sh"
dx=${1:-0.05}
out=${2:-out/moving_box_$dx}
kinds=${KINDS:-explicit iips-acs iips-mls}
# shellcheck disable=SC2086
"$bin" sweep "$here/moving_box.toml" --resume --out "$out" --jobs "${JOBS:-1}" ${THREADS:+--threads "$THREADS"} \
  --set resolution.dx="$dx" --vary "shifting.kind=$(commas "$kinds")" ${EXTRA:-}
dirs=()
for k in $kinds; do
  "$bin" plot "$out/runs/shifting.kind=$k" --vmax 1.6
  dirs+=("$out/runs/shifting.kind=$k")
done
"$bin" plot "${dirs[@]}" --out "$out/cd.png"
