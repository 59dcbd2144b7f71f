#!/usr/bin/env python3
"""Called by scripts/bench_swap.sh: swap and failover percentiles and the histogram figure."""
import json, sys
from benchstat import pct, plot
out, fig, without = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
swaps = [json.loads(l) for l in open(f"{out}/swap.jsonl")]
fails = [json.loads(l) for l in open(f"{out}/failover.jsonl")]
def row(name, v, unit, fmt="%.1f"):
    if not v: return f"| {name} | 0 | - | - | - | - |"
    return f"| {name} | {len(v)} | {fmt % pct(v, .5)} | {fmt % pct(v, .9)} | {fmt % max(v)} | {unit} |"
print("| measure | trials | p50 | p90 | max | unit |\n|---|---|---|---|---|---|")
ok = [s for s in swaps if s.get("ok") and s.get("elapsed_ms") is not None]
if swaps:
    print(row("swap: request to first sample under the new controller (supervisor)", [s["elapsed_ms"] for s in ok], "ms", "%.0f"))
    print(row("swap: whole `cstrctl swap` command (start-up, discovery, reply)", [s["cli_ms"] for s in ok], "ms", "%.0f"))
    print(row("swap: |bump| u(k) - u(k-1)", [abs(s["bump"]) for s in ok], "1/min", "%.2e"))
fo = [f for f in fails if "takeover_ms" in f]
print(row("failover: kill -9 to the first sample integrated with the standby's command", [f["takeover_ms"] for f in fo], "ms"))
print(row("failover: |bump|", [abs(f["bump"]) for f in fo], "1/min", "%.2e"))
print(f"\nswaps answered ok: {len(ok)} of {len(swaps)}; failovers seen: {len(fo)} of {len(fails)}; "
      f"fail-safe entries during the failover run: {fails[-1]['failsafe_enter_total'] if fails else 0}")
# Histograms, 2 x 2 (or 1 x 2 without swaps).
def hist(values, bins):
    if not values: return []
    lo, hi = min(values), max(values)
    w = (hi - lo) / bins or 1.0
    counts = [0] * bins
    for v in values: counts[min(bins - 1, int((v - lo) / w))] += 1
    return [(lo + (k + 0.5) * w, c, w) for k, c in enumerate(counts)]
panels = []
if ok:
    panels.append(("swap: request to first sample under the new controller [ms]", [s["elapsed_ms"] for s in ok]))
    panels.append(("swap: |bump| [1/min]", [abs(s["bump"]) for s in ok]))
panels.append(("failover: kill -9 to first sample under the standby [ms]", [f["takeover_ms"] for f in fo]))
panels.append(("failover: |bump| [1/min]", [abs(f["bump"]) for f in fo]))
with open(f"{out}/hist.dat", "w") as d:
    for _, v in panels:
        for x, c, w in hist(v, 25): d.write(f"{x} {c} {w}\n")
        d.write("\n\n")
rows = (len(panels) + 1) // 2
gp = [f"set terminal pngcairo noenhanced size 1000,{380 * rows} font 'sans,10'", f"set output '{fig}'",
      f"set multiplot layout {rows},2 title 'Swap and failover, {len(ok)} swaps and {len(fo)} failovers, 10 ms sample period'",
      "set style fill solid 0.6", "set grid", "unset key", "set ylabel 'trials'",
      "set yrange [0:*]"]  # autoscale would start at the smallest count and hide its bins
for i, (title, _) in enumerate(panels):
    gp += [f"set xlabel '{title}'", f"plot '{out}/hist.dat' index {i} using 1:2:3 with boxes lc rgb '#1f77b4'"]
gp.append("unset multiplot")
plot(f"{out}/hist.gp", "\n".join(gp) + "\n")
print(f"histograms: {fig}")
