#!/usr/bin/env python3
"""Load soak (docs/reliability.md, "Load"): the default deployment on a busy host.

Phase 1, "hold": plant, pid (priority 10), hybrid (priority 5, sat, phi 0.5) and supervisor, started
as the README starts them, run for --minutes under --load. Nobody fails, so every hand-over is
spurious. Reported: hand-overs (the plant's controller.changed), fail-safe entries and samples,
late plant ticks, alarms the supervisor raised, and the controllers' role changes. The counts run
from the supervisor's start-up choice taking effect until the load has been stopped and reaped
(a load's start and teardown are the load's; the soak's own shutdown of the services is not).
Beside them (the "host" block, and the last --report table), what the load did to the host:
CPU busy, context switches and processes created per second, pages reclaimed, the page cache,
the disks' writes and flushes, pressure stall (PSI) and the services' major faults. These
counters are host-wide: whatever else runs on the host is in them.

Phase 2, "kill": under the same load, --kills times kill -9 of the active controller, restarted as
standby 3 s later. Reported: kill to the plant's first sample under the standby (its
controller.changed log stamp), p50 / p90 / max, in ms and in sample periods.

With --secure, every service and cstrctl run under DDS Security (certificates from
scripts/make_certs.sh in OUT/pki), to compare the figures with security on.

Loads (--load). C is the host's core count (2 on the reference VM). The new kinds (forkexec,
ctxswitch, pagecache, fsync) are sized alike: 2 workers per core (2C, 4 on 2 cores; mix's --cpu 4
is the same count), unthrottled, so each keeps the cores saturated and they differ in what the
kernel must do for them; every worker is SCHED_OTHER, the services run SCHED_FIFO and mlockall'd.
  none       nothing.
  mix        stress-ng --cpu 4 --io 2 --vm 2 --vm-bytes 512M: CPU, sync() and anonymous memory (512 MiB in all)
             (the campaign's load of docs/reliability.md, kept as it was to compare with it).
  stress     the same as mix (its first name).
  hogs       --hogs busy loops (sh -c 'while :; do :; done'): pure CPU contention.
  build      a parallel C++ build of this repository (-j3) in OUT/load-build, over and over: CPU,
             memory, many short processes and disk, as on a developer's host.
  forkexec   process-creation storms: stress-ng --fork C (fork()+exit() as fast as it can) and C
             sh -c 'while :; do /bin/true; done' (fork()+execve()+exit()+wait() of a small binary, as
             scripts, cron jobs and health checks do; stress-ng 0.15's --exec and --spawn refuse to
             run as root, and the soak runs as root). One child at a time per worker, so the pid
             space and the host's other users are left alone. What it costs the loop: page-table
             copies, mm and pid locks, wake-ups of new tasks, the exec path's page faults.
  ctxswitch  stress-ng --switch C --yield C: context-switch storms (pairs of processes
             ping-ponging a pipe as fast as they can; processes calling sched_yield() in a loop).
             What it costs: a run queue that is never empty and switches in the 10^5 to 10^6 a
             second, cache and TLB refills after each one.
  pagecache  memory pressure that keeps the page cache under reclaim: stress-ng --vm C --vm-keep
             --vm-populate --vm-bytes (MemAvailable - 4 GiB) (in all; stress-ng 0.15 divides it
             among the workers) pins all but 4 GiB of the memory available at the start (the hold
             starts once 90 % of it is held, 10 to 40 s on the reference VM; it is ramp_s in the
             result), and C readers pull files of (4 GiB + 2 GiB) / C through the cache
             (sh -c 'while :; do cat FILE >/dev/null; done'; sparse files, so the reads cost
             memory, not disk), more than the 4 GiB left: free memory sits at the kernel's
             watermarks, kswapd and direct reclaim evict file pages (those of every process not
             mlockall'd, the files the host is working on) all the time. The result's "host"
             block shows it: pages reclaimed per second (/proc/vmstat pgsteal_*), direct-reclaim
             stalls, memory pressure (PSI), the page cache before the load and at the hold's start
             / min / max, and how much of a 64 MiB canary file read just before the load is still
             cached at the end. There is no swap on the reference VM: anonymous pages (and the
             services' mlockall'd ones) stay, file pages go.
  fsync      a disk-heavy writer: stress-ng --hdd C --hdd-opts fsync --hdd-bytes 256M
             --sync-file C --sync-file-bytes 256M, in OUT/load-fsync (removed after): writes
             with an fsync() after each one and sync_file_range() over 256 MiB files; the
             "host" block shows the disk's writes and flushes per second and I/O pressure.
  matrix     the hold phase once per load, forkexec, ctxswitch, pagecache, fsync, build, mix in
             this order, --minutes each, each on a fresh deployment (domain --domain + 2i, logs
             OUT/hold-LOAD.*; the kill phase too with --kills > 0, domain + 2i + 1, OUT/kill-LOAD.*),
             one JSON line per load appended to --json as it ends, the --report tables at the end.
             --matrix-loads LIST runs another list in the same way.
Every load's processes run in their own process group, killed by the group and reaped when the
phase ends, on failure too; the files a load makes (OUT/load-KIND) are removed with it. Every
stress-ng runs with --temp-path OUT/load-KIND and --metrics-brief (its bogo-op rates are in
OUT/load.KIND.log when it stops within the 5 s it is given after SIGTERM).

--require-clean: exit 1 if, under any load, the hold phase shows a spurious hand-over, a
fail-safe entry, an alarm raised, or a sample the historian's record lost (recorded_lost > 0,
or no record summary); the message names the load and its counts. --allow-failsafe LOAD:N
excuses up to N fail-safe entries under LOAD, each with its plant.failsafe alarm (and says so).
Exit 0 otherwise; exit 2 on bad arguments (an unknown --load names the option, the value and the
allowed values).

Usage: scripts/load_soak.py [--build build] [--minutes 10] [--load stress] [--kills 20]
       [--service-args "--deadline-periods 4"] [--plant-args "--handover-samples 2"] [--json FILE] [--secure]
       [--require-clean] [--matrix-loads forkexec,ctxswitch,...]
       scripts/load_soak.py --load matrix --minutes 0.5 --kills 0 --require-clean --json FILE   (ctest load.matrix_short)
       scripts/load_soak.py --report FILE     (the results in FILE as Markdown tables)
Builds nothing (but the build load). Every process it starts is killed by pid and reaped, also on failure.
"""
import argparse
import datetime
import json
import os
import re
import shlex
import shutil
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
        if p.group:
            # A member that outlived its group's leader (a compiler under the build load, a cat
            # under a reader's sh) is not left behind. The group id is the leader's pid, reaped
            # just now: it names this group until its last member is gone.
            # Then wait (up to 15 s) for the group to be gone: a worker killed with gigabytes
            # mapped takes seconds to exit, and the next load must not start beside it.
            t_end = time.monotonic() + 15
            while time.monotonic() < t_end:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    break
                time.sleep(0.1)
        if p in self.children:
            self.children.remove(p)
        for f in getattr(p, "cleanups", []):
            f()

    def stop_all(self):
        for p in list(reversed(self.children)):
            self.stop(p, wait=5.0)


