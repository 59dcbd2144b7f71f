#!/usr/bin/env python3
"""A full disk under a recording historian (docs/reliability.md, "A full disk"; ctest
integration.historian_disk_full).

The loop (plant, pid, supervisor) runs on a private domain; cstr-historian records into a small
tmpfs this test mounts. Twice the test fills the filesystem from outside, then frees it:

1. for less than the hold bound: nothing may be lost, the rows held in memory are written in order;
2. for longer than the bound (--hold-seconds 3): what overflowed is recorded as an outage gap, and
   only that.

Throughout: the historian raises historian.disk_full and the supervisor stands it as an alarm that
clears afterwards; the historian neither exits nor corrupts the file (the chain verifies); the
plant holds fail-safe no longer than a busy host's scheduling explains (MAX_JITTER_FAILSAFE).
Exit 0 on success, 1 with the reason, 77 where no tmpfs can be mounted (not root). Every process is killed by pid and reaped, the mount removed, also on failure.

With --read-only, the filesystem fails instead: an ext4 image on a loop device, mounted with
errors=remount-ro, is made to report an error (its trigger_fs_error), so that the kernel remounts
it read-only as after an I/O error. The historian must let go of the file, so that the operator
can unmount, check (e2fsck) and mount it again, and then write what it held, in order, with
nothing lost. Skipped (77) where loop devices or the trigger are not available.

Usage: historian_disk_full.py BIN_DIR [--read-only]
"""
import errno
import json
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HOLD_S = 3  # the historian's --hold-seconds in this test
# A historian that held the loop back (a writer blocked on its reader) would hold fail-safe for as
# long as the disk is full: at least 1 s, 100 samples. A busy CI host alone gave 2 samples once (a
# 50 ms scheduling gap); the load tests measure that rate, this test only the disk's effect.
MAX_JITTER_FAILSAFE = 10


class Fail(Exception):
    pass


def wait_for(what, cond, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.1)
    raise Fail(f"{what}: not within {timeout} s")


class Run:
    def __init__(self, bin_dir, work):
        self.bin, self.work = Path(bin_dir), work
        self.domain = str(150 + os.getpid() % 80)
        self.procs = {}

    def start(self, name, exe, *args):
        log = open(self.work / f"{name}.log", "w")
        self.procs[name] = subprocess.Popen([str(self.bin / exe), "--domain", self.domain, *args], stdout=log,
                                            stderr=subprocess.STDOUT)

    def start_loop(self, db, *historian_args):
        """Plant, pid and supervisor, and the historian recording into `db`; returns once it records."""
        self.start("plant", "cstr-plant", "--stats-out", str(self.work / "plant.json"))
        self.start("pid", "cstr-controller", "--id", "pid", "--algorithm", "pid", "--priority", "10")
        self.start("supervisor", "cstr-supervisor", "--initial-controller", "pid")
        self.start("historian", "cstr-historian", "record", "--db", str(db), *historian_args)
        wait_for("the historian records measurements", lambda: measurement_rows(db) > 200, 60)

    def stop_loop(self):
        """The plant's side first, the historian last (it records them to the end); Fail unless
        the historian exits 0."""
        for name in ("supervisor", "plant", "pid"):
            self.stop(name)
        rc = self.stop("historian")
        if rc != 0:
            raise Fail(f"the historian exited with {rc}: {self.log('historian')[-1500:]}")

    def log(self, name):
        return (self.work / f"{name}.log").read_text(errors="replace")

    def alive(self, name):
        return self.procs[name].poll() is None

    def stop(self, name):
        p = self.procs.pop(name)
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return p.returncode

    def stop_all(self):
        for name in list(self.procs):
            p = self.procs.pop(name)
            if p.poll() is None:
                p.kill()
            p.wait()


def fill(path):
    """Writes zeros into `path` until the filesystem refuses (ENOSPC)."""
    with open(path, "wb", buffering=0) as f:
        block = b"\0" * 65536
        try:
            while True:
                f.write(block)
        except OSError as e:
            if e.errno != errno.ENOSPC:
                raise
        try:  # the last partial block
            while True:
                f.write(b"\0" * 512)
        except OSError:
            pass


