#!/usr/bin/env python3
"""cstr-hmi under load: its CPU and memory with 0, 1 and 20 clients watching a loop live at
100 Hz, and the latency from a measurement's publication to its arrival at a live client,
beside the same measurement's arrival at a bare DDS reader in the same run.

The plant publishes at 100 Hz (its default). The bare DDS reader is `cstr-historian record`: it
stamps every sample with its reception time at the reader (recv_ns), and the plant stamps its
publication (wall_ns). The live clients are raw sockets, all read by one selector thread. Each
parses the server-sent events of /api/v1/loops/R1/live and stamps each sample's arrival. All
clocks are this host's CLOCK_REALTIME.

Usage: scripts/bench_hmi.py [--build DIR] [--seconds S] [--clients 0,1,20]
Prints one table and, with --json FILE, writes the figures. Nothing here is a test: no threshold.
"""
import argparse
import hashlib
import json
import os
import re
import secrets
import selectors
import signal
import socket
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def start(procs, bin_dir, domain, tmp, exe, *args):
    log = open(tmp / f"{exe}-{len(procs)}.log", "w")
    p = subprocess.Popen([str(bin_dir / exe), "--domain", domain, *args], stdout=log, stderr=subprocess.STDOUT)
    procs.append((p, log))
    return p, tmp / f"{exe}-{len(procs) - 1}.log"


def cpu_seconds(pid):
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mb(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return 0.0


def pct(values, q):
    if not values:
        return float("nan")
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100.0 * (len(s) - 1))))]


