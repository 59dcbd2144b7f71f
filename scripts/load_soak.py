#!/usr/bin/env python3
"""Load soak (docs/reliability.md, "Load"): the default deployment on a busy host.

Phase 1, "hold": plant, pid (priority 10), hybrid (priority 5, sat, phi 0.5) and supervisor, started
as the README starts them, run for --minutes under --load. Nobody fails, so every hand-over is
spurious. Reported: hand-overs (the plant's controller.changed), fail-safe entries and samples,
late plant ticks, alarms the supervisor raised, and the controllers' role changes.

Phase 2, "kill": under the same load, --kills times kill -9 of the active controller, restarted as
standby 3 s later. Reported: kill to the plant's first sample under the standby (its
controller.changed log stamp), p50 / p90 / max, in ms and in sample periods.

With --secure, every service and cstrctl run under DDS Security (certificates from
scripts/make_certs.sh in OUT/pki), to compare the figures with security on.

Loads: none; stress (stress-ng --cpu 4 --io 2 --vm 2 --vm-bytes 512M); hogs (N busy loops,
--hogs); build (a parallel C++ build of this repository, -j3, over and over).

Usage: scripts/load_soak.py [--build build] [--minutes 10] [--load stress] [--kills 20]
       [--service-args "--deadline-periods 4"] [--plant-args "--handover-samples 2"] [--json FILE] [--secure]
       scripts/load_soak.py --report FILE     (the results in FILE as Markdown tables)
Builds nothing. Every process it starts is killed by pid and reaped, also on failure.
"""
import argparse
import datetime
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STAMP = re.compile(r"^(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3})")
CHANGED = re.compile(r"controller\.changed: '([^']+)' replaces '([^']+)' at sample (\d+), bump (\S+) 1/min")


class Processes:
    """Every child, killed by pid (its process group) and reaped at exit."""

    def __init__(self):
        self.children = []

    def start(self, argv, log=None, group=False):
        out = open(log, "a") if log else subprocess.DEVNULL
        p = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, start_new_session=group)
        p.group = group
        self.children.append(p)
        return p

    def stop(self, p, sig=signal.SIGTERM, wait=10.0):
        if p.poll() is None:
            try:
                os.killpg(p.pid, sig) if p.group else p.send_signal(sig)
            except ProcessLookupError:
                pass
            try:
                p.wait(wait)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL) if p.group else p.kill()
                p.wait()
        if p in self.children:
            self.children.remove(p)

    def stop_all(self):
        for p in list(reversed(self.children)):
            self.stop(p, wait=5.0)


def start_load(procs, kind, hogs, out):
    if kind == "none":
        return []
    if kind == "stress":
        return [procs.start(["stress-ng", "--cpu", "4", "--io", "2", "--vm", "2", "--vm-bytes", "512M"],
                            out / "load.log", group=True)]
    if kind == "hogs":
        return [procs.start(["sh", "-c", "while :; do :; done"], group=True) for _ in range(hogs)]
    if kind == "build":
        script = (f"while :; do rm -rf {out}/build-load; cmake -S {ROOT} -B {out}/build-load -DCMAKE_BUILD_TYPE=Release"
                  f" >/dev/null && cmake --build {out}/build-load -j3 >/dev/null 2>&1; done")
        return [procs.start(["sh", "-c", script], out / "load.log", group=True)]
    raise SystemExit(f"load_soak: --load = '{kind}' is unknown; allowed: none, stress, hogs, build")


