#!/usr/bin/python3
"""The one-host live demo: plant, a PID controller, a hybrid controller in standby, the
supervisor and the historian on a private DDS domain; a scenario driven through cstrctl
(setpoint step under PID, live swap to the hybrid, feed disturbance, kill -9 of the active
controller and the failover, a restart, a swap back, a swap to cascade-smc (made by the operator
through cstr-hmi's API, as from the page) and the feed back to 10 mol/L under it, then a swap to
mpc, started beside them, and under it a setpoint step to 1.26 mol/L, 0.006 below the yield peak,
where the feedback laws are slow (docs/mpc.md), then mpc's economic mode (maximum yield) through an
unmeasured feed step 10 -> 11 mol/L, and a swap back to cascade-smc; then a summary from the
historian's audit of the recorded data. Every process is started here, killed by its pid and reaped.

Usage: scripts/demo.py [--build DIR] [--out DIR] [--domain N] [--hold SECONDS] [--secure]
                       [--hmi-listen ADDR:PORT] [--keep-running] [--io sim|modbus [--modbus-port N]]
With --io modbus the reactor is the virtual PLC cstr-vplc (docs/field_io.md), started first on a
free loopback port (15020..15099 unless --modbus-port), and the plant runs with --io modbus
against it: the same scenario through Modbus TCP, the feed disturbance written to the vPLC's C_Af
register. The audit must name the device as the plant's source; the vPLC is stopped by its pid
and reaped last, and must have followed the plant's D (its heartbeat) and exit 0.
The operator's web page (cstr-hmi, docs/hmi.md) runs beside the services: its URL and the
operator token made for this run are printed at the start. With --keep-running, everything
keeps running after the scenario until Ctrl-C, so the page can be used (press Swap).
With --secure, every service, cstrctl and cstr-hmi run with DDS Security on (authentication,
access control, encryption), with certificates made for this run by scripts/make_certs.sh, and
cstr-hmi serves HTTPS with a server certificate from the same CA (printed: the CA to trust).
Exits 0 only if every step did what it must, the record verifies and the audit is written with
PASS, or PASS WITH FINDINGS of the kinds the scenario may have (DEMO_FINDINGS); otherwise 1,
naming the step that failed.
"""
import argparse
import hashlib
import json
import re
import secrets
import os
import signal
import socket
import ssl
import subprocess
import sys
import time
import urllib.error
import urllib.request
from datetime import datetime


# The supervisor's alarms on what the loop does, as opposed to its parts failing.
LOOP_ALARMS = ("loop.saturated", "loop.deviation", "loop.oscillating", "loop.past_peak", "setpoint.unreachable",
               "command.slew_limited")


# cstr-historian audit's exit codes (docs/historian.md): PASS, PASS WITH FINDINGS; FAIL is 1.
AUDIT_PASS, AUDIT_FINDINGS = 0, 5
# Findings the demo's scenario may have: without DDS Security no identity is authenticated; a
# sample the historian lost is the recorder's completeness on a busy host, not the loop's doing.
# A brief fail-safe hold is the plant protecting itself when a command came late (one 3-sample
# hold in a fresh-clone CI, at the first cstrctl call): at most FAILSAFE_SAMPLES in all; longer is a
# loop lost. Any other (the plant applying another controller than the named one, a setpoint not
# in force, a clipped command) is what the scenario shows does not happen: the demo fails on it.
DEMO_FINDINGS = {"identity.unauthenticated", "samples.lost"}
DEMO_FINDINGS_SECURE = {"samples.lost"}
FAILSAFE_SAMPLES = 50  # 0.5 s at the 10 ms period


class DemoFailure(RuntimeError):
    """A step of the demo that did not do what it must; the demo stops and exits 1."""


# The name on every log line: scripts that reuse this module (scripts/endurance.py) set their own.
PROG = "demo"


def log(msg):
    print(f"{datetime.now().strftime('%H:%M:%S.%f')[:-3]} {PROG}: {msg}", flush=True)


