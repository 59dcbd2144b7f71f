#!/usr/bin/env python3
"""Called by scripts/bench_historian.sh: the table of rows/s per contender and the ratios, from the runs' JSON lines."""
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
by = {}
for r in rows:
    by.setdefault(r["contender"], []).append(r)
med = lambda xs: statistics.median(xs)
def rate(c, key="rows_per_s"):
    return med([r[key] for r in by[c]])
def cpu_rate(c):
    return med([r["rows"] / r["cpu_seconds"] for r in by[c] if r.get("cpu_seconds")])
print(f"{'contender':44} {'rows/s wall':>12} {'rows/CPU-s':>12}")
names = {"ours": "ours: batched + SHA-256 chain (NORMAL)", "ours-full": "ours: batched + chain, synchronous FULL",
         "insert": "baseline: one INSERT per transaction", "cli": "baseline: sqlite3 CLI .import (CSV)"}
for c in ["ours", "ours-full", "insert", "cli"]:
    print(f"{names[c]:44} {rate(c):12,.0f} {cpu_rate(c):12,.0f}")
print(f"{'verify (re-walk the chain)':44} {rate('verify'):12,.0f}")
print()
print(f"ours / one INSERT per transaction : {rate('ours') / rate('insert'):8.1f} x (wall), "
      f"{cpu_rate('ours') / cpu_rate('insert'):.1f} x (CPU)")
print(f"ours / sqlite3 CLI import         : {rate('ours') / rate('cli'):8.2f} x (wall), "
      f"{cpu_rate('ours') / cpu_rate('cli'):.2f} x (CPU)")
ratios = [o["rows_per_s"] / i["rows_per_s"] for o, i in zip(by["ours"], by["insert"])]
print(f"per round, ours / insert          : " + ", ".join(f"{x:.1f}" for x in ratios))
e = by["e2e"][0]
print()
print(f"end to end over DDS (replay --rate max -> record): {e['rows']:,} of {e['sent']:,} stored, "
      f"{e['lost']} lost, {e['rows_per_s']:,.0f} samples/s wall; recorder {e['recorder_cpu_s']:.1f} CPU-s "
      f"({e['rows'] / e['recorder_cpu_s']:,.0f} samples/CPU-s), replayer {e['replayer_cpu_s']:.1f} CPU-s; "
      f"replay ran at {e['replay_speed_vs_recording']:.1f} x the recorded pace")
