#!/usr/bin/env bash
# How much network dead time each controller tolerates (docs/reliability.md, "Delay margin").
# In-process, with cstr-sim: the setpoint step C_B 1.117 -> 1.15 mol/L on the nonlinear reactor,
# each command applied DELAY samples after the controller computed it (--delay-samples), for the
# ZN PID, the IMC-PID and the hybrid as deployed (deploy/config/controller-hybrid.toml:
# switching=sat, phi=0.5). Baseline: the same controller undelayed, in the same run. Prints IAE,
# its ratio to the baseline, the settling time and the overshoot per delay, the
# largest delay each controller holds with IAE within 2x of its own undelayed loop, and draws
# IAE and the IAE ratio against the dead time. Builds nothing.
# Usage: scripts/delay_margin.sh [build-dir]
#   env: DELAYS="0 1 2 3 5 10 20 30 50 75 100" (samples of 0.01 min) OUT=out/delay_margin
#        FIG=docs/figures/delay_margin.png
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-build}
SIM="$BUILD/bin/cstr-sim"
DELAYS=${DELAYS:-0 1 2 3 5 10 20 30 50 75 100}
OUT=${OUT:-out/delay_margin}
FIG=${FIG:-$ROOT/docs/figures/delay_margin.png}
[ -x "$SIM" ] || { echo "delay_margin.sh: $SIM is missing; build first (cmake --build --preset default)" >&2; exit 2; }
for d in $DELAYS; do
  [[ "$d" =~ ^[0-9]+$ ]] || { echo "delay_margin.sh: DELAYS entry '$d' is not a whole number of samples" >&2; exit 2; }
done
mkdir -p "$OUT"
: >"$OUT/runs.jsonl"
for d in $DELAYS; do
  "$SIM" step-up --setpoint 1.15 -c pid,imc-pid --delay-samples "$d" --json --no-plot --out-dir "$OUT/csv" \
    | /usr/bin/python3 -c "import json,sys; [print(json.dumps(dict(r, delay=$d, label=r['controller']))) for r in json.load(sys.stdin)]" \
    >>"$OUT/runs.jsonl"
  "$SIM" step-up --setpoint 1.15 -c hybrid --set switching=sat --set phi=0.5 --delay-samples "$d" --json --no-plot \
    --out-dir "$OUT/csv" \
    | /usr/bin/python3 -c "import json,sys; [print(json.dumps(dict(r, delay=$d, label='hybrid (sat)'))) for r in json.load(sys.stdin)]" \
    >>"$OUT/runs.jsonl"
done

/usr/bin/python3 "$(dirname "$0")/lib/delay_margin_report.py" "$OUT" "$FIG"