class Services:
    """Owns the child processes; stop() terminates each by pid and reaps it."""

    def __init__(self, bin_dir, out_dir, domain, security=None):
        self.bin, self.out, self.domain = bin_dir, out_dir, domain
        self.security = ["--security", security] if security else []
        self.procs = {}

    def start(self, name, exe, *args, subcommand=None, dds=True):
        logf = open(os.path.join(self.out, f"{name}.log"), "a")
        head = [os.path.join(self.bin, exe)] + ([subcommand] if subcommand else [])
        cmd = head + (["--domain", str(self.domain), *self.security] if dds else []) + list(args)
        self.procs[name] = (subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT), logf)
        log(f"started {name} (pid {self.procs[name][0].pid}): {' '.join(cmd[1:])}")
        if self.security and dds:
            # Every pair of secured participants authenticates on discovery. With the seven
            # services started within 25 ms (21 handshakes at once), supervisor and pid never
            # authenticated in 2 of 11 secured demos (the historian got pid's statuses); Fast DDS
            # 2.9 has no handshake retry settings to raise. Started 0.3 s apart, as systemd would.
            time.sleep(0.3)

    def check_alive(self):
        """Every service started is still running; a DemoFailure naming the first that is not."""
        for name, (p, _) in self.procs.items():
            if p.poll() is not None:
                tail = open(os.path.join(self.out, f"{name}.log"), errors="replace").read().splitlines()[-5:]
                raise DemoFailure(f"{name} exited with code {p.returncode}; the end of its log "
                                  f"({os.path.join(self.out, name + '.log')}):\n    " + "\n    ".join(tail))

    def kill9(self, name):
        p, logf = self.procs.pop(name)
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        logf.close()
        log(f"kill -9 {name} (pid {p.pid})")

    def stop(self, name):
        p, logf = self.procs.pop(name)
        terminate(p)
        logf.close()
        return p.returncode

    def stop_all(self, last=()):
        """Stops every service by its pid; those named in `last` after the others (the field
        device after the plant that polls it, so the plant's record does not end in an outage)."""
        for name in [n for n in self.procs if n not in last] + [n for n in last if n in self.procs]:
            self.stop(name)


def terminate(p, timeout=10):
    """SIGTERM, then SIGKILL if the process is not gone within `timeout` s; reaped either way."""
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def cstrctl(svc, *args, timeout=10, check=True):
    cmd = [os.path.join(svc.bin, "cstrctl"), "--domain", str(svc.domain), *svc.security, "--timeout", str(timeout),
           "--json", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout * 3 + 10)
    try:
        reply = json.loads(r.stdout) if r.stdout.strip() else {"ok": False, "message": r.stderr.strip()}
    except json.JSONDecodeError:
        reply = {"ok": False, "message": r.stdout.strip() or r.stderr.strip()}
    if check and r.returncode != 0:
        raise RuntimeError(f"cstrctl {' '.join(args)} failed ({r.returncode}): {reply.get('message')}")
    return reply


def alive_controllers(svc):
    """The controllers the supervisor's status lists as alive."""
    body = cstrctl(svc, "status", check=False).get("body") or {}
    return {c.get("id") for c in body.get("controllers", []) if c.get("alive")}


def all_alive(svc, *ids):
    """True once the supervisor's status lists every one of `ids` as alive."""
    return set(ids) <= alive_controllers(svc)