class Loop:
    """One deployment on its own domain, logs under out/<tag>.*"""

    def __init__(self, procs, args, domain, tag):
        self.procs, self.args, self.domain, self.tag = procs, args, domain, tag
        self.bin = Path(args.build) / "bin"
        self.extra = shlex.split(args.service_args)
        self.plant_extra = shlex.split(args.plant_args)
        self.controller_extra = shlex.split(args.controller_args)
        self.log = {n: args.out / f"{tag}.{n}.log" for n in ("plant", "pid", "hybrid", "supervisor", "historian")}
        for f in self.log.values():
            f.unlink(missing_ok=True)
        self.stats = args.out / f"{tag}.plant.json"
        self.ctrl = {}
        self.security = ["--security", str(args.pki)] if args.secure else []

    def common(self):
        return ["--domain", str(self.domain)] + self.security + self.extra

    def pause(self):
        # Secured participants authenticate pairwise on discovery; started within a few ms of
        # each other, some pairs never did (scripts/demo.py --secure staggers them the same way).
        if self.security:
            time.sleep(0.3)

    def start_controller(self, cid):
        alg = ["--algorithm", "pid", "--priority", "10"] if cid == "pid" else \
              ["--algorithm", "hybrid", "--priority", "5", "--set", "switching=sat", "--set", "phi=0.5"]
        self.ctrl[cid] = self.procs.start([str(self.bin / "cstr-controller"), *self.common(), *self.controller_extra,
                                           "--id", cid, *alg],
                                          self.log[cid])

    def start(self):
        subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
        self.plant = self.procs.start([str(self.bin / "cstr-plant"), *self.common(), *self.plant_extra,
                                       "--stats-out", str(self.stats)],
                                      self.log["plant"])
        self.pause()
        self.start_controller("pid")
        self.pause()
        self.start_controller("hybrid")
        self.pause()
        self.supervisor = self.procs.start([str(self.bin / "cstr-supervisor"), *self.common(),
                                            "--initial-controller", "pid"], self.log["supervisor"])
        self.pause()
        # The record of the soak: every topic, its losses counted by the historian (its summary).
        db = self.args.out / f"{self.tag}.historian.db"
        for f in db.parent.glob(db.name + "*"):
            f.unlink()
        self.historian = self.procs.start([str(self.bin / "cstr-historian"), "record", *self.common(), "--db", str(db),
                                           "--log-level", "warn", "--json"], self.log["historian"])
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            r = subprocess.run([str(self.bin / "cstrctl"), "--domain", str(self.domain), *self.security, "--json",
                                "--timeout", "2", "status"], capture_output=True, text=True)
            try:
                if json.loads(r.stdout)["body"]["active"]["id"] == "pid":
                    return
            except (ValueError, KeyError, TypeError):
                pass
            time.sleep(0.5)
        raise SystemExit(f"load_soak: [{self.tag}] the supervisor never reported pid active (logs in {self.args.out})")

    def stop(self):
        # The plant before the controllers: stopping them first would be a fail-safe of our own.
        # The historian last, so that it records the others' last samples.
        for p in [self.supervisor, self.plant, *self.ctrl.values(), self.historian]:
            self.procs.stop(p)

    def record_summary(self):
        """The historian's own summary line at exit (samples, gaps, lost), or {}."""
        for line in reversed(self.log["historian"].read_text(errors="replace").splitlines()):
            if line.startswith("{") and '"lost"' in line:
                return json.loads(line)
        return {}

    def lines(self, name, pattern, before=None, after=None):
        """Log lines with `pattern` stamped in [after, before): neither the start-up (controllers
        matching in any order before the supervisor decides) nor the soak's own shutdown is a fault."""
        text = self.log[name].read_text(errors="replace") if self.log[name].exists() else ""
        found = [l for l in text.splitlines() if pattern in l]
        return [l for l in found if (before is None or (stamp(l) is not None and stamp(l) < before))
                and (after is None or (stamp(l) is not None and stamp(l) >= after))]


def schedstat(pid):
    """Per process: (on-CPU ns, run-queue wait ns) summed over its threads (/proc/PID/task/*/schedstat)."""
    cpu = wait = 0
    for f in Path(f"/proc/{pid}/task").glob("*/schedstat"):
        try:
            a, b, _ = (int(x) for x in f.read_text().split())
        except (OSError, ValueError):
            continue
        cpu, wait = cpu + a, wait + b
    return cpu, wait


def stamp(line):
    m = STAMP.match(line)
    return datetime.datetime.fromisoformat(m.group(1)) if m else None


