#!/usr/bin/env python3
"""docs/operations.md, "Securing a plant network", step by step (ctest ops.secure_walkthrough):
every command of that section's code blocks, in order, as written there, with two substitutions:
the domain 42 becomes a private one and the port 8443 a free one, so parallel runs never meet.
A command ending in ' &' is a service: started, tracked by pid, killed and reaped at the end.
Between the steps, the checks an engineer would make: the operator's swap through the HMI is done
and names alice as authenticated, the revoked token is refused, the renewed controller's
certificate differs from the old one and the swap back to it is bumpless.
Usage: secure_walkthrough.py BIN_DIR"""
import json
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from hmi_loop import check, failures  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "operations.md"
SECTION = "## Securing a plant network"


def section_commands():
    """The section's code-block lines, without comments and blanks, continuation lines joined."""
    text = DOC.read_text()
    start = text.index(SECTION)
    end = text.find("\n## ", start + len(SECTION))
    body = text[start:end if end > 0 else len(text)]
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", body, re.S):
        pending = ""
        for line in block.splitlines():
            line = line.split("  # ")[0].rstrip() if not line.lstrip().startswith("#") else ""
            if not line:
                continue
            if line.endswith("\\"):
                pending += line[:-1]
                continue
            commands.append((pending + line).strip())
            pending = ""
    return commands


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Walk:
    def __init__(self, bin_dir):
        self.tmp = Path(tempfile.mkdtemp(prefix="cstr-secure-walk-"))
        # The doc's paths are the repository's: build/bin and scripts, here as links.
        (self.tmp / "build").mkdir()
        (self.tmp / "build" / "bin").symlink_to(Path(bin_dir).resolve())
        (self.tmp / "scripts").symlink_to(REPO / "scripts")
        (self.tmp / "deploy").symlink_to(REPO / "deploy")  # make_certs.sh reads ../deploy/security
        self.domain = str(30 + (os.getpid() * 11) % 160)
        self.port = str(free_port())
        self.services = {}  # the command's --id / executable -> Popen
        self.started = {}  # the same name -> the command line that started it

    def subst(self, cmd):
        return cmd.replace("--domain 42", f"--domain {self.domain}").replace("8443", self.port)

    def run(self, cmd, timeout=120):
        cmd = self.subst(cmd)
        if cmd.endswith(" &"):
            argv = shlex.split(cmd[:-2])
            name = argv[argv.index("--id") + 1] if "--id" in argv else Path(argv[0]).name
            if name in self.services:
                self.stop(name)  # the same line again: the service restarted (the renewal)
            self.started[name] = cmd
            log = open(self.tmp / f"{name}.log", "a")
            self.services[name] = subprocess.Popen(argv, cwd=self.tmp, stdout=log, stderr=subprocess.STDOUT)
            time.sleep(0.3)  # secured participants started apart, as systemd would (demo.py --secure)
            return None
        return subprocess.run(["bash", "-c", cmd], cwd=self.tmp, capture_output=True, text=True, timeout=timeout)

    def stop(self, name):
        p = self.services.pop(name)
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()

    def close(self, ok):
        for name in list(self.services):
            self.stop(name)
        if ok:
            shutil.rmtree(self.tmp, ignore_errors=True)
        else:
            print(f"kept for a look: {self.tmp}")