CPUS = os.cpu_count() or 2
MATRIX = ("forkexec", "ctxswitch", "pagecache", "fsync", "build", "mix")
LOADS = ("none", "mix", "stress", "hogs", "build", "forkexec", "ctxswitch", "pagecache", "fsync", "matrix")
STRESS_NG = {"mix", "stress", "forkexec", "ctxswitch", "pagecache", "fsync"}
GiB, MiB = 1 << 30, 1 << 20
PAGECACHE_HEADROOM = 4 * GiB  # what --load pagecache leaves of MemAvailable; its files are 2 GiB more
CANARY = 64 * MiB


def meminfo():
    """/proc/meminfo in bytes."""
    out = {}
    for line in open("/proc/meminfo"):
        k, v = line.split(":", 1)
        out[k] = int(v.split()[0]) * (1024 if v.strip().endswith("kB") else 1)
    return out


class Load:
    """One --load: its processes (each its own process group, in `procs`) and its files
    (OUT/load-KIND, removed when any of its processes is stopped and again at the end)."""

    def __init__(self, procs, kind, hogs, out):
        self.procs, self.kind, self.hogs, self.out = procs, kind, hogs, out
        self.dir = out / f"load-{kind}"
        self.log = out / f"load.{kind}.log"
        self.children, self.commands, self.setup = [], [], {}

    def spawn(self, argv):
        self.commands.append(shlex.join(argv))
        p = self.procs.start(argv, self.log, group=True)
        p.cleanups = [self.remove_files]
        self.children.append(p)

    def stress_ng(self, *opts):
        self.spawn(["stress-ng", *opts, "--temp-path", str(self.dir), "--metrics-brief"])

    def remove_files(self):
        # Once every process of the load is gone: a reader whose file vanished would loop on cat's error.
        if all(c.poll() is not None for c in self.children):
            shutil.rmtree(self.dir, ignore_errors=True)

    def start(self):
        kind, c = self.kind, CPUS
        shutil.rmtree(self.dir, ignore_errors=True)
        self.log.unlink(missing_ok=True)
        if kind != "none":
            self.dir.mkdir(parents=True, exist_ok=True)
        if kind == "none":
            pass
        elif kind in ("stress", "mix"):
            self.stress_ng("--cpu", "4", "--io", "2", "--vm", "2", "--vm-bytes", "512M")
        elif kind == "hogs":
            for _ in range(self.hogs):
                self.spawn(["sh", "-c", "while :; do :; done"])
        elif kind == "build":
            b = self.dir / "build"
            self.spawn(["sh", "-c", f"while :; do rm -rf {b}; cmake -S {ROOT} -B {b} -DCMAKE_BUILD_TYPE=Release"
                                    f" >/dev/null && cmake --build {b} -j3 >/dev/null 2>&1; done"])
        elif kind == "forkexec":
            # stress-ng 0.15's exec and spawn stressors refuse to run as root (the soak runs as root
            # for SCHED_FIFO and mlockall): the fork()+execve() half is a shell loop, the same everywhere.
            self.stress_ng("--fork", str(c))
            for _ in range(c):
                self.spawn(["sh", "-c", "while :; do /bin/true; done"])
        elif kind == "ctxswitch":
            self.stress_ng("--switch", str(c), "--yield", str(c))
        elif kind == "pagecache":
            m0 = meminfo()
            avail = m0["MemAvailable"]
            vm = max(512 * MiB, avail - PAGECACHE_HEADROOM) // MiB * MiB  # in all: stress-ng divides it among the workers
            size = (PAGECACHE_HEADROOM + 2 * GiB) // c
            files = [self.dir / f"cache-{i}.dat" for i in range(c)]
            for f in files:
                with open(f, "wb") as fh:
                    fh.truncate(size)  # sparse: reading it fills the page cache without disk reads
            t0 = time.monotonic()
            self.stress_ng("--vm", str(c), "--vm-bytes", f"{vm // MiB}M", "--vm-keep", "--vm-populate")
            # The hold is to run under pressure, not under the ramp to it: faulting in 20 GB takes
            # the VM 10 to 40 s. Wait (up to 60 s) until the workers hold 90 % of it; the readers
            # start then (their cache would only slow the ramp down).
            while time.monotonic() < t0 + 60 and meminfo()["AnonPages"] < m0["AnonPages"] + 0.9 * vm:
                time.sleep(0.5)
            for f in files:
                self.spawn(["sh", "-c", f"while :; do cat {shlex.quote(str(f))} >/dev/null; done"])
            self.setup = {"mem_available_mib": avail // MiB, "vm_bytes_mib": vm // MiB, "reader_file_mib": size // MiB,
                          "readers": c, "ramp_s": round(time.monotonic() - t0, 1)}
        elif kind == "fsync":
            self.stress_ng("--hdd", str(c), "--hdd-opts", "fsync", "--hdd-bytes", "256M",
                           "--sync-file", str(c), "--sync-file-bytes", "256M")
        else:
            raise SystemExit(f"load_soak: --load = '{kind}' is unknown; allowed: {', '.join(LOADS)}")
        return self

    def stop(self):
        # SIGTERM to each group (stress-ng then prints its --metrics-brief), SIGKILL 5 s later;
        # the last started first (pagecache's readers before the memory they press against).
        for p in reversed(self.children):
            self.procs.stop(p, wait=5.0)
        self.remove_files()
        self.children = []