def wait_until(what, cond, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if cond():
                return True
        except (RuntimeError, subprocess.TimeoutExpired):
            pass
        time.sleep(0.2)
    raise RuntimeError(f"timed out waiting for {what}")


def active_of(svc):
    body = cstrctl(svc, "status", check=False).get("body") or {}
    return (body.get("active") or {}).get("id")


def swap(svc, target, label, swaps, restart):
    """A live swap through cstrctl; its reply (sample, bump, time) goes into the summary."""
    def ask(lbl):
        log(f"live swap {lbl}")
        # Secured, a restarted controller must authenticate with the plant before the plant applies
        # it; on a busy host that took over 10 s once (a fresh-clone CI run): wait up to 30 s.
        r = cstrctl(svc, "swap", target, timeout=30 if svc.security else 10)
        swaps.append((lbl, r["body"]))
        log(f"  {r['message']}")
    swap_once_more(svc, target, label, ask, restart)


def swap_from_hmi(svc, hmi, target, label, swaps, restart):
    """The same swap as an operator makes it from the page: a POST to cstr-hmi's API."""
    def ask(lbl):
        log(f"live swap {lbl}, by the operator through cstr-hmi")
        r = hmi.post("/api/v1/loops/R1/swap", {"controller": target})
        swaps.append((lbl, r["body"]))
        log(f"  {r['message']}")
    swap_once_more(svc, target, label, ask, restart)


def swap_once_more(svc, target, label, ask, restart):
    """`ask(label)`, once more after starting `target` anew if, secured, the plant never applied it.
    Fast DDS 2.9 now and then never finishes the key exchange between the plant and a controller
    the supervisor did authenticate (await_known): the plant never hears its commands, and the
    supervisor abandons the swap ("the plant kept applying ..."; a fresh-clone CI run, hybrid ->
    cascade-smc). A new participant authenticates afresh, as an operator's restart would."""
    try:
        return ask(label)
    except RuntimeError as e:
        if not svc.security or "the plant kept applying" not in str(e):
            raise
        log(f"  {e}: the plant never heard '{target}' (a key exchange that never ends, docs/operations.md); "
            f"starting it anew, then the swap once more")
    svc.stop(target)
    restart(target)
    await_known(svc, (target,), restart)
    hold(svc, 2, f"{target} tracking in standby")
    return ask(f"{label} (asked again, from {active_of(svc)})")


# The demo's controllers, id -> cstr-controller's options, in the order they are started.
CONTROLLERS = {
    "pid": ("--id", "pid", "--algorithm", "pid", "--priority", "10"),
    "hybrid": ("--id", "hybrid", "--algorithm", "hybrid", "--priority", "5", "--set", "switching=sat", "--set", "phi=0.5"),
    # The sliding-mode design that is well posed on this plant (docs/sliding-mode-design.md):
    # it reads C_A as well as C_B.
    "cascade": ("--id", "cascade", "--algorithm", "cascade-smc", "--priority", "3"),
}


# Started by the demo after the loop is up, not by start_loop: the endurance run and the kill
# soak rotate through CONTROLLERS, whose bounds were measured with those three.
MPC = ("--id", "mpc", "--algorithm", "mpc", "--priority", "2")


def start_controller(svc, cid):
    """One of CONTROLLERS, at start-up or restarted after a kill (it comes back as standby)."""
    svc.start(cid, "cstr-controller", *CONTROLLERS[cid])


def await_known(svc, ids, restart):
    """Returns once the supervisor knows every controller of `ids` as alive. With DDS Security each
    pair of participants authenticates first, which takes seconds on a busy host. Fast DDS 2.9
    now and then never finishes a key exchange it began (cstrctl rejoins for it: client.cpp); in
    a fresh-clone CI the supervisor never knew the hybrid in 60 s. A controller it has not
    authenticated in 20 s is started anew (`restart(id)`), as an operator would: a new
    participant authenticates afresh."""
    names = ", ".join(ids)
    for _ in range(2 if svc.security else 0):
        try:
            wait_until(f"the supervisor to know {names}", lambda: all_alive(svc, *ids), 20)
            return
        except RuntimeError:
            try:
                known = alive_controllers(svc)
            except (RuntimeError, subprocess.TimeoutExpired):
                known = set()
            missing = [c for c in ids if c not in known] if known else []  # no answer: nothing to tell
            if not missing:
                continue
            log(f"the supervisor has not authenticated {', '.join(missing)} in 20 s (a Fast DDS 2.9 key exchange "
                f"that never ends): starting {'it' if len(missing) == 1 else 'them'} anew")
            for c in missing:
                svc.stop(c)
                restart(c)
    wait_until(f"the supervisor to know {names}", lambda: all_alive(svc, *ids), 60)


def start_loop(svc, db, plant_args=()):
    """The historian recording into `db` (None: no historian), the plant (with `plant_args`), the
    three controllers and the supervisor; returns once the supervisor has put pid in charge and
    knows every controller."""
    if db:
        # --json: its summary at exit is one JSON document (scripts/endurance.py reads it).
        svc.start("historian", "cstr-historian", "--db", db, "--json", subcommand="record")
    svc.start("plant", "cstr-plant", "--name", "plant", *plant_args)
    for cid in CONTROLLERS:
        start_controller(svc, cid)
    svc.start("supervisor", "cstr-supervisor", "--initial-controller", "pid")
    time.sleep(1.0)
    svc.check_alive()
    await_known(svc, CONTROLLERS, lambda cid: start_controller(svc, cid))
    # A fresh-clone CI run's supervisor never knew pid itself, and so never put it in charge: the
    # restart above is what lets this wait succeed.
    wait_until("the supervisor to put pid in charge", lambda: active_of(svc) == "pid", 30)


# Loopback ports the demo's vPLC may take (the team's range for manual Modbus runs).
VPLC_PORTS = range(15020, 15100)


def port_free(port):
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def start_vplc(svc, source_dir, port=0):
    """cstr-vplc on 127.0.0.1, laid out by deploy/config/field-io-vplc.toml with its port replaced;
    returns (map file, port) once it listens. Port 0: the first free one of VPLC_PORTS (another
    one if a process takes it between the check and the vPLC's bind)."""
    template = open(os.path.join(source_dir, "deploy", "config", "field-io-vplc.toml")).read()
    for candidate in ([port] if port else [p for p in VPLC_PORTS if port_free(p)][:5]):
        map_file = os.path.join(svc.out, "field-io.toml")
        with open(map_file, "w") as f:
            f.write(re.sub(r"(?m)^port = \d+", f"port = {candidate}", template))
        vlog = os.path.join(svc.out, "vplc.log")
        seen = open(vlog).read().count("listening on") if os.path.exists(vlog) else 0
        svc.start("vplc", "cstr-vplc", "--io-config", map_file, "--listen", f"127.0.0.1:{candidate}", dds=False)
        p = svc.procs["vplc"][0]
        end = time.monotonic() + 10
        while time.monotonic() < end and p.poll() is None and open(vlog).read().count("listening on") <= seen:
            time.sleep(0.05)
        if p.poll() is None and open(vlog).read().count("listening on") > seen:
            log(f"cstr-vplc listens on 127.0.0.1:{candidate}")
            return map_file, candidate
        tail = open(vlog, errors="replace").read().splitlines()[-3:]
        svc.stop("vplc")
        if port or "cannot listen" not in "\n".join(tail):
            raise DemoFailure(f"cstr-vplc did not listen on 127.0.0.1:{candidate} within 10 s: " + " | ".join(tail))
    raise DemoFailure(f"no free loopback port for cstr-vplc in {VPLC_PORTS.start}..{VPLC_PORTS.stop - 1}")


def mpc_view(svc):
    """(mpc's economic target, its forecast's points, the plant's C_B) from the supervisor's status."""
    body = cstrctl(svc, "status", check=False).get("body") or {}
    mpc = next((c for c in body.get("controllers", []) if c.get("id") == "mpc"), {})
    return mpc.get("target_c_b"), len((mpc.get("forecast") or {}).get("c_b") or []), (body.get("plant") or {}).get("c_b")


def economic_mode(svc, hold_s):
    """mpc at maximum yield through an unmeasured feed step (issue 26): its target, the most C_B left
    of the peak, must move with the feed (1.2658 at C_Af = 10, 1.3646 at 11 in the nominal model),
    and C_B must follow it."""
    log("mpc to maximum yield (tune mpc max_yield=1): C_B to the most the plant holds left of the peak")
    log(f"  {cstrctl(svc, 'tune', 'mpc', 'max_yield=1')['message']}")
    def at_target(lo, hi):
        target, _, cb = mpc_view(svc)
        return target is not None and lo < target < hi and cb is not None and abs(cb - target) < 2e-3
    wait_until("mpc to hold its economic target at C_Af = 10 (1.2658 +- 0.01)", lambda: at_target(1.255, 1.276), 60)
    before = mpc_view(svc)
    log(f"  target C_B = {before[0]:.4f} mol/L, C_B = {before[2]:.4f}, forecast of {before[1]} points")
    if before[1] < 2:
        raise DemoFailure(f"mpc's status carries no forecast ({before[1]} points)")
    hold(svc, hold_s / 2, "mpc at maximum yield")
    log("feed disturbance C_Af 10 -> 11 mol/L, unmeasured by mpc: the optimum moves with it")
    log(f"  {cstrctl(svc, 'disturb', '--caf', '11')['message']}")
    wait_until("mpc to hold the new optimum at C_Af = 11 (1.3646 +- 0.01)", lambda: at_target(1.355, 1.375), 90)
    after = mpc_view(svc)
    log(f"  target C_B = {after[0]:.4f} mol/L (+{after[0] - before[0]:.4f}), C_B = {after[2]:.4f}")
    hold(svc, hold_s / 2, "mpc holds the new optimum")
    # A law that regulates to the setpoint takes over from where mpc holds the loop only if the
    # setpoint is there too (a DCS's setpoint tracking before a transfer): with the setpoint left
    # at 1.26, cascade-smc's first answer moved D by -0.023 1/min. 1e-3 under the target: the
    # supervisor's reachability rule has it a hair above what the guard's margin leaves.
    setpoint = round(after[0] - 1e-3, 4)
    log(f"the optimum as the setpoint before mpc hands over: {setpoint} mol/L")
    log(f"  {cstrctl(svc, 'setpoint', str(setpoint))['message']}")


def hold(svc, seconds, why):
    log(f"{why}: {seconds:.0f} s (= {seconds:.0f} model min at 1 min/s)")
    time.sleep(seconds)  # the plant runs on its own; this is the scenario's pace, not a synchronisation
    svc.check_alive()


class Hmi:
    """The running cstr-hmi: its URL, the operator's token, and the CA to trust (HTTPS)."""

    def __init__(self, url, token, ca):
        self.url, self.token, self.ca = url, token, ca

    def post(self, path, body, timeout=40):
        req = urllib.request.Request(self.url.rstrip("/") + path, data=json.dumps(body).encode(), method="POST",
                                     headers={"Authorization": "Bearer " + self.token,
                                              "Content-Type": "application/json"})
        ctx = ssl.create_default_context(cafile=self.ca) if self.ca else None
        try:
            with urllib.request.urlopen(req, timeout=timeout, context=ctx) as r:
                return json.loads(r.read())
        except urllib.error.HTTPError as e:
            body = json.loads(e.read() or b"{}")
            raise RuntimeError(f"cstr-hmi POST {path} answered {e.code}: {body.get('error')}") from None


def start_hmi(svc, args, out, bin_dir):
    """cstr-hmi with one operator whose token is made for this run (only its SHA-256 is on disk);
    under --secure on HTTPS, with its certificate from the run's CA. An Hmi, or None if not built."""
    if not os.path.exists(os.path.join(bin_dir, "cstr-hmi")):
        log("cstr-hmi is not built: no web page in this run")
        return None
    token = secrets.token_urlsafe(24)
    users = os.path.join(out, "hmi-users")
    with open(users, "w") as f:
        f.write(f"operator operator {hashlib.sha256(token.encode()).hexdigest()}\n")
    tls, ca = [], None
    if svc.security:
        pki = svc.security[1]
        tls = ["--tls-cert", os.path.join(pki, "cstr-hmi_tls_cert.pem"), "--tls-key",
               os.path.join(pki, "cstr-hmi_tls_key.pem")]
        ca = os.path.join(pki, "identity_ca.pem")
    svc.start("hmi", "cstr-hmi", "--listen", args.hmi_listen, "--users", users, *tls)
    url = None
    end = time.monotonic() + 20
    while url is None and time.monotonic() < end:
        m = re.search(r"serving (https?://\S+)", open(os.path.join(out, "hmi.log"), errors="replace").read())
        url = m.group(1) if m else None
        if url is None:
            svc.check_alive()
            time.sleep(0.1)
    if url is None:
        raise DemoFailure("cstr-hmi did not say where it serves within 20 s (hmi.log)")
    log(f"HMI: {url}  user 'operator', token {token}" + (f"  (trust the CA {ca})" if ca else ""))
    return Hmi(url, token, ca)


def keep_running(svc):
    """Everything stays up for the operator until Ctrl-C (then the summary, as without it)."""
    hmi = [line for line in open(os.path.join(svc.out, "hmi.log"), errors="replace")
           if "serving" in line] if "hmi" in svc.procs else []
    log("scenario done; every service keeps running" + (f" ({hmi[0].strip()})" if hmi else "") +
        ". Ctrl-C stops them all.")
    try:
        while True:
            time.sleep(1.0)
            svc.check_alive()
    except KeyboardInterrupt:
        log("Ctrl-C: stopping")


def main():
    step = ["start-up"]
    try:
        return run(step)
    except (DemoFailure, RuntimeError, subprocess.TimeoutExpired, OSError) as e:
        print(f"\ndemo: FAILED at step '{step[0]}': {e}", file=sys.stderr, flush=True)
        return 1


def run(step):
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default=os.path.join(here, "..", "build"))
    ap.add_argument("--out", default=os.path.join(here, "..", "out", "demo"))
    ap.add_argument("--domain", type=int, default=100 + os.getpid() % 100)
    ap.add_argument("--hold", type=float, default=8.0, help="wall seconds per scenario segment")
    ap.add_argument("--secure", action="store_true",
                    help="DDS Security on for every participant, certificates from scripts/make_certs.sh")
    ap.add_argument("--hmi-listen", default="127.0.0.1:0",
                    help="where cstr-hmi serves the page (port 0: any free one, printed)")
    ap.add_argument("--keep-running", action="store_true",
                    help="after the scenario, keep every service and the HMI running until Ctrl-C")
    ap.add_argument("--io", choices=("sim", "modbus"), default="sim",
                    help="the plant's field I/O: its simulator, or the virtual PLC cstr-vplc over Modbus TCP")
    ap.add_argument("--modbus-port", type=int, default=0,
                    help=f"the vPLC's loopback port with --io modbus (0: the first free one in "
                         f"{VPLC_PORTS.start}..{VPLC_PORTS.stop - 1})")
    args = ap.parse_args()
    if not 0 <= args.domain <= 232:
        sys.exit(f"demo: --domain = {args.domain} is out of range; allowed: [0, 232]")
    if not 0 <= args.modbus_port <= 65535:
        sys.exit(f"demo: --modbus-port = {args.modbus_port} is out of range; allowed: [0, 65535]")
    bin_dir = os.path.join(os.path.abspath(args.build), "bin")
    out = os.path.abspath(os.path.join(args.out, datetime.now().strftime("%Y%m%dT%H%M%S")))
    os.makedirs(out, exist_ok=True)
    db = os.path.join(out, "historian.db")
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    security = None
    if args.secure:
        step[0] = "make certificates"
        security = os.path.join(out, "pki")
        names = ["plant", "pid", "hybrid", "controller:cascade", "controller:mpc", "supervisor", "historian",
                 "cstrctl", "cstr-hmi", "tls-server:cstr-hmi"]
        r = subprocess.run([os.path.join(here, "make_certs.sh"), security, "--san", "DNS:localhost,IP:127.0.0.1",
                            *names], capture_output=True, text=True)
        if r.returncode != 0:
            raise DemoFailure(f"scripts/make_certs.sh exited {r.returncode}: {(r.stderr or r.stdout).strip()}")
        log(f"DDS Security on: certificates and signed permissions in {security}")
        step[0] = "start-up"

    svc = Services(bin_dir, out, args.domain, security)
    swaps = []
    try:
        log(f"DDS domain {args.domain}, logs and records in {out}")
        have_historian = os.path.exists(os.path.join(bin_dir, "cstr-historian"))
        plant_args = []
        if args.io == "modbus":
            step[0] = "start the virtual PLC"
            map_file, port = start_vplc(svc, os.path.join(here, ".."), args.modbus_port)
            plant_args = ["--io", "modbus", "--io-config", map_file]
            step[0] = "start-up"
        start_loop(svc, db if have_historian else None, plant_args)
        if args.io == "modbus":
            source = f"modbus 127.0.0.1:{port} unit 1"
            if f"measurements from {source}" not in open(os.path.join(out, "plant.log"), errors="replace").read():
                raise DemoFailure(f"the plant does not declare its source as {source} (plant.log)")
            log(f"the plant's measurements come from {source}")
        hmi = start_hmi(svc, args, out, bin_dir)
        def restart(cid):  # one of CONTROLLERS, started anew (swap_once_more)
            start_controller(svc, cid)
        hold(svc, 3, "steady state under the PID")

        step[0] = "setpoint step"
        log("setpoint 1.117 -> 1.2 mol/L under the PID")
        r = cstrctl(svc, "setpoint", "1.2")
        log(f"  {r['message']}")
        hold(svc, args.hold, "PID tracks the new setpoint")

        step[0] = "swap to the hybrid"
        swap(svc, "hybrid", "pid -> hybrid", swaps, restart)
        hold(svc, args.hold, "hybrid in charge")

        step[0] = "feed disturbance"
        log("feed disturbance C_Af 10 -> 11 mol/L")
        r = cstrctl(svc, "disturb", "--caf", "11")
        log(f"  {r['message']}")
        hold(svc, args.hold, "hybrid rejects the disturbance")

        step[0] = "failover"
        log("kill -9 of the active controller (hybrid): the PID must take over by itself")
        svc.kill9("hybrid")
        wait_until("failover to pid", lambda: active_of(svc) == "pid", 15)
        log("  supervisor confirms pid in charge")
        hold(svc, 3, "PID after the failover")

        step[0] = "restart of the hybrid"
        log("restart the hybrid (it comes back as standby)")
        start_controller(svc, "hybrid")
        wait_until("the restarted hybrid to report alive", lambda: all_alive(svc, "hybrid"), 20)
        hold(svc, 3, "hybrid tracking in standby")

        step[0] = "swap to the restarted hybrid"
        swap(svc, "hybrid", "pid -> hybrid (restarted)", swaps, restart)
        hold(svc, args.hold / 2, "hybrid in charge again")

        step[0] = "swap to cascade-smc"
        if hmi:
            swap_from_hmi(svc, hmi, "cascade", "hybrid -> cascade-smc", swaps, restart)
        else:
            swap(svc, "cascade", "hybrid -> cascade-smc", swaps, restart)
        hold(svc, args.hold / 2, "cascade-smc in charge")

        step[0] = "feed disturbance under cascade-smc"
        log("feed disturbance C_Af 11 -> 10 mol/L under cascade-smc")
        r = cstrctl(svc, "disturb", "--caf", "10")
        log(f"  {r['message']}")
        hold(svc, args.hold, "cascade-smc rejects the disturbance")

        step[0] = "swap to mpc"
        def start_mpc(_cid="mpc"):  # at first, and again if its key exchange never ends (await_known)
            svc.start("mpc", "cstr-controller", *MPC)
        start_mpc()
        await_known(svc, ("mpc",), start_mpc)
        hold(svc, 2, "mpc tracking in standby")
        swap(svc, "mpc", "cascade-smc -> mpc", swaps, start_mpc)
        hold(svc, args.hold / 2, "mpc in charge")

        step[0] = "setpoint near the peak under mpc"
        log("setpoint 1.2 -> 1.26 mol/L under mpc, 0.006 below the yield peak")
        r = cstrctl(svc, "setpoint", "1.26")
        log(f"  {r['message']}")
        hold(svc, args.hold, "mpc settles near the peak")

        step[0] = "economic mode under mpc through a feed step"
        economic_mode(svc, args.hold)
        step[0] = "swap back from mpc"
        swap(svc, "cascade", "mpc -> cascade-smc", swaps, restart)
        hold(svc, args.hold / 2, "cascade-smc in charge after mpc")
        for label, b in swaps:  # both ways bumpless (issue 26: |bump| <= 1e-3 1/min)
            if "mpc" in label and b and abs(b.get("bump", 0.0)) > 1e-3:
                raise DemoFailure(f"swap {label}: bump {b.get('bump'):+.6f} 1/min, more than 1e-3")

        step[0] = "summary"
        events = (cstrctl(svc, "events", "--last", "1000").get("body") or {}).get("events", [])
        svc.check_alive()
        if args.keep_running:
            keep_running(svc)
    finally:
        vplc = svc.procs.get("vplc", (None,))[0]
        svc.stop_all(last=("vplc",))
        log("all services stopped")
    if args.io == "modbus":
        check_vplc(vplc, out)

    print()
    print("=" * 78)
    print("Summary")
    print("=" * 78)
    for label, b in swaps:
        if b:
            print(f"swap {label:28s} sample {b.get('sample')}, bump {b.get('bump'):+.6f} 1/min, "
                  f"{b.get('elapsed_ms')} ms after the request")
    codes = {}
    for e in events:
        codes[e.get("code")] = codes.get(e.get("code"), 0) + 1
    for code in ("failover", "failsafe.enter", "controller.changed", "command.refused.stale"):
        print(f"events {code:28s} {codes.get(code, 0)}")
    if args.io == "modbus":
        # The device's faults, each named by the plant (docs/field_io.md, "Faults"): on a loaded
        # host a late answer is a timeout and a reconnect; counted here, judged by the audit.
        for code in ("io.connected", "io.disconnected", "io.timeout", "io.bad_response", "io.reconnected",
                     "io.identity_mismatch", "io.address_refused"):
            print(f"events {code:28s} {codes.get(code, 0)}")
        # The map checks the device's identity and address before any write (docs/field_io.md,
        # "Security"): the vPLC is the device configured, so the plant must have said so.
        refused = [e.get("text", "") for e in events if e.get("code") in ("io.identity_mismatch", "io.address_refused")]
        if refused:
            raise DemoFailure("the plant refused the vPLC: " + "; ".join(refused[:3]))
        if not any("identifies as configured" in e.get("text", "") for e in events
                   if e.get("code") in ("io.connected", "io.reconnected")):
            raise DemoFailure("no io.connected event names the device's identity (the [identity] check did not run)")
    # The loop's own alarms (docs/operations.md, "Loop protection") must not fire on the demo's
    # ordinary steps, swaps and failover: each would be a false alarm an operator learns to ignore.
    loop_alarms = [e.get("text", "") for e in events if e.get("code") == "alarm.raised" and
                   e.get("text", "").split(":")[0] in LOOP_ALARMS]
    print(f"events {'alarm.raised (loop alarms)':28s} {len(loop_alarms)}")
    if loop_alarms:
        raise DemoFailure("loop alarms raised during the ordinary scenario: " + "; ".join(loop_alarms[:5]))
    if not have_historian:
        raise DemoFailure(f"{bin_dir}/cstr-historian is not built: nothing was recorded")
    step[0] = "verify the record"
    historian = os.path.join(bin_dir, "cstr-historian")
    r = subprocess.run([historian, "verify", "--db", db], capture_output=True, text=True)
    if r.returncode != 0:
        raise DemoFailure(f"cstr-historian verify --db {db} exited {r.returncode}: {(r.stderr or r.stdout).strip()}")
    print(f"\nrecord verified: {r.stdout.strip().splitlines()[-1] if r.stdout.strip() else db}")
    step[0] = "audit"
    r = subprocess.run([historian, "audit", "--db", db, "--out", out, "--name", "audit"], capture_output=True, text=True)
    report = os.path.join(out, "audit.json")
    if r.returncode not in (AUDIT_PASS, AUDIT_FINDINGS) or not os.path.exists(report):
        raise DemoFailure(f"cstr-historian audit --db {db} exited {r.returncode}: {(r.stderr or r.stdout).strip()}")
    audit = json.load(open(report))
    print_audit(audit)
    # The audit names what the measurements came from, as the plant declared it.
    declared = (audit.get("summary") or {}).get("plant_source")
    for s in audit.get("plant_sources", []):
        print(f"plant source: {s.get('description')}, declared by '{s.get('plant')}' at {s.get('time_utc')}")
    want = "modbus" if args.io == "modbus" else "simulator"
    if declared != want:
        raise DemoFailure(f"the audit states the plant's source as {declared!r}, not {want!r}")
    # A swap the plant never applied, asked again after a restart (swap_once_more): the audit names
    # that stretch as a disagreement, rightly; it is the demo's excused one.
    again = {b.get("controller") for label, b in swaps if "(asked again" in label and b}
    check_findings(audit, args.secure, again)
    # The historian re-runs every controller on the recorded measurements (C_A included): each
    # command cascade-smc and mpc sent must be its law's answer.
    for algorithm in ("cascade-smc", "mpc"):
        runs = [r for loop in loops_of(audit) for r in loop.get("reexecution", []) if r.get("algorithm") == algorithm]
        if not runs or not any(r.get("compared", 0) > 0 for r in runs):
            raise DemoFailure(f"the audit re-executed no {algorithm} command")
        for r in runs:
            if r.get("unexplained_count", 0) != 0 or r.get("error"):
                raise DemoFailure(f"{algorithm} re-execution: {r.get('unexplained_count')} unexplained commands "
                                  f"of {r.get('compared')}; {r.get('error') or ''}")
    pngs = [os.path.join(out, f) for f in sorted(os.listdir(out)) if f.startswith("audit") and f.endswith(".png")]
    if not pngs:
        raise DemoFailure(f"the audit drew no trend plot in {out}")
    print(f"\naudit report: {os.path.join(out, 'audit.md')}")
    for png in pngs:
        print(f"trend plot:   {png}")
    print(f"logs:         {out}")
    return 0


