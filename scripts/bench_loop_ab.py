#!/usr/bin/env python3
"""Loop latency of two builds side by side (docs/performance.md, "Before and after a refactoring").

The same measurement as scripts/bench_latency.sh's "ours" row (cstr-plant --latency-out: the plant's
write() of measurement k to its take() of the PID's answer, steady clock), for a baseline build and
a candidate build, interleaved A B B A per repeat so that both share the host's load. Ratios
(candidate / baseline) are taken per repeat, then the median; a ratio within the spread of the
baseline's own repeats is noise.

Usage: scripts/bench_loop_ab.py --baseline DIR --candidate DIR [--samples 5000] [--repeats 3]
       [--time-scale 2] [--transport shm|udp] [--baseline-qos FILE] [--candidate-qos FILE] [--json FILE]
  --baseline-qos / --candidate-qos: one build with two QoS files (default: the transport's profile),
  e.g. the QoS file of an older commit (`git show REV:deploy/qos/cstr_qos.xml > /tmp/old.xml`).
  DIR is a build directory with bin/cstr-plant and bin/cstr-controller (build a baseline with
  `git worktree add --detach ../base <commit>` and `cmake --preset default` there).
Builds nothing. Every process it starts is killed by pid and reaped, also on failure.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WARMUP = 200


def percentile(values, q):
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def run_pair(build, qos, domain, samples, time_scale, out):
    """One plant + PID controller run; the round trips [us] after the warm-up."""
    bin_dir = Path(build) / "bin"
    subprocess.run(["fastdds", "shm", "clean"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    duration = (samples + WARMUP + 300) * 0.01  # the plant starts before the controller has matched
    common = ["--domain", str(domain), "--qos", str(qos), "--time-scale", str(time_scale), "--log-level", "warn"]
    with open(f"{out}.controller.log", "w") as clog:
        controller = subprocess.Popen([str(bin_dir / "cstr-controller"), "--id", "pid", "--algorithm", "pid", *common],
                                      stdout=clog, stderr=subprocess.STDOUT)
    try:
        with open(f"{out}.plant.log", "w") as plog:
            rc = subprocess.run([str(bin_dir / "cstr-plant"), *common, "--duration", f"{duration:.2f}",
                                 "--latency-out", out], stdout=plog, stderr=subprocess.STDOUT,
                                timeout=duration / time_scale * 3 + 60).returncode
        if rc != 0:
            sys.exit(f"bench_loop_ab: {bin_dir}/cstr-plant exited with {rc}; see {out}.plant.log")
    finally:
        controller.terminate()
        try:
            controller.wait(timeout=10)
        except subprocess.TimeoutExpired:
            controller.kill()
            controller.wait()
    values = [float(x) for x in open(out) if x.strip()][WARMUP:WARMUP + samples]
    if len(values) < samples // 2:
        sys.exit(f"bench_loop_ab: only {len(values)} round trips from {build} (wanted {samples}); see {out}.plant.log")
    return values


def summary(v):
    return {"n": len(v), "p50": percentile(v, 0.5), "p90": percentile(v, 0.9), "p99": percentile(v, 0.99), "max": max(v)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, help="build directory of the baseline")
    ap.add_argument("--candidate", required=True, help="build directory of the candidate")
    ap.add_argument("--samples", type=int, default=5000, help="round trips per run after the warm-up (>= 100)")
    ap.add_argument("--repeats", type=int, default=3, help="A B B A blocks (>= 1)")
    ap.add_argument("--time-scale", type=float, default=2.0, help="model min per wall s (2: a 5 ms period)")
    ap.add_argument("--transport", choices=["shm", "udp"], default="shm")
    ap.add_argument("--json", help="write the per-run figures here")
    ap.add_argument("--baseline-qos", help="QoS profiles file of the baseline runs (default: the transport's)")
    ap.add_argument("--candidate-qos", help="QoS profiles file of the candidate runs (default: the transport's)")
    a = ap.parse_args()
    if a.samples < 100:
        ap.error(f"--samples {a.samples}: must be at least 100")
    if a.repeats < 1:
        ap.error(f"--repeats {a.repeats}: must be at least 1")
    for name in ("baseline", "candidate"):
        for exe in ("cstr-plant", "cstr-controller"):
            if not os.access(Path(getattr(a, name)) / "bin" / exe, os.X_OK):
                ap.error(f"--{name} {getattr(a, name)}: bin/{exe} is not built there")
    default_qos = ROOT / "deploy" / "qos" / ("cstr_qos_shm.xml" if a.transport == "shm" else "cstr_qos.xml")
    qos = {name: Path(getattr(a, f"{name}_qos") or default_qos) for name in ("baseline", "candidate")}
    for name, f in qos.items():
        if not f.is_file():
            ap.error(f"--{name}-qos {f}: not a file")
    domain = 100 + os.getpid() % 100
    runs = {"baseline": [], "candidate": []}
    with tempfile.TemporaryDirectory(prefix="bench_loop_ab.") as tmp:
        for rep in range(a.repeats):
            for i, name in enumerate(("baseline", "candidate", "candidate", "baseline")):
                load = open("/proc/loadavg").read().split()[0]
                print(f"bench_loop_ab: repeat {rep + 1}/{a.repeats}, run {i + 1}/4: {name} (load {load})", flush=True)
                v = run_pair(getattr(a, name), qos[name], domain, a.samples, a.time_scale, f"{tmp}/{name}_{rep}_{i}.rtt")
                runs[name].append(summary(v))
                domain = 100 + (domain - 99) % 100
    print(f"\nround trip [us], {a.transport}, {a.samples} samples per run after {WARMUP} warm-up, "
          f"period {10 / a.time_scale:.1f} ms; median over {2 * a.repeats} runs per build (min..max)")
    print("| build | p50 | p90 | p99 |")
    print("|---|---|---|---|")
    for name in ("baseline", "candidate"):
        cells = [f"{statistics.median(r[k] for r in runs[name]):.0f} "
                 f"({min(r[k] for r in runs[name]):.0f}..{max(r[k] for r in runs[name]):.0f})" for k in ("p50", "p90", "p99")]
        print(f"| {name} | " + " | ".join(cells) + " |")
    # Pairs: run i of the baseline with run i of the candidate (A B B A: neighbours in time).
    ratios = {k: [c[k] / b[k] for b, c in zip(runs["baseline"], runs["candidate"])] for k in ("p50", "p90", "p99")}
    print("| candidate / baseline | " + " | ".join(
        f"{statistics.median(ratios[k]):.2f} ({min(ratios[k]):.2f}..{max(ratios[k]):.2f})" for k in ("p50", "p90", "p99")) + " |")
    # The baseline against itself: how far apart two runs of the same binaries are here and now.
    noise = {k: max(r[k] for r in runs["baseline"]) / min(r[k] for r in runs["baseline"]) for k in ("p50", "p90", "p99")}
    print("| baseline max / min (noise) | " + " | ".join(f"{noise[k]:.2f}" for k in ("p50", "p90", "p99")) + " |")
    if a.json:
        Path(a.json).write_text(json.dumps({"runs": runs, "ratios": ratios, "noise": noise}, indent=1))


if __name__ == "__main__":
    main()