def start_load(procs, kind, hogs, out):
    """The load's processes (scripts/wakeup_latency.py); stopping them removes its files."""
    return Load(procs, kind, hogs, out).start().children


def canary(out):
    """A 64 MiB file written and read just before the load; fincore tells how much stays cached."""
    f = out / "canary.dat"
    with open(f, "wb") as fh:
        block = os.urandom(MiB)
        for _ in range(CANARY // MiB):
            fh.write(block)
        fh.flush()
        os.fsync(fh.fileno())
    with open(f, "rb") as fh:
        while fh.read(MiB):
            pass
    return f


def resident_pct(f):
    r = subprocess.run(["fincore", "--bytes", "--noheadings", "--output", "RES", str(f)], capture_output=True, text=True)
    try:
        return round(100.0 * int(r.stdout.split()[0]) / f.stat().st_size, 1)
    except (ValueError, IndexError, OSError):
        return None


def host_counters():
    """Cumulative host counters: CPU jiffies, context switches, processes created, reclaim,
    faults, the disks' writes and flushes, pressure stall time (us)."""
    c = {}
    for line in open("/proc/stat"):
        f = line.split()
        if f[0] == "cpu":
            v = [int(x) for x in f[1:]]
            c["cpu_total"], c["cpu_idle"] = sum(v[:8]), v[3] + v[4]
        elif f[0] in ("ctxt", "processes"):
            c[f[0]] = int(f[1])
    vm = dict(line.split() for line in open("/proc/vmstat"))
    c["pgsteal"] = sum(int(v) for k, v in vm.items() if k in ("pgsteal_kswapd", "pgsteal_direct"))
    c["pgsteal_direct"] = int(vm.get("pgsteal_direct", 0))
    c["pgscan"] = sum(int(v) for k, v in vm.items() if k in ("pgscan_kswapd", "pgscan_direct"))
    c["allocstall"] = sum(int(v) for k, v in vm.items() if k.startswith("allocstall"))
    c["refault_file"] = int(vm.get("workingset_refault_file", 0))
    c["pgmajfault"] = int(vm.get("pgmajfault", 0))
    disks = {d.name for d in Path("/sys/block").iterdir() if (d / "device").exists()}
    c["disk_sectors_written"] = c["disk_flushes"] = 0
    for line in open("/proc/diskstats"):
        f = line.split()
        if f[2] in disks:
            c["disk_sectors_written"] += int(f[9])
            c["disk_flushes"] += int(f[18]) if len(f) > 18 else 0
    for r in ("cpu", "io", "memory"):
        try:
            some = open(f"/proc/pressure/{r}").readline()
            c[f"psi_{r}"] = int(some.rsplit("total=", 1)[1])
        except (OSError, IndexError, ValueError):
            pass
    return c


def host_summary(c0, c1, elapsed, mem):
    d = {k: c1[k] - c0[k] for k in c0 if k in c1}
    per_s = lambda k: round(d[k] / elapsed, 1) if k in d else None
    h = {
        "cpu_busy_pct": round(100.0 * (1 - d["cpu_idle"] / d["cpu_total"]), 1) if d.get("cpu_total") else None,
        "ctxt_per_s": per_s("ctxt"),
        "processes_per_s": per_s("processes"),
        "pgscan_per_s": per_s("pgscan"),
        "pgsteal_per_s": per_s("pgsteal"),
        "pgsteal_direct": d.get("pgsteal_direct"),
        "allocstalls": d.get("allocstall"),
        "refault_file_per_s": per_s("refault_file"),
        "major_faults_per_s": per_s("pgmajfault"),
        "disk_write_mib_per_s": round(d["disk_sectors_written"] * 512 / MiB / elapsed, 1),
        "disk_flushes_per_s": per_s("disk_flushes"),
        "pressure_some_pct": {r: round(d[f"psi_{r}"] / 1e4 / elapsed, 1) for r in ("cpu", "io", "memory")
                              if f"psi_{r}" in d},
    }
    if mem:
        cached = [m["Cached"] // MiB for m in mem]
        h["cached_mib"] = {"start": cached[0], "min": min(cached), "max": max(cached), "end": cached[-1]}
        h["memfree_mib_min"] = min(m["MemFree"] for m in mem) // MiB
    return h


def major_faults(pid):
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[9])
    except (OSError, IndexError, ValueError):
        return None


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


def hold_phase(procs, args, kind, domain, tag):
    loop = Loop(procs, args, domain, tag)
    loop.start()
    t_start = datetime.datetime.now()  # the supervisor has put pid in charge: from here, nobody fails
    probe = canary(args.out)
    canary_before = resident_pct(probe)
    cached_before = meminfo()["Cached"] // MiB
    load = Load(procs, kind, args.hogs, args.out).start()
    print(f"load_soak: [{tag}] hold phase, {args.minutes} min under '{kind}'"
          f"{': ' + '; '.join(load.commands) if load.commands else ''}", flush=True)
    services = {"plant": loop.plant, "supervisor": loop.supervisor, **loop.ctrl}
    sched0 = {n: schedstat(p.pid) for n, p in services.items()}
    faults = {**services, "historian": loop.historian}
    faults0 = {n: major_faults(p.pid) for n, p in faults.items()}
    host0 = host_counters()
    t0 = time.monotonic()
    t_end = time.monotonic() + args.minutes * 60
    loads, mem = [], [meminfo()]
    while time.monotonic() < t_end:
        time.sleep(min(2.0, max(0.0, t_end - time.monotonic())))
        loads.append(float(open("/proc/loadavg").read().split()[0]))
        mem.append(meminfo())
    elapsed = time.monotonic() - t0
    host = host_summary(host0, host_counters(), elapsed, mem)
    host["canary_resident_pct"] = {"before": canary_before, "after": resident_pct(probe)}
    host.setdefault("cached_mib", {})["before_load"] = cached_before
    probe.unlink(missing_ok=True)
    sched = {}
    for n, p in services.items():
        cpu, wait = schedstat(p.pid)
        sched[n] = {"cpu_ms_per_s": round((cpu - sched0[n][0]) / 1e6 / elapsed, 2),
                    "runqueue_wait_ms_per_s": round((wait - sched0[n][1]) / 1e6 / elapsed, 3)}
    majflt = {n: (major_faults(p.pid) - faults0[n]) if faults0[n] is not None and major_faults(p.pid) is not None
              else None for n, p in faults.items()}
    t_load_stop = time.monotonic()
    load.stop()
    # The counts end here, once the load is stopped and reaped, before the services are: a load's
    # teardown is still the load (pagecache's 20 GB take seconds to free), the soak's own is not.
    t_stop = datetime.datetime.now()
    load_stop_s = round(time.monotonic() - t_load_stop, 1)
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
        "load": kind,
        "load_commands": load.commands,
        "load_setup": load.setup,
        "load_stop_s": load_stop_s,
        "domain": domain,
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
        "service_major_faults": majflt,
        "host": host,
    }