def check_vplc(p, out):
    """The vPLC, stopped by its pid (SIGTERM) and reaped, exited 0 and followed the plant's D: its
    log names the heartbeat it took D from and its scans."""
    text = open(os.path.join(out, "vplc.log"), errors="replace").read()
    if p is None or p.returncode != 0:
        raise DemoFailure(f"cstr-vplc exited with code {None if p is None else p.returncode} (vplc.log)")
    if "following the D register" not in text:
        raise DemoFailure("cstr-vplc never followed the plant's D: no heartbeat reached it (vplc.log)")
    m = re.search(r"stopped after (\d+) scans, (.*)", text)
    if not m:
        raise DemoFailure("cstr-vplc did not report its scans at exit (vplc.log)")
    # Both feed steps reached the device's process, not only the plant's published C_Af.
    for step in ("C_Af = 11 mol/L from its register (was 10)", "C_Af = 10 mol/L from its register (was 11)"):
        if step not in text:
            raise DemoFailure(f"the disturbance did not reach cstr-vplc: no '{step}' in vplc.log")
    # Stopped after the plant, the device loses the heartbeat once at the end: that one is no fault.
    at_stop = m.group(2).strip() == "in fail-safe"
    log(f"cstr-vplc (pid {p.pid}) stopped and reaped: {m.group(1)} scans, "
        f"{text.count('fail-safe, holding D') - at_stop} heartbeat loss(es) while the plant ran")


