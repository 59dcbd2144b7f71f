#!/usr/bin/env python3
"""Called by scripts/bench_scale.sh: medians per (rate, N), the table for docs/performance.md and the scale figure."""
import json, statistics, sys, collections
from benchstat import plot
rows = [json.loads(l) for l in open(sys.argv[1])]
out, fig = sys.argv[2], sys.argv[3]
groups = collections.defaultdict(list)
for r in rows: groups[(r["rate_hz"], r.get("shards", 1), r["n"])].append(r)
def med(rs, k):
    v = [r[k] for r in rs if r.get(k) is not None]
    return statistics.median(v) if v else None
def f(x, fmt="%.1f"):
    return "-" if x is None else fmt % x
print("| rate | N | achieved Hz | plant CPU us/loop-sample | controller CPU us/loop-sample | plant CPU % | controller CPU % | "
      "RSS plant/ctl MB | fail-safe loop-samples | not under control % | deadline missed cmd/meas | samples lost | late ticks | first match s | all commanded s | RTT p50/p99 ms | load |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
curve = collections.defaultdict(list)
for (rate, shards, n), rs in sorted(groups.items()):
    curve_key = (rate, shards)
    p, c = med(rs, "plant_cpu_us_per_loop_sample"), med(rs, "controller_cpu_us_per_loop_sample")
    # Not under control: held by the fail-safe, or never commanded yet (starting).
    held = [(r["failsafe_samples"] + (r.get("starting_samples") or 0)) / max(1, n * r["samples"])
            for r in rs if r.get("failsafe_samples") is not None and r.get("samples")]
    curve[curve_key].append((n, p, c, 100 * statistics.median(held) if held else None))
    shown_n = str(n) if shards == 1 else f"{n} ({shards} x {n // shards})"
    print(f"| {rate} Hz | {shown_n} | {f(med(rs, 'achieved_hz'))} | {f(p)} | {f(c)} | {f(100 * med(rs, 'plant_cpu_fraction'), '%.0f')} | "
          f"{f(100 * med(rs, 'controller_cpu_fraction'), '%.0f')} | {f(med(rs, 'plant_rss_mb'), '%.0f')}/{f(med(rs, 'controller_rss_mb'), '%.0f')} | "
          f"{f(med(rs, 'failsafe_samples'), '%.0f')} | {f(curve[curve_key][-1][3], '%.1f')} | {f(med(rs, 'command_deadline_missed'), '%.0f')}/{f(med(rs, 'measurement_deadline_missed'), '%.0f')} | "
          f"{f(med(rs, 'measurement_samples_lost'), '%.0f')} | "
          f"{f(med(rs, 'late_ticks'), '%.0f')} | {f(med(rs, 'first_match_s'), '%.2f')} | {f(med(rs, 'all_commanded_s'), '%.2f')} | "
          f"{f(med(rs, 'rtt_p50_us') and med(rs, 'rtt_p50_us') / 1e3, '%.2f')}/{f(med(rs, 'rtt_p99_us') and med(rs, 'rtt_p99_us') / 1e3, '%.1f')} | "
          f"{f(med(rs, 'load1'), '%.1f')} |")
with open(f"{out}/scale.dat", "w") as d:
    for (rate, shards), pts in sorted(curve.items()):
        d.write(f"# {rate} Hz, {shards} pair(s): N plant_us controller_us not_under_control_percent\n")
        nan = lambda x: x if x is not None else "NaN"
        for n, p, c, h in pts: d.write(f"{n} {nan(p)} {nan(c)} {nan(h)}\n")
        d.write("\n\n")
cpu, held = [], []
for i, (rate, shards) in enumerate(sorted(curve)):
    label = f"{rate} Hz" if shards == 1 else f"{rate} Hz, {shards} pairs"
    cpu.append(f"'{out}/scale.dat' index {i} using 1:2 with linespoints title 'plant, {label}'")
    cpu.append(f"'{out}/scale.dat' index {i} using 1:3 with linespoints title 'controller, {label}'")
    held.append(f"'{out}/scale.dat' index {i} using 1:4 with linespoints title '{label}'")
# Two panels: what a loop-sample costs, and whether the loops are still controlled.
gp = f"""set terminal pngcairo noenhanced size 900,820 font 'sans,10'
set output '{fig}'
set multiplot layout 2,1 title 'N loops: one plant and one controller with N loops each, or K pairs with N/K each; 2 vCPU shared'
set logscale xy
set xlabel 'loops N'
set ylabel 'CPU [us] per loop-sample'
set grid
set key top right
plot {', '.join(cpu)}
unset logscale y
set yrange [0:100]
set ylabel 'loop-samples not under control [%]'
set key top left
plot {', '.join(held)}
unset multiplot
"""
plot(f"{out}/scale.gp", gp)
print(f"\nplot: {fig}; runs: {sys.argv[1]}")
