#!/usr/bin/env python3
"""Called by scripts/bench_sim.sh: cstr-sim against the scipy baseline, median speed-up of the pairs."""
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