def holders(mnt):
    """Processes with a file under `mnt` open or mapped, as 'pid name: path' (for the failure message)."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            paths = [os.readlink(f) for f in (proc / "fd").iterdir()]
            paths += [l.split()[-1] for l in (proc / "maps").read_text().splitlines() if str(mnt) in l]
            name = (proc / "comm").read_text().strip()
        except OSError:
            continue
        found += [f"{proc.name} {name}: {p}" for p in sorted(set(paths)) if p.startswith(str(mnt))]
    return "; ".join(found)


def measurement_rows(db):
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as c:
            return c.execute("SELECT count(*) FROM measurement").fetchone()[0]
    except sqlite3.Error:
        return 0


def episode(run, mnt, refused_count, hold_for):
    """Fills the disk, waits for the historian's refusal, holds `hold_for` s, frees the disk and
    waits for the held rows to be written."""
    filler = mnt / "filler"
    fill(filler)
    wait_for("the historian reports the refusal",
             lambda: run.log("historian").count("the disk refuses the record") > refused_count, 20)
    wait_for("the supervisor raises historian.disk_full",
             lambda: run.log("supervisor").count("alarm.raised: historian.disk_full") > refused_count, 20)
    time.sleep(hold_for)
    if not run.alive("historian"):
        raise Fail(f"the historian exited on the full disk (historian.log):\n{run.log('historian')[-2000:]}")
    filler.unlink()
    wait_for("the historian writes the held rows",
             lambda: run.log("historian").count("the disk takes the record again") > refused_count, 20)


def check_record(bin_dir, db, work, want_outage):
    """The chain verifies; every measurement between the first and last recorded is a row or in an
    outage gap (none lost, none twice); the plant held fail-safe no longer than scheduling explains
    (MAX_JITTER_FAILSAFE). Returns a summary line."""
    v = subprocess.run([str(Path(bin_dir) / "cstr-historian"), "verify", "--db", str(db)], capture_output=True,
                       text=True)
    if v.returncode != 0:
        raise Fail(f"verify failed: {v.stdout}{v.stderr}")
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as c:
        rows, first, last = c.execute("SELECT count(*), min(dds_seq), max(dds_seq) FROM measurement").fetchone()
        gaps = dict(c.execute("SELECT kind, sum(count) FROM gap WHERE topic = 'cstr/measurement' AND basis = 'dds' "
                              "GROUP BY kind").fetchall())
    inside = sum(n for kind, n in gaps.items() if kind != "join")  # join: before the first row
    if rows + inside != last - first + 1 or gaps.get("loss", 0) or bool(gaps.get("outage")) != want_outage:
        raise Fail(f"measurements: {rows} rows, seq {first}..{last}, gaps {gaps}")
    stats = json.loads((work / "plant.json").read_text())
    if (stats.get("failsafe_samples") or 0) > MAX_JITTER_FAILSAFE:
        raise Fail(f"the loop was touched: {stats['failsafe_samples']} fail-safe samples "
                   f"(more than the host's scheduling explains: {MAX_JITTER_FAILSAFE})")
    return (f"{rows} measurements recorded, {gaps.get('outage', 0)} in an outage gap, 0 lost; the chain verifies; "
            f"{stats.get('samples')} plant samples, {stats.get('failsafe_samples') or 0} fail-safe")


def read_only(bin_dir, work):
    """The ext4 image remounted read-only by the kernel, then checked and mounted again."""
    mnt, img = work / "mnt", work / "fs.img"
    subprocess.run(["truncate", "-s", "64M", str(img)], check=True)
    if subprocess.run(["mkfs.ext4", "-q", "-F", str(img)], capture_output=True).returncode or subprocess.run(
            ["mount", "-o", "loop,errors=remount-ro", str(img), str(mnt)], capture_output=True).returncode:
        print("historian_disk_full: cannot make or mount an ext4 loop image; skipped")
        return 77
    dev = Path(subprocess.run(["findmnt", "-n", "-o", "SOURCE", str(mnt)], capture_output=True,
                              text=True).stdout.strip()).name
    trigger = Path(f"/sys/fs/ext4/{dev}/trigger_fs_error")
    if not trigger.exists():
        subprocess.run(["umount", str(mnt)], capture_output=True)
        print(f"historian_disk_full: {trigger} is not available; skipped")
        return 77
    run = Run(bin_dir, work)
    db = mnt / "h.db"
    try:
        # FULL: every commit is on disk before the error, so the file the check leaves is the
        # historian's committed record (with NORMAL the filesystem may lose the last commits).
        run.start_loop(db, "--synchronous", "full")
        trigger.write_text("cstr test: simulated I/O error\n")
        wait_for("the historian reports the refusal", lambda: "the disk refuses the record" in run.log("historian"), 20)
        wait_for("the supervisor raises historian.disk_full",
                 lambda: "alarm.raised: historian.disk_full" in run.log("supervisor"), 20)
        # The operator's repair: the historian has let go of the file, so the filesystem unmounts.
        try:
            wait_for("the filesystem unmounts (the historian let go of the file)",
                     lambda: subprocess.run(["umount", str(mnt)], capture_output=True).returncode == 0, 30)
        except Fail as e:
            raise Fail(f"{e}; {subprocess.run(['umount', str(mnt)], capture_output=True, text=True).stderr.strip()}; "
                       f"files under it held by: {holders(mnt) or 'no process'}") from None
        fsck = subprocess.run(["e2fsck", "-f", "-y", str(img)], capture_output=True, text=True)
        if fsck.returncode > 2:
            raise Fail(f"e2fsck exited {fsck.returncode}: {fsck.stdout}{fsck.stderr}")
        subprocess.run(["mount", "-o", "loop,errors=remount-ro", str(img), str(mnt)], check=True)
        wait_for("the historian writes the held rows", lambda: "the disk takes the record again" in run.log("historian"),
                 30)
        run.stop_loop()
        print(f"historian_disk_full: read-only remount survived; {check_record(bin_dir, db, work, False)}")
        return 0
    except Fail as e:
        print(f"historian_disk_full: FAILED (read-only): {e} (logs in {work})")
        return 1
    finally:
        run.stop_all()
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def main():
    bin_dir = sys.argv[1] if len(sys.argv) > 1 else "build/bin"
    if "--read-only" in sys.argv[2:]:
        work = Path(tempfile.mkdtemp(prefix="disk_ro."))
        (work / "mnt").mkdir()
        subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
        return read_only(bin_dir, work)
    work = Path(tempfile.mkdtemp(prefix="disk_full."))
    mnt = work / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mnt)], capture_output=True).returncode:
        print("historian_disk_full: cannot mount a tmpfs (not root?); skipped")
        return 77
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    run = Run(bin_dir, work)
    db = mnt / "h.db"
    try:
        run.start_loop(db, "--hold-seconds", str(HOLD_S), "--json")

        episode(run, mnt, 0, HOLD_S - 2)  # inside the bound: nothing is left out
        if "the hold bound is reached" in run.log("historian"):
            raise Fail("samples were left out inside the hold bound")
        wait_for("the alarm clears", lambda: "alarm.cleared: historian.disk_full" in run.log("supervisor"), 20)
        # The operator acknowledges it (ISA-18.2: until then a new refusal only counts as a repeat).
        subprocess.run([str(run.bin / "cstrctl"), "--domain", run.domain, "--timeout", "10", "ack",
                        "historian.disk_full"], check=True, capture_output=True)
        episode(run, mnt, 1, HOLD_S + 3)  # beyond it: the rest is an outage gap

        run.stop_loop()
        summary = next((json.loads(l) for l in reversed(run.log("historian").splitlines()) if l.startswith("{")), {})
        if summary.get("disk_refusals") != 2 or not summary.get("left_out"):
            raise Fail(f"expected 2 disk refusals and samples left out in the second: {summary}")

        print(f"historian_disk_full: 2 full-disk episodes, the second beyond the {HOLD_S} s bound; "
              f"{check_record(bin_dir, db, work, True)}")
        return 0
    except Fail as e:
        print(f"historian_disk_full: FAILED: {e} (logs in {work})")
        return 1
    finally:
        run.stop_all()
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


if __name__ == "__main__":
    sys.exit(main())
