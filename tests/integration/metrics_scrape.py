#!/usr/bin/env python3
"""--metrics of every long-running service (docs/operations.md, "Metrics"), against real processes.

Starts a plant, two controllers, a supervisor and a historian on a private DDS domain, each with
--metrics on a free loopback port; waits until each answers; lints every /metrics page with
`promtool check metrics`; and checks that the key series exist with values that follow from
what the processes did: samples and commands grow between two scrapes, the controller in charge
is role="active", a live swap is counted once by the supervisor and moves the role, the
historian's rows grow and its size gauge matches the file. Run by ctest as
integration.metrics_scrape with the build's bin/ directory. Every process is killed by its pid
and reaped, also when a check fails.
"""
import contextlib
import os
import re
import select
import shutil
import socket
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

from checks import check, failures, finish, stop

BIN = Path(sys.argv[1])
DOMAIN = str(20 + (os.getpid() * 7) % 200)  # our own domain: parallel tests never meet
SAMPLE = re.compile(r'^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})?\s+(\S+)$')


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def scrape(port, timeout=2.0):
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=timeout) as r:
        return r.read().decode()


def parse(text):
    """{(name, frozenset(labels)): value} of the exposition text."""
    out = {}
    for line in text.splitlines():
        if not line or line.startswith("#"):
            continue
        m = SAMPLE.match(line)
        if not m:
            continue
        labels = frozenset(re.findall(r'(\w+)="([^"]*)"', m.group(2) or ""))
        out[(m.group(1), labels)] = float(m.group(3))
    return out


def value(series, name, **labels):
    return series.get((name, frozenset(labels.items())))


def wait_for(what, predicate, timeout=40.0):
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        try:
            if predicate():
                return True
        except OSError:
            pass
        time.sleep(0.2)
    check(f"waiting for {what}", False, "timed out")
    return False


def lint(name, text):
    r = subprocess.run(["promtool", "check", "metrics"], input=text, capture_output=True, text=True, timeout=30)
    check(f"{name}: promtool check metrics", r.returncode == 0 and not r.stdout.strip() and not r.stderr.strip(),
          f"exit {r.returncode}\n{r.stdout}{r.stderr}")


def cstrctl(*args):
    r = subprocess.run([str(BIN / "cstrctl"), "--domain", DOMAIN, "--timeout", "15", "--json", *args],
                       capture_output=True, text=True, timeout=60)
    return r.returncode, r.stdout + r.stderr


