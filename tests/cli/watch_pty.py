#!/usr/bin/env python3
"""cstrctl watch in a pseudo-terminal, against a real plant, controller and supervisor.

Checks that the view shows the loop (controller in charge, C_B and setpoint, the braille trend),
that it refreshes at 2 Hz or more with new samples, and that Ctrl-C ends it with exit 0 and the
terminal restored. Run by ctest as cli.watch_pty with the build's bin/ directory.
"""
import fcntl
import os
import pty
import re
import select
import shutil
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

BIN = Path(sys.argv[1])
DOMAIN = str(150 + os.getpid() % 80)  # our own domain: parallel tests never meet
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def start(exe, *args):
    return subprocess.Popen([str(BIN / exe), "--domain", DOMAIN, *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def main():
    if shutil.which("fastdds"):
        subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    services = []
    watcher = None
    try:
        services.append(start("cstr-plant", "--log-level", "warn"))
        services.append(start("cstr-controller", "--id", "pid", "--algorithm", "pid", "--priority", "10",
                              "--log-level", "warn"))
        services.append(start("cstr-controller", "--id", "hybrid", "--algorithm", "hybrid", "--priority", "5",
                              "--log-level", "warn"))
        services.append(start("cstr-supervisor", "--initial-controller", "pid", "--log-level", "warn"))

        watcher, fd = pty.fork()
        if watcher == 0:
            os.execv(str(BIN / "cstrctl"), ["cstrctl", "--domain", DOMAIN, "watch", "--rate", "5", "--window", "30"])
        fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))

        raw = b""
        samples = set()
        frames = 0
        first_frame_at = None
        deadline = time.monotonic() + 40
        # Wait until the view shows the pid in charge, then count frames for 3 s.
        while time.monotonic() < deadline:
            r, _, _ = select.select([fd], [], [], 0.2)
            if r:
                try:
                    chunk = os.read(fd, 65536)
                except OSError:
                    break
                raw += chunk
            text = raw.decode("utf-8", "replace")
            screens = text.split("\x1b[H")[1:]
            if first_frame_at is None and any("in charge  pid (epoch" in s for s in screens):
                first_frame_at = (time.monotonic(), len(screens))
            if first_frame_at and time.monotonic() - first_frame_at[0] >= 3.0:
                frames = len(screens) - first_frame_at[1]
                for s in screens[first_frame_at[1]:]:
                    m = re.search(r"at sample (\d+)", ANSI.sub("", s))
                    if m:
                        samples.add(int(m.group(1)))
                break
        text = raw.decode("utf-8", "replace")
        # Whole frames only (each ends by clearing below it): the last read may stop mid-frame.
        screens = [ANSI.sub("", s) for s in text.split("\x1b[H")[1:] if "\x1b[J" in s]
        last = screens[-1] if screens else ""
        problems = []
        if first_frame_at is None:
            problems.append("the view never showed 'in charge  pid'")
        if frames < 2 * 3:
            problems.append(f"{frames} frames in 3 s: fewer than 2 Hz")
        if len(samples) < 2 * 3:
            problems.append(f"the plant's sample number changed only {len(samples)} time(s) on screen")
        if not re.search(r"C_B\s+1\.\d{4} mol/L\s+setpoint 1\.\d{4}", last):
            problems.append("no C_B and setpoint line")
        if "standbys: hybrid standby, alive" not in last:
            problems.append("the standby's health is not shown")
        if "alarms" not in last or not re.search(r"[\u2801-\u28ff]", last):
            problems.append("no alarms line or no braille trend")
        if "C_B and its setpoint [mol/L] over the last 30 s" not in last:
            problems.append("no trend title")

        # Ctrl-C: a clean exit, the cursor shown again and the normal screen back.
        os.kill(watcher, signal.SIGINT)
        end = time.monotonic() + 5
        status = None
        while time.monotonic() < end:
            try:
                r, _, _ = select.select([fd], [], [], 0.1)
                if r:
                    raw += os.read(fd, 65536)
            except OSError:
                pass
            pid, st = os.waitpid(watcher, os.WNOHANG)
            if pid == watcher:
                status = st
                watcher = None
                break
        if status is None:
            problems.append("cstrctl watch did not exit within 5 s of Ctrl-C")
        elif not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0:
            problems.append(f"cstrctl watch ended with status {status}, not exit 0")
        if not raw.endswith(b"\x1b[?25h\x1b[?1049l"):
            problems.append("the terminal was not restored (cursor, normal screen)")
        print(last)
        print(f"{frames} frames in 3 s, {len(samples)} distinct samples shown")
        if problems:
            print("FAILED: " + "; ".join(problems))
            return 1
        print("cstrctl watch: ok")
        return 0
    finally:
        if watcher:
            os.kill(watcher, signal.SIGKILL)
            os.waitpid(watcher, 0)
        for p in services:
            p.send_signal(signal.SIGTERM)
        for p in services:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


if __name__ == "__main__":
    sys.exit(main())
