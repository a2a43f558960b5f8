#!/usr/bin/env bash
# The moving square (SPHERIC test 6, cases/moving_box.toml) with each scheme at one resolution:
# C_D(t) of all of them in one figure, and the |v|/U map of each at t_end.
#   usage: cases/moving_box.sh [DX [OUT]]      default DX = 0.05, OUT = out/moving_box_<DX>
#   env:   KINDS="explicit iips-acs iips-mls"  the schemes, in order
#          ASPHODEL=target/release/asphodel     the binary (built with cargo build --release)
#          EXTRA="--set time.t_end=2.0"         more options for every run
set -euo pipefail
dx=${1:-0.05}
out=${2:-out/moving_box_$dx}
bin=${ASPHODEL:-target/release/asphodel}
kinds=${KINDS:-explicit iips-acs iips-mls}
dirs=()
for k in $kinds; do
    # shellcheck disable=SC2086
    "$bin" run cases/moving_box.toml --quiet --set resolution.dx="$dx" --set shifting.kind="$k" ${EXTRA:-} --out "$out/$k"
    "$bin" plot "$out/$k" --vmax 1.6
    dirs+=("$out/$k")
done
"$bin" plot "${dirs[@]}" --out "$out/cd.png"
