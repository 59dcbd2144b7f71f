#!/usr/bin/env python3
"""cstr-hmi over HTTPS against real services on a private domain (ctest hmi.tls): its server
certificate from scripts/make_certs.sh (the deployment's CA), then
- curl trusting that CA is served; curl trusting another CA, plain http:// to the TLS port, and
  TLS 1.1 (openssl s_client) all fail; sslscan finds only TLS 1.2/1.3 and AEAD suites;
- plain HTTP on a non-loopback address, and a key that is not the certificate's, are refused at
  start with the option named;
- an operator is always answered: while 200 slow unauthenticated connections (a slowloris, from
  ten loopback addresses) are held open and 100 live streams of a viewer run, an operator's
  request is answered within 3 s every time, and within 1 s at least 8 times of 10;
- the caps: the 101st stream of a user is 429, the 33rd connection of one address is closed;
- failed logins: the 6th from one address is 429 even with a right token, an event names it.
Usage: tls_test.py BIN_DIR"""
import json
import os
import shutil
import socket
import ssl
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from hmi_loop import Loop, check, failures  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
MAKE_CERTS = REPO / "scripts" / "make_certs.sh"


def run(*cmd, timeout=60, **kw):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, **kw)


def issue(pki, *names):
    r = run(MAKE_CERTS, pki, "--san", "DNS:localhost,IP:127.0.0.1", *names, timeout=120)
    if r.returncode != 0:
        raise RuntimeError(f"make_certs.sh failed: {r.stderr}")


def curl(loop, *args, path="/api/v1/loops"):
    return run("curl", "-sS", "--max-time", "10", "-H", "Authorization: Bearer " + loop.operator_token, *args,
               f"https://127.0.0.1:{loop.port}{path}")


def refused_at_start(bin_dir, users, args, needle):
    r = run(Path(bin_dir) / "cstr-hmi", "--users", users, "--domain", str(30 + os.getpid() % 150), *args, timeout=60)
    return r.returncode == 2 and needle in r.stderr, f"rc={r.returncode} {r.stderr.strip()}"


class Slowloris:
    """Connections that each send one header line every 2 s and never finish their request; each
    is opened again when the server closes it, so `n` stay held (from 127.0.0.2 .. .11)."""

    def __init__(self, loop, n):
        self.loop, self.n, self.stop = loop, n, threading.Event()
        self.opened = 0
        self.threads = [threading.Thread(target=self.attack, args=(i,), daemon=True) for i in range(n)]

    def attack(self, i):
        source = f"127.0.0.{2 + i % 10}"
        while not self.stop.is_set():
            try:
                raw = socket.create_connection(("127.0.0.1", self.loop.port), timeout=5, source_address=(source, 0))
                s = self.loop.tls.wrap_socket(raw, server_hostname="127.0.0.1")
                self.opened += 1
                s.sendall(b"GET /api/v1/loops HTTP/1.1\r\nHost: 127.0.0.1\r\n")
                while not self.stop.wait(2.0):
                    s.sendall(b"X-Slow: 1\r\n")
            except OSError:
                self.stop.wait(0.2)

    def __enter__(self):
        for t in self.threads:
            t.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        for t in self.threads:
            t.join(timeout=10)


def open_stream(loop, source, token):
    """A live view as the page opens it; the response (status 200 and streaming) or the error."""
    c = loop.connection(timeout=10, source=source)
    c.request("GET", "/api/v1/loops/R1/live",
              headers={"Authorization": "Bearer " + token, "Host": f"127.0.0.1:{loop.port}"})
    return c, c.getresponse()


def main():
    bin_dir = sys.argv[1]
    tmp = Path(tempfile.mkdtemp(prefix="cstr-hmi-tls-"))
    try:
        pki, other = tmp / "pki", tmp / "other"
        issue(pki, "tls-server:cstr-hmi")
        issue(other, "tls-server:cstr-hmi")  # another deployment: another CA
        cert, key = pki / "cstr-hmi_tls_cert.pem", pki / "cstr-hmi_tls_key.pem"

        users = tmp / "users"
        users.write_text("alice operator " + "0" * 64 + "\n")
        ok, detail = refused_at_start(bin_dir, users, ["--listen", "0.0.0.0:0"], "--tls-cert FILE --tls-key FILE")
        check("plain HTTP on a non-loopback address: refused at start, naming --tls-cert", ok, detail)
        ok, detail = refused_at_start(bin_dir, users, ["--listen", "127.0.0.1:0", "--tls-cert", cert, "--tls-key",
                                                       other / "cstr-hmi_tls_key.pem"], "is not the key of --tls-cert")
        check("a key that is not the certificate's: refused at start", ok, detail)

        hmi_args = ["--tls-cert", str(cert), "--tls-key", str(key), "--max-streams-per-user", "100",
                    "--max-streams", "128"]
        with Loop(bin_dir, hmi_args=hmi_args, tls_ca=pki / "identity_ca.pem") as loop:
            tls_checks(loop, pki, other)
            always_answered(loop)
            throttled(loop)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


