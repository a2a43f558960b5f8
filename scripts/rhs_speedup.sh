#!/usr/bin/env bash
# The right-hand side's speed against another build (issue 20), robust to a noisy machine:
#   scripts/rhs_speedup.sh BASE_BINARY [REPEATS] [OUT]
# runs Taylor–Green at Δ/L = 0.003125 (102 400 particles), explicit shifting, 41 steps, on 1 and
# 2 threads with BASE_BINARY and with this build (ASPHODEL, default target/release/asphodel),
# interleaved REPEATS times (default 2), and prints the best particle-steps per second of each,
# the speed-up and the 1 → 2 threads efficiency. Any build that has `run` will do as the base,
# e.g. one of the commit an issue started from:
#   git worktree add /tmp/base d26fd01 && (cd /tmp/base && cargo build --release)
#   scripts/rhs_speedup.sh /tmp/base/target/release/asphodel
set -euo pipefail
base=${1:?usage: scripts/rhs_speedup.sh BASE_BINARY [REPEATS] [OUT]}
reps=${2:-2}
out=${3:-out/rhs_speedup}
root=$(cd "$(dirname "$0")/.." && pwd)
new=${ASPHODEL:-$root/target/release/asphodel}
for r in $(seq 1 "$reps"); do
  for b in base new; do
    bin=$base
    [ $b = new ] && bin=$new
    for t in 1 2; do
      d=$out/$b/t$t/$r
      [ -f "$d/summary.json" ] && continue
      rm -rf "$d"
      "$bin" -q run "$root/cases/taylor_green.toml" --set resolution.dx=0.003125 --set shifting.kind=explicit \
        --set time.t_end=0.0095 --set output.dt=0.0095 --threads "$t" --out "$d" >/dev/null
    done
  done
done
python3 - "$out" <<'PY'
import glob, json, sys
out = sys.argv[1]
best = {}
for b in ("base", "new"):
    for t in (1, 2):
        runs = [json.load(open(f)) for f in glob.glob(f"{out}/{b}/t{t}/*/summary.json")]
        best[b, t] = max(s["particle_steps_per_s"] for s in runs)
        steps = runs[0]["steps"]
    print(f"{b:4}: 1 thread {best[b, 1]:.3e}, 2 threads {best[b, 2]:.3e} particle-steps/s "
          f"({steps} steps), efficiency 1 -> 2 threads {best[b, 2] / (2 * best[b, 1]):.0%}")
for t in (1, 2):
    print(f"speed-up on {t} thread{'s' if t > 1 else ''}: {best['new', t] / best['base', t]:.2f} x")
PY
