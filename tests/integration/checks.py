"""What the Python integration tests share: named checks that go on after a failure, one summary
line and exit code, and stopping the processes a test started, by their pid, reaped."""
import os
import signal
import subprocess

failures = []


def check(name, ok, detail=""):
    print(("ok    " if ok else "FAIL  ") + name + ("" if ok else "\n      " + str(detail)[:3000]), flush=True)
    if not ok:
        failures.append(name)
    return ok


def stop(procs, grace=15):
    """SIGTERM to every process still running (SIGCONT first: it may be stopped), then SIGKILL
    to any that has not ended within `grace` seconds; each is reaped."""
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGCONT)
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def finish():
    """The summary line; the exit code of the test."""
    print(f"{len(failures)} failure(s)" if failures else "all checks passed")
    return 1 if failures else 0
