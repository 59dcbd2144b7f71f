#!/usr/bin/env bash
# Closed-loop simulation speed: cstr-sim (CVODE) against a SciPy solve_ivp baseline on the same
# scenario and tolerances, measured in the same run as PAIRS (ours, then the baseline, repeated)
# so that load from other processes hits both; reports the median ratio.
# Usage: scripts/bench_sim.sh [build-dir] [pairs]
set -euo pipefail
BUILD=${1:-build}
PAIRS=${2:-5}
SIM="$BUILD/bin/cstr-sim"
[ -x "$SIM" ] || { echo "bench_sim: $SIM not built (cmake --build --preset default)" >&2; exit 2; }
out=$(mktemp)
trap 'rm -f "$out"' EXIT
for _ in $(seq "$PAIRS"); do
  ours=$("$SIM" step-up --controller pid --repeat 200 --json --no-plot --out-dir "${TMPDIR:-/tmp}/bench_sim")
  # Debian's python3 has python3-scipy (a pyenv python on PATH may not).
  base=$(/usr/bin/python3 "$(dirname "$0")/bench_sim_baseline.py" 3)
  echo "$ours" | /usr/bin/python3 -c 'import json,sys; print(json.dumps(json.load(sys.stdin)[0]))' >> "$out"
  echo "$base" >> "$out"
done
/usr/bin/python3 "$(dirname "$0")/lib/bench_sim_summary.py" "$out"
