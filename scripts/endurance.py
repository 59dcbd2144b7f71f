#!/usr/bin/env python3
"""Endurance (issue 25, item 6: "Weeks of uptime, measured in an hour"): the demo's loop under an
operator's churn for --minutes, every service's resources sampled, and growth beyond noise failed.

The loop is scripts/demo.py's, started by its code: cstr-historian recording, cstr-plant, the
controllers pid, hybrid and cascade-smc (priorities 10, 5, 3), cstr-supervisor and cstr-hmi, on a
private DDS domain. Before the run's clock starts, swaps pid <-> hybrid (~50, about a minute) fill
the event lists the supervisor and the HMI keep to their 300 events: the state weeks of operation
leave, so that their filling is not read as growth. Through the run:
  - a live swap every 2 min, to the next controller of pid -> hybrid -> cascade after the active one;
  - kill -9 of the active controller every 5 min: the supervisor must fail over by itself (the
    plant applying another controller within 15 s); the killed one is started again 3 s later and
    must come back as standby;
  - a step every 3 min, alternately of the C_B setpoint (1.05, 1.0, 1.1 mol/L) and of the feed
    C_Af (10.5, 9.5, 10.0 mol/L): small steps inside the reachable range;
  - one live view of cstr-hmi (GET /api/v1/loops/R1/live, text/event-stream) open and read
    throughout; its batches are counted, and the stream ending is a failure.
Below 60 minutes the schedule is compressed in proportion (--minutes 5: a swap every 10 s, a kill
every 25 s, a step every 15 s), but never below a swap every 10 s, a kill every 20 s and a step
every 10 s, so that even a short run does each at least twice.

Every --interval seconds (default 10) it samples, per service process (a restarted controller is a
new instance, with its own series): RSS, RssAnon, open file descriptors, threads and CPU time from
/proc, and the historian database's size (the .db and -wal files, and its pages through a
read-only SQLite connection). At the end the historian's summary (samples lost) is read and the
record is verified (cstr-historian verify).

Usage: scripts/endurance.py [--build build] [--minutes 60] [--out out/endurance] [--domain N]
                            [--interval 10] [--hmi-listen 127.0.0.1:0]
Exit 0 when every check passed, 1 when one failed (each failure is named: the service, the metric,
its slope and the bound), 2 on a bad argument, 130 on Ctrl-C. Builds nothing. Every process it
starts is killed by its pid and reaped, also on failure and on Ctrl-C. Results: OUT/<time>/
endurance.json (every sample and result), endurance.png (if matplotlib is installed), the logs.
"""
import argparse
import contextlib
import http.client
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from datetime import datetime
from pathlib import Path
from types import SimpleNamespace

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
import demo  # noqa: E402  (the loop, cstrctl and cstr-hmi are started by the demo's own code)

demo.PROG = "endurance"
log = demo.log

# The schedule at --minutes >= 60 [s], and the shortest periods a compressed one may have: a kill
# takes about 10 s (failover, 3 s, restart, standby), so a faster one would overlap the next.
PERIOD_S = {"swap": 120.0, "kill": 300.0, "step": 180.0}
FLOOR_S = {"swap": 10.0, "kill": 20.0, "step": 10.0}
ROTATION = tuple(demo.CONTROLLERS)  # pid, hybrid, cascade: the swaps' order
SETPOINTS = (1.05, 1.0, 1.1)  # mol/L: reachable at every feed below (max ~1.2 at C_Af 9.5)
FEEDS = (10.5, 9.5, 10.0)  # mol/L
RESTART_AFTER_S = 3.0
FAILOVER_S = 15.0
END_MARGIN_S = 10.0  # no action starts this close to the end: the last one must finish in the run

# The analysis. The warm-up: the longer of 20 % of the run and 2 minutes (start-up allocations,
# DDS discovery, caches filling). A restarted controller is also skipped for its first minute.
WARMUP_FRACTION, WARMUP_MIN_S = 0.20, 120.0
INSTANCE_SETTLE_S = 60.0
# Growth of RSS, CPU and the database needs 3 minutes after the warm-up: over less, a page
# faulted in or a burst of work reads as a trend. Counts (fds, threads) are exact: 1 minute.
MIN_GROWTH_S, MIN_COUNT_S = 180.0, 60.0
# Bounds (stated in --help and the report).
RSS_MIB_H, RSS_PCT_H = 2.0, 5.0  # RSS: fail above max(2 MiB/h, 5 %/h of its mean), if steady:
SETTLING = 0.5  # not steady: growing in its last third at less than half the rate of its first
COUNT_RISE = 2.0  # fds, threads: fail when the fitted rise over the window exceeds 2
CPU_REL, CPU_ABS_MS_S = 0.5, 1.0  # CPU per interval: fail when the fitted rise exceeds
# max(50 % of its mean, 1 ms/s) and the slope is 3 standard errors above 0 (bursts are not a trend)
SIGNIFICANT = 3.0
DB_ACCEL = 1.5  # database: fail when it grows 1.5x faster in the last third than in the first
RECORD_END_SLACK_S = 5.0  # the newest measurement in the record, before the end of the run
# Memory that grows by design until it is full, each bounded: while it fills, its growth is no
# leak. A service's RSS is checked from the moment its cache is full when that leaves a window;
# otherwise its bound is raised by the cache's fill rate, measured by a proxy of the run.
HMI_TREND_S, HMI_POINT_B = 1800.0, 256  # cstr-hmi's trend: every sample of 30 min (~110-130 B each)
HISTORIAN_CACHE_B, HISTORIAN_FILL = 40 * 2**20, 1.5  # SQLite's page cache of 32 MiB (cache_size -32768)
# The supervisor caches its last 256 replies, the HMI's event lists (up to 300 events, ~80 kB)
# among them, and the HMI keeps the newest list: both grow with each event until the list is
# full (measured ~21-43 KiB per event in the supervisor, ~12 KiB in cstr-hmi). The start-up fills
# the list first (swaps), as weeks of operation would have.
SUPERVISOR_EVENTS, SUPERVISOR_EVENT_KIB, HMI_EVENT_KIB = 300, 96, 32
PREFILL_S = 150.0  # the longest the start-up swaps to fill the event list (~50 swaps, ~65 s, suffice)

HELP_BOUNDS = f"""bounds (after a warm-up of the longer of {WARMUP_FRACTION:.0%} of the run and {WARMUP_MIN_S / 60:.0f} min;
a restarted controller's instance is also skipped for its first {INSTANCE_SETTLE_S:.0f} s):
  RSS            fail if the least-squares slope > max({RSS_MIB_H:g} MiB/h, {RSS_PCT_H:g} %/h of its mean) and the growth
                 is steady: the medians of the window's thirds rise (a one-off step does not), and
                 the last third grows at least {SETTLING:.0%} as fast as the first (a settling heap does not).
                 The bound is per hour of the schedule: compressed k-fold (below 60 min), an hour's
                 swaps, kills and steps take 60/k min, so memory that grows with them grows k-fold
                 faster; the bound is multiplied by k (12 at --minutes 5)
  fds, threads   fail if the fitted rise over the window > {COUNT_RISE:g}
  CPU            reported in ms per s; fail if the per-interval CPU's rise over the window (the median
                 slope of all pairs, so that a burst of a few intervals is not a climb)
                 > max({CPU_REL:.0%} of its mean, {CPU_ABS_MS_S:g} ms/s) and its least-squares slope > {SIGNIFICANT:g} standard errors
  database       bytes/h and bytes per recorded sample reported; fail if its growth rate in the last
                 third of the window > {DB_ACCEL:g}x that in the first third (it must be linear)
  caches that fill by design: RSS checked from the time they are full if that leaves a window,
  else with the bound raised by their fill rate while they fill:
    cstr-hmi        its trend of every sample of {HMI_TREND_S / 60:.0f} min: full {HMI_TREND_S / 60 + 1:.0f} min after its start;
                    fill rate {HMI_POINT_B} B per sample on the live stream
    cstr-historian  SQLite's 32 MiB page cache: full once the database has {HISTORIAN_CACHE_B / 2**20:.0f} MiB of pages;
                    fill rate {HISTORIAN_FILL:g}x the database's page growth
    event lists     the supervisor's last 256 replies hold the HMI's lists of up to {SUPERVISOR_EVENTS} events, and the
                    HMI keeps one: full 60 s after the list holds {SUPERVISOR_EVENTS} events, which the start-up
                    brings about by swapping pid <-> hybrid (before the run's clock starts); if it
                    could not, fill rate {SUPERVISOR_EVENT_KIB} KiB (supervisor) and {HMI_EVENT_KIB} KiB (HMI) per event added
  also failed    a service that dies, a swap or failover that does not happen, the HMI's live
                 stream ending, samples lost in the historian's summary, a record that does not verify
RSS, CPU and database checks need {MIN_GROWTH_S / 60:.0f} min of window, fd and thread checks {MIN_COUNT_S / 60:.0f} min (less one
sampling interval): in shorter runs (--minutes below 5) and on shorter-lived instances (a killed
controller's) they are reported as not checked, which does not fail the run."""