def check_findings(audit, secure, asked_again=()):
    """Prints every finding of the audit; fails on one the scenario must not have. A disagreement
    while the supervisor named a controller of `asked_again` (the plant never heard it, and the
    swap to it was asked again after a restart) is excused, and said so."""
    findings = (audit.get("findings") or {}).get("items", [])
    allowed = DEMO_FINDINGS_SECURE if secure else DEMO_FINDINGS
    print(f"\naudit verdict: {audit.get('summary', {}).get('verdict')}, {len(findings)} finding(s)")
    for f in findings:
        print(f"finding {f.get('kind'):26s} {f.get('from_utc')} to {f.get('to_utc')}: {f.get('text')}")
    held = sum(f.get("count", 0) for f in findings if f.get("kind") == "failsafe")

    def excused(f):
        return f.get("kind") == "controller.disagreement" and any(
            f"supervisor named '{c}'" in f.get("text", "") for c in asked_again)
    for f in filter(excused, findings):
        print(f"excused: {f.get('kind')}, the swap the plant never applied and the demo asked again")
    unexpected = [f for f in findings if f.get("kind") not in allowed and not excused(f) and
                  not (f.get("kind") == "failsafe" and held <= FAILSAFE_SAMPLES)]
    if unexpected:
        raise DemoFailure(f"the audit found what the demo's scenario must not have: "
                          + "; ".join(f"{f.get('kind')}: {f.get('text')}" for f in unexpected[:5]))


