#!/usr/bin/env bash
# The cost of IIPS against explicit shifting on Taylor–Green, in one script run (issue 19):
#   scripts/iips_cost.sh DX [OUT] [VARIANT ...]
# runs explicit shifting and each variant (a name and its --set overrides, "name:key=v,key=v")
# with the setting that converges at fine Δ (cases/taylor_green_iips.toml: c0 = 20, the
# second-moment correction) at resolution DX, one after another on 2 threads, then prints l2_vx, the wall time and its ratio to explicit, and the
# IIPS statistics. Default variants: iips-acs and iips-mls as shipped. Completed (and failed) runs are kept;
# an interrupted one (Ctrl-C, or a session's end: SIGINT saves a snapshot) continues from its
# last snapshot when the script is run again, and its wall time adds up over the pieces (a
# restart continues the run to the bit, so l2_vx is the uninterrupted run's).
set -euo pipefail
dx=${1:?usage: scripts/iips_cost.sh DX [OUT] [VARIANT ...]}
out=${2:-out/iips_cost_$dx}
shift $(( $# >= 2 ? 2 : 1 ))
variants=("$@")
[ ${#variants[@]} -eq 0 ] && variants=("iips-acs:shifting.kind=iips-acs" "iips-mls:shifting.kind=iips-mls")
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${ASPHODEL:-$root/target/release/asphodel}
fine=(--set resolution.dx=$dx)
mkdir -p "$out"
status() { # the status of run $1's summary (none without one)
  [ -f "$out/$1/summary.json" ] || { echo none; return; }
  python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["status"])' "$out/$1/summary.json"
}
run() { # name, overrides...
  local name=$1; shift
  case $(status "$name") in
    none) "$bin" -q run "$root/cases/taylor_green_iips.toml" "${fine[@]}" "$@" --threads 2 --out "$out/$name" ;;
    interrupted) # continue from its last snapshot with the case it resolved (the wall time adds up)
      local snap
      snap=$(ls "$out/$name"/snapshots/snap_*.h5 | sort | tail -n 1)
      "$bin" -q run "$out/$name/case.resolved.toml" --restart "$snap" --threads 2 --out "$out/$name" ;;
    *) return 0 ;; # completed (or failed: the table shows it)
  esac
}
run explicit --set shifting.kind=explicit
for v in "${variants[@]}"; do
  name=${v%%:*}; sets=()
  IFS=',' read -ra kv <<< "${v#*:}"
  for x in "${kv[@]}"; do sets+=(--set "$x"); done
  run "$name" "${sets[@]}"
done
python3 - "$out" explicit "${variants[@]%%:*}" <<'PY'
import json, sys
out, names = sys.argv[1], sys.argv[2:]
base = json.load(open(f"{out}/explicit/summary.json"))["wall_time_s"]
print(f"{'run':28} {'l2_vx':>10} {'wall s':>8} {'/explicit':>9} {'activ.':>6} {'unconv.':>7} {'outer':>6} {'inner':>7} {'unknowns':>8} {'IIPS %':>6}")
for n in names:
    s = json.load(open(f"{out}/{n}/summary.json")); i = s.get("iips") or {}
    print(f"{n:28} {s['errors']['l2_vx']:10.3e} {s['wall_time_s']:8.1f} {s['wall_time_s']/base:9.2f} "
          f"{i.get('activations', 0):6} {i.get('unconverged', 0):7} {i.get('mean_outer', 0):6.2f} {i.get('mean_inner', 0):7.1f} "
          f"{i.get('mean_unknown_fraction', 0):8.3f} {100*i.get('share_of_wall_time', 0):6.1f}")
PY
