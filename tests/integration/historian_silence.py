#!/usr/bin/env python3
"""A recorder that stops hearing says so (docs/reliability.md, "A recorder that stopped hearing";
ctest integration.historian_silence).

The loop (plant, pid, supervisor) and cstr-historian run on a private domain. The plant is stopped
(SIGSTOP) for 8 s and continued: the historian must report the silence while it lasts
(historian.silent, first after 5 s, then every 2 s) and its end with its length
(historian.heard_again, 8 s within 1.5 s), record measurements again, and stop cleanly. The supervisor
hears the plant stop too, so its alarm is measurement.silent, not a second one (the unit tests
LoopSupervisor.AHistorian* check that rule). Exit 0 on success, 1 with the reason. Every process is
killed by pid and reaped, also on failure.

Then a stuck taker (the historian's test fault --fault-stall-taker-after: the thread that takes
samples from DDS blocks for good, as a Fast DDS take() that never returns would): the historian
must name it (historian.stuck, with the topic, within 5 to 8 s), and on SIGTERM close its record
(it verifies) and exit 1 within 10 s of the bound, without the DDS teardown that would hang.

Usage: historian_silence.py BIN_DIR
"""
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from historian_disk_full import Fail, Run, measurement_rows, wait_for

STOP_S = 8.0
STALL_AFTER_S = 3.0
# Fast DDS 2.9.1 now and then aborts the historian soon after the stopped plant comes back (the
# assertion below; docs/reliability.md, "An abort inside Fast DDS"). The silence is then run once
# more, saying so; a second abort, or any other failure, fails the test.
FASTDDS_ABORT = "PDP.cpp:1140"


def events(db, code):
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as c:
        return c.execute("SELECT value, severity, text FROM event WHERE code = ? ORDER BY rid", (code,)).fetchall()


def main():
    bin_dir = sys.argv[1]
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    with tempfile.TemporaryDirectory(prefix="cstr-silence-") as tmp:
        work = Path(tmp)
        run = Run(bin_dir, work)
        db = work / "h.db"
        try:
            try:
                silence(run, db)
            except Fail as e:
                if FASTDDS_ABORT not in run.log("historian"):
                    raise
                print(f"historian_silence: the historian aborted inside Fast DDS ({FASTDDS_ABORT}: {e}); "
                      "the silence once more", flush=True)
                if "plant" in run.procs:
                    run.procs["plant"].send_signal(signal.SIGCONT)
                run.stop_all()
                again = work / "again"
                again.mkdir()
                run = Run(bin_dir, again)
                silence(run, again / "h.db")
            stuck(bin_dir, work)
            return 0
        except Fail as e:
            print(f"historian_silence: FAILED: {e}", file=sys.stderr)
            for name in ("historian", "plant"):
                if (run.work / f"{name}.log").exists():
                    print(f"--- {name}.log (tail)\n{run.log(name)[-1500:]}", file=sys.stderr)
            return 1
        finally:
            if "plant" in run.procs:
                run.procs["plant"].send_signal(signal.SIGCONT)
            run.stop_all()


def silence(run, db):
    """The plant stopped for STOP_S under the recording historian."""
    run.start_loop(db)
    plant = run.procs["plant"]
    plant.send_signal(signal.SIGSTOP)
    time.sleep(STOP_S)  # the fault itself lasts this long; what follows waits on conditions
    plant.send_signal(signal.SIGCONT)
    before = measurement_rows(db)
    wait_for("the historian records measurements again", lambda: measurement_rows(db) > before + 200, 30)
    wait_for("historian.heard_again in the record", lambda: events(db, "historian.heard_again"), 10)
    run.stop_loop()
    silent = events(db, "historian.silent")
    ended = events(db, "historian.heard_again")
    if not silent:
        raise Fail(f"no historian.silent event while the plant was stopped for {STOP_S:g} s")
    first = silent[0][0]
    if not 5.0 <= first <= 6.5:
        raise Fail(f"the first historian.silent reports {first:.2f} s of silence: expected 5 to 6.5 s")
    if not 2 <= len(silent) <= 3:
        raise Fail(f"{len(silent)} historian.silent events in a {STOP_S:g} s silence: expected 2 or 3 "
                   f"(at 5 s, then every 2 s): {silent}")
    if len(ended) != 1 or abs(ended[0][0] - STOP_S) > 1.5:
        raise Fail(f"historian.heard_again: {ended}; expected one, reporting {STOP_S:g} s within 1.5 s")
    print(f"historian_silence: silence passed: {len(silent)} historian.silent "
          f"({', '.join(f'{v:.2f} s' for v, _, _ in silent)}, {silent[0][1]}), heard again after {ended[0][0]:.2f} s")


def stuck(bin_dir, work):
    """A taker that never returns: named, and the stop still closes the record."""
    work = work / "stuck"
    work.mkdir()
    run = Run(bin_dir, work)
    db = work / "h.db"
    try:
        run.start_loop(db, "--fault-stall-taker-after", str(STALL_AFTER_S))
        wait_for("historian.stuck in the historian's log", lambda: "historian.stuck" in run.log("historian"), 20)
        line = next(l for l in run.log("historian").splitlines() if "historian.stuck" in l)
        if "cstr/measurement" not in line:
            raise Fail(f"historian.stuck does not name the topic: {line}")
        for name in ("supervisor", "plant", "pid"):
            run.stop(name)
        t0 = time.monotonic()
        rc = run.stop("historian")
        took = time.monotonic() - t0
        if rc != 1 or took > 14.0:
            raise Fail(f"the stuck historian exited {rc} {took:.1f} s after SIGTERM; expected 1 within 14 s")
        v = subprocess.run([str(Path(bin_dir) / "cstr-historian"), "verify", "--db", str(db)], capture_output=True,
                           text=True)
        if v.returncode != 0:
            raise Fail(f"the record of the stuck historian does not verify: {(v.stdout + v.stderr)[-500:]}")
        print(f"historian_silence: stuck passed: named ({line.split('historian.stuck: ', 1)[-1][:120]}), "
              f"exited 1 {took:.1f} s after SIGTERM, record verified")
    finally:
        run.stop_all()


if __name__ == "__main__":
    sys.exit(main())
