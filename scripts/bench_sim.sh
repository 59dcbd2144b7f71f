#!/usr/bin/env bash
# Closed-loop simulation speed: cstr-sim (CVODE) against a SciPy solve_ivp baseline on the same
# scenario and tolerances, measured in the same run. Usage: scripts/bench_sim.sh [build-dir]
set -euo pipefail
BUILD=${1:-build}
SIM="$BUILD/bin/cstr-sim"
[ -x "$SIM" ] || { echo "bench_sim: $SIM not built (cmake --build --preset default)" >&2; exit 2; }
ours=$("$SIM" step-up --controller pid --repeat 200 --json --no-plot --out-dir "${TMPDIR:-/tmp}/bench_sim")
# Debian's python3 has python3-scipy (a pyenv python on PATH may not).
base=$(/usr/bin/python3 "$(dirname "$0")/bench_sim_baseline.py" 3)
python3 - "$ours" "$base" <<'PY'
import json, sys
ours = json.loads(sys.argv[1])[0]
base = json.loads(sys.argv[2])
print(f"cstr-sim (CVODE BDF)   : {ours['sim_min_per_wall_s']:12.1f} simulated min / wall s")
print(f"baseline (scipy BDF)   : {base['sim_min_per_wall_s']:12.1f} simulated min / wall s")
print(f"speed-up               : {ours['sim_min_per_wall_s'] / base['sim_min_per_wall_s']:12.1f} x")
print(f"final C_B ours / scipy : {ours['final_output']:.10f} / {base['final_output']:.10f} "
      f"(|diff| = {abs(ours['final_output'] - base['final_output']):.2e})")
PY
