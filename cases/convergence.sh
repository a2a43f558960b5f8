#!/usr/bin/env bash
# Taylor–Green convergence table: a thin wrapper over `asphodel sweep` (one folder per run,
# sweep.csv with the observed orders, the figures). Works from any folder; runs already completed
# by this build are kept and interrupted ones continued (--resume), so it can be run again after
# an interruption. Exits non-zero when a run fails.
#
# usage: cases/convergence.sh [DX_LIST [SCHEME_LIST [OUT]]]
#   DX_LIST      default "0.05 0.025 0.0125"
#   SCHEME_LIST  default "explicit:limited explicit:full none:limited none:full"
#                (shifting.kind:riemann.dissipation)
#   OUT          default out/convergence (relative to the current folder)
# env: ASPHODEL (binary; default: asphodel on PATH, else this checkout's target/release/asphodel,
#      built if missing), THREADS (threads per run), JOBS (runs side by side, default 1)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
. "$here/lib.sh"
dxs=${1:-"0.05 0.025 0.0125"}
schemes=${2:-"explicit:limited explicit:full none:limited none:full"}
out=${3:-out/convergence}
"$bin" sweep "$here/taylor_green.toml" --resume --out "$out" --jobs "${JOBS:-1}" ${THREADS:+--threads "$THREADS"} \
  --vary "resolution.dx=$(commas "$dxs")" --vary "shifting.kind:riemann.dissipation=$(commas "$schemes")"