def main():
    if shutil.which("promtool") is None:
        print("promtool not found (Debian package prometheus; scripts/setup.sh installs it)")
        return 1
    if shutil.which("fastdds"):
        subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    procs = {}
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "record.db"
        ports = {n: free_port() for n in ("plant", "pid", "hybrid", "supervisor", "historian")}
        notify = {}  # service -> its fake systemd notify socket
        said = {n: [] for n in ports}  # service -> what it told that socket, line by line
        done = threading.Event()

        def drain():
            # Read as systemd does, all the time: sd_notify blocks a sender whose datagrams nobody
            # takes (net.unix.max_dgram_qlen is 10), which would stall the service's loop.
            while not done.is_set():
                by_socket = {sock: n for n, sock in notify.items()}
                for sock in select.select(list(by_socket), [], [], 0.1)[0]:
                    said[by_socket[sock]] += sock.recv(4096).decode().split("\n")
        reader = threading.Thread(target=drain)
        common = ["--domain", DOMAIN, "--log-level", "warn"]
        cmds = {
            "historian": ["cstr-historian", "record", "--db", str(db), *common],
            "plant": ["cstr-plant", *common],
            "pid": ["cstr-controller", "--id", "pid", "--algorithm", "pid", "--priority", "10", *common],
            "hybrid": ["cstr-controller", "--id", "hybrid", "--algorithm", "hybrid", "--priority", "5", *common],
            "supervisor": ["cstr-supervisor", "--initial-controller", "pid", *common],
        }
        try:
            for n, (exe, *args) in cmds.items():
                # A bare port: the service binds 127.0.0.1 (the scrapes below go there).
                # stderr to a file: a pipe nobody reads would block a service that logs much.
                # Each with its own fake systemd notify socket and health file: every service
                # says READY=1 and pings from its loop (health_watchdog.py stops one and watches).
                notify[n] = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
                notify[n].bind(str(Path(tmp) / f"{n}.notify"))
                env = dict(os.environ, NOTIFY_SOCKET=str(Path(tmp) / f"{n}.notify"), WATCHDOG_USEC="1000000")
                env.pop("WATCHDOG_PID", None)
                with open(Path(tmp) / f"{n}.log", "w") as log:
                    procs[n] = subprocess.Popen([str(BIN / exe), *args, "--metrics", str(ports[n]),
                                                 "--health-file", str(Path(tmp) / f"{n}.health")],
                                                stdout=subprocess.DEVNULL, stderr=log, env=env)
            reader.start()
            # The endpoint answers from the start; the DDS series once the service is set up.
            for n in cmds:
                wait_for(f"{n} to answer /metrics", lambda n=n: "cstr_dds_matched_endpoints" in scrape(ports[n]))
            if failures:
                return 1
            # The loop under control: the plant applies the pid (mode normal), the pid is active.
            wait_for("the plant in normal mode",
                     lambda: value(parse(scrape(ports["plant"])), "cstr_plant_mode", loop="R1", mode="normal") == 1)
            wait_for("the pid active", lambda: value(parse(scrape(ports["pid"])), "cstr_controller_role",
                                                       loop="R1", role="active") == 1)

            first = {n: parse(scrape(ports[n])) for n in cmds}
            t0 = time.monotonic()
            time.sleep(1.5)  # the plant runs at 100 Hz; the scrapes compare what happened meanwhile
            text = {n: scrape(ports[n]) for n in cmds}
            dt = time.monotonic() - t0
            second = {n: parse(t) for n, t in text.items()}
            for n, t in text.items():
                lint(n, t)

            # Every service: the DDS series, with what discovery must have matched by now.
            for n in cmds:
                s = second[n]
                w = value(s, "cstr_dds_matched_endpoints", kind="writer")
                r = value(s, "cstr_dds_matched_endpoints", kind="reader")
                check(f"{n}: cstr_dds_matched_endpoints writer and reader >= 1", w is not None and r is not None
                      and w >= 1 and r >= 1, f"writer {w}, reader {r}")
                for kind in ("offered", "requested"):
                    v = value(s, "cstr_dds_deadline_missed_total", kind=kind)
                    check(f"{n}: cstr_dds_deadline_missed_total{{kind={kind}}} present", v is not None and v >= 0)
                check(f"{n}: cstr_service_info", any(k[0] == "cstr_service_info" and v == 1 for k, v in s.items()))
            # The plant's measurements reach both controllers, the supervisor and the historian.
            w = value(second["plant"], "cstr_dds_matched_endpoints", kind="writer")
            check("plant: its writers matched >= 4 readers", w is not None and w >= 4, f"{w}")

            p0, p1 = first["plant"], second["plant"]
            d = value(p1, "cstr_plant_samples_total", loop="R1") - value(p0, "cstr_plant_samples_total", loop="R1")
            rate = d / dt
            print(f"      plant: {d:.0f} samples in {dt:.2f} s between two scrapes")
            # 100 Hz nominal; a busy shared host loses some ticks, never half of them.
            check("plant: cstr_plant_samples_total grows at ~100/s", 50 <= rate <= 110, f"{rate:.1f}/s")
            check("plant: mode normal, not failsafe or starting",
                  value(p1, "cstr_plant_mode", loop="R1", mode="normal") == 1
                  and value(p1, "cstr_plant_mode", loop="R1", mode="failsafe") == 0
                  and value(p1, "cstr_plant_mode", loop="R1", mode="starting") == 0)
            check("plant: failsafe and late-tick counters present",
                  value(p1, "cstr_plant_failsafe_samples_total", loop="R1") is not None
                  and value(p1, "cstr_plant_late_ticks_total") is not None)

            c0, c1 = first["pid"], second["pid"]
            cmd0 = value(c0, "cstr_controller_commands_total", loop="R1")
            cmd1 = value(c1, "cstr_controller_commands_total", loop="R1")
            check("pid: cstr_controller_commands_total grows with the samples", cmd1 - cmd0 >= 0.5 * d,
                  f"{cmd1 - cmd0} commands for {d} samples")
            n_obs = value(c1, "cstr_controller_compute_duration_seconds_count", loop="R1")
            total = value(c1, "cstr_controller_compute_duration_seconds_sum", loop="R1")
            check("pid: one compute-time observation per command", n_obs is not None and abs(n_obs - cmd1) <= 2,
                  f"{n_obs} observations, {cmd1} commands")
            # A PID step is microseconds; 1 ms on average would mean the timer measures something else.
            check("pid: mean compute time in (0, 1 ms)", n_obs and 0 < total / n_obs < 1e-3, f"{total} s / {n_obs}")
            check("hybrid: standby", value(second["hybrid"], "cstr_controller_role", loop="R1", role="standby") == 1)

            h0, h1 = first["historian"], second["historian"]
            rows = value(h1, "cstr_historian_rows_total") - value(h0, "cstr_historian_rows_total")
            # Each sample is a measurement and a command or two (pid and hybrid both answer).
            check("historian: cstr_historian_rows_total grows at least with the samples", rows >= d, f"{rows} rows")
            commits = value(h1, "cstr_historian_commit_duration_seconds_count")
            check("historian: commit latency histogram observed", commits is not None and commits >= 1, f"{commits}")
            size = value(h1, "cstr_historian_database_size_bytes")
            with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as con:
                pages = con.execute("PRAGMA page_count").fetchone()[0] * con.execute("PRAGMA page_size").fetchone()[0]
            # The gauge is set at each commit (every 200 ms) and read here a moment after the
            # scrape: the record may have grown since by what about a second adds (~100 kB).
            check("historian: database size gauge near the record's size",
                  size and 0 < size <= pages and pages - size <= max(0.2 * pages, 256 * 1024),
                  f"gauge {size}, record {pages} bytes")
            size0 = value(h0, "cstr_historian_database_size_bytes")
            check("historian: database size grows between the scrapes", size0 and size > size0, f"{size0} -> {size}")
            check("historian: gaps counter present", value(h1, "cstr_historian_gaps_total") is not None)

            s1 = second["supervisor"]
            check("supervisor: no swap yet", value(s1, "cstr_supervisor_swaps_total", loop="R1") == 0)
            check("supervisor: failovers and standing alarms present",
                  value(s1, "cstr_supervisor_failovers_total", loop="R1") == 0
                  and value(s1, "cstr_supervisor_standing_alarms", loop="R1") is not None)
            rc, out = cstrctl("swap", "hybrid")
            check("cstrctl swap hybrid", rc == 0, out)
            s2 = parse(scrape(ports["supervisor"]))
            check("supervisor: the swap counted once", value(s2, "cstr_supervisor_swaps_total", loop="R1") == 1,
                  value(s2, "cstr_supervisor_swaps_total", loop="R1"))
            wait_for("hybrid active, pid standby after the swap",
                     lambda: value(parse(scrape(ports["hybrid"])), "cstr_controller_role", loop="R1", role="active") == 1
                     and value(parse(scrape(ports["pid"])), "cstr_controller_role", loop="R1", role="standby") == 1)
            for n, p in procs.items():
                check(f"{n} still running", p.poll() is None, (Path(tmp) / f"{n}.log").read_text())
            for n in notify:
                # READY=1 first, then pings every 0.5 s: the run above lasted several seconds.
                told = said[n]
                check(f"{n}: READY=1, then WATCHDOG=1 pings", told[:1] == ["READY=1"] and told.count("WATCHDOG=1") >= 3,
                      told[:20])
                age = time.time() - (Path(tmp) / f"{n}.health").stat().st_mtime
                check(f"{n}: health file fresh", age < 2.0, f"{age:.2f} s old")
        finally:
            stop(procs.values())
            done.set()
            if reader.is_alive():
                reader.join()
            for sock in notify.values():
                sock.close()
    return finish()


if __name__ == "__main__":
    sys.exit(main())
