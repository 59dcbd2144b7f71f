#!/usr/bin/env python3
"""Kill -9 every controller of a running loop and restart them in a random order, RUNS times
(docs/reliability.md, "No lasting disagreement"; ctest integration.kill_restart_soak).

The loop: cstr-plant, cstr-supervisor and the three controllers of deploy/config/controller-*.toml
(pid, hybrid, cascade) on a private domain. Each run kills the three in a random order, a random
0 to 200 ms apart, waits 0 to 1 s (the plant holds its fail-safe input meanwhile), and starts them
again in another random order, 0 to 500 ms apart. Then, within --agree-s, the plant must apply the
controller the supervisor names, every controller must be alive again, and that one alone must
report the role `active`: never two in charge. The time to agreement of each run is reported.

Usage: scripts/kill_restart_soak.py [--build build] [--runs 50] [--seed N] [--agree-s 15]
                                    [--out DIR] [--json FILE]
Exit 0 when every run agreed in time, 1 otherwise (the logs are kept in --out). Every process it
starts is killed by its pid and reaped, also on failure.
"""
import argparse
import json
import os
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONTROLLERS = ("pid", "hybrid", "cascade")


class Loop:
    def __init__(self, build, out, domain):
        self.bin = Path(build) / "bin"
        self.out = out
        self.domain = str(domain)
        self.procs = {}  # name -> Popen
        self.logs = []

    def start(self, name, exe, *args):
        log = open(self.out / f"{name}.log", "a")
        self.logs.append(log)
        self.procs[name] = subprocess.Popen([str(self.bin / exe), "--domain", self.domain, "--log-level", "warn", *args],
                                            stdout=log, stderr=subprocess.STDOUT)

    def start_controller(self, cid):
        self.start(cid, "cstr-controller", "--config", str(ROOT / "deploy" / "config" / f"controller-{cid}.toml"))

    def kill(self, name):
        p = self.procs.pop(name)
        p.send_signal(signal.SIGKILL)
        p.wait()

    def status(self):
        """The supervisor's view (cstrctl over DDS), or None when it did not answer."""
        r = subprocess.run([str(self.bin / "cstrctl"), "--domain", self.domain, "--timeout", "3", "status", "--json"],
                           capture_output=True, text=True, timeout=30)
        if r.returncode != 0:
            return None
        return json.loads(r.stdout).get("body")

    def close(self):
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs.values():
            try:
                p.wait(timeout=8)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for log in self.logs:
            log.close()


def agreement(s):
    """'' when the loop agrees (the plant applies the named one, all alive, one active), else why not."""
    if s is None:
        return "no answer from the supervisor"
    named = (s.get("active") or {}).get("id", "")
    applied = (s.get("plant") or {}).get("applied_controller", "")
    ctrls = {c["id"]: c for c in s.get("controllers", [])}
    missing = [c for c in CONTROLLERS if not (ctrls.get(c) or {}).get("alive")]
    active = sorted(c["id"] for c in ctrls.values() if c.get("alive") and c.get("role", "").lower() == "active")
    if missing:
        return f"not alive yet: {', '.join(missing)}"
    if applied != named:
        return f"the plant applies '{applied}', the supervisor names '{named}'"
    if active != [named]:
        return f"reporting active: {active}, named '{named}'"
    return ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default=str(ROOT / "build"))
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--seed", type=int, default=None, help="random seed (default: from the clock, printed)")
    ap.add_argument("--agree-s", type=float, default=15.0,
                    help="wall seconds after the last restart within which the loop must agree")
    ap.add_argument("--out", help="log directory (default: a temporary one, kept on failure)")
    ap.add_argument("--json", help="write the per-run figures here")
    a = ap.parse_args()
    if a.runs < 1:
        ap.error(f"--runs {a.runs}: must be at least 1")
    if not 1.0 <= a.agree_s <= 120.0:
        ap.error(f"--agree-s {a.agree_s}: allowed 1 to 120")
    for exe in ("cstr-plant", "cstr-supervisor", "cstr-controller", "cstrctl"):
        if not os.access(Path(a.build) / "bin" / exe, os.X_OK):
            ap.error(f"--build {a.build}: bin/{exe} is not built there")
    seed = a.seed if a.seed is not None else int(time.time())
    rng = random.Random(seed)
    out = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="kill_restart_soak."))
    out.mkdir(parents=True, exist_ok=True)
    domain = 100 + (os.getpid() * 11) % 120
    print(f"kill_restart_soak: {a.runs} runs, seed {seed}, domain {domain}, logs in {out}", flush=True)
    if shutil.which("fastdds"):
        subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    loop = Loop(a.build, out, domain)
    results = []
    failures = 0
    try:
        loop.start("plant", "cstr-plant")
        for cid in CONTROLLERS:
            loop.start_controller(cid)
        loop.start("supervisor", "cstr-supervisor", "--initial-controller", "pid")
        deadline = time.monotonic() + 60
        while (why := agreement(loop.status())) and time.monotonic() < deadline:
            time.sleep(0.2)
        if why:
            print(f"kill_restart_soak: FAILED: the loop did not come up within 60 s: {why}")
            return 1
        for run in range(1, a.runs + 1):
            kills, starts = list(CONTROLLERS), list(CONTROLLERS)
            rng.shuffle(kills)
            rng.shuffle(starts)
            gaps = [rng.uniform(0.0, 0.2) for _ in kills]
            pause = rng.uniform(0.0, 1.0)
            delays = [rng.uniform(0.0, 0.5) for _ in starts]
            for cid, gap in zip(kills, gaps):
                loop.kill(cid)
                time.sleep(gap)
            time.sleep(pause)
            for cid, delay in zip(starts, delays):
                loop.start_controller(cid)
                time.sleep(delay)
            t0 = time.monotonic()
            why = "not checked"
            while time.monotonic() - t0 < a.agree_s:
                s = loop.status()
                why = agreement(s)
                if not why:
                    break
                time.sleep(0.1)
            took = time.monotonic() - t0
            ok = not why
            failures += not ok
            named = (s or {}).get("active", {}).get("id", "")
            results.append({"run": run, "killed": kills, "restarted": starts, "pause_s": round(pause, 3),
                            "agreed": ok, "seconds": round(took, 2), "named": named, "why": why})
            print(f"run {run:2d}/{a.runs}: killed {','.join(kills)}, restarted {','.join(starts)}: "
                  + (f"agreed on '{named}' after {took:.1f} s" if ok else f"FAILED after {took:.1f} s: {why}"),
                  flush=True)
    finally:
        loop.close()
    # How often the supervisor had to follow the plant (two in charge at once), from its log.
    followed = (out / "supervisor.log").read_text(errors="replace").count("active.followed")
    print(f"kill_restart_soak: the supervisor followed the plant {followed} time(s) (active.followed)")
    times = [r["seconds"] for r in results if r["agreed"]]
    if times:
        print(f"kill_restart_soak: {len(times)} of {len(results)} runs agreed within {a.agree_s:g} s; "
              f"time to agreement p50 {statistics.median(times):.1f} s, max {max(times):.1f} s")
    if a.json:
        Path(a.json).write_text(json.dumps({"seed": seed, "followed": followed, "runs": results}, indent=1))
    if failures or len(results) < a.runs:
        print(f"kill_restart_soak: FAILED: {failures} run(s) without agreement; logs kept in {out}")
        return 1
    if not a.out:
        shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
