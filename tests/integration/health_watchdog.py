#!/usr/bin/env python3
"""Health of a service whose loop thread stops (docs/operations.md, "Health"), with a fake systemd.

The test binds an AF_UNIX datagram socket, as systemd's notify socket, and starts a controller
with NOTIFY_SOCKET and WATCHDOG_USEC set and --health-file. It must say READY=1, then WATCHDOG=1
about twice per watchdog period and keep the health file fresh. After kill -STOP (the loop
thread, and every other, stopped) no ping may come for a whole watchdog period, which is what
makes systemd restart it, and the health file goes stale as a container health check sees it.
After SIGCONT the pings come back; SIGTERM ends it with STOPPING=1. Run by ctest as
integration.health_watchdog; the controller is killed by its pid and reaped, also on failure.
"""
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from checks import check, finish, stop

BIN = Path(sys.argv[1])
DOMAIN = str(20 + (os.getpid() * 11) % 200)
WATCHDOG_S = 1.0          # WATCHDOG_USEC given to the controller
HEALTH_MAX_AGE_S = 3.0    # the compose file's health check: older than this is unhealthy


def receive(sock, until):
    """Datagrams until the monotonic time `until`, each as (arrival time, text)."""
    got = []
    while True:
        left = until - time.monotonic()
        if left <= 0:
            return got
        sock.settimeout(left)
        try:
            data = sock.recv(4096)
        except socket.timeout:
            return got
        got.append((time.monotonic(), data.decode()))


def wait_state(pid, letter, timeout=5.0):
    """Waits until /proc says the process is in state `letter` (T = stopped)."""
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        if fields[0] == letter:
            return True
        time.sleep(0.01)
    return False


def health_age(path):
    return time.time() - path.stat().st_mtime


def main():
    if shutil.which("fastdds"):
        subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    with tempfile.TemporaryDirectory() as tmp:
        sock_path = Path(tmp) / "notify.sock"
        health = Path(tmp) / "health"
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        sock.bind(str(sock_path))
        env = dict(os.environ, NOTIFY_SOCKET=str(sock_path), WATCHDOG_USEC=str(int(WATCHDOG_S * 1e6)))
        env.pop("WATCHDOG_PID", None)
        log = open(Path(tmp) / "controller.log", "w")
        p = subprocess.Popen([str(BIN / "cstr-controller"), "--id", "pid", "--algorithm", "pid", "--domain", DOMAIN,
                              "--health-file", str(health)], env=env, stdout=subprocess.DEVNULL, stderr=log)
        try:
            got = []
            # READY=1 first (the loop thread's first pass), within the start-up time.
            until = time.monotonic() + 30
            ready_at = None
            while ready_at is None and time.monotonic() < until:
                for t, text in receive(sock, min(until, time.monotonic() + 0.5)):
                    got.append((t, text))
                    if "READY=1" in text.split("\n"):
                        ready_at = t
                        break
            check("READY=1 received", ready_at is not None, got)
            if ready_at is None:
                return 1

            # Running: WATCHDOG=1 every half period or so, and a fresh health file.
            pings = [t for t, text in receive(sock, time.monotonic() + 3.0) if "WATCHDOG=1" in text.split("\n")]
            gaps = [b - a for a, b in zip(pings, pings[1:])]
            print(f"      {len(pings)} pings in 3 s, gaps {min(gaps, default=0):.3f}..{max(gaps, default=0):.3f} s")
            check("WATCHDOG=1 about twice per watchdog period", len(pings) >= 4 and max(gaps) < WATCHDOG_S,
                  f"{len(pings)} pings in 3 s, gaps {gaps}")
            check("health file fresh while running", health.exists() and health_age(health) < 1.5,
                  f"age {health_age(health) if health.exists() else 'missing'}")
            stamp = float(health.read_text().split()[0])
            check("health file holds the wall time", abs(stamp - time.time()) < 2.0, health.read_text())

            # Stopped: no ping for a whole watchdog period (systemd would restart it), file stale.
            os.kill(p.pid, signal.SIGSTOP)
            stopped = wait_state(p.pid, "T")
            check("controller stopped (state T)", stopped)
            stopped_at = time.monotonic()
            receive(sock, time.monotonic() + 0.05)  # what was sent before the stop took effect
            late = [(t - stopped_at, text) for t, text in receive(sock, stopped_at + 1.5 * WATCHDOG_S)]
            check("no WATCHDOG=1 for 1.5 watchdog periods after kill -STOP", not late, late)
            time.sleep(max(0.0, HEALTH_MAX_AGE_S + 0.5 - (time.monotonic() - stopped_at)))
            age = health_age(health)
            print(f"      health file {age:.2f} s old, {time.monotonic() - stopped_at:.2f} s after kill -STOP")
            check(f"health file stale (older than {HEALTH_MAX_AGE_S} s) after kill -STOP", age > HEALTH_MAX_AGE_S,
                  f"age {age:.2f} s")

            # Resumed: pings again, a fresh file; SIGTERM: STOPPING=1 and exit 0.
            os.kill(p.pid, signal.SIGCONT)
            back = [t for t, text in receive(sock, time.monotonic() + 2.0) if "WATCHDOG=1" in text.split("\n")]
            check("WATCHDOG=1 again after SIGCONT", len(back) >= 2, back)
            check("health file fresh again after SIGCONT", health_age(health) < 1.5, f"age {health_age(health):.2f}")
            p.send_signal(signal.SIGTERM)
            rc = p.wait(timeout=15)
            tail = [text for _, text in receive(sock, time.monotonic() + 0.5)]
            check("exit 0 after SIGTERM", rc == 0, f"exit {rc}: {(Path(tmp) / 'controller.log').read_text()}")
            check("STOPPING=1 at shutdown", any("STOPPING=1" in t for t in tail), tail)
        finally:
            stop([p])
            sock.close()
            log.close()
    return finish()


if __name__ == "__main__":
    sys.exit(main())
