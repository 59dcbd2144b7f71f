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
/usr/bin/python3 - "$out" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
ours, base = rows[0::2], rows[1::2]
ratios = [o["sim_min_per_wall_s"] / b["sim_min_per_wall_s"] for o, b in zip(ours, base)]
med = lambda xs: statistics.median(xs)
print(f"pairs                  : {len(ratios)}")
print(f"cstr-sim (CVODE BDF)   : {med([o['sim_min_per_wall_s'] for o in ours]):10.1f} simulated min / wall s (median)")
print(f"baseline (scipy BDF)   : {med([b['sim_min_per_wall_s'] for b in base]):10.1f} simulated min / wall s (median)")
print(f"speed-up               : {med(ratios):10.1f} x median (min {min(ratios):.1f}, max {max(ratios):.1f})")
d = abs(ours[-1]["final_output"] - base[-1]["final_output"])
print(f"final C_B ours / scipy : {ours[-1]['final_output']:.10f} / {base[-1]['final_output']:.10f} (|diff| = {d:.2e})")
PY
