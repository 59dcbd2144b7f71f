#!/usr/bin/python3
"""Loop protection, live: the sequence that once lost the reactor past its yield peak, run on the
real services, with the peak guard's view of every sample drawn as a PNG.

The plant, pid, hybrid (switching=sat phi=0.5) and cascade-smc controllers and the supervisor run
on a private DDS domain. Under the hybrid: C_Af 11 mol/L, setpoint 1.3 mol/L (reachable there),
C_Af 10 mol/L (1.3 is not: the loop must hold the reachable maximum and stand setpoint.unreachable),
then setpoint 1.2 mol/L (the alarm clears; C_B settles). The start past the peak and the way back
are tests/unit/test_peak_guard.cpp's (FoundPastThePeakItSteersBackBumplessly).

`cstrctl --json status` is read about four times a second: C_B, D, the requested setpoint and the one in force,
the guard's limit and the peak D* (the supervisor's PeakGuard, the controllers' own rule), and the
standing alarms. Writes OUT/loop_protection.csv and OUT/loop_protection.png, prints the measured
times, and exits 1 if the loop did not do what docs/operations.md ("Loop protection") says.

Usage: scripts/loop_protection.py [--build DIR] [--out DIR] [--domain N]
"""
import argparse
import csv
import os
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from demo import DemoFailure, Services, cstrctl, log, wait_until  # noqa: E402


def sample(svc, t0):
    body = cstrctl(svc, "status", check=False).get("body") or {}
    plant = body.get("plant") or {}
    peak = plant.get("peak") or {}
    if not peak:
        return None
    return {
        "t": time.monotonic() - t0,
        "c_b": plant["c_b"],
        "d": plant["u_applied"],
        "c_af": plant["c_af"],
        "requested": peak["setpoint_requested"],
        "in_force": peak["setpoint_in_force"],
        "d_limit": peak["d_limit"],
        "d_peak": peak["d_peak"],
        "alarms": " ".join(a["code"] for a in body.get("alarms", [])),
    }


class Sampler:
    """Four threads each asking `cstrctl --json status` in turn: one answer takes about a second
    (a DDS participant is made and discovered each time), so four give a sample every ~0.25 s."""

    def __init__(self, svc, t0, threads=4):
        self.svc, self.t0, self.rows, self.lock = svc, t0, [], threading.Lock()
        self.stop = threading.Event()
        self.threads = [threading.Thread(target=self.loop, args=(i,), daemon=True) for i in range(threads)]
        for t in self.threads:
            t.start()

    def loop(self, i):
        time.sleep(0.25 * i)
        while not self.stop.is_set():
            row = sample(self.svc, self.t0)
            if row:
                with self.lock:
                    self.rows.append(row)

    def newest(self):
        with self.lock:
            return max(self.rows, key=lambda r: r["t"]) if self.rows else None

    def all(self):
        self.stop.set()
        for t in self.threads:
            t.join()
        return sorted(self.rows, key=lambda r: r["t"])


def wait_for(sampler, what, cond, timeout, hold=0.0):
    """Waits until every sample of the last `hold` seconds (at least one) satisfies cond, so that
    a trajectory passing through the target does not count as settled; returns the seconds from
    the call to the first sample of that stretch."""
    start = time.monotonic() - sampler.t0
    while time.monotonic() - sampler.t0 - start < timeout:
        with sampler.lock:
            rows = sorted((r for r in sampler.rows if r["t"] > start), key=lambda r: r["t"])
        since = None
        for r in rows:
            since = (since if since is not None else r["t"]) if cond(r) else None
        if since is not None and rows[-1]["t"] - since >= hold:
            return since - start
        time.sleep(0.05)
    raise DemoFailure(f"timed out after {timeout} s waiting for {what}; last: {sampler.newest()}")