class Failure(demo.DemoFailure):
    """The loop cannot go on (a service died, the HMI's stream ended): the run stops here."""


def churn_factor(periods):
    """How many times faster than at 60 minutes the schedule swaps, kills and steps (the most)."""
    return round(max(PERIOD_S[k] / periods[k] for k in PERIOD_S), 2)


def schedule(minutes):
    """The actions, [(t_s, kind)], sorted: each cadence compressed in proportion below 60 minutes."""
    duration = minutes * 60.0
    scale = min(1.0, minutes / 60.0)
    periods = {k: max(FLOOR_S[k], PERIOD_S[k] * scale) for k in PERIOD_S}
    order = {"kill": 0, "swap": 1, "step": 2}
    acts = [(n * p, k) for k, p in periods.items() for n in range(1, int(duration / p) + 1)
            if n * p <= duration - END_MARGIN_S]
    return periods, sorted(acts, key=lambda a: (a[0], order[a[1]]))


# --- /proc ---------------------------------------------------------------------------------------

CLK_TCK = os.sysconf("SC_CLK_TCK")


def proc_sample(pid):
    """RSS (kB, and its anonymous, file and shared parts), fds, threads and CPU s of `pid`, or None
    when it is gone (or a zombie: killed, not reaped yet)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        rest = stat[stat.rindex(")") + 2:].split()  # comm may hold spaces; fields from 3 on
        if rest[0] in ("Z", "X"):
            return None
        status = dict(line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                      if ":" in line)
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, ValueError):
        return None
    kb = lambda k: int(status[k].split()[0]) if k in status else 0  # noqa: E731
    return {"rss_kb": kb("VmRSS"), "rss_anon_kb": kb("RssAnon"), "rss_file_kb": kb("RssFile"),
            "rss_shmem_kb": kb("RssShmem"), "fds": fds, "threads": int(status["Threads"]),
            "cpu_s": (int(rest[11]) + int(rest[12])) / CLK_TCK}  # utime + stime


def db_sample(db):
    """(bytes of the .db and -wal files, bytes of its pages or None). The files grow in steps (the
    WAL keeps its size after a checkpoint, the .db grows at one), the pages with every commit."""
    files = sum(f.stat().st_size for f in db.parent.glob(db.name + "*") if not f.name.endswith("-shm"))
    pages = None
    with contextlib.suppress(sqlite3.Error):
        # Read-only, for an instant: a WAL reader never blocks the recorder (cstr-hmi's
        # --historian-db reads the same way).
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0)) as c:
            pages = c.execute("PRAGMA page_count").fetchone()[0] * c.execute("PRAGMA page_size").fetchone()[0]
    return files, pages


def hmi_events(hmi):
    """How many events the supervisor's last answer to the HMI's poll held (at most 300), from
    cstr-hmi's cache: no request of ours reaches the supervisor. None when it did not answer."""
    req = urllib.request.Request(hmi.url.rstrip("/") + "/api/v1/loops/R1/events",
                                 headers={"Authorization": "Bearer " + hmi.token})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return len(json.loads(r.read()).get("events") or [])
    except (OSError, ValueError):
        return None


def thread_digest(gdb_out):
    """From `thread apply all bt`: one line per thread, its LWP, the call it waits in (frame #0) and
    the innermost frame of Fast DDS or of ours, e.g. 'LWP 123: __libc_recvfrom <- ...UDPChannelResource::Receive'."""
    threads = []
    for line in gdb_out.splitlines():
        if line.startswith("Thread "):
            threads.append([line.split("(LWP ", 1)[1].split(")")[0] if "(LWP " in line else line, None, None, None])
        elif threads and line.startswith("#"):
            rest = line.split(None, 1)[1] if " " in line else ""
            rest = rest.split(" in ", 1)[1] if rest.startswith("0x") and " in " in rest else rest
            func = rest.split(" (")[0]
            if " from " in rest and func == "??":
                func = "?? in " + rest.rsplit("/", 1)[-1]
            t = threads[-1]
            t[1] = t[1] or func
            if not t[2] and func.startswith(("eprosima::", "cstr::")):
                t[2] = func  # the innermost frame of Fast DDS or of ours, by name
            if not t[3] and ("libfastrtps" in func or "cstr::" in func):
                t[3] = func  # else the innermost that is in them at all
    return [f"LWP {lwp}: {first[:60]}" + (f" <- {(ours or near)[:140]}" if (ours or near) else "")
            for lwp, first, ours, near in threads if first]


class Sampler(threading.Thread):
    """Every `interval` s: each running service's /proc figures (one series per process instance)
    and the database's size. `lock` is held while the services are killed or started."""

    def __init__(self, svc, lock, db, hmi, interval, t0):
        super().__init__(daemon=True)
        self.svc, self.lock, self.db, self.hmi, self.interval, self.t0 = svc, lock, db, hmi, interval, t0
        self.instances = {}  # "name[pid]" -> {"service", "pid", "started_s", "samples": [...]}
        self.db_series = []  # [t, file bytes, page bytes]
        self.events = []  # [t, events in the supervisor's answer to the HMI (up to 300)]
        self.loadavg = []
        self.threads_dumped = False
        self.stuck_threads = []  # where each of the historian's threads waited, once it stopped hearing
        self.stopping = threading.Event()

    def note_start(self, name):
        """A service (re)started now: its instance begins here (the first ones before t0)."""
        p = self.svc.procs[name][0]
        self.instances[f"{name}[{p.pid}]"] = {"service": name, "pid": p.pid, "restarted": True,
                                              "started_s": round(time.monotonic() - self.t0, 1), "samples": []}

    def sample(self):
        t = round(time.monotonic() - self.t0, 2)
        with self.lock:
            running = [(n, p.pid) for n, (p, _) in list(self.svc.procs.items())]
        for name, pid in running:
            key = f"{name}[{pid}]"
            if key not in self.instances:
                self.instances[key] = {"service": name, "pid": pid, "restarted": False, "started_s": t,
                                       "samples": []}
            s = proc_sample(pid)
            if s:
                self.instances[key]["samples"].append({"t": t, **s})
        self.db_series.append([t, *db_sample(self.db)])
        self.watch_recorder()
        self.events.append([t, hmi_events(self.hmi)])
        self.loadavg.append([t, float(Path("/proc/loadavg").read_text().split()[0])])

    def watch_recorder(self):
        """Once the record's newest measurement is older than RECORD_END_SLACK_S, the historian's
        threads as they are then (historian-threads.txt): where a recorder that stopped hearing
        waits is the evidence its cause needs, and it is gone once the run stops it."""
        newest = recorded_until(self.db) if self.db.exists() else None
        if self.threads_dumped or newest is None or time.time() - newest <= RECORD_END_SLACK_S:
            return
        self.threads_dumped = True
        with self.lock:
            proc = self.svc.procs.get("historian")
        if not proc:
            return
        out = self.db.parent / "historian-threads.txt"
        log(f"the record's newest measurement is {time.time() - newest:.1f} s old: the historian's threads -> {out}")
        with contextlib.suppress(OSError, subprocess.TimeoutExpired):
            r = subprocess.run(["gdb", "-batch", "-p", str(proc[0].pid), "-ex", "set pagination off",
                                "-ex", "thread apply all bt 30"], capture_output=True, text=True, timeout=60)
            out.write_text(r.stdout + r.stderr)
            self.stuck_threads = thread_digest(r.stdout or "")
            for line in self.stuck_threads:
                log(f"  {line}")

    def run(self):
        # On a fixed grid from t0, so that the samples do not drift later by the time they take.
        k = 0
        while True:
            self.sample()
            k += 1
            if self.stopping.wait(max(0.0, self.t0 + k * self.interval - time.monotonic())):
                return

    def stop(self):
        self.stopping.set()
        self.join(timeout=10)
        self.sample()  # the last figures, just before the services are stopped


