#!/usr/bin/env python3
"""Wake-up latency of a 10 ms periodic thread (cstr-wakeup-probe, cyclictest-style) on a busy host,
on the normal scheduler and at the services' real-time priority, per load (docs/reliability.md,
"Load"). The probe also reports its run-queue wait (/proc/thread-self/schedstat): time it was runnable
but not running, i.e. what the guest's scheduler cost it; lateness beyond that was spent outside it.

Usage: scripts/wakeup_latency.py [--build build] [--seconds 30] [--loads none,stress,hogs,build]
Prints a Markdown table; builds nothing.
"""
import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_soak import Processes, ROOT, start_load  # noqa: E402


def steal_jiffies():
    fields = open("/proc/stat").readline().split()
    return int(fields[8]) if len(fields) > 8 else 0


def probe(binary, seconds, rt):
    # The probe reports its own run-queue wait (/proc/thread-self/schedstat) beside its lateness.
    r = subprocess.run([str(binary), "--seconds", str(seconds), "--rt-priority", str(rt), "--json",
                        "--log-level", "warn"], capture_output=True, text=True, check=True)
    result = json.loads(r.stdout)
    result["rt"] = rt
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--loads", default="none,stress,hogs,build")
    ap.add_argument("--hogs", type=int, default=8)
    ap.add_argument("--rt", type=int, default=40, help="the real-time priority to compare against (0: skip)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "wakeup")
    args = ap.parse_args()
    binary = Path(args.build) / "bin" / "cstr-wakeup-probe"
    if not binary.exists():
        ap.error(f"{binary} is not built")
    args.out.mkdir(parents=True, exist_ok=True)
    procs = Processes()
    rows = []
    try:
        for load in args.loads.split(","):
            loads = start_load(procs, load, args.hogs, args.out)
            time.sleep(3 if load != "none" else 0)
            for rt in ([0, args.rt] if args.rt else [0]):
                s0 = steal_jiffies()
                r = probe(binary, args.seconds, rt)
                r["load"] = load
                r["steal_jiffies"] = steal_jiffies() - s0
                rows.append(r)
                print(json.dumps(r), flush=True)
            for p in loads:
                procs.stop(p)
    finally:
        procs.stop_all()
    print("\n| load | scheduler | p50 | p99 | p99.9 | max | late > 1 period | late > 2 periods | run-queue wait |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        sched = f"SCHED_FIFO {r['rt']}" if r["realtime"] else "normal"
        print(f"| {r['load']} | {sched} | {r['p50_us'] / 1e3:.2f} ms | {r['p99_us'] / 1e3:.2f} ms | "
              f"{r['p999_us'] / 1e3:.2f} ms | {r['max_us'] / 1e3:.1f} ms | {r['over_1_period']} | {r['over_2_periods']} | "
              f"{r.get('runqueue_wait_ms_per_s', 'n/a')} ms/s |")


if __name__ == "__main__":
    main()
