#!/usr/bin/env python3
"""Does a service's log line wait on the disk under load? (docs/reliability.md, "The load matrix")

The services log through spdlog to stderr, which a deployment redirects to a file: one write()
per line, in the thread that logs, the plant's real-time loop thread included. This writes a
typical event line to a file every 10 ms from a SCHED_FIFO thread (priority 40, the loop's),
first on the host as it is, then beside the load matrix's `mix` (stress-ng --cpu 4 --io 2 --vm 2
--vm-bytes 512M: the --io workers' sync() storm), and prints each write()'s p50, p99 and max and
the loaded/quiet ratios. A write that waited on sync() would show as a max of milliseconds.

  scripts/bench_log_write.py [--seconds 30] [--dir DIR]
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

LINE = (b"2026-12-24T18:15:29.778 warning [cstr-plant] [R1] plant.failsafe: no command for 3 periods; "
        b"holding D = 0.5714 1/min\n")


def measure(path, seconds):
    """write() times [s] of one line every 10 ms for `seconds`, appended to `path`."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    times = []
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            t0 = time.perf_counter()
            os.write(fd, LINE)
            times.append(time.perf_counter() - t0)
            time.sleep(0.01)
    finally:
        os.close(fd)
    return sorted(times)


def summary(times):
    n = len(times)
    return {"n": n, "p50": times[n // 2], "p99": times[min(n - 1, int(n * 0.99))], "max": times[-1]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="per phase (default 30)")
    ap.add_argument("--dir", default=None, help="where the log file goes (default: a new directory under /tmp)")
    a = ap.parse_args()
    if not 1.0 <= a.seconds <= 3600.0:
        ap.error(f"--seconds = {a.seconds} is out of range; allowed: [1, 3600]")
    if not shutil.which("stress-ng"):
        print("bench_log_write: error: stress-ng is missing (scripts/setup.sh installs it)", file=sys.stderr)
        return 2
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(40))
        policy = "SCHED_FIFO 40"
    except PermissionError:
        policy = "SCHED_OTHER (no permission for SCHED_FIFO)"
    work = tempfile.mkdtemp(prefix="cstr-logwrite-", dir=a.dir)
    path = os.path.join(work, "service.log")
    try:
        quiet = summary(measure(path, a.seconds))
        load = subprocess.Popen(["stress-ng", "--cpu", "4", "--io", "2", "--vm", "2", "--vm-bytes", "512M",
                                 "--timeout", f"{int(a.seconds) + 10}s"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                # Not our SCHED_FIFO: the load runs as a host's other work does.
                                preexec_fn=lambda: os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0)))
        try:
            time.sleep(2.0)  # the workers started
            loaded = summary(measure(path, a.seconds))
        finally:
            load.kill()
            load.wait()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"bench_log_write: one line every 10 ms, {policy}, file in {a.dir or tempfile.gettempdir()}")
    for name, s in (("quiet", quiet), ("mix", loaded)):
        print(f"  {name:5s} n={s['n']:5d} p50={s['p50'] * 1e6:7.1f} us  p99={s['p99'] * 1e6:7.1f} us  "
              f"max={s['max'] * 1e3:7.3f} ms")
    print("  mix/quiet: " + ", ".join(f"{k} {loaded[k] / quiet[k]:.2f}x" for k in ("p50", "p99", "max")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