# --- the HMI's live stream -----------------------------------------------------------------------

class LiveStream(threading.Thread):
    """One GET /api/v1/loops/R1/live kept open and read: batches ("data:" lines) and the samples
    in them counted. cstr-hmi writes a keep-alive comment every 10 s without samples, so 30 s of
    silence is a dead stream, as is the connection ending."""

    def __init__(self, hmi, loop="R1", silence_s=30.0):
        super().__init__(daemon=True)
        self.hmi, self.path, self.silence_s = hmi, f"/api/v1/loops/{loop}/live", silence_s
        self.batches = self.samples = self.comments = self.restarts = self.seq_gaps = self.repeated = 0
        self.first_seq = self.last_seq = None
        self.max_silence_s = 0.0
        self.error = None
        self.opened = threading.Event()
        self.closing = False
        self.sock = None
        self.t_open = self.t_close = None

    def run(self):
        try:
            u = urllib.parse.urlsplit(self.hmi.url)
            conn = http.client.HTTPConnection(u.hostname, u.port, timeout=self.silence_s)
            conn.connect()
            # The socket itself: http.client lets go of it once a "Connection: close" answer
            # starts, and close() must be able to end the read.
            self.sock = conn.sock
            conn.request("GET", self.path, headers={"Authorization": "Bearer " + self.hmi.token})
            r = conn.getresponse()
            if r.status != 200 or not r.getheader("Content-Type", "").startswith("text/event-stream"):
                raise RuntimeError(f"GET {self.path} answered {r.status} {r.getheader('Content-Type')}: "
                                   f"{r.read(300).decode(errors='replace')}")
            self.t_open = time.monotonic()
            self.opened.set()
            last, last_seq = self.t_open, None
            while True:
                line = r.readline()
                if not line:
                    raise RuntimeError("cstr-hmi closed the stream")
                now = time.monotonic()
                self.max_silence_s, last = max(self.max_silence_s, now - last), now
                if line.startswith(b"data:"):
                    last_seq = self.count(json.loads(line[5:]), last_seq)
                elif line.startswith(b":"):
                    self.comments += 1
        except Exception as e:  # noqa: BLE001  (whatever ends the stream is reported as it is)
            if not self.closing:
                self.error = f"{type(e).__name__}: {e}"
        finally:
            self.opened.set()

    def count(self, batch, last_seq):
        seqs = batch.get("seq") or []
        self.batches += 1
        self.samples += len(seqs)
        if batch.get("restart"):
            self.restarts, last_seq = self.restarts + 1, None  # a new window: no gap to count
        if seqs:
            if last_seq is not None and seqs[0] > last_seq + 1:
                self.seq_gaps += seqs[0] - last_seq - 1
            if last_seq is not None and seqs[0] <= last_seq:
                self.repeated += 1
            last_seq = self.last_seq = seqs[-1]
            self.first_seq = seqs[0] if self.first_seq is None else self.first_seq
        return last_seq

    def stats(self):
        return {"batches": self.batches, "samples": self.samples, "keepalive_comments": self.comments,
                "restarts": self.restarts, "samples_missing_between_batches": self.seq_gaps,
                "batches_repeating_a_sample": self.repeated, "first_seq": self.first_seq, "last_seq": self.last_seq,
                "max_silence_s": round(self.max_silence_s, 2), "open_s": round(self.seconds(), 1),
                "error": self.error}

    def seconds(self):
        """How long the stream was open (so far)."""
        return ((self.t_close or time.monotonic()) - self.t_open) if self.t_open else 0.0

    def close(self):
        self.t_close = time.monotonic()
        self.closing = True
        with contextlib.suppress(OSError, AttributeError):
            self.sock.shutdown(socket.SHUT_RDWR)
        self.join(timeout=5)


# --- the scenario --------------------------------------------------------------------------------

def loop_state(svc):
    """(the supervisor's active controller, the one the plant applies, {id: role of the alive})."""
    body = demo.cstrctl(svc, "status", check=False).get("body") or {}
    roles = {c.get("id"): str(c.get("role", "")).lower() for c in body.get("controllers", []) if c.get("alive")}
    return (body.get("active") or {}).get("id"), (body.get("plant") or {}).get("applied_controller"), roles


def fill_event_lists(svc, hmi):
    """Swap pid <-> hybrid until the HMI's event list holds its 300 events (each swap adds ~5, from
    the supervisor, the plant and both controllers): the state weeks of operation leave, so that
    the lists' growth (SUPERVISOR_EVENTS) is over before the run. Ends with pid in charge.
    The number of swaps made."""
    n, swaps, end = hmi_events(hmi) or 0, 0, time.monotonic() + PREFILL_S
    log(f"filling the event lists to their steady state: the HMI's holds {n} of {SUPERVISOR_EVENTS}; "
        f"swapping pid <-> hybrid")
    while (n < SUPERVISOR_EVENTS or swaps % 2) and time.monotonic() < end:
        demo.cstrctl(svc, "swap", "hybrid" if swaps % 2 == 0 else "pid")
        swaps += 1
        n = hmi_events(hmi) or n  # the HMI asks for the list every second: it lags a swap or two
    svc.check_alive()
    log(f"  {swaps} swaps: the HMI's event list holds {n} events" +
        ("" if n >= SUPERVISOR_EVENTS else f" (not full in {PREFILL_S:.0f} s: the fill rate is allowed for instead)"))
    return swaps


