#!/usr/bin/env python3
"""Called by scripts/delay_margin.sh: IAE against dead time per controller, the margin at 2x, and the figure."""
import json, math, sys
from benchstat import plot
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
plot(f"{out}/margin.gp", gp)
print(f"plot: {fig}")
