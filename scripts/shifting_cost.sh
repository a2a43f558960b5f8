#!/usr/bin/env bash
# The cost of each shifting kind on one case, robust to a shared, noisy machine (issue 19):
#   scripts/shifting_cost.sh CASE.toml REPEATS OUT [--set key=value ...]
# runs explicit shifting, iips-acs and iips-mls interleaved (explicit, acs, mls, explicit, …)
# REPEATS times on 2 threads, then prints for each kind the fastest and the median wall time, its
# overhead over explicit shifting, and the fastest time of each phase. Interleaving spreads the
# machine's slow spells over all kinds; the fastest of several runs is the least disturbed one.
# Completed runs are kept (rerun to continue). Environment: ASPHODEL (the binary), THREADS (2).
#   e.g. scripts/shifting_cost.sh cases/impinging_jet.toml 3 out/jet_cost
#        scripts/shifting_cost.sh cases/moving_box.toml 2 out/box_cost --set resolution.dx=0.025 --set time.t_end=2.0
set -euo pipefail
case_file=${1:?usage: scripts/shifting_cost.sh CASE.toml REPEATS OUT [--set key=value ...]}
reps=${2:?repeats}
out=${3:?output folder}
shift 3
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${ASPHODEL:-$root/target/release/asphodel}
kinds=(explicit iips-acs iips-mls)
for r in $(seq 1 "$reps"); do
  for k in "${kinds[@]}"; do
    d=$out/$k/$r
    [ -f "$d/summary.json" ] && continue
    rm -rf "$d"
    "$bin" -q run "$case_file" "$@" --set shifting.kind="$k" --threads "${THREADS:-2}" --out "$d" >/dev/null
  done
done
python3 - "$out" "${kinds[@]}" <<'PY'
import glob, json, statistics, sys
out, kinds = sys.argv[1], sys.argv[2:]
base = None
for k in kinds:
    runs = [json.load(open(f)) for f in sorted(glob.glob(f"{out}/{k}/*/summary.json"))]
    wall = [s["wall_time_s"] for s in runs]
    lo, med = min(wall), statistics.median(wall)
    base = base or (lo, med)
    phases = {p: min(s["phases"][p] for s in runs) for p in runs[0]["phases"]}
    print(f"{k:9} fastest {lo:8.2f} s ({100 * (lo / base[0] - 1):+5.1f} %)  median {med:8.2f} s "
          f"({100 * (med / base[1] - 1):+5.1f} %)  runs: {' '.join(f'{w:.1f}' for w in wall)}")
    print("          fastest phases [s]: " + " ".join(f"{p} {v:.2f}" for p, v in phases.items() if v >= 0.05))
PY