def watch(port, token, n, seconds, hmi_pid):
    """n live clients for `seconds`: {seq: [arrival_ns, ...]}, CPU share and peak RSS of cstr-hmi."""
    sel = selectors.DefaultSelector()
    socks = []
    for _ in range(n):
        s = socket.create_connection(("127.0.0.1", port))
        s.sendall(f"GET /api/v1/loops/R1/live HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                  f"Authorization: Bearer {token}\r\n\r\n".encode())
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, {"buf": b"", "head": True})
        socks.append(s)
    arrivals = {}
    cpu0, t0 = cpu_seconds(hmi_pid), time.monotonic()
    peak = rss_mb(hmi_pid)
    next_rss = t0 + 0.5
    while time.monotonic() - t0 < seconds:
        for key, _ in sel.select(timeout=0.1):
            now = time.time_ns()
            st = key.data
            try:
                chunk = key.fileobj.recv(1 << 16)
            except BlockingIOError:
                continue
            if not chunk:
                sel.unregister(key.fileobj)
                continue
            st["buf"] += chunk
            if st["head"]:
                if b"\r\n\r\n" not in st["buf"]:
                    continue
                st["buf"] = st["buf"].split(b"\r\n\r\n", 1)[1]
                st["head"] = False
            while b"\n\n" in st["buf"]:
                event, st["buf"] = st["buf"].split(b"\n\n", 1)
                if event.startswith(b"data: "):
                    for seq in json.loads(event[6:])["seq"]:
                        arrivals.setdefault(seq, []).append(now)
        if time.monotonic() >= next_rss:
            peak = max(peak, rss_mb(hmi_pid))
            next_rss += 0.5
    if n == 0:
        time.sleep(max(0.0, seconds - (time.monotonic() - t0)))
    cpu = (cpu_seconds(hmi_pid) - cpu0) / (time.monotonic() - t0)
    for s in socks:
        s.close()
    return arrivals, cpu, peak


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default=str(HERE.parent / "build"))
    ap.add_argument("--seconds", type=float, default=20.0, help="wall seconds per client count")
    ap.add_argument("--clients", default="0,1,20")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    bin_dir = Path(args.build).resolve() / "bin"
    counts = [int(c) for c in args.clients.split(",")]
    domain = str(20 + os.getpid() % 200)
    tmp = Path(tempfile.mkdtemp(prefix="bench-hmi-"))
    token = secrets.token_urlsafe(18)
    (tmp / "users").write_text(f"bench viewer {hashlib.sha256(token.encode()).hexdigest()}\n")
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    procs = []
    results = []
    try:
        db = tmp / "baseline.db"
        total = args.seconds * len(counts) + 30
        start(procs, bin_dir, domain, tmp, "cstr-plant", "--log-level", "warn")
        start(procs, bin_dir, domain, tmp, "cstr-controller", "--id", "pid", "--algorithm", "pid", "--log-level", "warn")
        start(procs, bin_dir, domain, tmp, "cstr-supervisor", "--initial-controller", "pid", "--log-level", "warn")
        historian, _ = start(procs, bin_dir, domain, tmp, "cstr-historian", "record", "--db", str(db),
                             "--seconds", str(total), "--log-level", "warn")
        hmi, hmi_log = start(procs, bin_dir, domain, tmp, "cstr-hmi", "--listen", "127.0.0.1:0", "--users",
                             str(tmp / "users"), "--log-level", "warn")
        port = None
        deadline = time.monotonic() + 30
        while port is None and time.monotonic() < deadline:
            m = re.search(r"serving http://127\.0\.0\.1:(\d+)/", hmi_log.read_text())
            port = int(m.group(1)) if m else None
            time.sleep(0.1)
        if port is None:
            sys.exit("bench_hmi: cstr-hmi did not start: " + hmi_log.read_text())
        # Discovery and start-up, before anything is measured: cstr-hmi's CPU stays high for its
        # first ~20 s (idle rows of 10 s in a row measured 18.9 %, then 4.3 % and 4.4 %).
        time.sleep(20.0)
        for n in counts:
            arrivals, cpu, peak = watch(port, token, n, args.seconds, hmi.pid)
            results.append({"clients": n, "arrivals": arrivals, "cpu": cpu, "rss_mb": peak})
            print(f"  {n} client(s): {len(arrivals)} samples seen, cstr-hmi CPU {cpu * 100:.1f} %", flush=True)
        historian.send_signal(signal.SIGTERM)
        historian.wait(timeout=20)
    finally:
        for p, log in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p, log in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            log.close()

    rows = sqlite3.connect(db).execute("SELECT seq, wall_ns, recv_ns FROM measurement").fetchall()
    published = {seq: wall for seq, wall, _ in rows}
    dds_latency = {seq: (recv - wall) / 1e6 for seq, wall, recv in rows}
    out = []
    print(f"\ncstr-hmi, plant at 100 Hz, {args.seconds:g} s per row (host: {os.cpu_count()} CPUs, "
          f"load {os.getloadavg()[0]:.1f})")
    print(f"{'clients':>7s} {'CPU %':>6s} {'RSS MB':>7s} {'samples':>8s} {'live p50 ms':>11s} {'live p99 ms':>11s} "
          f"{'DDS p50 ms':>10s} {'DDS p99 ms':>10s} {'p50 ratio':>9s} {'p99 ratio':>9s}")
    for r in results:
        live = [(t - published[seq]) / 1e6 for seq, ts in r["arrivals"].items() if seq in published for t in ts]
        dds = [dds_latency[seq] for seq in r["arrivals"] if seq in dds_latency]
        row = {"clients": r["clients"], "cpu_pct": round(r["cpu"] * 100, 2), "rss_mb": round(r["rss_mb"], 1),
               "samples": len(r["arrivals"]), "deliveries": len(live),
               "live_p50_ms": pct(live, 50), "live_p99_ms": pct(live, 99),
               "dds_p50_ms": pct(dds, 50), "dds_p99_ms": pct(dds, 99)}
        row["p50_ratio"] = row["live_p50_ms"] / row["dds_p50_ms"] if dds and live else float("nan")
        row["p99_ratio"] = row["live_p99_ms"] / row["dds_p99_ms"] if dds and live else float("nan")
        out.append(row)
        f = lambda v: "-" if v != v else f"{v:.2f}"  # noqa: E731
        print(f"{row['clients']:>7d} {row['cpu_pct']:>6.1f} {row['rss_mb']:>7.1f} {row['samples']:>8d} "
              f"{f(row['live_p50_ms']):>11s} {f(row['live_p99_ms']):>11s} {f(row['dds_p50_ms']):>10s} "
              f"{f(row['dds_p99_ms']):>10s} {f(row['p50_ratio']):>9s} {f(row['p99_ratio']):>9s}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    print(f"\nlogs and the baseline record in {tmp}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