def tls_checks(loop, pki, other):
    r = curl(loop, "--cacert", pki / "identity_ca.pem")
    check("curl --cacert of the deployment's CA: served", r.returncode == 0 and '"user"' in r.stdout,
          f"{r.returncode} {r.stdout[:200]} {r.stderr}")
    r = curl(loop, "--cacert", other / "identity_ca.pem")
    check("curl trusting another CA: fails", r.returncode == 60, f"{r.returncode} {r.stderr}")
    r = run("curl", "-sS", "--max-time", "10", f"http://127.0.0.1:{loop.port}/")
    check("plain http:// to the TLS port: fails", r.returncode != 0 and "HTTP/" not in r.stdout,
          f"{r.returncode} {r.stdout[:200]} {r.stderr}")
    versions = {}
    for v in ("-tls1_1", "-tls1_2", "-tls1_3"):
        # The client's own floor lowered, so a refusal is the server's.
        r = run("openssl", "s_client", v, "-cipher", "DEFAULT:@SECLEVEL=0", "-connect", f"127.0.0.1:{loop.port}",
                "-CAfile", pki / "identity_ca.pem", "-verify_return_error", input="", timeout=20)
        versions[v] = r.returncode == 0 and "Verify return code: 0 (ok)" in r.stdout
    check("TLS 1.1 refused, TLS 1.2 and 1.3 accepted (openssl s_client)",
          versions == {"-tls1_1": False, "-tls1_2": True, "-tls1_3": True}, versions)
    if shutil.which("sslscan"):
        r = run("sslscan", "--no-colour", "--no-heartbleed", f"127.0.0.1:{loop.port}", timeout=120)
        enabled = {line.split()[0] for line in r.stdout.splitlines() if line.strip().endswith("enabled")}
        accepted = [line.split()[4] for line in r.stdout.splitlines()
                    if line.split()[:1] in (["Accepted"], ["Preferred"]) and len(line.split()) > 4]
        weak = [c for c in accepted if not ("GCM" in c or "CHACHA20" in c)]
        check("sslscan: only TLSv1.2 and TLSv1.3 enabled, every accepted suite AEAD",
              enabled == {"TLSv1.2", "TLSv1.3"} and accepted and not weak, f"enabled={enabled} weak={weak} "
              f"accepted={accepted}")
    else:
        check("sslscan is installed (scripts/setup.sh)", False)


def always_answered(loop):
    streams, received = [], {}
    with Slowloris(loop, 200) as slow:
        deadline = time.monotonic() + 20
        while slow.opened < 200 and time.monotonic() < deadline:
            time.sleep(0.1)
        for i in range(100):
            streams.append(open_stream(loop, f"127.0.0.{20 + i % 4}", loop.viewer_token))
        statuses = [r.status for _, r in streams]
        for i, (_, r) in enumerate(streams):
            r.fp.raw._sock.settimeout(5)
            try:
                received[i] = b"data: " in r.fp.read1(65536) + r.fp.read1(65536)
            except OSError:
                received[i] = False
        check("100 live streams of one viewer open at once, each receiving",
              statuses.count(200) == 100 and all(received.values()),
              f"statuses={sorted(set(statuses))} receiving={sum(received.values())}")
        c, extra = open_stream(loop, "127.0.0.24", loop.viewer_token)
        check("the 101st stream of that user: 429 naming the cap", extra.status == 429 and
              "allowed: at most 100 per user" in extra.read().decode(), extra.status)
        c.close()
        times = []
        for _ in range(10):
            t0 = time.monotonic()
            s, body = loop.request("GET", "/api/v1/loops/R1", timeout=5)
            times.append((time.monotonic() - t0, s))
            time.sleep(0.3)
        # A server the attack holds answers after its header timeout (5 s) or not at all. This test's
        # own 200 TLS clients and 100 streams load the host too: in a CI run beside other tests one
        # answer of 10 took 1.68 s, the other nine at most 0.88 s. So: every one within 3 s, and at
        # least 8 of 10 within 1 s.
        check(f"while {slow.opened} slow connections were opened and 100 streams run: an operator is answered "
              "10 times of 10 within 3 s, at least 8 of them within 1 s",
              all(s == 200 and dt < 3.0 for dt, s in times) and sum(dt < 1.0 for dt, _ in times) >= 8,
              [f"{dt:.3f}s/{s}" for dt, s in times])
        print(f"      operator's answers: max {max(dt for dt, _ in times) * 1000:.0f} ms over 10")
    for c, _ in streams:
        c.close()
    # 32 connections of one address are held; the 33rd is closed at once.
    held = [socket.create_connection(("127.0.0.1", loop.port), timeout=5, source_address=("127.0.0.30", 0))
            for _ in range(32)]
    time.sleep(0.5)
    extra = socket.create_connection(("127.0.0.1", loop.port), timeout=5, source_address=("127.0.0.30", 0))
    extra.settimeout(3)
    try:
        closed = extra.recv(1) == b""
    except ConnectionResetError:
        closed = True
    except socket.timeout:
        closed = False
    check("the 33rd connection of one address is closed at once", closed)
    for s in held + [extra]:
        s.close()


def throttled(loop):
    source = "127.0.0.40"
    codes = [loop.request("GET", "/api/v1/loops", token="wrong-" + "x" * 30, source=source)[0] for _ in range(5)]
    s, body = loop.request("GET", "/api/v1/loops", token="operator", source=source)
    check("5 failed logins, then 429 for that address even with the right token",
          codes == [401] * 5 and s == 429 and "too many failed logins from 127.0.0.40" in body.get("error", ""),
          f"{codes} {s} {body}")
    check("another address is served meanwhile", loop.request("GET", "/api/v1/loops")[0] == 200)
    deadline, found = time.monotonic() + 10, None
    while time.monotonic() < deadline and not found:
        s, ev = loop.request("GET", "/api/v1/loops/R1/events")
        found = next((e for e in ev.get("events", []) if e["code"] == "hmi.login_throttled"
                      and "127.0.0.40" in e["text"]), None) if s == 200 else None
        time.sleep(0.3)
    check("an event names the throttled address", found is not None, found)


if __name__ == "__main__":
    if not shutil.which("curl") or not shutil.which("openssl"):
        print("curl or openssl missing: skipped")
        sys.exit(77)
    sys.exit(main())