def hold_phase(procs, args):
    loop = Loop(procs, args, args.domain, "hold")
    loop.start()
    t_start = datetime.datetime.now()  # the supervisor has put pid in charge: from here, nobody fails
    load = start_load(procs, args.load, args.hogs, args.out)
    print(f"load_soak: hold phase, {args.minutes} min under '{args.load}'", flush=True)
    services = {"plant": loop.plant, "supervisor": loop.supervisor, **loop.ctrl}
    sched0 = {n: schedstat(p.pid) for n, p in services.items()}
    t0 = time.monotonic()
    t_end = time.monotonic() + args.minutes * 60
    loads = []
    while time.monotonic() < t_end:
        time.sleep(min(10.0, max(0.0, t_end - time.monotonic())))
        loads.append(float(open("/proc/loadavg").read().split()[0]))
    t_stop = datetime.datetime.now()
    elapsed = time.monotonic() - t0
    sched = {}
    for n, p in services.items():
        cpu, wait = schedstat(p.pid)
        sched[n] = {"cpu_ms_per_s": round((cpu - sched0[n][0]) / 1e6 / elapsed, 2),
                    "runqueue_wait_ms_per_s": round((wait - sched0[n][1]) / 1e6 / elapsed, 3)}
    for p in load:
        procs.stop(p)
    loop.stop()
    stats = json.loads(loop.stats.read_text()) if loop.stats.exists() else {}
    record = loop.record_summary()
    alarms = loop.lines("supervisor", "alarm.raised", t_stop, t_start)
    codes = {}
    for a in alarms:
        m = re.search(r"alarm\.raised: (\S+):", a)
        codes[m.group(1) if m else "?"] = codes.get(m.group(1) if m else "?", 0) + 1
    roles = sum(len(loop.lines(c, "controller.active", t_stop, t_start)) +
                len(loop.lines(c, "controller.standby", t_stop, t_start)) for c in ("pid", "hybrid"))
    return {
        "minutes": args.minutes,
        "load": args.load,
        "loadavg_mean": round(sum(loads) / len(loads), 2) if loads else None,
        "samples": stats.get("samples"),
        "spurious_handovers": len(loop.lines("plant", "controller.changed", t_stop, t_start)),
        "failsafe_entries": len(loop.lines("plant", "failsafe.enter", t_stop, t_start)),
        "failsafe_samples": stats.get("failsafe_samples"),
        "held_samples": stats.get("held_samples"),
        "late_ticks": stats.get("late_ticks"),
        "refused": stats.get("refused"),
        "alarms_raised": len(alarms),
        "alarms_by_code": codes,
        "role_changes": roles,
        "recorded_samples": record.get("samples"),
        "recorded_lost": record.get("lost"),
        "schedstat": sched,
    }


def kill_phase(procs, args):
    loop = Loop(procs, args, args.domain + 1, "kill")
    loop.start()
    load = start_load(procs, args.load, args.hogs, args.out)
    time.sleep(2)
    print(f"load_soak: kill phase, {args.kills} x kill -9 of the active controller under '{args.load}'", flush=True)
    trials = []
    for i in range(args.kills):
        # Whoever the plant applies now (a spurious hand-over may have moved the loop).
        changed = loop.lines("plant", "controller.changed")
        m = CHANGED.search(changed[-1]) if changed else None
        active = m.group(1) if m else "pid"
        before = len(changed)
        killed_at = datetime.datetime.now()
        os.kill(loop.ctrl[active].pid, signal.SIGKILL)
        loop.ctrl[active].wait()
        procs.children.remove(loop.ctrl[active])
        line, t_end = None, time.monotonic() + 5
        while line is None and time.monotonic() < t_end:
            changed = loop.lines("plant", "controller.changed")
            line = changed[before] if len(changed) > before else None
            time.sleep(0.05)
        trial = {"trial": i + 1, "killed": active}
        m = CHANGED.search(line) if line else None
        if m:
            trial.update(new=m.group(1), old=m.group(2), bump=float(m.group(4)),
                         takeover_ms=(stamp(line) - killed_at).total_seconds() * 1e3)
        trials.append(trial)
        loop.start_controller(active)
        time.sleep(3)
    t_stop = datetime.datetime.now()
    failsafe = len(loop.lines("plant", "failsafe.enter", t_stop))
    for p in load:
        procs.stop(p)
    loop.stop()
    stats = json.loads(loop.stats.read_text()) if loop.stats.exists() else {}
    ms = sorted(t["takeover_ms"] for t in trials if "takeover_ms" in t)
    q = lambda f: round(ms[min(len(ms) - 1, int(f * len(ms)))], 1) if ms else None
    period_ms = 10.0
    return {
        "kills": args.kills,
        "taken_over": len(ms),
        "takeover_ms": {"p50": q(0.5), "p90": q(0.9), "max": round(ms[-1], 1) if ms else None},
        "takeover_periods": {"p50": round(q(0.5) / period_ms, 2) if ms else None,
                             "max": round(ms[-1] / period_ms, 2) if ms else None},
        "failsafe_entries": failsafe,
        "failsafe_samples": stats.get("failsafe_samples"),
        "handovers_seen_by_plant": stats.get("handovers"),
        "max_abs_bump": max((abs(t["bump"]) for t in trials if "bump" in t), default=None),
        "trials": trials,
    }


