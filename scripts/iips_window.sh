#!/usr/bin/env bash
# IIPS variants on one window of a run, from the same snapshot (issue 19): each variant continues
# SNAPSHOT to T_END with its --set overrides, one after another on 2 threads, and the script
# prints what the window's activations cost and reached.
#   scripts/iips_window.sh SNAPSHOT T_END OUT VARIANT...
# VARIANT is "name:key=v,key=v" ("name:" for none). The case is the one the snapshot's run wrote
# beside it (RUN/case.resolved.toml), so the overrides are the only difference.
set -euo pipefail
snap=${1:?usage: scripts/iips_window.sh SNAPSHOT T_END OUT VARIANT...}
t_end=${2:?T_END}
out=${3:?OUT}
shift 3
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${ASPHODEL:-$root/target/release/asphodel}
case_file=$(cd "$(dirname "$snap")/.." && pwd)/case.resolved.toml
threads=${THREADS:-2}
mkdir -p "$out"
names=()
for v in "$@"; do
  name=${v%%:*}; names+=("$name"); sets=()
  rest=${v#*:}
  if [ -n "$rest" ]; then
    IFS=',' read -ra kv <<< "$rest"
    for x in "${kv[@]}"; do sets+=(--set "$x"); done
  fi
  [ -f "$out/$name/summary.json" ] && continue
  "$bin" -q run "$case_file" --restart "$snap" --set time.t_end="$t_end" "${sets[@]}" \
    --threads "$threads" --out "$out/$name"
done
python3 - "$snap" "$out" "${names[@]}" <<'PY'
import csv, json, sys
import h5py
snap, out, names = sys.argv[1], sys.argv[2], sys.argv[3:]
with h5py.File(snap) as f:
    step0 = int(f.attrs["step"])
    before = json.loads(f.attrs["run_totals"])
keys = ("iips", "iips_assemble", "iips_solve", "acs", "mls")
print(f"window from step {step0} (t = {float(h5py.File(snap).attrs['time']):g} s); times are the window's")
print(f"{'variant':22} {'wall s':>7} {'IIPS s':>7} {'steps':>5} {'activ.':>6} {'conv %':>6} "
      f"{'outer':>5} {'inner':>6} {'res':>5} {'after':>8} {'upd.':>8} {'max δx/Δ':>8} {'l2_vx':>9}")
for n in names:
    s = json.load(open(f"{out}/{n}/summary.json"))
    rows = [r for r in csv.DictReader(open(f"{out}/{n}/iips.csv")) if int(r["step"]) > step0]
    a = max(len(rows), 1)
    f = lambda k: sum(float(r[k]) for r in rows)
    iips_s = sum(s["phases"].get(k, 0.0) - before["phases"].get(k, 0.0) for k in keys)
    err = (s.get("errors") or {}).get("l2_vx", float("nan"))
    print(f"{n:22} {s['wall_time_s'] - before['wall_time_s']:7.1f} {iips_s:7.1f} {s['steps'] - step0:5} {len(rows):6} "
          f"{100 * f('converged') / a:6.1f} {f('outer') / a:5.2f} {f('inner') / a:6.1f} "
          f"{f('worst_inner_residual') / a:5.2f} {f('after') / a:8.2e} {f('after_update') / a:8.2e} "
          f"{max([float(r['max_shift_over_dx']) for r in rows] or [0]):8.3f} {err:9.3e}")
PY
