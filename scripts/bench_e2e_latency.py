#!/usr/bin/python3
"""The loop's field-to-field latency through the virtual PLC against the simulator's, in one run
(docs/field_io.md, "Timing"). Each repeat runs the same loop twice, back to back so that both share
the host's load: cstr-plant with its simulator, then cstr-plant --io modbus against cstr-vplc on a
free loopback port; pid controls it in both (no supervisor: the one controller owns the loop).
The plant records, per answered sample k (cstr-plant --e2e-latency-out):

  sensor to command   from the start of reading sample k from the field I/O (the Modbus poll, or
                      the simulator's CVODE period) to the plant taking pid's command answering k:
                      the read, the publish, the controller and the DDS round trip;
  sensor to actuator  to the end of writing that command to the field I/O, at the next tick: one
                      period of the plant's sampling plus the write (a Modbus request, or nothing).

Ratios (modbus / simulator) are per repeat, then the median. Every process is stopped by its pid
and reaped, also on failure. Exit 0 with the report (and --json FILE), 1 naming what failed.
--check (ctest integration.field_io_e2e_latency) also fails unless, for both backends, the
median sensor-to-actuator latency is one period (10 +- 1 ms: the plant's sampling, not the
backend, sets it) and the median command was taken within half the period it answers (a p99
would fail on any host stall in a 5 s run).

Usage: scripts/bench_e2e_latency.py [--build DIR] [--seconds S] [--repeats N] [--domain D] [--json FILE]
                                    [--check]
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import demo  # noqa: E402  (terminate: how every script here stops a process)
WARMUP = 200  # samples: start-up (discovery, the device's first answers) is not the loop's latency


class Fail(RuntimeError):
    pass


def free_port():
    for port in demo.VPLC_PORTS:  # the team's range for manual Modbus runs
        if demo.port_free(port):
            return port
    raise Fail("no free loopback port in 15020..15099")


def pct(xs, q):
    s = sorted(xs)
    return s[min(len(s) - 1, int(q / 100.0 * len(s)))]


def summary(xs):
    return {"n": len(xs), "p50_us": pct(xs, 50), "p99_us": pct(xs, 99), "max_us": max(xs)}


class Procs:
    def __init__(self, work):
        self.work, self.procs = work, []

    def start(self, name, cmd):
        log = open(os.path.join(self.work, name + ".log"), "w")
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        self.procs.append((p, log))
        return p

    def stop(self, p):
        demo.terminate(p)

    def stop_all(self):
        for p, log in reversed(self.procs):
            self.stop(p)
            log.close()
        self.procs = []


def one_run(bin_dir, work, backend, seconds, domain, procs):
    """One loop of `seconds`; returns the two latency lists [us] after the warm-up."""
    prefix = os.path.join(work, f"{backend}-{domain}")
    plant = [os.path.join(bin_dir, "cstr-plant"), "--domain", str(domain), "--duration", str(seconds),
             "--e2e-latency-out", prefix, "--stats-out", prefix + ".json", "--log-level", "warn"]
    if backend == "modbus":
        port = free_port()
        template = open(os.path.join(HERE, "..", "deploy", "config", "field-io-vplc.toml")).read()
        map_file = prefix + ".toml"
        with open(map_file, "w") as f:
            f.write(re.sub(r"(?m)^port = \d+", f"port = {port}", template))
        vplc = procs.start(f"vplc-{domain}", [os.path.join(bin_dir, "cstr-vplc"), "--io-config", map_file,
                                              "--listen", f"127.0.0.1:{port}"])
        vlog = os.path.join(work, f"vplc-{domain}.log")
        end = time.monotonic() + 10
        while "listening on" not in open(vlog).read():
            if vplc.poll() is not None or time.monotonic() > end:
                raise Fail(f"cstr-vplc did not listen on {port}: {open(vlog).read()[-500:]}")
            time.sleep(0.05)
        plant += ["--io", "modbus", "--io-config", map_file]
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    procs.start(f"pid-{backend}-{domain}", [os.path.join(bin_dir, "cstr-controller"), "--domain", str(domain), "--id",
                                            "pid", "--algorithm", "pid", "--log-level", "warn"])
    p = procs.start(f"plant-{backend}-{domain}", plant)
    try:
        p.wait(timeout=seconds + 60)
    except subprocess.TimeoutExpired:
        raise Fail(f"the {backend} plant did not end within {seconds + 60} s")
    procs.stop_all()
    if p.returncode != 0:
        raise Fail(f"the {backend} plant exited {p.returncode}: "
                   f"{open(os.path.join(work, f'plant-{backend}-{domain}.log')).read()[-800:]}")
    out = []
    for kind in ("sensor-to-command", "sensor-to-actuator"):
        xs = [float(x) for x in open(f"{prefix}.{kind}").read().split()][WARMUP:]
        if len(xs) < 100:
            raise Fail(f"{backend}: only {len(xs)} {kind} latencies after the warm-up (is pid answering?)")
        out.append(xs)
    stats = json.load(open(prefix + ".json"))
    return out, stats


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default=os.path.join(HERE, "..", "build"))
    ap.add_argument("--seconds", type=float, default=20.0, help="wall seconds per run (1 model min per s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--domain", type=int, default=200 + os.getpid() % 30)
    ap.add_argument("--json")
    ap.add_argument("--check", action="store_true", help="fail unless the latencies are within the period (see above)")
    a = ap.parse_args()
    bin_dir = os.path.join(os.path.abspath(a.build), "bin")
    results = {"simulator": [], "modbus": []}
    with tempfile.TemporaryDirectory(prefix="bench_e2e-") as work:
        procs = Procs(work)
        try:
            for rep in range(a.repeats):
                for backend in ("simulator", "modbus"):
                    load = open("/proc/loadavg").read().split()[0]
                    print(f"bench_e2e_latency: repeat {rep + 1}/{a.repeats}, {backend}, {a.seconds:g} s "
                          f"(load {load})", flush=True)
                    (cmd, act), stats = one_run(bin_dir, work, backend, a.seconds, a.domain, procs)
                    results[backend].append({"sensor_to_command": summary(cmd), "sensor_to_actuator": summary(act),
                                             "failsafe_samples": stats.get("failsafe_samples"),
                                             "samples": stats.get("samples"), "load": float(load)})
        except Fail as e:
            print(f"bench_e2e_latency: FAIL: {e}", file=sys.stderr)
            return 1
        finally:
            procs.stop_all()
    report = {"seconds": a.seconds, "repeats": a.repeats, "period_ms": 10.0, "warmup_samples": WARMUP,
              "runs": results, "ratio_modbus_over_simulator": {}}
    print(f"\n{'':22s} {'backend':10s} {'n':>6s} {'p50 us':>9s} {'p99 us':>9s} {'max us':>9s}")
    for kind in ("sensor_to_command", "sensor_to_actuator"):
        for backend in ("simulator", "modbus"):
            for r in results[backend]:
                s = r[kind]
                print(f"{kind.replace('_', ' '):22s} {backend:10s} {s['n']:6d} {s['p50_us']:9.0f} {s['p99_us']:9.0f} "
                      f"{s['max_us']:9.0f}")
        ratios = {}
        for q in ("p50_us", "p99_us", "max_us"):
            per = [m[kind][q] / s[kind][q] for m, s in zip(results["modbus"], results["simulator"])]
            ratios[q.removesuffix("_us")] = statistics.median(per)
        report["ratio_modbus_over_simulator"][kind] = ratios
        print(f"{'':22s} modbus / simulator (median of {a.repeats}): p50 {ratios['p50']:.2f}, "
              f"p99 {ratios['p99']:.2f}, max {ratios['max']:.2f}")
    fs = {b: sum(r["failsafe_samples"] or 0 for r in results[b]) for b in results}
    print(f"fail-safe samples: simulator {fs['simulator']}, modbus {fs['modbus']}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(report, f, indent=2)
    if a.check:
        bad = []
        for backend, runs in results.items():
            for r in runs:
                act, cmd = r["sensor_to_actuator"]["p50_us"], r["sensor_to_command"]["p50_us"]
                if not 9000 <= act <= 11000:
                    bad.append(f"{backend}: sensor to actuator p50 {act:.0f} us, not one period (10 +- 1 ms)")
                if cmd >= 5000:
                    bad.append(f"{backend}: sensor to command p50 {cmd:.0f} us, not within half the 10 ms period")
        if bad:
            print("bench_e2e_latency: FAIL: " + "; ".join(bad), file=sys.stderr)
            return 1
        print("bench_e2e_latency: check passed: sensor to actuator one period, commands within half of it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
