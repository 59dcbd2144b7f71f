#!/usr/bin/env python3
"""cstr-hmi on a secured loop (ctest hmi.secure_identity): every service with --security and
certificates from scripts/make_certs.sh, cstr-hmi with its own (role hmi: it reads measurements
and replies and writes requests, nothing else). A swap through the HMI's API is applied (checked
over DDS with cstrctl), and the supervisor's events record it as alice through cstr-hmi,
authenticated by its certificate; cstr-hmi itself writes no event. Usage: secure_identity_test.py BIN_DIR"""
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from hmi_loop import Loop, check, failures  # noqa: E402

SOURCE = Path(__file__).resolve().parents[2]


class SecuredLoop(Loop):
    """The test loop with --security DIR on every process (Loop's own option), and cstrctl calls."""

    def __init__(self, bin_dir, security, domain):
        super().__init__(bin_dir, domain=domain, security=security)

    def ctl(self, *args):
        r = subprocess.run([str(self.bin / "cstrctl"), "--domain", self.domain, *self.security, "--json", *args],
                           capture_output=True, text=True, timeout=60)
        return json.loads(r.stdout) if r.stdout.strip() else {"ok": False, "message": r.stderr}


def main():
    certs = Path(tempfile.mkdtemp(prefix="cstr-hmi-secure-"))
    domain = 20 + (os.getpid() * 7) % 200
    env = dict(os.environ, CSTR_LIVE_DOMAINS="0-230", CSTR_REPLAY_DOMAINS="231-232")
    r = subprocess.run([str(SOURCE / "scripts/make_certs.sh"), str(certs), "plant", "pid", "hybrid", "supervisor",
                        "cstrctl", "cstr-hmi"], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        print("make_certs.sh failed: " + r.stderr)
        return 1
    loop = SecuredLoop(sys.argv[1], certs, domain)
    with loop:
        s, body = loop.request("POST", "/api/v1/loops/R1/swap", body={"controller": "hybrid"})
        check("a swap through cstr-hmi is applied (200)", s == 200, f"{s} {body}")
        check("the plant applies hybrid (cstrctl status over DDS)",
              loop.cstrctl_status()["plant"]["applied_controller"] == "hybrid")
        deadline, requested, from_hmi = time.monotonic() + 10, None, []
        while time.monotonic() < deadline and requested is None:
            events = loop.ctl("events", "--last", "1000").get("body", {}).get("events", [])
            requested = next((e for e in events if e["code"] == "swap.requested"), None)
            from_hmi = [e for e in events if e["source"] == "cstr-hmi"]
            time.sleep(0.3)
        text = (requested or {}).get("text", "")
        check("the supervisor records alice through cstr-hmi, authenticated by its certificate",
              "by alice via cstr-hmi (CN=cstr-hmi, authenticated)" in text, text)
        print("recorded: " + text)
        check("cstr-hmi wrote no event (its permissions allow requests only)", not from_hmi, from_hmi)
        # The page's event log is the supervisor's events, as cstr-hmi polls them (300 at a time).
        deadline, shown = time.monotonic() + 10, None
        while time.monotonic() < deadline and shown is None:
            s, ev = loop.request("GET", "/api/v1/loops/R1/events")
            shown = next((e for e in (ev.get("events", []) if s == 200 else [])
                          if e["code"] == "swap.requested" and "by alice via cstr-hmi (CN=cstr-hmi" in e["text"]), None)
            time.sleep(0.3)
        check("the page's event log shows the swap naming alice via cstr-hmi, authenticated", shown is not None,
              f"{s} {str(ev)[:300]}")
        check("cstr-hmi still running", loop.alive())
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