def until(what, fn, timeout=60, pause=2.0, quiet=False):
    """fn() until it returns something, within timeout seconds; one check either way (none when
    quiet and it fails). Every 2 s, as an engineer would look: each cstrctl run is one more secured
    participant whose handshakes the services must serve."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = fn()
        if got:
            check(what, True)
            return got
        time.sleep(pause)
    if not quiet:
        check(what, False, f"not within {timeout} s")
    return None


def main():
    commands = section_commands()
    check("the section has its steps", len(commands) >= 12, commands)
    w = Walk(sys.argv[1])
    try:
        walk(w, commands)
    finally:
        w.close(not failures)
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


def walk(w, commands):
    """Each command in turn. A few need patience, as they would by hand: the loop's first status
    (every pair of participants authenticates), the first swap through the HMI (cstr-hmi
    authenticates too), the refusal after a revocation (the file is read again each second) and
    the swap to the restarted controller (it authenticates before the supervisor knows it)."""
    status_cmd = None
    restart = None
    for cmd in commands:
        if "cstrctl" in cmd and cmd.endswith("--json status"):
            status_cmd = cmd
            # Up means what an engineer would look for: pid in charge, hybrid alive beside it.
            # When Fast DDS 2.9 loses a key exchange for good, the doc's remedy: restart the
            # service the supervisor does not list (docs/reliability.md), at most twice.
            for attempt in range(3):
                if until("the secured loop comes up: pid active, hybrid alive (cstrctl status)",
                         lambda: ok_run(w, cmd, lambda r: both_alive(r.stdout)), 40, quiet=attempt < 2):
                    break
                if attempt == 2:
                    return
                for name in not_listed(w, cmd):
                    print(f"      the loop is not up after 40 s; {name} is not listed: restart it")
                    w.run(w.started[name])
            continue
        if "curl" in cmd and "/swap" in cmd:
            until("the operator's swap through the HMI is done (curl)",
                  lambda: ok_run(w, cmd, lambda r: '"ok":true' in r.stdout.replace(" ", "")), 60)
            continue
        if "curl" in cmd and "%{http_code}" in cmd:
            until("the revoked token is refused (401)", lambda: ok_run(w, cmd, lambda r: r.stdout.strip() == "401"), 10)
            continue
        if "cstrctl" in cmd and " swap " in cmd:
            # The restarted controller authenticates with the supervisor first (a few seconds).
            # When Fast DDS 2.9 loses that handshake for good, the doc's remedy: restart it again.
            for attempt in range(3):
                if until(f"$ {cmd[:110]} (once the restarted controller is known)", lambda: ok_run(w, cmd), 40,
                         quiet=attempt < 2):
                    break
                print("      the supervisor does not know the restarted pid after 40 s: restart it again")
                w.run(restart)
            continue
        if cmd.endswith(" &") and "--id pid" in cmd:
            restart = cmd
        before = cert_serial(w, "pid") if cmd.endswith("make_certs.sh pki pid") else None
        r = w.run(cmd)
        if r is None:
            continue
        check(f"$ {cmd[:110]}", r.returncode == 0, f"exit {r.returncode}: {r.stdout[-500:]} {r.stderr[-800:]}")
        if before is not None:
            check("the renewed certificate of pid is a new one", cert_serial(w, "pid") != before)
        if "cstrctl" in cmd and " events" in cmd:
            check("the record names alice through cstr-hmi, authenticated",
                  "alice" in r.stdout and "cstr-hmi" in r.stdout and "authenticated" in r.stdout, r.stdout[-1500:])
    if status_cmd:
        body = json.loads(w.run(status_cmd).stdout)["body"]
        check("after the renewal, pid is in charge again", (body.get("active") or {}).get("id") == "pid",
              body.get("active"))


def both_alive(text):
    body = json.loads(text).get("body") or {}
    alive = {c["id"] for c in body.get("controllers", []) if c.get("alive")}
    return (body.get("active") or {}).get("id") == "pid" and {"pid", "hybrid"} <= alive


def not_listed(w, status_cmd):
    """The services a secured status shows unknown: the supervisor itself when cstrctl finds no
    supervisor, else each controller it does not list alive, else pid when another is active."""
    r = w.run(status_cmd)
    if r.returncode != 0:
        return ["cstr-supervisor"]
    body = json.loads(r.stdout).get("body") or {}
    alive = {c["id"] for c in body.get("controllers", []) if c.get("alive")}
    missing = [c for c in ("pid", "hybrid") if c not in alive]
    return missing or ["pid"]


def ok_run(w, cmd, accept=lambda r: True):
    r = w.run(cmd)
    return r if r.returncode == 0 and accept(r) else None


def cert_serial(w, name):
    r = subprocess.run(["openssl", "x509", "-noout", "-serial", "-in", str(w.tmp / "pki" / f"{name}_cert.pem")],
                       capture_output=True, text=True)
    return r.stdout.strip()


if __name__ == "__main__":
    sys.exit(main())
