#!/usr/bin/env python3
"""Called by scripts/bench_scale.sh: one run's JSON line (CPU per loop-sample, RSS, deadline misses, RTT) from its counters and files."""
import json, os, sys
from benchstat import pct as quantile
(out, tag, n, rate, rep, load, p0, p1, c0, c1, prss, crss, pthr, cthr, pstop, cstop,
 tp0, tp1, tc0, tc1, t_start, t_kill) = sys.argv[1:]
n, rate = int(n), int(rate)
window_p, window_c = float(tp1) - float(tp0), float(tc1) - float(tc0)
shards = int(os.environ.get("SHARDS", "1"))
tags = [tag] if shards == 1 else [f"{tag}_s{k}" for k in range(1, shards + 1)]
def load_json(path):
    try: return json.load(open(path))
    except (OSError, ValueError): return {}
def merged(kind):
    # Counts add up over the shards; start-up times are those of the slowest shard.
    parts = [load_json(f"{out}/{t}.{kind}.json") for t in tags]
    m = {}
    for p in parts:
        for k, v in p.items():
            if not isinstance(v, (int, float)): continue
            if k.endswith("_s"): m[k] = -1.0 if v < 0 or m.get(k, 0) < 0 else max(m.get(k, v), v)
            elif k == "samples": m[k] = min(m.get(k, v), v)
            else: m[k] = m.get(k, 0) + v
    return m
plant, ctl = merged("plant"), merged("controller")
rtt = []
for t in tags:
    if os.path.exists(f"{out}/{t}.rtt"):
        rtt += [float(x) for x in open(f"{out}/{t}.rtt") if x.strip()]
rtt.sort()
pct = lambda q: quantile(rtt, q) if rtt else None
# Loop-samples in a CPU window: the plant's achieved rate (its samples from the start to SIGTERM,
# of the slowest shard), which is the schedule unless the plant fell behind (late_ticks).
achieved = (plant.get("samples") or 0) / (float(t_kill) - float(t_start))
print(json.dumps({
    "n": n, "rate_hz": rate, "rep": rep, "load1": float(load), "achieved_hz": achieved,
    "plant_cpu_us_per_loop_sample": (float(p1) - float(p0)) * 1e6 / max(1.0, n * achieved * window_p),
    "controller_cpu_us_per_loop_sample": (float(c1) - float(c0)) * 1e6 / max(1.0, n * achieved * window_c),
    "plant_cpu_fraction": (float(p1) - float(p0)) / window_p, "controller_cpu_fraction": (float(c1) - float(c0)) / window_c,
    "plant_rss_mb": int(prss) / 1024, "controller_rss_mb": int(crss) / 1024,
    "plant_threads": int(pthr), "controller_threads": int(cthr),
    "samples": plant.get("samples"), "late_ticks": plant.get("late_ticks"),
    "failsafe_samples": plant.get("failsafe_samples"),
    "starting_samples": plant.get("starting_samples"),
    "command_deadline_missed": plant.get("command_deadline_missed"),
    "measurement_deadline_missed": ctl.get("measurement_deadline_missed"),
    "measurement_samples_lost": ctl.get("measurement_samples_lost"),
    "commands_sent": ctl.get("commands_sent"),
    "first_match_s": plant.get("first_match_s"), "all_commanded_s": plant.get("all_commanded_s"),
    "rtt_p50_us": pct(0.5), "rtt_p99_us": pct(0.99), "rtt_count": len(rtt),
    "plant_stop": pstop, "controller_stop": cstop, "shards": shards}))
