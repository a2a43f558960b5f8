#!/usr/bin/env bash
# Serial, np 1 and np 2 on this machine (issue 21): by default Taylor–Green at Δ/L = 0.00625
# (25 600 particles), explicit shifting, to t = 0.05 (≈ 100 steps); with CASE=moving_box the
# moving square at Δ/L = 0.025 (78 400 fluid particles), explicit shifting, t = 0.5 to 0.6 s
# (≈ 80 steps, restarted from a snapshot at t = 0.5 s that a serial run writes first, so that the
# square moves and the flow is not at rest). Diagnostics every 1000 steps (so that the gathered
# output is the snapshots), one thread per rank, REPEATS times in turn (default 2); prints the
# best wall time of each, particle-steps per second, and rank 0's share of the wall time in the
# collectives (its waits included) and in the gathered output, and the halo's depth and the
# particles the ranks hold over those they own.
# Needs the MPI build: cargo build --release --features mpi.
#   [CASE=moving_box] scripts/mpi_scaling.sh [REPEATS] [OUT] [--set key=value ...]
set -euo pipefail
reps=${1:-2}
case=${CASE:-taylor_green}
out=${2:-out/mpi_scaling_$case}
shift $(( $# > 2 ? 2 : $# ))
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${ASPHODEL:-$root/target/release/asphodel}
export OMPI_ALLOW_RUN_AS_ROOT=${OMPI_ALLOW_RUN_AS_ROOT:-1} OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=${OMPI_ALLOW_RUN_AS_ROOT_CONFIRM:-1}
restart=()
case $case in
  taylor_green) set_args=(--set resolution.dx=0.00625 --set shifting.kind=explicit --set time.t_end=0.05
                  --set output.dt=0.05) ;;
  moving_box)
    set_args=(--set resolution.dx=0.025 --set shifting.kind=explicit --set time.t_end=0.6 --set output.dt=0.5)
    if [ ! -f "$out/start/snapshots/snap_000001.h5" ]; then
      rm -rf "$out/start"
      "$bin" -q run "$root/cases/moving_box.toml" "${set_args[@]}" --set time.t_end=0.5 --threads 2 --out "$out/start"
    fi
    restart=(--restart "$out/start/snapshots/snap_000001.h5") ;;
  *) echo "CASE is taylor_green or moving_box" >&2; exit 2 ;;
esac
set_args+=(--set output.diagnostics_every=1000 "$@")
for r in $(seq 1 "$reps"); do
  for how in serial_t1 serial_t2 np1 np2; do
    d=$out/$how/$r
    [ -f "$d/summary.json" ] && continue
    rm -rf "$d"
    file=$root/cases/$case.toml
    case $how in
      serial_t1) "$bin" -q run "$file" "${set_args[@]}" "${restart[@]}" --threads 1 --out "$d" ;;
      serial_t2) "$bin" -q run "$file" "${set_args[@]}" "${restart[@]}" --threads 2 --out "$d" ;;
      np*) mpirun --oversubscribe -np "${how#np}" "$bin" -q run "$file" "${set_args[@]}" "${restart[@]}" \
             --threads 1 --out "$d" ;;
    esac
  done
done
python3 - "$out" <<'PY'
import glob, json, os, sys
out = sys.argv[1]
# a restarted segment: its own wall time and steps
start = f"{out}/start/summary.json"
steps0 = json.load(open(start))["steps"] if os.path.exists(start) else 0
for how in ("serial_t1", "serial_t2", "np1", "np2"):
    runs = [json.load(open(f)) for f in glob.glob(f"{out}/{how}/*/summary.json")]
    seg = lambda s: s["wall_time_s"] - s.get("wall_time_before_restart_s", 0.0)
    s = min(runs, key=seg)
    w, steps = seg(s), s["steps"] - steps0
    extra = ""
    if "exchange_s" in s:
        extra = f", collectives {100 * s['exchange_s'] / w:.0f} %, gathered output {100 * s['gathered_output_s'] / w:.0f} % of rank 0's time"
        if "held_over_owned" in s:
            extra += f", halo {s['halo_depth_m']:.4g} m, held/owned {s['held_over_owned']:.3f}"
    print(f"{how:9}: {w:7.2f} s, {s['fluid_particles'] * steps / w:.3e} fluid particle-steps/s ({steps} steps){extra}")
PY
