"""A loop for the cstr-hmi tests: plant, pid and hybrid controllers, supervisor and cstr-hmi on a
private DDS domain, with an operator (alice), a viewer (bob) and an engineer (carol); over HTTPS
when given a CA to trust (tls_ca) and cstr-hmi's --tls-cert/--tls-key in hmi_args. Every process
is killed by its pid and reaped on exit, also when a test fails."""
import hashlib
import http.client
import json
import os
import re
import secrets
import shutil
import signal
import ssl
import subprocess
import sys
import tempfile
import time
from pathlib import Path


failures = []


def check(name, ok, detail=""):
    """One named check of a test script; the failures are collected in `failures`."""
    print(("ok    " if ok else "FAIL  ") + name)
    if not ok:
        failures.append(name)
        print("      " + str(detail)[:1500])


class Loop:
    HMI_REJOIN_S = 25  # secured: no supervisor status through cstr-hmi this long, start it again
    CONTROLLER_RESTART_S = 20  # secured: a controller the supervisor has not listed this long, start it anew

    def __init__(self, bin_dir, domain=None, plant_args=(), hmi_args=(), tls_ca=None, security=None, extra=()):
        self.bin = Path(bin_dir)
        # 20..199: inside the live domains that make_certs.sh grants by default (0-199), so a
        # secured loop joins with any caller's certificates.
        self.domain = str(domain if domain is not None else 20 + (os.getpid() * 7) % 180)
        self.tmp = Path(tempfile.mkdtemp(prefix="cstr-hmi-test-"))
        self.procs = []
        self.operator_token = secrets.token_urlsafe(24)
        self.viewer_token = secrets.token_urlsafe(24)
        self.engineer_token = secrets.token_urlsafe(24)
        self.users = self.tmp / "users"
        self.users.write_text(
            f"alice operator {hashlib.sha256(self.operator_token.encode()).hexdigest()}\n"
            f"bob viewer {hashlib.sha256(self.viewer_token.encode()).hexdigest()}\n"
            f"carol engineer {hashlib.sha256(self.engineer_token.encode()).hexdigest()}\n")
        self.plant_args = list(plant_args)
        # More standbys beside pid and hybrid: (id, algorithm, priority), e.g. ("mpc", "mpc", 3).
        self.extra = list(extra)
        self.hmi_args = list(hmi_args)
        self.tls = ssl.create_default_context(cafile=str(tls_ca)) if tls_ca else None
        # DDS Security for every process (certificates in that directory, make_certs.sh).
        self.security = ["--security", str(security)] if security else []
        self.port = None
        self.hmi = None

    def _start(self, exe, *args):
        log = open(self.tmp / f"{exe}-{len(self.procs)}.log", "w")
        p = subprocess.Popen([str(self.bin / exe), "--domain", self.domain, *self.security, *args], stdout=log,
                             stderr=subprocess.STDOUT)
        self.procs.append((p, log))
        if self.security:
            time.sleep(0.3)  # secured participants started apart, as demo.py --secure does
        return p

    def __enter__(self):
        # `with` calls __exit__ only once __enter__ returned: a loop that does not come up must
        # still have every process it started stopped by pid and reaped.
        try:
            return self._up()
        except BaseException:
            self.__exit__(*sys.exc_info())
            raise

    def _up(self):
        if shutil.which("fastdds"):
            subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
        self._start("cstr-plant", "--log-level", "warn", *self.plant_args)
        controllers = {"pid": ("pid", 10, ()), "hybrid": ("hybrid", 5, ("--set", "switching=sat", "--set", "phi=0.5")),
                       **{cid: (algorithm, priority, ()) for cid, algorithm, priority in self.extra}}
        starts = {cid: (lambda cid=cid, c=c: self._start_controller(cid, *c)) for cid, c in controllers.items()}
        procs = {cid: start() for cid, start in starts.items()}
        self._start("cstr-supervisor", "--initial-controller", "pid", "--log-level", "warn")
        self.hmi, self.port = self.start_hmi()
        # Ready when the supervisor's status shows the pid applied by the plant and every
        # controller alive.
        deadline = time.monotonic() + (90 if self.security else 45)
        rejoin_at = time.monotonic() + self.HMI_REJOIN_S if self.security else None
        restart_at = time.monotonic() + self.CONTROLLER_RESTART_S if self.security else None
        restarts = dict.fromkeys(procs, 0)
        while time.monotonic() < deadline:
            s, body = self.request("GET", "/api/v1/loops/R1")
            alive = {c["id"] for c in body.get("controllers", []) if c.get("alive")} if s == 200 else set()
            if s == 200 and (body.get("plant") or {}).get("applied_controller") == "pid" and alive >= set(procs):
                for cid, _, _ in self.extra:
                    self._prove_applied(cid, starts[cid], procs)
                return self
            if restart_at is not None and time.monotonic() > restart_at and s == 200:
                # The same key exchange lost between the supervisor and one controller: the
                # supervisor never lists it. Started anew, at most twice, as scripts/demo.py does.
                for cid in sorted(set(procs) - alive):
                    if restarts[cid] < 2:
                        print(f"hmi_loop: the supervisor has not listed '{cid}' in {self.CONTROLLER_RESTART_S} s; "
                              "starting it anew", flush=True)
                        self._restart(cid, starts[cid], procs)
                        restarts[cid] += 1
                restart_at = time.monotonic() + self.CONTROLLER_RESTART_S
            if rejoin_at is not None and time.monotonic() > rejoin_at and s == 503:
                # Fast DDS 2.9 now and then never completes a secured participant's key exchange
                # with a peer it authenticated (docs/reliability.md, "A key exchange that never
                # completes"); cstr-hmi has no rejoin of its own yet, so start it again, as an
                # operator would (docs/operations.md).
                print(f"hmi_loop: cstr-hmi has had no status from the supervisor for {self.HMI_REJOIN_S} s "
                      f"({body.get('error')}); starting it again", flush=True)
                self.hmi.terminate()
                self.hmi.wait(timeout=10)
                self.hmi, self.port = self.start_hmi()
                rejoin_at = time.monotonic() + self.HMI_REJOIN_S
            time.sleep(0.2)
        raise RuntimeError(f"the loop did not come up through cstr-hmi: {s} {body}")

    def _start_controller(self, cid, algorithm, priority, args):
        return self._start("cstr-controller", "--id", cid, "--algorithm", algorithm, "--priority", str(priority),
                           *args, "--log-level", "warn")

    @staticmethod
    def _restart(cid, start, procs):
        p = procs[cid]
        p.terminate()
        p.wait(timeout=10)
        procs[cid] = start()

    def _prove_applied(self, cid, start, procs):
        """A swap to `cid` and back to pid through cstrctl, so that a test starts from a controller the
        plant has applied. Secured, a swap gives the controller a new command writer (Writer::setStrength),
        which the plant must match afresh; on a busy host that can outlast the supervisor's 3 s, and the
        swap is abandoned ("the plant kept applying"). So it is asked for again first; and since Fast DDS
        2.9 now and then never completes that key exchange at all (docs/reliability.md), a controller
        still not applied is started anew, at most twice, as scripts/demo.py does."""
        def status():
            return next((c for c in self.cstrctl_status().get("controllers", []) if c["id"] == cid), {})

        def started_at(c):  # the sample a process started at: its identity across restarts
            return c.get("last_answered_seq", 0) - c.get("commands_sent", 0)
        restarts = 0
        for attempt in range(6):
            r = self.cstrctl("--timeout", "15", "swap", cid)
            if r.returncode == 0:
                back = self.cstrctl("--timeout", "15", "swap", "pid")
                if back.returncode != 0:
                    raise RuntimeError(f"cstrctl swap pid (after {cid}) failed: {back.stderr.strip()}")
                return
            if "the plant kept applying" not in r.stderr or restarts == 2:
                raise RuntimeError(f"cstrctl swap {cid} failed: {r.stderr.strip()}")
            if attempt % 2 == 0:
                print(f"hmi_loop: the plant never applied '{cid}' ({r.stderr.strip()}); asking again", flush=True)
                continue
            print(f"hmi_loop: the plant never applied '{cid}' twice; starting it anew", flush=True)
            before = started_at(status())
            self._restart(cid, start, procs)
            restarts += 1
            deadline = time.monotonic() + 60
            # The new process's status: alive, and started at a later sample than the old one.
            while True:
                c = status()
                if c.get("alive") and started_at(c) > before:
                    break
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the restarted '{cid}' never reported alive")
                time.sleep(0.5)
        raise RuntimeError(f"cstrctl swap {cid}: the plant never applied it")

    def cstrctl(self, *args):
        return subprocess.run([str(self.bin / "cstrctl"), "--domain", self.domain, *self.security, *args],
                              capture_output=True, text=True, timeout=90)

    def start_hmi(self, *args):
        """One more cstr-hmi on the loop's domain (the loop's hmi_args and extra args, e.g.
        --historian-db); (process, port)."""
        p = self._start("cstr-hmi", "--listen", "127.0.0.1:0", "--users", str(self.users), *self.hmi_args, *args)
        log = self.tmp / f"cstr-hmi-{len(self.procs) - 1}.log"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            m = re.search(r"serving https?://127\.0\.0\.1:(\d+)/", log.read_text())
            if m:
                return p, int(m.group(1))
            if p.poll() is not None:
                raise RuntimeError("cstr-hmi exited: " + log.read_text())
            time.sleep(0.05)
        raise RuntimeError("cstr-hmi did not say where it serves: " + log.read_text())

    def __exit__(self, *exc):
        for p, log in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p, log in reversed(self.procs):
            try:
                p.wait(timeout=8)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            log.close()
        if exc[0] is None:
            shutil.rmtree(self.tmp, ignore_errors=True)
        else:
            print(f"logs kept in {self.tmp}")
        return False

    def print_logs(self, lines=40):
        """The tail of every service's log, for a failed step (the directory is removed on a clean exit)."""
        for path in sorted(self.tmp.glob("*.log")):
            tail = path.read_text(errors="replace").splitlines()[-lines:]
            print(f"--- {path.name} (last {len(tail)} lines)\n" + "\n".join(tail))

    @property
    def url(self):
        return f"{'https' if self.tls else 'http'}://127.0.0.1:{self.port}/"

    def connection(self, port=None, timeout=20, source=None):
        """An HTTP(S) connection to cstr-hmi, from the loopback address `source` if given."""
        src = (source, 0) if source else None
        if self.tls:
            return http.client.HTTPSConnection("127.0.0.1", port or self.port, timeout=timeout, context=self.tls,
                                               source_address=src)
        return http.client.HTTPConnection("127.0.0.1", port or self.port, timeout=timeout, source_address=src)

    def request(self, method, path, body=None, token="operator", headers=None, raw_body=None, timeout=20, port=None,
                source=None):
        """One request (to the loop's cstr-hmi, or the one on `port`); returns (status, parsed JSON or text)."""
        port = port or self.port
        c = self.connection(port, timeout, source)
        h = {"Host": f"127.0.0.1:{port}"}
        if token == "operator":
            h["Authorization"] = "Bearer " + self.operator_token
        elif token == "viewer":
            h["Authorization"] = "Bearer " + self.viewer_token
        elif token == "engineer":
            h["Authorization"] = "Bearer " + self.engineer_token
        elif token:
            h["Authorization"] = "Bearer " + token
        data = raw_body
        if body is not None:
            data = json.dumps(body).encode()
            h["Content-Type"] = "application/json"
        h.update(headers or {})
        try:
            c.request(method, path, body=data, headers=h)
            r = c.getresponse()
            text = r.read().decode("utf-8", "replace")
            try:
                return r.status, json.loads(text)
            except json.JSONDecodeError:
                return r.status, text
        finally:
            c.close()

    def cstrctl_status(self):
        """The loop's status as cstrctl sees it over DDS, not through cstr-hmi."""
        r = subprocess.run([str(self.bin / "cstrctl"), "--domain", self.domain, *self.security, "status", "--json"],
                           capture_output=True, text=True, timeout=30)
        return json.loads(r.stdout)["body"]

    def alive(self):
        return self.hmi.poll() is None