def loops_of(audit):
    """The audit's per-loop reports (an object keyed by loop id)."""
    loops = audit.get("loops") or {}
    return list(loops.values()) if isinstance(loops, dict) else list(loops)


def print_audit(a):
    """The parts of the historian's audit a plant engineer looks at first."""
    def fmt(v, p=3):
        return "n/a" if v is None else f"{v:.{p}f}"
    segs = a.get("segments") or a.get("performance") or []
    if segs:
        print("\nPer segment (from the historian's record; metric definitions in docs/metrics.md):")
        print(f"{'segment':34s} {'controller':10s} {'rise':>7s} {'settle':>7s} {'over%':>7s} {'IAE':>8s} {'ISE':>9s}")
        for s in segs:
            m = s.get("metrics", s)
            print(f"{str(s.get('label', s.get('kind', '')))[:34]:34s} {str(s.get('controller', ''))[:10]:10s} "
                  f"{fmt(m.get('rise_time')):>7s} {fmt(m.get('settling_time')):>7s} {fmt(m.get('overshoot_pct'), 2):>7s} "
                  f"{fmt(m.get('iae'), 4):>8s} {fmt(m.get('ise'), 5):>9s}")
    comp = a.get("completeness") or {}
    if comp:
        # Sentences, not the JSON (audit.json has it whole): samples per topic, losses, continuity.
        per_topic = ", ".join(f"{t.removeprefix('cstr/')} {n}" for t, n in sorted(comp.get("samples_per_topic", {}).items()))
        kinds = comp.get("missing_by_kind") or {}
        not_lost = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items()) if k in ("join", "not_owner"))
        print(f"\nRecorded samples: {per_topic}")
        print(f"Samples lost: {comp.get('samples_lost', 0)}" + (f" (not losses: {not_lost})" if not_lost else ""))
        for c in comp.get("measurement_continuity", []):
            print(f"Measurements of {c.get('loop')}: seq {c.get('first_seq')}..{c.get('last_seq')}, "
                  f"{c.get('received')} received, {c.get('missing')} missing")
    chain = a.get("verification") or a.get("chain") or {}
    if chain:
        print(f"Hash chain: {'intact' if chain.get('ok') else 'BROKEN'}, {chain.get('rows', 0)} rows, "
              f"head sha256 {str(chain.get('head_hash', ''))[:16]}...")
    for loop in loops_of(a):
        for r in loop.get("reexecution", []):
            print(f"re-execution {str(r.get('controller'))[:10]:10s} {str(r.get('algorithm'))[:12]:12s} "
                  f"{r.get('compared', 0)} compared, {r.get('explained', 0)} explained, "
                  f"{r.get('unexplained_count', 0)} unexplained")
    missed = a.get("control_periods_missed")
    if missed is not None:
        print(f"Control periods without a fresh command: {missed}")


if __name__ == "__main__":
    sys.exit(main())
