#!/usr/bin/env bash
# Taylor–Green convergence table with plain `asphodel run --set …` calls, the way a sweep is
# scripted on a cluster. Each run writes out/sweep/<label>/summary.json; the table is collected
# from those files into out/sweep/table.csv. Runs already completed are kept, so the script can be
# run again after an interruption.
#
# usage: cases/convergence.sh [dx list] [scheme list]
#   dx list      default "0.05 0.025 0.0125"
#   scheme list  default "explicit:limited explicit:full none:limited none:full"
#                (shifting.kind:riemann.dissipation)
# env: ASPHODEL (binary, default target/release/asphodel), THREADS (default: all cores)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${ASPHODEL:-target/release/asphodel}
[ -x "$bin" ] || cargo build --release --quiet
dxs=${1:-"0.05 0.025 0.0125"}
schemes=${2:-"explicit:limited explicit:full none:limited none:full"}
root=out/sweep
mkdir -p "$root"
for s in $schemes; do
  kind=${s%%:*}; diss=${s##*:}
  for dx in $dxs; do
    label="${kind}_${diss}_dx${dx}"
    # a run that already completed is kept (run the script again to finish an interrupted table)
    if grep -qs '"status": "completed"' "$root/$label/summary.json"; then
      echo "keeping $root/$label (completed)" >&2
      continue
    fi
    "$bin" run cases/taylor_green.toml --quiet ${THREADS:+--threads $THREADS} \
      --set resolution.dx="$dx" --set shifting.kind="$kind" --set riemann.dissipation="$diss" \
      --out "$root/$label" || echo "run $label failed (exit $?)" >&2
  done
done
python3 - "$root" <<'PY'
import json, sys, glob, os, math
root = sys.argv[1]
rows = []
for f in sorted(glob.glob(os.path.join(root, "*", "summary.json"))):
    s = json.load(open(f))
    o = dict(x.split("=", 1) for x in s["overrides"])
    e = s.get("errors", {})
    rows.append(dict(label=os.path.basename(os.path.dirname(f)), kind=o.get("shifting.kind"), dissipation=o.get("riemann.dissipation"),
                     dx=float(o["resolution.dx"]), particles=s["particles"], steps=s["steps"], status=s["status"],
                     l2_vx=e.get("l2_vx"), l2_vx_rel=e.get("l2_vx_rel"), wall_time_s=s["wall_time_s"],
                     particle_steps_per_s=s["particle_steps_per_s"]))
rows.sort(key=lambda r: (r["kind"], r["dissipation"], -r["dx"]))
prev = {}
with open(os.path.join(root, "table.csv"), "w") as out:
    cols = ["kind", "dissipation", "dx", "particles", "steps", "status", "l2_vx", "l2_vx_rel", "order", "wall_time_s", "particle_steps_per_s"]
    out.write(",".join(cols) + "\n")
    for r in rows:
        k = (r["kind"], r["dissipation"])
        p = prev.get(k)
        r["order"] = math.log(p["l2_vx"] / r["l2_vx"]) / math.log(p["dx"] / r["dx"]) if p and r["l2_vx"] and p["l2_vx"] else ""
        prev[k] = r
        out.write(",".join(str(r[c]) for c in cols) + "\n")
print(open(os.path.join(root, "table.csv")).read())
PY
