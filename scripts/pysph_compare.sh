#!/usr/bin/env bash
# asphodel's SSP-RK3 step against PySPH's EDAC step on the same machine, one thread each
# (issue 20): Taylor–Green at 6 400 particles (asphodel Δ/L = 0.0125; PySPH's own Taylor–Green
# example with --scheme edac --nx 80), in µs per particle-step, REPEATS times in turn.
#   scripts/pysph_compare.sh [REPEATS] [OUT]
# PySPH is not one of asphodel's dependencies; install it into the Python that PYTHON names
# (default python3), e.g. in a virtual environment:
#   python3 -m venv ~/pysph && ~/pysph/bin/pip install numpy cython setuptools wheel mako pytools compyle cyarray
#   ~/pysph/bin/pip install --no-build-isolation pysph
#   PYTHON=~/pysph/bin/python scripts/pysph_compare.sh
# PySPH's time is its "Run took" line for PYSPH_STEPS_LONG steps minus that for PYSPH_STEPS_SHORT
# steps, over the difference in steps: code generation, compilation and the first steps cancel.
set -euo pipefail
reps=${1:-3}
out=${2:-out/pysph_compare}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${ASPHODEL:-$root/target/release/asphodel}
py=${PYTHON:-python3}
short=${PYSPH_STEPS_SHORT:-50}
long=${PYSPH_STEPS_LONG:-350}
mkdir -p "$out"
"$py" -c "import pysph" 2>/dev/null || { echo "error: PySPH is not importable by $py (see the header of $0)" >&2; exit 2; }
pysph_run() { # steps → seconds of PySPH's solver loop
  OMP_NUM_THREADS=1 "$py" -m pysph.examples.taylor_green --scheme edac --nx 80 --max-steps "$1" \
    --disable-output -d "$out/pysph_$1" 2>&1 | sed -n 's/.*Run took: \([0-9.]*\) secs.*/\1/p' | tail -1
}
pysph_run "$short" >/dev/null # compiles once (PySPH caches the generated code)
for r in $(seq 1 "$reps"); do
  a=$("$bin" bench "$root/cases/taylor_green.toml" --set resolution.dx=0.0125 --threads 1 |
    awk '/^time step/ {s = 1} s && /total/ {print $2; exit}')
  t1=$(pysph_run "$short")
  t2=$(pysph_run "$long")
  p=$(python3 -c "print(f'{($t2 - $t1) / ($long - $short) / 6400 * 1e6:.2f}')")
  echo "run $r: asphodel SSP-RK3 step $a µs/particle, PySPH EDAC step $p µs/particle, ratio $(python3 -c "print(f'{$a / $p:.2f}')")"
done
