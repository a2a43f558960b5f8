#!/usr/bin/env bash
# The right-hand side's speed against another build (issue 20), robust to a noisy machine:
#   scripts/rhs_speedup.sh BASE_BINARY [REPEATS] [OUT]
# runs Taylor–Green at Δ/L = 0.003125 (102 400 particles), explicit shifting, 41 steps, on 1 and
# 2 threads with BASE_BINARY and with this build (ASPHODEL, default target/release/asphodel),
# interleaved REPEATS times (default 2), and prints the best particle-steps per second of each,
# the speed-up and the 1 → 2 threads efficiency; then the same ratios within each repeat (runs
# next to each other in time, so a slow spell of the host cancels) and their medians, and the
# share of each run's wall time the host took from this machine (steal time from /proc/stat: a
# shared virtual machine's other tenants; runs with more than a few per cent of it are not
# comparable to quiet ones). Each repeat ends with two one-thread runs of this build at once, as
# two processes that share nothing but the machine: their throughput against twice the lone
# one-thread run's is what the host gives two cores at that moment, the ceiling of any 1 → 2
# threads efficiency measured beside it. Any build that has `run` will do as the base,
# e.g. one of the commit an issue started from:
#   git worktree add /tmp/base d26fd01 && (cd /tmp/base && cargo build --release)
#   scripts/rhs_speedup.sh /tmp/base/target/release/asphodel
set -euo pipefail
base=${1:?usage: scripts/rhs_speedup.sh BASE_BINARY [REPEATS] [OUT]}
reps=${2:-2}
out=${3:-out/rhs_speedup}
root=$(cd "$(dirname "$0")/.." && pwd)
new=${ASPHODEL:-$root/target/release/asphodel}
# run_tg BINARY THREADS OUT: the measured run
run_tg() {
  "$1" -q run "$root/cases/taylor_green.toml" --set resolution.dx=0.003125 --set shifting.kind=explicit \
    --set time.t_end=0.0095 --set output.dt=0.0095 --threads "$2" --out "$3" >/dev/null
}
for r in $(seq 1 "$reps"); do
  for b in base new; do
    bin=$base
    [ $b = new ] && bin=$new
    for t in 1 2; do
      d=$out/$b/t$t/$r
      [ -f "$d/summary.json" ] && continue
      rm -rf "$d"
      s0=$(awk '/^cpu /{print $9}' /proc/stat)
      run_tg "$bin" "$t" "$d"
      s1=$(awk '/^cpu /{print $9}' /proc/stat)
      echo $((s1 - s0)) > "$d/steal_ticks"
    done
  done
  # the host's two cores: two one-thread runs at once
  d=$out/pair/$r
  if [ ! -f "$d/b/summary.json" ]; then
    rm -rf "$d"
    for k in a b; do
      run_tg "$new" 1 "$d/$k" &
    done
    wait
  fi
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
import os, statistics
tick = os.sysconf("SC_CLK_TCK")
def run(b, t, r):
    d = f"{out}/{b}/t{t}/{r}"
    s = json.load(open(f"{d}/summary.json"))
    st = int(open(f"{d}/steal_ticks").read()) / tick if os.path.exists(f"{d}/steal_ticks") else float("nan")
    # steal over the machine's cores, as a share of the run's core-seconds
    return s["particle_steps_per_s"], st / (os.cpu_count() * s["wall_time_s"])
reps = sorted({os.path.basename(p) for p in glob.glob(f"{out}/new/t1/*")}, key=int)
rows = []
print("within each repeat: speed-up on 1 / 2 threads, efficiency base / new, the host's two cores, host steal per run (base t1 t2, new t1 t2)")
for r in reps:
    try:
        (b1, sb1), (b2, sb2), (n1, sn1), (n2, sn2) = (run(b, t, r) for b in ("base", "new") for t in (1, 2))
    except FileNotFoundError:
        continue
    pair = [f"{out}/pair/{r}/{k}/summary.json" for k in "ab"]
    host = (sum(json.load(open(f))["particle_steps_per_s"] for f in pair) / (2 * n1)
            if all(os.path.exists(f) for f in pair) else float("nan"))
    rows.append((n1 / b1, n2 / b2, b2 / (2 * b1), n2 / (2 * n1), host))
    print(f"  repeat {r}: {n1 / b1:.2f} x / {n2 / b2:.2f} x, {b2 / (2 * b1):.0%} / {n2 / (2 * n1):.0%}, "
          f"two 1-thread runs at once {host:.0%}, steal " + " ".join(f"{x:.0%}" for x in (sb1, sb2, sn1, sn2)))
if rows:
    m = [statistics.median(c) for c in zip(*rows)]
    print(f"medians of the repeats: speed-up {m[0]:.2f} x on 1 thread, {m[1]:.2f} x on 2; efficiency base {m[2]:.0%}, "
          f"new {m[3]:.0%}; two 1-thread runs at once {m[4]:.0%} of twice one")
PY