def kill_phase(procs, args, kind, domain, tag):
    loop = Loop(procs, args, domain, tag)
    loop.start()
    load = Load(procs, kind, args.hogs, args.out).start()
    time.sleep(2)
    print(f"load_soak: [{tag}] kill phase, {args.kills} x kill -9 of the active controller under '{kind}'", flush=True)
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
    load.stop()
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
    report_rows([json.loads(l) for l in open(path) if l.strip()])


def report_rows(rows):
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
    hosts = [r for r in rows if (r.get("hold") or {}).get("host")]
    if not hosts:
        return
    # What each load did to the host during the hold phase (its intensity, and the evidence that it
    # did what it is named for): /proc/stat, /proc/vmstat, /proc/diskstats, /proc/pressure, fincore.
    print("\n| configuration | load | CPU busy | context switches/s | processes created/s | pages reclaimed/s (direct) "
          "| page cache MiB before load / hold start / min / max | free MiB min | canary cached after | disk writes MiB/s, flushes/s "
          "| pressure some: cpu / io / memory | services' major faults |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in hosts:
        h = r["hold"]["host"]
        c = h.get("cached_mib") or {}
        psi = h.get("pressure_some_pct") or {}
        can = (h.get("canary_resident_pct") or {}).get("after")
        faults = sum(v for v in (r["hold"].get("service_major_faults") or {}).values() if v is not None)
        print(f"| {r['label']} | {r['load']} | {h['cpu_busy_pct']} % | {h['ctxt_per_s']:,.0f} | {h['processes_per_s']:,.0f} | "
              f"{h['pgsteal_per_s']:,.0f} ({h['pgsteal_direct']:,}) | {c.get('before_load', 'n/a')} / {c.get('start')} / {c.get('min')} / {c.get('max')} | "
              f"{h.get('memfree_mib_min')} | {'n/a' if can is None else f'{can:g} %'} | "
              f"{h['disk_write_mib_per_s']}, {h['disk_flushes_per_s']:,.0f} | "
              f"{psi.get('cpu', 'n/a')} / {psi.get('io', 'n/a')} / {psi.get('memory', 'n/a')} % | {faults} |")


def excused_failsafe(result, allowed):
    """The fail-safe entries --allow-failsafe excuses under this load: all, if at most `allowed`."""
    entries = (result.get("hold") or {}).get("failsafe_entries", 0)
    return entries if entries <= allowed else 0


def unclean(result, allowed_failsafe=0):
    """--require-clean: what the hold phase under this load counted that it must not, or None.
    The excused fail-safe entries (excused_failsafe) are not counted, nor one plant.failsafe
    alarm for each; any other alarm is."""
    h = result.get("hold") or {}
    lost = h.get("recorded_lost")
    excused = excused_failsafe(result, allowed_failsafe)
    excused_alarms = min(excused, (h.get("alarms_by_code") or {}).get("plant.failsafe", 0))
    bad = {"spurious hand-overs": h.get("spurious_handovers", 0),
           "fail-safe entries": h.get("failsafe_entries", 0) - excused,
           "alarms raised": h.get("alarms_raised", 0) - excused_alarms}
    if any(bad.values()) or lost is None or lost > 0:
        codes = ", ".join(f"{k} {v}" for k, v in sorted((h.get("alarms_by_code") or {}).items()))
        counts = ", ".join(f"{v} {k}" + (f" ({codes})" if k == "alarms raised" and codes else "") for k, v in bad.items())
        counts += ", " + (f"{lost} recorded samples lost" if lost is not None else "recorded samples lost unknown (no historian summary)")
        return f"load '{result['load']}': {counts} in {h.get('minutes', 0):g} min ({h.get('samples')} samples)"
    return None


def allowance(text):
    """--allow-failsafe LOAD:N[,LOAD:N] as {LOAD: N}; argparse names the option on a ValueError."""
    out = {}
    for item in filter(None, text.split(",")):
        load, _, n = item.partition(":")
        if load not in LOADS or not n.isdigit():
            raise argparse.ArgumentTypeError(f"'{item}' is not LOAD:N with LOAD one of {', '.join(LOADS)} and N >= 0")
        out[load] = int(n)
    return out


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--report":
        return report(sys.argv[2])
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="scripts/load_soak.py --report FILE prints the results in FILE as tables")
    ap.add_argument("--build", default="build")
    ap.add_argument("--minutes", type=float, default=10.0, help="length of the hold phase [wall min] (per load)")
    ap.add_argument("--load", default="stress", help=" | ".join(LOADS) + " (Loads, above)")
    ap.add_argument("--matrix-loads", default=",".join(MATRIX), help="the loads --load matrix runs, in order")
    ap.add_argument("--hogs", type=int, default=8, help="busy loops for --load hogs")
    ap.add_argument("--kills", type=int, default=20, help="kill -9 trials (0: skip the kill phase)")
    ap.add_argument("--domain", type=int, default=70 + os.getpid() % 100)
    ap.add_argument("--service-args", default="", help="extra options for every service (e.g. '--rt-priority 0')")
    ap.add_argument("--plant-args", default="", help="extra options for the plant only (e.g. '--handover-samples 2')")
    ap.add_argument("--controller-args", default="", help="extra options for both controllers only (e.g. '--deadline-periods 5')")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "load_soak")
    ap.add_argument("--json", type=Path, help="append the result as one JSON line to FILE (one per load)")
    ap.add_argument("--label", default="", help="name of this configuration in the result")
    ap.add_argument("--secure", action="store_true", help="every service and cstrctl under DDS Security")
    ap.add_argument("--allow-failsafe", type=allowance, default={}, metavar="LOAD:N[,LOAD:N]",
                    help="--require-clean: up to N fail-safe entries (each with its plant.failsafe alarm) under "
                         "LOAD are not counted")
    ap.add_argument("--require-clean", action="store_true",
                    help="exit 1 if a hold phase shows a spurious hand-over, a fail-safe entry, an alarm or a lost sample")
    args = ap.parse_args()
    if args.load not in LOADS:
        ap.error(f"--load = '{args.load}' is unknown; allowed: {', '.join(LOADS)}")
    kinds = [args.load]
    if args.load == "matrix":
        kinds = [k for k in args.matrix_loads.split(",") if k]
        wrong = [k for k in kinds if k not in LOADS or k == "matrix"]
        if wrong or not kinds:
            ap.error(f"--matrix-loads = '{args.matrix_loads}' is unknown or empty; allowed: a comma-separated list of "
                     f"{', '.join(k for k in LOADS if k != 'matrix')}")
    elif args.matrix_loads != ",".join(MATRIX):
        ap.error(f"--matrix-loads = '{args.matrix_loads}' is for --load matrix only (--load = '{args.load}')")
    if args.minutes < 0 or args.kills < 0:
        ap.error(f"--minutes = {args.minutes} and --kills = {args.kills} must be >= 0")
    if args.require_clean and args.minutes == 0:
        ap.error("--require-clean judges the hold phase: --minutes = 0 has none; allowed: > 0")
    last = args.domain + 2 * len(kinds) - 1
    if args.domain < 0 or last > 232:
        ap.error(f"--domain = {args.domain}: the run needs domains {args.domain} to {last}; allowed: 0 to {233 - 2 * len(kinds)}")
    for k in kinds:
        need = "stress-ng" if k in STRESS_NG else "cmake" if k == "build" else None
        if need and shutil.which(need) is None:
            ap.error(f"--load {k} needs {need} (scripts/setup.sh installs it)")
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
    matrix = args.load == "matrix"
    results = []
    try:
        for i, kind in enumerate(kinds):
            if i:
                time.sleep(2)  # the previous load's processes are reaped and its files gone; let the host settle
            result = {"label": args.label, "secure": args.secure, "service_args": args.service_args,
                      "plant_args": args.plant_args, "controller_args": args.controller_args, "load": kind,
                      "when": datetime.datetime.utcnow().isoformat(timespec="seconds") + "Z"}
            if matrix:
                result["matrix"] = kinds
            domain = args.domain + 2 * i
            if args.minutes > 0:
                result["hold"] = hold_phase(procs, args, kind, domain, f"hold-{kind}" if matrix else "hold")
                print(json.dumps(result["hold"]), flush=True)
            if args.kills > 0:
                result["kill"] = kill_phase(procs, args, kind, domain + 1, f"kill-{kind}" if matrix else "kill")
                print(json.dumps({k: v for k, v in result["kill"].items() if k != "trials"}), flush=True)
            results.append(result)
            if args.json:
                with open(args.json, "a") as f:
                    f.write(json.dumps(result) + "\n")
    finally:
        procs.stop_all()
        for d in args.out.glob("load-*"):
            shutil.rmtree(d, ignore_errors=True)
        (args.out / "canary.dat").unlink(missing_ok=True)
    if matrix:
        print()
        report_rows(results)
    if args.require_clean:
        bad = [m for m in (unclean(r, args.allow_failsafe.get(r["load"], 0)) for r in results) if m]
        for r in results:
            if n := excused_failsafe(r, args.allow_failsafe.get(r["load"], 0)):
                print(f"load_soak: --allow-failsafe: load '{r['load']}': {n} fail-safe entr{'y' if n == 1 else 'ies'} "
                      f"({(r.get('hold') or {}).get('failsafe_samples')} samples) allowed, not counted", flush=True)
        if bad:
            for m in bad:
                print(f"load_soak: --require-clean: {m}", file=sys.stderr)
            sys.exit(1)
        print(f"load_soak: --require-clean: clean under {', '.join(kinds)}: 0 spurious hand-overs, 0 fail-safe entries, "
              f"0 alarms raised, 0 recorded samples lost", flush=True)


if __name__ == "__main__":
    main()