def plot(rows, marks, png):
    data = tempfile.NamedTemporaryFile("w", suffix=".dat", delete=False)
    for r in rows:
        data.write(f"{r['t']:.3f} {r['c_b']:.6f} {r['requested']:.6f} {r['in_force']:.6f} {r['d']:.6f} "
                   f"{r['d_limit']:.6f} {r['d_peak']:.6f}\n")
    data.close()
    # Labels at alternating heights, so that two marks close in time stay readable.
    arrows = "\n".join(f'set arrow from {t:.2f}, graph 0 to {t:.2f}, graph 1 nohead dt 3 lc rgb "#888888"\n'
                       f'set label "{label}" at {t + 0.3:.2f}, graph {0.95 - 0.07 * (i % 2):.2f} font ",9" '
                       f'tc rgb "#555555"' for i, (t, label) in enumerate(marks))
    script = f"""
set terminal pngcairo size 1100,760 font ",10" noenhanced
set output "{png}"
set multiplot layout 2,1 title "Loop protection, live (hybrid in charge): the guard keeps D left of the yield peak"
set grid
set key outside right
set xlabel ""
set ylabel "C_B [mol/L]"
{arrows}
plot "{data.name}" u 1:2 w l lw 2 lc rgb "#1f77b4" t "C_B", \\
     "" u 1:3 w l dt 2 lw 1.5 lc rgb "#ef6c00" t "setpoint requested", \\
     "" u 1:4 w l lw 1.5 lc rgb "#c62828" t "setpoint in force"
set xlabel "wall time [s] (1 model min per s)"
set ylabel "D [1/min]"
set yrange [0.4:1.4]
plot "{data.name}" u 1:5 w l lw 2 lc rgb "#2ca02c" t "D applied", \\
     "" u 1:6 w l dt 2 lw 1.5 lc rgb "#9467bd" t "guard limit 0.97 D*", \\
     "" u 1:7 w l dt 4 lw 1.5 lc rgb "#000000" t "yield peak D*"
unset multiplot
"""
    subprocess.run(["gnuplot"], input=script, text=True, check=True)
    os.unlink(data.name)


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default=os.path.join(root, "build"), help="build directory (default: build)")
    ap.add_argument("--out", default=os.path.join(root, "build", "loop-protection"), help="output directory")
    ap.add_argument("--domain", type=int, default=os.getpid() % 150 + 60, help="DDS domain id (default: from pid)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    svc = Services(os.path.join(a.build, "bin"), a.out, a.domain)
    rows, marks, times, sampler = [], [], {}, None
    try:
        svc.start("plant", "cstr-plant", "--log-level", "warn")
        svc.start("pid", "cstr-controller", "--id", "pid", "--algorithm", "pid", "--priority", "10")
        svc.start("hybrid", "cstr-controller", "--id", "hybrid", "--algorithm", "hybrid", "--priority", "5",
                  "--set", "switching=sat", "--set", "phi=0.5")
        svc.start("cascade", "cstr-controller", "--id", "cascade", "--algorithm", "cascade-smc", "--priority", "3")
        svc.start("supervisor", "cstr-supervisor", "--initial-controller", "hybrid")
        wait_until("the hybrid in charge", lambda: (cstrctl(svc, "status", check=False).get("body") or {})
                   .get("active", {}).get("id") == "hybrid", 30)
        t0 = time.monotonic()
        sampler = Sampler(svc, t0)
        wait_for(sampler, "a first sample", lambda r: True, 10)

        def step(label, *args):
            cstrctl(svc, *args)
            marks.append((time.monotonic() - t0, label))
            log(label)

        step("C_Af 11", "disturb", "--caf", "11")
        time.sleep(1.0)  # its own mark, apart from the setpoint's
        step("setpoint 1.3", "setpoint", "1.3")
        times["at 1.3"] = wait_for(sampler, "C_B at 1.3", lambda r: abs(r["c_b"] - 1.3) < 0.005, 60, hold=2)
        step("C_Af 10", "disturb", "--caf", "10")
        times["at the maximum"] = wait_for(
            sampler, "C_B at the reachable maximum with setpoint.unreachable standing",
            lambda r: abs(r["c_b"] - r["in_force"]) < 0.005 and "setpoint.unreachable" in r["alarms"], 60, hold=2)
        step("setpoint 1.2", "setpoint", "1.2")
        times["at 1.2"] = wait_for(
            sampler, "C_B at 1.2 and the alarm cleared",
            lambda r: abs(r["c_b"] - 1.2) < 0.005 and "setpoint.unreachable" not in r["alarms"], 60, hold=2)
        rows = sampler.all()
        max_d = max(r["d"] for r in rows)
        limit = min(r["d_limit"] for r in rows)
        svc.check_alive()
        if max_d > limit + 1e-6:
            raise DemoFailure(f"D reached {max_d:.4f} 1/min, above the guard's limit {limit:.4f}")
    except (DemoFailure, RuntimeError, subprocess.SubprocessError) as e:
        log(f"FAILED: {e}")
        return 1
    finally:
        if sampler:
            sampler.stop.set()
        svc.stop_all()
    with open(os.path.join(a.out, "loop_protection.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    png = os.path.join(a.out, "loop_protection.png")
    plot(rows, marks, png)
    held = [r for r in rows if "setpoint.unreachable" in r["alarms"]]
    log(f"C_B at 1.3 after {times['at 1.3']:.1f} s; after C_Af 10, at the reachable maximum "
        f"{held[-1]['in_force']:.4f} mol/L in {times['at the maximum']:.1f} s; at 1.2 in {times['at 1.2']:.1f} s; "
        f"max D {max_d:.4f} 1/min (guard limit {limit:.4f}, peak D* {min(r['d_peak'] for r in rows):.4f})")
    log(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