class Scenario:
    """The actions of the schedule, each recorded as it happened (or why it did not)."""

    def __init__(self, svc, lock, sampler, stream, t0):
        self.svc, self.lock, self.sampler, self.stream, self.t0 = svc, lock, sampler, stream, t0
        self.actions = []
        self.steps = 0

    def record(self, kind, ok, **what):
        self.actions.append({"t_s": round(time.monotonic() - self.t0, 1), "kind": kind, "ok": ok, **what})
        if not ok:
            log(f"  FAILED: {what.get('error')}")

    def check(self):
        """Between actions: every service still running and the HMI's stream still open."""
        self.svc.check_alive()
        if self.stream.error:
            raise Failure(f"the HMI's live stream died: {self.stream.error}")

    def wait_until(self, t_s):
        while (left := self.t0 + t_s - time.monotonic()) > 0:
            time.sleep(min(1.0, left))
            self.check()

    def swap(self):
        active, _, _ = loop_state(self.svc)
        target = ROTATION[(ROTATION.index(active) + 1) % len(ROTATION)] if active in ROTATION else ROTATION[0]
        try:
            swaps = []
            # The supervisor answers once the plant applies the new controller (else cstrctl fails).
            demo.swap(self.svc, target, f"{active} -> {target}", swaps, self.restart)
            b = swaps[0][1] or {}
            self.record("swap", True, source=active, target=target, bump=b.get("bump"), elapsed_ms=b.get("elapsed_ms"))
        except (RuntimeError, subprocess.TimeoutExpired, KeyError) as e:
            self.record("swap", False, source=active, target=target, error=f"swap {active} -> {target}: {e}")

    def restart(self, cid):
        """`cid` started anew, its process sampled from now on (kill, and demo.swap_once_more)."""
        with self.lock:
            demo.start_controller(self.svc, cid)
            self.sampler.note_start(cid)

    def kill(self):
        active, _, _ = loop_state(self.svc)
        # A status call that timed out on a busy host names nobody: ask again before calling it a failure.
        for _ in range(5):
            if active in ROTATION:
                break
            time.sleep(1.0)
            active, _, _ = loop_state(self.svc)
        if active not in ROTATION or active not in self.svc.procs:
            return self.record("kill", False, error=f"no running active controller to kill (supervisor: {active})")
        log(f"kill -9 of the active controller ({active}): the supervisor must fail over by itself")
        with self.lock:
            self.svc.kill9(active)
        t_kill = time.monotonic()
        try:
            demo.wait_until(f"failover from {active}", lambda: (s := loop_state(self.svc))[0] not in (None, active)
                            and s[0] == s[1], FAILOVER_S)
            new = loop_state(self.svc)[0]
            took = time.monotonic() - t_kill
            log(f"  failover to {new}, confirmed {took:.1f} s after the kill")
            self.record("failover", True, killed=active, new=new, confirmed_s=round(took, 2))
        except (RuntimeError, subprocess.TimeoutExpired) as e:
            self.record("failover", False, killed=active, error=f"failover after kill -9 of {active}: {e}")
        time.sleep(RESTART_AFTER_S)
        self.restart(active)
        try:
            demo.wait_until(f"the restarted {active} to be alive as standby",
                            lambda: loop_state(self.svc)[2].get(active) == "standby", 30)
            self.record("restart", True, controller=active)
        except (RuntimeError, subprocess.TimeoutExpired) as e:
            self.record("restart", False, controller=active, error=f"restart of {active}: {e}")
        time.sleep(3.0)  # as the demo does: the standby tracks before it may be swapped to

    def step(self):
        i, self.steps = self.steps, self.steps + 1
        if i % 2 == 0:
            what, args = f"setpoint C_B = {SETPOINTS[i // 2 % 3]} mol/L", ("setpoint", str(SETPOINTS[i // 2 % 3]))
        else:
            what, args = f"feed C_Af = {FEEDS[i // 2 % 3]} mol/L", ("disturb", "--caf", str(FEEDS[i // 2 % 3]))
        log(what)
        try:
            r = demo.cstrctl(self.svc, *args)
            log(f"  {r['message']}")
            self.record("step", True, step=what)
        except (RuntimeError, subprocess.TimeoutExpired, KeyError) as e:
            self.record("step", False, step=what, error=f"{what}: {e}")

    def run(self, acts, duration):
        for t_s, kind in acts:
            self.wait_until(t_s)
            getattr(self, kind)()
            self.check()
        self.wait_until(duration)


# --- the analysis --------------------------------------------------------------------------------

def fit(points):
    """Least squares of [(t, y)]: (slope per s, its standard error), or None with < 3 points."""
    n = len(points)
    if n < 3:
        return None
    mt, my = sum(t for t, _ in points) / n, sum(y for _, y in points) / n
    sxx = sum((t - mt) ** 2 for t, _ in points)
    if sxx <= 0:
        return None
    b = sum((t - mt) * (y - my) for t, y in points) / sxx
    resid = sum((y - my - b * (t - mt)) ** 2 for t, y in points)
    return b, (resid / (n - 2) / sxx) ** 0.5


def median_slope(points):
    """Theil-Sen: the median of the slopes between every pair of [(t, y)], or None with < 3 points.
    A burst of a few intervals (a checkpoint, a neighbour's build starting) moves a least-squares
    line by its square; it moves this one by at most its share of the pairs."""
    slopes = sorted((y2 - y1) / (t2 - t1) for i, (t1, y1) in enumerate(points) for t2, y2 in points[i + 1:]
                    if t2 > t1)
    if len(points) < 3 or not slopes:
        return None
    k = len(slopes)
    return slopes[k // 2] if k % 2 else (slopes[k // 2 - 1] + slopes[k // 2]) / 2


def cpu_rates(samples, min_dt):
    """CPU per interval [(mid t, ms of CPU per s)] from consecutive samples at least `min_dt` s
    apart: CPU time counts in 10 ms ticks, so the last sample (taken at the stop, just after the
    one before) would read as 0 or as a burst."""
    return [((a["t"] + b["t"]) / 2, (b["cpu_s"] - a["cpu_s"]) * 1e3 / (b["t"] - a["t"]))
            for a, b in zip(samples, samples[1:]) if b["t"] - a["t"] >= min_dt]


def analyse_instance(inst, warmup_s, slack_s, cache=None, churn=1.0):
    """The checks of one process instance over its samples after the warm-up; each a dict with
    its figures, the bound and a verdict ('ok', 'FAIL' or 'not checked: why'). A window may be one
    sampling interval (`slack_s`) short of a minimum: the samples fall where they fall."""
    start = max(warmup_s, inst["started_s"] + INSTANCE_SETTLE_S) if inst["restarted"] else warmup_s
    pts = [s for s in inst["samples"] if s["t"] >= start]
    window = pts[-1]["t"] - pts[0]["t"] if len(pts) > 1 else 0.0
    out = {"window_s": round(window, 1), "samples": len(pts)}
    need_growth, need_count = MIN_GROWTH_S - slack_s, MIN_COUNT_S - slack_s
    short = lambda need: f"not checked: {window:.0f} s of window, < {need:.0f} s"  # noqa: E731
    out["rss"] = rss_check(inst, pts, start, need_growth, cache, churn)
    # fds and threads: counts, flat by design; the fitted rise over the window against 2.
    for key in ("fds", "threads"):
        f = fit([(s["t"], s[key]) for s in pts])
        c = {"first": pts[0][key] if pts else None, "last": pts[-1][key] if pts else None,
             "max": max(s[key] for s in pts) if pts else None}
        if f:
            c["slope_per_h"] = round(f[0] * 3600, 2)
            c["rise_over_window"] = round(f[0] * window, 2)
            c["bound_rise"] = COUNT_RISE
        c["verdict"] = (short(need_count) if window < need_count or not f else
                        "FAIL" if c["rise_over_window"] > COUNT_RISE else "ok")
        out[key] = c
    # CPU: ms per s over the window, and whether the per-interval figure climbs.
    rates = cpu_rates(pts, slack_s / 2)
    cpu = {"ms_per_s": round((pts[-1]["cpu_s"] - pts[0]["cpu_s"]) * 1e3 / window, 2) if window > 0 else None}
    # The rise is the median slope's (a climb, not a burst), its significance least squares'.
    f, m = fit(rates), median_slope(rates)
    if f and m is not None and cpu["ms_per_s"] is not None:
        cpu["interval_slope_ms_s_per_h"] = round(m * 3600, 3)
        cpu["interval_rise_ms_s"] = round(m * window, 3)
        cpu["least_squares_rise_ms_s"] = round(f[0] * window, 3)
        cpu["interval_rise_sigmas"] = round(f[0] / f[1], 1) if f[1] > 0 else None
        cpu["bound_rise_ms_s"] = round(max(CPU_REL * cpu["ms_per_s"], CPU_ABS_MS_S), 3)
    cpu["verdict"] = (short(need_growth) if window < need_growth or "bound_rise_ms_s" not in cpu else
                      "FAIL" if cpu["interval_rise_ms_s"] > cpu["bound_rise_ms_s"] and
                      (f[1] == 0 or f[0] / f[1] > SIGNIFICANT) else "ok")
    out["cpu"] = cpu
    return out


def rss_check(inst, pts, start, need_s, cache, churn):
    """RSS: the slope per hour against max(2 MiB/h, 5 %/h of its mean), times `churn` (the
    schedule's compression). With a cache that fills by design: over the samples once it is full
    if they span `need_s`, else over `pts` with the bound raised by the cache's fill rate."""
    rss, extra = {}, 0.0
    if cache:
        full = [s for s in inst["samples"] if cache["full_at_s"] is not None and s["t"] >= max(start, cache["full_at_s"])]
        if len(full) > 1 and full[-1]["t"] - full[0]["t"] >= need_s:
            pts = full
            rss["note"] = f"from {full[0]['t']:.0f} s, when {cache['what']} had filled"
        else:
            extra = cache["allowance_kib_h"]
            rss["note"] = (f"{cache['what']} still filling" +
                           (f" until {cache['full_at_s']:.0f} s" if cache["full_at_s"] is not None else "") +
                           f": bound raised by its fill rate, {extra / 1024:.1f} MiB/h")
    window = pts[-1]["t"] - pts[0]["t"] if len(pts) > 1 else 0.0
    rss["window_s"] = round(window, 1)
    rss["mean_kib"] = round(sum(s["rss_kb"] for s in pts) / len(pts), 1) if pts else None
    rss["anon_mean_kib"] = round(sum(s["rss_anon_kb"] for s in pts) / len(pts), 1) if pts else None
    f = fit([(s["t"], s["rss_kb"]) for s in pts])
    fa = fit([(s["t"], s["rss_anon_kb"]) for s in pts])
    if f:
        rss["slope_kib_h"] = round(f[0] * 3600, 1)
        rss["anon_slope_kib_h"] = round(fa[0] * 3600, 1) if fa else None
        rss["fill_allowance_kib_h"] = round(extra, 1)
        rss["churn_factor"] = churn
        rss["bound_kib_h"] = round(max(RSS_MIB_H * 1024, RSS_PCT_H / 100 * rss["mean_kib"]) * churn + extra, 1)
    if window < need_s or not f:
        rss["verdict"] = f"not checked: {window:.0f} s of window, < {need_s:.0f} s"
        return rss
    # A leak grows all the time, at its own rate. A step (a thread started, a buffer grown once) is
    # one rise: the thirds of the window do not each sit higher than the one before (medians). A
    # cache or heap settling grows ever slower: its last third grows at less than SETTLING of the
    # rate of its first third.
    xy = [(s["t"], s["rss_kb"]) for s in pts]
    rss["thirds_median_kib"] = thirds_medians(xy)
    a, b, c = rss["thirds_median_kib"]
    first, last = (fit(p) for p in thirds(xy)[::2])
    rss["thirds_slope_kib_h"] = [round(first[0] * 3600, 1) if first else None, round(last[0] * 3600, 1) if last else None]
    settling = bool(first and last and first[0] > 0 and last[0] < SETTLING * first[0])
    steady = a < b < c and not settling
    rss["verdict"] = "FAIL" if rss["slope_kib_h"] > rss["bound_kib_h"] and steady else "ok"
    if rss["slope_kib_h"] > rss["bound_kib_h"] and not steady:
        why = (f"settling: its last third grows {last[0] * 3600 / 1024:.1f} MiB/h, its first "
               f"{first[0] * 3600 / 1024:.1f} MiB/h" if settling else
               f"a step: the medians of the window's thirds are {a / 1024:.1f}, {b / 1024:.1f}, {c / 1024:.1f} MiB")
        rss["note"] = ((rss["note"] + "; ") if rss.get("note") else "") + f"slope above the bound, not steady growth ({why})"
    return rss


def thirds(points):
    """[(t, y)] cut by time into its first, middle and last third."""
    t0, t1 = points[0][0], points[-1][0]
    return [[(t, y) for t, y in points if t0 + i * (t1 - t0) / 3 <= t <= t0 + (i + 1) * (t1 - t0) / 3] for i in range(3)]


def thirds_medians(points):
    """The medians of y in the first, middle and last third of [(t, y)] by time."""
    return [sorted(y for _, y in p)[len(p) // 2] if p else None for p in thirds(points)]


def caches(sampler, stream, db_result, warmup_s):
    """Per service whose memory fills by design: what it is, when it is full (run s, or None:
    not in this run) and its fill rate [KiB/h], from the run's own figures."""
    # The event lists (the supervisor's answers to the HMI's poll, and the HMI's copy): full once
    # they hold 300 events, and a minute later every cached answer is a full one. The start-up
    # fills them (fill_event_lists), so this is only a fallback for when that fell short.
    ev = [(t, n) for t, n in sampler.events if n is not None and t >= warmup_s]
    ev_full = next((t + 60.0 for t, n in sampler.events if n is not None and n >= SUPERVISOR_EVENTS), None)
    ev_per_h = 0.0
    if ev_full is None and len(ev) > 1 and ev[-1][0] > ev[0][0]:
        ev_per_h = (ev[-1][1] - ev[0][1]) * 3600 / (ev[-1][0] - ev[0][0])
    hmi = next((i for i in sampler.instances.values() if i["service"] == "hmi"), None)
    rate = stream.samples / stream.seconds() if stream and stream.seconds() > 0 else 100.0
    trend_full = (hmi["started_s"] if hmi else 0.0) + HMI_TREND_S + 60.0
    out = {"hmi": {"what": f"its {HMI_TREND_S / 60:.0f}-minute trend" + ("" if ev_full else " and its event list"),
                   "full_at_s": max(trend_full, ev_full) if ev_full is not None else None,
                   "allowance_kib_h": rate * HMI_POINT_B * 3600 / 1024 + HMI_EVENT_KIB * ev_per_h}}
    full = next((t for t, _, pages in sampler.db_series if pages and pages >= HISTORIAN_CACHE_B), None)
    out["historian"] = {"what": "its SQLite page cache", "full_at_s": full,
                        "allowance_kib_h": HISTORIAN_FILL * max(db_result.get("pages_bytes_per_h") or 0, 0) / 1024}
    out["supervisor"] = {"what": f"its cache of event lists ({SUPERVISOR_EVENTS} events each)", "full_at_s": ev_full,
                         "events_per_h": round(ev_per_h), "allowance_kib_h": SUPERVISOR_EVENT_KIB * ev_per_h}
    for c in out.values():
        c["allowance_kib_h"] = round(c["allowance_kib_h"], 1)
    return out


def analyse_db(series, warmup_s, final_bytes, summary, slack_s):
    """Growth of the database after the warm-up: bytes/h (files and pages), bytes per recorded
    sample, and the growth rate of the window's last third against its first (pages: smooth)."""
    pts = [p for p in series if p[0] >= warmup_s]
    window = pts[-1][0] - pts[0][0] if len(pts) > 1 else 0.0
    out = {"window_s": round(window, 1), "final_bytes": final_bytes}
    ff = fit([(p[0], p[1]) for p in pts])
    pages = [(p[0], p[2]) for p in pts if p[2] is not None]
    fp = fit(pages)
    out["files_bytes_per_h"] = round(ff[0] * 3600) if ff else None
    out["pages_bytes_per_h"] = round(fp[0] * 3600) if fp else None
    samples = summary.get("samples")
    out["bytes_per_sample"] = round(final_bytes / samples, 1) if samples and final_bytes else None
    if window < MIN_GROWTH_S - slack_s or len(pages) < 9:
        out["verdict"] = f"not checked: {window:.0f} s of window, < {MIN_GROWTH_S - slack_s:.0f} s"
        return out
    t0, third = pages[0][0], (pages[-1][0] - pages[0][0]) / 3
    first = fit([p for p in pages if p[0] <= t0 + third])
    last = fit([p for p in pages if p[0] >= t0 + 2 * third])
    if not first or not last or first[0] <= 0:
        out["verdict"] = "FAIL"
        out["why"] = "no growth in the first third of the window: the historian did not record"
        return out
    out["first_third_bytes_per_h"], out["last_third_bytes_per_h"] = round(first[0] * 3600), round(last[0] * 3600)
    out["last_over_first"] = round(last[0] / first[0], 3)
    out["bound_last_over_first"] = DB_ACCEL
    out["verdict"] = "FAIL" if out["last_over_first"] > DB_ACCEL else "ok"
    return out


def mib(kib):
    return f"{kib / 1024:.2f} MiB"


def failures_of(results):
    """Every failed growth check, as a sentence naming the service, the metric, the slope and the bound."""
    out = []
    for key, r in results["instances"].items():
        if r["rss"]["verdict"] == "FAIL":
            x = r["rss"]
            out.append(f"{key}: RSS grows {mib(x['slope_kib_h'])}/h over {x['window_s']:.0f} s after the warm-up; bound "
                       f"{mib(x['bound_kib_h'])}/h = max({RSS_MIB_H:g} MiB/h, {RSS_PCT_H:g} %/h of its mean "
                       f"{mib(x['mean_kib'])})" + (f" x {x['churn_factor']:g} (the schedule's compression)"
                                                   if x["churn_factor"] != 1 else "") + (f" + {mib(x['fill_allowance_kib_h'])}/h ({x['note']})"
                                                   if x.get("fill_allowance_kib_h") else ""))
        for m in ("fds", "threads"):
            if r[m]["verdict"] == "FAIL":
                out.append(f"{key}: {m} rise {r[m]['rise_over_window']:+.1f} over {r['window_s']:.0f} s "
                           f"({r[m]['first']} -> {r[m]['last']}, slope {r[m]['slope_per_h']:+.1f}/h); bound {COUNT_RISE:g}")
        if r["cpu"]["verdict"] == "FAIL":
            c = r["cpu"]
            out.append(f"{key}: CPU per interval rises {c['interval_rise_ms_s']:+.2f} ms/s over {r['window_s']:.0f} s "
                       f"(slope {c['interval_slope_ms_s_per_h']:+.2f} ms/s per h, {c['interval_rise_sigmas']} standard "
                       f"errors); bound {c['bound_rise_ms_s']} ms/s = max({CPU_REL:.0%} of its mean "
                       f"{c['ms_per_s']} ms/s, {CPU_ABS_MS_S:g} ms/s)")
    d = results["db"]
    if d["verdict"] == "FAIL":
        out.append(f"historian database: " + (d.get("why") or
                   f"grows {d['last_over_first']}x as fast in the last third of the window "
                   f"({d['last_third_bytes_per_h'] / 2**20:.1f} MiB/h) as in the first "
                   f"({d['first_third_bytes_per_h'] / 2**20:.1f} MiB/h); bound {DB_ACCEL:g}x"))
    return out


def run_failures(res, stream, fatal, scenario_ran):
    """What the run itself must have done: every action, at least 2 of each kind, the HMI's stream
    to the end, no sample lost, a record that verifies, every service stopping cleanly."""
    out = [a["error"] for a in res["actions"] if not a["ok"]]
    done = res["actions_done"]
    if scenario_ran and not fatal:
        out += [f"only {done[k]} {k}(s) done: the schedule needs at least 2" for k in ("swap", "failover", "step")
                if done[k] < 2]
    if stream and stream.error and not fatal:
        out.append(f"the HMI's live stream died: {stream.error}")
    if stream and stream.batches == 0:
        out.append("the HMI's live stream delivered no event")
    summary = res["historian_summary"]
    if not summary:
        out.append("the historian printed no summary line at exit (historian.log)")
    elif summary.get("lost", 0) != 0:
        out.append(f"the historian lost {summary['lost']} samples (its summary: {json.dumps(summary)})")
    if not res["verify"].startswith("verified"):
        out.append(f"the record is {res['verify']}")
    for name, code in res["exit_codes"].items():
        if name in res["exited_before_stop"]:
            if not fatal:  # else the run stopped on it, and said so
                out.append(f"{name} had exited with code {code} before it was stopped")
        elif code != 0:
            out.append(f"{name} exited with code {code} when stopped (SIGTERM)")
    return out


# --- the report ----------------------------------------------------------------------------------

def print_report(res):
    """One screen: the schedule done, the stream, per service its slopes, the database, the verdict."""
    a = res["actions_done"]
    print("\n" + "=" * 100)
    print(f"Endurance: {res['minutes']:g} min, warm-up {res['warmup_s']:.0f} s, schedule: swap every "
          f"{res['periods_s']['swap']:.0f} s, kill every {res['periods_s']['kill']:.0f} s, step every "
          f"{res['periods_s']['step']:.0f} s")
    print("=" * 100)
    print(f"start-up: {res['prefill_swaps'] or 0} swaps to fill the event lists; "
          f"run: {a['swap']} swaps, {a['kill']} kills, {a['failover']} failovers, {a['restart']} restarts as standby, "
          f"{a['step']} steps; failed actions: {res['actions_failed']}")
    s = res["stream"] or {"batches": 0, "samples": 0, "keepalive_comments": 0, "restarts": 0,
                          "samples_missing_between_batches": 0, "max_silence_s": 0, "error": "never opened"}
    print(f"HMI live stream: {s['batches']} events ({s['samples']} samples, {s['keepalive_comments']} keep-alives, "
          f"{s['restarts']} restarts, {s['samples_missing_between_batches']} samples skipped), longest silence "
          f"{s['max_silence_s']} s" + (f"; DIED: {s['error']}" if s["error"] else ""))
    h = res["historian_summary"]
    print(f"historian: {h.get('samples')} samples recorded, {h.get('lost')} lost, {h.get('gaps')} gaps; "
          f"record {res['verify']}")
    if res["instances"]:
        print(f"\n{'service[pid]':22s} {'window':>7s} {'RSS MiB':>8s} {'MiB/h':>7s} {'bound':>6s} "
              f"{'anon/h':>7s} {'fds':>9s} {'rise':>5s} {'thr':>7s} {'rise':>5s} {'CPU ms/s':>8s} {'rise':>6s}  verdict")
    for key, r in res["instances"].items():
        rs, fd, th, c = r["rss"], r["fds"], r["threads"], r["cpu"]
        num = lambda v, fmt: "-" if v is None else format(v, fmt)  # noqa: E731
        verdicts = {m: r[m]["verdict"] for m in ("rss", "fds", "threads", "cpu")}
        bad = [m for m, v in verdicts.items() if v == "FAIL"]
        unchecked = [m for m, v in verdicts.items() if v.startswith("not")]
        verdict = ("FAIL " + ",".join(bad)) if bad else "ok" + (f" (not checked: {','.join(unchecked)})" if unchecked else "")
        print(f"{key:22s} {r['window_s']:6.0f}s {num(rs['mean_kib'] and rs['mean_kib'] / 1024, '8.1f')} "
              f"{num(rs.get('slope_kib_h') and rs['slope_kib_h'] / 1024, '+7.2f')} "
              f"{num(rs.get('bound_kib_h') and rs['bound_kib_h'] / 1024, '6.2f')} "
              f"{num(rs.get('anon_slope_kib_h') and rs['anon_slope_kib_h'] / 1024, '+7.2f')} "
              f"{str(fd['first']) + '->' + str(fd['last']):>9s} {num(fd.get('rise_over_window'), '+5.1f')} "
              f"{str(th['first']) + '->' + str(th['last']):>7s} {num(th.get('rise_over_window'), '+5.1f')} "
              f"{num(c['ms_per_s'], '8.2f')} {num(c.get('interval_rise_ms_s'), '+6.2f')}  {verdict}")
    for key, r in res["instances"].items():
        if r["rss"].get("note"):
            print(f"  {key} RSS: {r['rss']['note']}")
    if res["skipped_instances"]:
        print(f"(not analysed, window < {MIN_COUNT_S:.0f} s: {', '.join(res['skipped_instances'])})")
    d = res["db"]
    per_h = lambda v: "n/a" if v is None else f"{v / 2**20:.1f} MiB/h"  # noqa: E731
    print(f"\ndatabase: {d['final_bytes'] / 2**20:.1f} MiB at the end, {d['bytes_per_sample']} bytes per recorded sample; "
          f"growth {per_h(d['pages_bytes_per_h'])} (pages), {per_h(d['files_bytes_per_h'])} (.db + -wal files)")
    if "last_over_first" in d:
        print(f"          last third {per_h(d['last_third_bytes_per_h'])} vs first {per_h(d['first_third_bytes_per_h'])}: "
              f"{d['last_over_first']}x (bound {DB_ACCEL:g}x) {d['verdict']}")
    else:
        print(f"          linearity {d['verdict']}")
    k = res["churn_factor"]
    print(f"\nbounds: RSS max({RSS_MIB_H:g} MiB/h, {RSS_PCT_H:g} %/h of mean)" + (f" x {k:g} (compression)" if k != 1 else "") +
          f" + fill rate of a filling cache, if steady; fds, threads: fitted rise <= {COUNT_RISE:g}; "
          f"CPU per interval: rise <= max({CPU_REL:.0%} of mean, {CPU_ABS_MS_S:g} ms/s) or < {SIGNIFICANT:g} s.e.; "
          f"database last/first third <= {DB_ACCEL:g}x")
    if res["growth_note"]:
        print(res["growth_note"])


def plot(res, instances, path):
    """RSS, fds and threads of every instance over time; skipped with a note without matplotlib."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log("matplotlib is not installed: no plot (the samples are in endurance.json)")
        return None
    fig, axes = plt.subplots(3, 1, figsize=(11, 9), sharex=True)
    colours, labelled = {}, set()
    for inst in instances.values():
        name = inst["service"]
        colour = colours.setdefault(name, f"C{len(colours) % 10}")
        ts = [s["t"] / 60 for s in inst["samples"]]
        for ax, key, scale in zip(axes, ("rss_kb", "fds", "threads"), (1 / 1024, 1, 1)):
            ax.plot(ts, [s[key] * scale for s in inst["samples"]], color=colour,
                    label=name if name not in labelled else None, linewidth=1)
        labelled.add(name)
    for ax, label in zip(axes, ("RSS [MiB]", "open fds", "threads")):
        ax.set_ylabel(label)
        ax.axvline(res["warmup_s"] / 60, color="grey", linestyle="--", linewidth=0.8)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8, ncol=4)
    axes[-1].set_xlabel("minutes since the start of the run (dashed: end of the warm-up)")
    fig.suptitle(f"endurance: {res['minutes']:g} min, {res['actions_done']['swap']} swaps, "
                 f"{res['actions_done']['kill']} kills, {res['actions_done']['step']} steps")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return str(path)


# --- main ----------------------------------------------------------------------------------------

def parse_args():
    here = Path(__file__).resolve().parent
    ap = argparse.ArgumentParser(description=__doc__.split("\nUsage:")[0], epilog=HELP_BOUNDS,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=str(here.parent / "build"), help="the build tree (its bin/ is used)")
    ap.add_argument("--minutes", type=float, default=60.0,
                    help="length of the run after start-up, warm-up included [wall min]; allowed [1, 1440]; "
                         "below 60 the schedule is compressed in proportion (floors: swap 10 s, kill 20 s, step 10 s)")
    ap.add_argument("--out", default=str(here.parent / "out" / "endurance"),
                    help="results and logs go to OUT/<date-time>/")
    ap.add_argument("--domain", type=int, default=None,
                    help="the run's own DDS domain: one no other participant on this host uses (default: "
                         "from the pid, the next free one); allowed [0, 232]")
    ap.add_argument("--interval", type=float, default=10.0, help="sampling period [s]; allowed [1, 60]")
    ap.add_argument("--hmi-listen", default="127.0.0.1:0", help="where cstr-hmi serves (port 0: any free one)")
    args = ap.parse_args()
    for opt, value, lo, hi in (("--minutes", args.minutes, 1, 1440), ("--domain", args.domain, 0, 232),
                               ("--interval", args.interval, 1, 60)):
        if value is not None and not lo <= value <= hi:
            ap.error(f"{opt} = {value:g} is out of range; allowed: [{lo}, {hi}]")
    busy = domains_in_use()
    if args.domain is None:
        args.domain = free_domain(150 + os.getpid() % 80, busy)
    elif args.domain in busy:
        ap.error(f"--domain = {args.domain} is in use on this host (UDP port {discovery_port(args.domain)} is bound); "
                 f"allowed: a free domain in [0, 232], e.g. {free_domain(args.domain, busy)}")
    for exe in ("cstr-plant", "cstr-controller", "cstr-supervisor", "cstr-historian", "cstr-hmi", "cstrctl"):
        if not os.access(Path(args.build) / "bin" / exe, os.X_OK):
            ap.error(f"--build = {args.build}: bin/{exe} is not built there")
    return args


def discovery_port(domain):
    """The UDP port every participant of `domain` binds for discovery (RTPS: 7400 + 250 d)."""
    return 7400 + 250 * domain


def domains_in_use():
    """The DDS domains some participant on this host is in: their discovery ports are bound."""
    ports = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        with contextlib.suppress(OSError):
            ports |= {int(line.split()[1].rsplit(":", 1)[1], 16) for line in Path(table).read_text().splitlines()[1:]}
    return {d for d in range(233) if discovery_port(d) in ports}


def free_domain(first, busy):
    """`first`, or the next domain after it (in [150, 229], then anywhere) that nobody uses: two
    runs on one domain would command each other's plant."""
    for d in [first] + list(range(first + 1, 230)) + list(range(150, first)) + list(range(233)):
        if d not in busy:
            return d
    raise SystemExit("endurance: every DDS domain is in use on this host")


def stop_services(svc, lock):
    """Every service by its pid, reaped: the HMI and the supervisor first, the plant, the
    controllers, the historian last (it records the others to the end). Their exit codes, and
    the names of those that had exited before they were stopped."""
    order = ["hmi", "supervisor", "plant", *ROTATION, "historian"]
    codes, early = {}, set()
    with lock:
        for name in sorted(svc.procs, key=lambda n: order.index(n) if n in order else -1):
            t = time.monotonic()
            if svc.procs[name][0].poll() is not None:
                early.add(name)
            codes[name] = svc.stop(name)
            if time.monotonic() - t > 3.0:
                log(f"{name} took {time.monotonic() - t:.1f} s to stop")
    return codes, early


def historian_summary(out):
    """The historian's own summary line at exit (samples, gaps, lost), or {} (scripts/load_soak.py)."""
    path = out / "historian.log"
    for line in reversed(path.read_text(errors="replace").splitlines() if path.exists() else []):
        if line.startswith("{") and '"lost"' in line:
            return json.loads(line)
    return {}


def on_sigterm(*_):
    raise KeyboardInterrupt


def main():
    args = parse_args()
    # SIGTERM (a CI timeout) unwinds like Ctrl-C, so that every child is stopped and reaped.
    signal.signal(signal.SIGTERM, on_sigterm)
    bin_dir = str(Path(args.build).resolve() / "bin")
    out = Path(args.out).resolve() / datetime.now().strftime("%Y%m%dT%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    db = out / "historian.db"
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    periods, acts = schedule(args.minutes)
    duration = args.minutes * 60.0
    warmup = max(WARMUP_FRACTION * duration, WARMUP_MIN_S)
    log(f"DDS domain {args.domain}, {args.minutes:g} min, logs and results in {out}")
    log(f"schedule: a swap every {periods['swap']:.0f} s, a kill -9 every {periods['kill']:.0f} s, a step every "
        f"{periods['step']:.0f} s ({len(acts)} actions); sampling every {args.interval:g} s; warm-up {warmup:.0f} s")

    svc, lock = demo.Services(bin_dir, str(out), args.domain), threading.Lock()
    stream = sampler = scenario = None
    fatal, interrupted, codes, early, prefill = None, False, {}, set(), None
    run_end_wall = None
    t0 = time.monotonic()
    try:
        demo.start_loop(svc, str(db))
        hmi = demo.start_hmi(svc, SimpleNamespace(hmi_listen=args.hmi_listen), str(out), bin_dir)
        stream = LiveStream(hmi)
        stream.start()
        stream.opened.wait(30)
        if stream.error or not stream.opened.is_set():
            raise Failure(f"the HMI's live stream did not open: {stream.error or 'no answer in 30 s'}")
        log(f"HMI live stream open: GET {hmi.url.rstrip('/')}{stream.path}")
        prefill = fill_event_lists(svc, hmi)
        t0 = time.monotonic()
        sampler = Sampler(svc, lock, db, hmi, args.interval, t0)
        sampler.start()
        scenario = Scenario(svc, lock, sampler, stream, t0)
        scenario.run(acts, duration)
        run_end_wall = time.time()
        log("run done")
    except KeyboardInterrupt:
        interrupted = True
        log("interrupted: stopping every service")
    except (demo.DemoFailure, RuntimeError, subprocess.TimeoutExpired, OSError) as e:
        fatal = str(e)
        log(f"FAILED: {e}")
    finally:
        if stream:
            stream.close()
        if sampler:
            sampler.stop()
        codes, early = stop_services(svc, lock)
        log("all services stopped")
    if interrupted:
        return 130
    return report(args, bin_dir, out, db, periods, warmup, duration, t0, sampler, scenario, stream, fatal, codes,
                  early, prefill, run_end_wall)


def recorded_until(db):
    """The wall time [s] of the newest measurement in the record, or None."""
    with contextlib.suppress(sqlite3.Error):
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5.0)) as c:
            newest = c.execute("SELECT max(src_ns) FROM measurement").fetchone()[0]
            return newest / 1e9 if newest else None
    return None


def report(args, bin_dir, out, db, periods, warmup, duration, t0, sampler, scenario, stream, fatal, codes, early,
           prefill, run_end_wall=None):
    """The analysis, endurance.json, the plot and the summary; 0 when every check passed, else 1."""
    failures = [f"the run stopped: {fatal}"] if fatal else []
    summary = historian_summary(out)
    r = subprocess.run([os.path.join(bin_dir, "cstr-historian"), "verify", "--db", str(db)],
                       capture_output=True, text=True) if db.exists() else None
    verify = "verified" if r and r.returncode == 0 else \
        f"NOT verified ({r.returncode if r else 'no database'}: {(r.stderr or r.stdout).strip()[-300:] if r else ''})"
    actions = scenario.actions if scenario else []
    done = {k: sum(1 for a in actions if a["kind"] == k and a["ok"]) for k in ("swap", "failover", "restart", "step")}
    done["kill"] = sum(1 for a in actions if a["kind"] == "failover")
    instances = sampler.instances if sampler else {}
    run_s = time.monotonic() - t0
    res = {"minutes": args.minutes, "domain": args.domain, "interval_s": args.interval, "warmup_s": warmup,
           "periods_s": periods, "churn_factor": churn_factor(periods), "prefill_swaps": prefill, "run_s": round(run_s, 1), "actions": actions, "actions_done": done,
           "actions_failed": sum(1 for a in actions if not a["ok"]),
           "stream": stream.stats() if stream else {}, "historian_summary": summary, "verify": verify,
           "exit_codes": codes, "exited_before_stop": sorted(early), "instances": {}, "skipped_instances": []}
    final = sum(f.stat().st_size for f in out.glob(db.name + "*") if not f.name.endswith("-shm"))
    res["db"] = analyse_db(sampler.db_series if sampler else [], warmup, final, summary, args.interval)
    res["caches"] = caches(sampler, stream, res["db"], warmup) if sampler else {}
    for key, inst in instances.items():
        a = analyse_instance(inst, warmup, args.interval, res["caches"].get(inst["service"]), res["churn_factor"])
        if a["window_s"] >= MIN_COUNT_S - args.interval:
            res["instances"][key] = a
        else:
            res["skipped_instances"].append(key)
    window = duration - warmup
    res["growth_note"] = "" if window >= MIN_GROWTH_S or fatal else (
        f"growth checks not made: the run's window after the warm-up is {max(window, 0):.0f} s, < {MIN_GROWTH_S:.0f} s "
        f"(--minutes 5 or more gives one); swaps, failovers, the stream and the record were checked")

    # The verdict: growth first, then the events the run must have.
    failures += failures_of(res) + run_failures(res, stream, fatal, scenario is not None)
    # A recorder that stops receiving loses no sequence number it saw: "0 lost" and a chain that
    # verifies say nothing of a record that ends early. The newest measurement must be the run's.
    newest = recorded_until(db) if db.exists() else None
    res["recorded_until_s_before_end"] = round(run_end_wall - newest, 1) if newest and run_end_wall else None
    if run_end_wall and not fatal and (newest is None or run_end_wall - newest > RECORD_END_SLACK_S):
        failures.append("the record ends " + ("before any measurement" if newest is None else
                        f"{run_end_wall - newest:.1f} s before the run did") +
                        f" (allowed: {RECORD_END_SLACK_S:g} s): the historian stopped recording measurements" +
                        (f"; its threads then: {'; '.join(sampler.stuck_threads)}" if sampler and
                         sampler.stuck_threads else ""))
    res["failures"] = failures
    res["passed"] = not failures
    res["samples"] = {"instances": instances, "db": sampler.db_series if sampler else [],
                      "supervisor_events_seen_by_hmi": sampler.events if sampler else [],
                      "loadavg": sampler.loadavg if sampler else []}
    (out / "endurance.json").write_text(json.dumps(res, indent=1))
    png = plot(res, instances, out / "endurance.png") if instances else None
    print_report(res)
    print(f"\nresults: {out / 'endurance.json'}" + (f"\nplot:    {png}" if png else ""))
    if failures:
        print(f"\nendurance: FAILED ({len(failures)}):", file=sys.stderr)
        for f in failures:
            print(f"  - {f}", file=sys.stderr)
        return 1
    print("\nendurance: passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
