#!/usr/bin/env bash
# Serial, np 1 and np 2 on this machine (issue 21): Taylor–Green at Δ/L = 0.00625 (25 600
# particles), explicit shifting, to t = 0.05 (≈ 100 steps), diagnostics every 1000 steps (so
# that the gathered output is the two snapshots), one thread per rank, REPEATS times in turn
# (default 2); prints the best wall time of each, particle-steps per second, and rank 0's share
# of the wall time in the collectives (its waits included) and in the gathered output.
# Needs the MPI build: cargo build --release --features mpi.
#   scripts/mpi_scaling.sh [REPEATS] [OUT] [--set key=value ...]
set -euo pipefail
reps=${1:-2}
out=${2:-out/mpi_scaling}
shift $(( $# > 2 ? 2 : $# ))
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${ASPHODEL:-$root/target/release/asphodel}
export OMPI_ALLOW_RUN_AS_ROOT=${OMPI_ALLOW_RUN_AS_ROOT:-1} OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=${OMPI_ALLOW_RUN_AS_ROOT_CONFIRM:-1}
set_args=(--set resolution.dx=0.00625 --set shifting.kind=explicit --set time.t_end=0.05 --set output.dt=0.05
  --set output.diagnostics_every=1000 "$@")
for r in $(seq 1 "$reps"); do
  for how in serial_t1 serial_t2 np1 np2; do
    d=$out/$how/$r
    [ -f "$d/summary.json" ] && continue
    rm -rf "$d"
    case $how in
      serial_t1) "$bin" -q run "$root/cases/taylor_green.toml" "${set_args[@]}" --threads 1 --out "$d" ;;
      serial_t2) "$bin" -q run "$root/cases/taylor_green.toml" "${set_args[@]}" --threads 2 --out "$d" ;;
      np*) mpirun --oversubscribe -np "${how#np}" "$bin" -q run "$root/cases/taylor_green.toml" "${set_args[@]}" \
             --threads 1 --out "$d" ;;
    esac
  done
done
python3 - "$out" <<'PY'
import glob, json, sys
out = sys.argv[1]
for how in ("serial_t1", "serial_t2", "np1", "np2"):
    runs = [json.load(open(f)) for f in glob.glob(f"{out}/{how}/*/summary.json")]
    s = min(runs, key=lambda s: s["wall_time_s"])
    w = s["wall_time_s"]
    extra = ""
    if "exchange_s" in s:
        extra = f", collectives {100 * s['exchange_s'] / w:.0f} %, gathered output {100 * s['gathered_output_s'] / w:.0f} % of rank 0's time"
    print(f"{how:9}: {w:7.2f} s, {s['particle_steps_per_s']:.3e} particle-steps/s ({s['steps']} steps){extra}")
PY
