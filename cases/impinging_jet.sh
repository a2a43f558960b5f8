#!/usr/bin/env bash
# The impinging jet (cases/impinging_jet.toml) with each scheme at one resolution: the averaged
# plate pressure of all of them against Taylor's solution in one figure, the stagnation history,
# the p/(ρU²) map of each at t_end and the Table 2 stations (asphodel report).
#   usage: cases/impinging_jet.sh [DX [OUT]]   default DX = 0.1 (H/Δ = 10), OUT = out/impinging_jet_<DX>
#   env:   KINDS="explicit iips-acs iips-mls"  the schemes, in order
#          ASPHODEL=target/release/asphodel     the binary (built with cargo build --release)
#          EXTRA="--set time.t_end=0.1"         more options for every run
set -euo pipefail
dx=${1:-0.1}
out=${2:-out/impinging_jet_$dx}
bin=${ASPHODEL:-target/release/asphodel}
kinds=${KINDS:-explicit iips-acs iips-mls}
dirs=()
for k in $kinds; do
    # shellcheck disable=SC2086
    "$bin" run cases/impinging_jet.toml --quiet --set resolution.dx="$dx" --set shifting.kind="$k" ${EXTRA:-} --out "$out/$k"
    "$bin" plot "$out/$k"
    "$bin" report "$out/$k" > "$out/$k/report.txt"
    dirs+=("$out/$k")
done
"$bin" plot "${dirs[@]}" --out "$out/plate.png"
