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

/usr/bin/python3 - "$OUT" "$FIG" <<'PY'
import json, math, subprocess, sys
out, fig = sys.argv[1], sys.argv[2]
runs = [json.loads(l) for l in open(f"{out}/runs.jsonl")]
labels = list(dict.fromkeys(r["label"] for r in runs))
dt = 0.01  # sample period [min], cstr-sim's default
def num(x, f="{:.4f}"):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f.format(x)
print("setpoint step C_B 1.117 -> 1.15 mol/L, dead time = delay x 0.01 min; ratio = IAE / the same controller's undelayed IAE")
print(f"{'controller':14} {'delay':>5} {'dead [min]':>10} {'IAE':>8} {'ratio':>7} {'settle':>7} {'over%':>7}")
margin = {}
for lab in labels:
    rs = sorted((r for r in runs if r["label"] == lab), key=lambda r: r["delay"])
    base = next((r for r in rs if r["delay"] == 0), None)
    if base is None:
        sys.exit("delay_margin.sh: DELAYS must include 0, the baseline")
    with open(f"{out}/{lab.split()[0]}.dat", "w") as f:
        for r in rs:
            ratio = r["iae"] / base["iae"]
            f.write(f"{r['delay'] * dt} {ratio} {r['iae']}\n")
            if ratio <= 2.0 and (lab not in margin or r["delay"] > margin[lab]) and all(
                    q["iae"] / base["iae"] <= 2.0 for q in rs if q["delay"] <= r["delay"]):
                margin[lab] = r["delay"]
            print(f"{lab:14} {r['delay']:5d} {r['delay'] * dt:10.2f} {r['iae']:8.4f} {ratio:7.2f} "
                  f"{num(r['settling_time'], '{:.2f}'):>7} {num(r['overshoot_pct'], '{:.1f}'):>7}")
print()
for lab in labels:
    d = margin.get(lab, 0)
    print(f"{lab}: IAE within 2x of its undelayed loop up to {d} samples ({d * dt:.2f} min) of the delays tried")
def plots(col):
    return ", ".join(f"'{out}/{lab.split()[0]}.dat' using 1:{col} with linespoints lw 2 title '{lab}'" for lab in labels)
gp = f"""set terminal pngcairo size 1200,500 font 'sans,11'
set output '{fig}'
set multiplot layout 1,2 title 'Dead time between controller and plant, C_B step 1.117 -> 1.15 mol/L (cstr-sim --delay-samples)'
set xlabel 'command dead time [min] (samples x 0.01 min)'
set grid
set key left top
set ylabel 'IAE [mol/L min]'
plot {plots(3)}
set ylabel 'IAE / the same controller without delay'
set logscale y
plot {plots(2)}, 2 with lines dt 2 lc 'gray' title '2x'
unset multiplot
"""
open(f"{out}/margin.gp", "w").write(gp)
subprocess.run(["gnuplot", f"{out}/margin.gp"], check=False)
print(f"plot: {fig}")
PY