def report(path):
    """Markdown tables of every result in a --json file (docs/reliability.md, "Load")."""
    rows = [json.loads(l) for l in open(path) if l.strip()]
    print("| configuration | load | minutes | samples | spurious hand-overs | fail-safe entries | fail-safe samples "
          "| held samples | late ticks | alarms raised | mean load average | recorded samples (lost) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        h = r.get("hold")
        if not h:
            continue
        codes = ", ".join(f"{k} {v}" for k, v in sorted(h["alarms_by_code"].items()))
        print(f"| {r['label']} | {r['load']} | {h['minutes']:g} | {h['samples']} | {h['spurious_handovers']} | "
              f"{h['failsafe_entries']} | {h['failsafe_samples']} | {h['held_samples'] if h.get('held_samples') is not None else 'n/a'} | {h['late_ticks']} | "
              f"{h['alarms_raised']}{' (' + codes + ')' if codes else ''} | {h['loadavg_mean']} | "
              f"{h.get('recorded_samples', 'n/a')} ({h.get('recorded_lost', 'n/a')}) |")
    print("\n| configuration | load | kills | taken over | p50 | p90 | max | max in periods | fail-safe entries | largest bump |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        k = r.get("kill")
        if not k:
            continue
        t = k["takeover_ms"]
        print(f"| {r['label']} | {r['load']} | {k['kills']} | {k['taken_over']} | {t['p50']} ms | {t['p90']} ms | "
              f"{t['max']} ms | {k['takeover_periods']['max']} | {k['failsafe_entries']} | {k['max_abs_bump']} |")
    print("\n| configuration | load | plant: on-CPU / run-queue wait | pid | hybrid | supervisor |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        st = (r.get("hold") or {}).get("schedstat")
        if not st:
            continue
        cell = lambda n: f"{st[n]['cpu_ms_per_s']} / {st[n]['runqueue_wait_ms_per_s']} ms/s" if n in st else "n/a"
        print(f"| {r['label']} | {r['load']} | {cell('plant')} | {cell('pid')} | {cell('hybrid')} | {cell('supervisor')} |")


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--report":
        return report(sys.argv[2])
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog="scripts/load_soak.py --report FILE prints the results in FILE as tables")
    ap.add_argument("--build", default="build")
    ap.add_argument("--minutes", type=float, default=10.0, help="length of the hold phase [wall min]")
    ap.add_argument("--load", default="stress", help="none | stress | hogs | build")
    ap.add_argument("--hogs", type=int, default=8, help="busy loops for --load hogs")
    ap.add_argument("--kills", type=int, default=20, help="kill -9 trials (0: skip the kill phase)")
    ap.add_argument("--domain", type=int, default=70 + os.getpid() % 100)
    ap.add_argument("--service-args", default="", help="extra options for every service (e.g. '--rt-priority 0')")
    ap.add_argument("--plant-args", default="", help="extra options for the plant only (e.g. '--handover-samples 2')")
    ap.add_argument("--controller-args", default="", help="extra options for both controllers only (e.g. '--deadline-periods 5')")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "load_soak")
    ap.add_argument("--json", type=Path, help="append the result as one JSON line to FILE")
    ap.add_argument("--label", default="", help="name of this configuration in the result")
    ap.add_argument("--secure", action="store_true", help="every service and cstrctl under DDS Security")
    args = ap.parse_args()
    if args.minutes < 0 or args.kills < 0:
        ap.error(f"--minutes = {args.minutes} and --kills = {args.kills} must be >= 0")
    if args.load == "stress" and subprocess.run(["which", "stress-ng"], capture_output=True).returncode != 0:
        ap.error("--load stress needs stress-ng (scripts/setup.sh installs it)")
    for b in ("cstr-plant", "cstr-controller", "cstr-supervisor", "cstr-historian", "cstrctl"):
        if not (Path(args.build) / "bin" / b).exists():
            ap.error(f"{args.build}/bin/{b} is not built")
    args.out.mkdir(parents=True, exist_ok=True)
    args.pki = args.out / "pki"
    if args.secure:
        subprocess.run([str(ROOT / "scripts" / "make_certs.sh"), str(args.pki), "plant", "pid", "hybrid", "supervisor",
                        "historian", "cstrctl"], check=True, capture_output=True)
    procs = Processes()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    result = {"label": args.label, "secure": args.secure, "service_args": args.service_args, "plant_args": args.plant_args, "controller_args": args.controller_args, "load": args.load,
              "when": datetime.datetime.utcnow().isoformat(timespec="seconds") + "Z"}
    try:
        if args.minutes > 0:
            result["hold"] = hold_phase(procs, args)
            print(json.dumps(result["hold"]), flush=True)
        if args.kills > 0:
            result["kill"] = kill_phase(procs, args)
            print(json.dumps({k: v for k, v in result["kill"].items() if k != "trials"}), flush=True)
    finally:
        procs.stop_all()
    if args.json:
        with open(args.json, "a") as f:
            f.write(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
