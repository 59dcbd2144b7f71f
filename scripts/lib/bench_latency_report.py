#!/usr/bin/env python3
"""Called by scripts/bench_latency.sh: round-trip percentiles and ratios against raw Fast DDS, the CDF figure, allocations per sample."""
import statistics, sys
from benchstat import pct, plot
out, repeats, warmup, samples, period_ms, fig = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5], sys.argv[6]
kinds = ["ours", "raw-waitset", "raw-listener"]
def load(kind, tr, rep):
    try: v = [float(x) for x in open(f"{out}/{kind}_{tr}_{rep}.rtt") if x.strip()]
    except OSError: return []
    return v[warmup:warmup + samples]
stats, pooled = {}, {}
for tr in ["shm", "udp"]:
    for k in kinds:
        for rep in range(1, repeats + 1):
            v = load(k, tr, rep)
            pooled.setdefault((k, tr), []).extend(v)
            if v: stats[(k, tr, rep)] = {"n": len(v), "p50": pct(v, .5), "p90": pct(v, .9), "p99": pct(v, .99), "max": max(v)}
print(f"\nround trip [us], {samples} samples per run after {warmup} warm-up, period {period_ms} ms; median of {repeats} repeats (min..max)")
print("| transport | | samples | p50 | p90 | p99 | max | ours / this at p50 | ours / this at p99 |")
print("|---|---|---|---|---|---|---|---|---|")
for tr in ["shm", "udp"]:
    for k in kinds:
        runs = [stats[(k, tr, r)] for r in range(1, repeats + 1) if (k, tr, r) in stats]
        if not runs: continue
        m = lambda key: statistics.median(x[key] for x in runs)
        rng = lambda key: f"{min(x[key] for x in runs):.0f}..{max(x[key] for x in runs):.0f}"
        ratio = ""
        if k != "ours":
            r50 = [stats[("ours", tr, r)]["p50"] / stats[(k, tr, r)]["p50"] for r in range(1, repeats + 1)
                   if ("ours", tr, r) in stats and (k, tr, r) in stats]
            r99 = [stats[("ours", tr, r)]["p99"] / stats[(k, tr, r)]["p99"] for r in range(1, repeats + 1)
                   if ("ours", tr, r) in stats and (k, tr, r) in stats]
            ratio = f" {statistics.median(r50):.2f} ({min(r50):.2f}..{max(r50):.2f}) | {statistics.median(r99):.2f} ({min(r99):.2f}..{max(r99):.2f})"
        else:
            ratio = " | "
        print(f"| {tr} | {k} | {min(x['n'] for x in runs)} | {m('p50'):.0f} ({rng('p50')}) | {m('p90'):.0f} | "
              f"{m('p99'):.0f} ({rng('p99')}) | {m('max'):.0f} |{ratio} |")
# CDF against the baseline, all repeats pooled.
with open(f"{out}/cdf.dat", "w") as d:
    for tr in ["shm", "udp"]:
        for k in kinds:
            v = sorted(pooled[(k, tr)])
            d.write(f"# {k} {tr}\n")
            step = max(1, len(v) // 2000)
            for i in range(0, len(v), step): d.write(f"{v[i]} {(i + 1) / len(v)}\n")
            if v: d.write(f"{v[-1]} 1.0\n")
            d.write("\n\n")
plots = []
idx = 0
for tr, dash in [("shm", 1), ("udp", 2)]:
    for k, color in zip(kinds, ["#d62728", "#1f77b4", "#2ca02c"]):
        plots.append(f"'{out}/cdf.dat' index {idx} using 1:2 with lines dt {dash} lw 2 lc rgb '{color}' title '{k}, {tr}'")
        idx += 1
plot(f"{out}/cdf.gp", f"""set terminal pngcairo noenhanced size 900,560 font 'sans,10'
set output '{fig}'
set title 'Loop round trip, {repeats} x {samples} samples per curve (period {period_ms} ms): ours against raw Fast DDS'
set logscale x
set xlabel 'round trip [us]'
set ylabel 'fraction of samples'
set yrange [0:1]
set grid
set key bottom right
plot {', '.join(plots)}
""")
print(f"\nCDF: {fig}")
a = open(f"{out}/alloc.txt").read().split("|")
ours1, ours2 = [list(map(int, x.split())) for x in a[0:2]]
raw1, raw2 = [list(map(int, x.split())) for x in a[2:4]]
per = lambda x1, x2, i: (x2[i] - x1[i]) / 1000
print("\nheap allocations per sample (2000-sample run minus 1000-sample run, / 1000):")
print(f"| process | loop (main) thread | all threads |\n|---|---|---|")
print(f"| cstr-plant (lock-step) | {per(ours1, ours2, 0):.2f} | {per(ours1, ours2, 1):.2f} |")
print(f"| cstr-controller | {per(ours1, ours2, 2):.2f} | {per(ours1, ours2, 3):.2f} |")
print(f"| raw ping (waitset) | {per(raw1, raw2, 0):.2f} | {per(raw1, raw2, 1):.2f} |")
print(f"| raw pong (waitset) | {per(raw1, raw2, 2):.2f} | {per(raw1, raw2, 3):.2f} |")
