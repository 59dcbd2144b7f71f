#!/usr/bin/env python3
"""The loop through the virtual PLC (ctest integration.field_io_loop; docs/field_io.md).

cstr-vplc serves the reactor on a free loopback port; cstr-plant --io modbus polls it; pid and the
supervisor run on a private DDS domain derived from this test's pid. The test

1. waits until pid controls the reactor through the device and takes it to a new setpoint;
2. kills the vPLC with kill -9 by its pid: the plant must raise one named outage event and
   failsafe.enter, and publish no measurement while the device is gone (no command computed from
   bad data);
3. restarts the vPLC on the same port: the plant must raise io.reconnected within its backoff cap,
   failsafe.exit, and the loop must hold the setpoint again.

Every process is killed by its pid and reaped, also on failure; waits are on conditions with
deadlines. Exit 0 on success, 1 with the reason.

Usage: field_io_loop.py BIN_DIR SOURCE_DIR
"""
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from historian_disk_full import Fail, Run, wait_for  # noqa: E402

SETPOINT = 1.0  # mol/L, reachable (steady state 1.117)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def map_on_port(source, name, work, port):
    """A copy of deploy/config/NAME in `work` with its device on `port`; its path."""
    path = work / "map.toml"
    path.write_text(re.sub(r"(?m)^port = \d+", f"port = {port}", (source / "deploy/config" / name).read_text()))
    return path


def start_vplc(run, map_file, port, *args):
    """Starts cstr-vplc with `args` (its log appended to, across restarts) and returns once it listens."""
    run.vplc_starts = getattr(run, "vplc_starts", 0) + 1
    log = open(run.work / "vplc.log", "a")
    run.procs["vplc"] = subprocess.Popen([str(run.bin / "cstr-vplc"), "--io-config", str(map_file), "--listen",
                                          f"127.0.0.1:{port}", *args], stdout=log, stderr=subprocess.STDOUT)
    wait_for("cstr-vplc listens", lambda: run.log("vplc").count("listening on") >= run.vplc_starts, 10)


def stop_loop(run):
    """Stops the supervisor and pid, then the plant, which must exit 0."""
    for name in ("supervisor", "pid"):
        run.stop(name)
    rc = run.stop("plant")
    if rc != 0:
        raise Fail(f"the plant exited {rc}:\n{run.log('plant')[-2000:]}")


def report_failure(run, test, e):
    """The reason and the tail of every service's log; the exit code of a failed test."""
    print(f"{test}: FAIL: {e}")
    for name in ("vplc", "plant", "pid", "supervisor"):
        if (run.work / f"{name}.log").exists():
            print(f"--- {name}.log (tail)\n{run.log(name)[-1500:]}")
    return 1


def status(run):
    r = subprocess.run([str(run.bin / "cstrctl"), "--domain", run.domain, "status", "--json", "--timeout", "3"],
                       capture_output=True, text=True, timeout=30)
    if r.returncode != 0:
        return None
    try:
        return json.loads(r.stdout)
    except json.JSONDecodeError:
        return None


def holds_setpoint(run):
    s = status(run)
    if not s:
        return False
    m = s.get("body", {}).get("plant", {})
    return m.get("mode") == "normal" and abs(m.get("c_b", 0.0) - SETPOINT) < 0.01


def main():
    bin_dir, source = Path(sys.argv[1]), Path(sys.argv[2])
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    with tempfile.TemporaryDirectory(prefix="field_io_loop-") as tmp:
        work = Path(tmp)
        run = Run(bin_dir, work)
        run.domain = str(20 + os.getpid() % 200)
        port = free_port()
        map_file = map_on_port(source, "field-io-vplc.toml", work, port)
        try:
            start_vplc(run, map_file, port)
            run.start("plant", "cstr-plant", "--io", "modbus", "--io-config", str(map_file), "--stats-out",
                      str(work / "plant.json"))
            run.start("pid", "cstr-controller", "--id", "pid", "--algorithm", "pid", "--priority", "10")
            run.start("supervisor", "cstr-supervisor", "--initial-controller", "pid")
            wait_for("the plant declares its source", lambda: f"source modbus 127.0.0.1:{port}" in run.log("plant"), 20)
            wait_for("pid takes the reactor to the setpoint through the vPLC",
                     lambda: subprocess.run([str(bin_dir / "cstrctl"), "--domain", run.domain, "setpoint",
                                             str(SETPOINT)], capture_output=True, timeout=30).returncode == 0, 60)
            wait_for(f"C_B within 0.01 of {SETPOINT} in normal mode", lambda: holds_setpoint(run), 60)

            # The device vanishes.
            p = run.procs.pop("vplc")
            at_kill = len(run.log("plant"))
            at_kill_supervisor = len(run.log("supervisor"))
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
            killed = time.monotonic()
            outage = ("io.disconnected", "io.timeout", "io.bad_response")
            since_kill = lambda: run.log("plant")[at_kill:]  # noqa: E731
            wait_for("the plant names the outage", lambda: any(c in since_kill() for c in outage), 5)
            wait_for("the plant goes fail-safe", lambda: "failsafe.enter" in since_kill(), 5)
            detect_s = time.monotonic() - killed
            wait_for("the supervisor sees the measurements stop (none is published from no data)",
                     lambda: "measurement.silent" in run.log("supervisor")[at_kill_supervisor:], 10)
            if "io.reconnected" in since_kill() or "failsafe.exit" in since_kill():
                raise Fail(f"the plant came back without its device:\n{since_kill()[-3000:]}")

            # It comes back on the same port.
            down_s = time.monotonic() - killed
            at_restart = len(run.log("plant"))
            start_vplc(run, map_file, port)
            back = time.monotonic()
            since_restart = lambda: run.log("plant")[at_restart:]  # noqa: E731
            wait_for("io.reconnected", lambda: "io.reconnected" in since_restart(), 2.0 + 1.0)
            reconnect_s = time.monotonic() - back
            wait_for("failsafe.exit", lambda: "failsafe.exit" in since_restart(), 5)
            wait_for(f"C_B within 0.01 of {SETPOINT} again", lambda: holds_setpoint(run), 60)
            # Timeouts of a live device on a loaded host are faults too, each named: counted, reported.
            spurious = sum(run.log("plant")[:at_kill].count(c) for c in outage)
            stop_loop(run)
            stats = json.loads((work / "plant.json").read_text())
            if not stats.get("failsafe_samples") or stats.get("refused"):
                raise Fail(f"plant stats: {stats}")
            print(f"field_io_loop: outage named and fail-safe within {detect_s:.2f} s of kill -9; device down "
                  f"{down_s:.2f} s; reconnected {reconnect_s:.2f} s after its restart; "
                  f"{stats['failsafe_samples']} fail-safe samples of {stats['samples']}; setpoint held again; "
                  f"{spurious} timeouts or bad answers of the live device before the kill")
            return 0
        except Fail as e:
            return report_failure(run, "field_io_loop", e)
        finally:
            run.stop_all()


if __name__ == "__main__":
    sys.exit(main())
