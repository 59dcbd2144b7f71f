#!/usr/bin/env python3
"""A measured feed through the virtual PLC (ctest integration.field_io_analyser; docs/field_io.md).

cstr-vplc serves the reactor with deploy/config/field-io-vplc-analyser.toml ([c_af] an input
register: the feed analyser) and --c-af 10.5; cstr-plant --io modbus reads it, pid and the
supervisor run on a private DDS domain. The test

1. waits until the plant publishes the measured C_Af (10.5 mol/L, not its nominal 10) in
   Measurement.c_af, as `cstrctl status` shows it;
2. asks for a feed disturbance (cstrctl disturb 12): the plant must refuse it with
   disturbance.refused saying the feed is measured by the device, and keep publishing the
   measured 10.5 (never 12); the supervisor must end the request on that refusal, so cstrctl
   exits 1 with the plant's reason well within its 5 s timeout.

Every process is killed by its pid and reaped, also on failure; waits are on conditions with
deadlines. Exit 0 on success, 1 with the reason.

Usage: field_io_analyser.py BIN_DIR SOURCE_DIR
"""
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from field_io_loop import free_port, map_on_port, report_failure, start_vplc, status, stop_loop  # noqa: E402
from historian_disk_full import Fail, Run, wait_for  # noqa: E402

MEASURED = 10.5  # mol/L, the analyser's reading (--c-af)
REQUESTED = 12.0  # mol/L, the disturbance the plant must refuse


def plant_c_af(run):
    s = status(run)
    return s.get("body", {}).get("plant", {}).get("c_af") if s else None


def main():
    bin_dir, source = Path(sys.argv[1]), Path(sys.argv[2])
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    with tempfile.TemporaryDirectory(prefix="field_io_analyser-") as tmp:
        work = Path(tmp)
        run = Run(bin_dir, work)
        run.domain = str(20 + os.getpid() % 200)
        port = free_port()
        map_file = map_on_port(source, "field-io-vplc-analyser.toml", work, port)
        try:
            start_vplc(run, map_file, port, "--c-af", str(MEASURED))
            run.start("plant", "cstr-plant", "--io", "modbus", "--io-config", str(map_file))
            run.start("pid", "cstr-controller", "--id", "pid", "--algorithm", "pid", "--priority", "10")
            run.start("supervisor", "cstr-supervisor", "--initial-controller", "pid")
            wait_for("the plant declares its source", lambda: f"source modbus 127.0.0.1:{port}" in run.log("plant"), 20)
            wait_for(f"the plant publishes the measured C_Af = {MEASURED}",
                     lambda: abs((plant_c_af(run) or 0.0) - MEASURED) < 1e-6, 60)

            at_request = len(run.log("plant"))
            started = time.monotonic()
            # In the background: the supervisor forwards it, and the plant's refusal ends the request
            # (before cstrctl's 5 s, which would be a timeout: exit 4).
            run.procs["cstrctl"] = subprocess.Popen(
                [str(bin_dir / "cstrctl"), "--domain", run.domain, "--timeout", "5", "disturb", str(REQUESTED)],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            refusal = re.compile(r"disturbance\.refused: C_Af = 12\.0+ mol/L from .* refused: the feed is measured "
                                 rf"by the device \(modbus 127\.0\.0\.1:{port} unit 1\)")
            wait_for("the plant refuses the disturbance, naming the device",
                     lambda: refusal.search(run.log("plant")[at_request:]), 20)
            refused_s = time.monotonic() - started
            ctl = run.procs.pop("cstrctl")
            answer = ctl.communicate(timeout=60)[0].strip().splitlines()
            answered_s = time.monotonic() - started
            if ctl.returncode != 1 or not any("refused by plant" in line and "measured by the device" in line
                                              for line in answer):
                raise Fail(f"cstrctl disturb on a measured feed: exit {ctl.returncode} (want 1, refused by the "
                           f"plant): {answer}")
            if answered_s > 4.5:
                raise Fail(f"cstrctl's refusal took {answered_s:.1f} s: the request ran to its timeout")
            c_af = plant_c_af(run)
            if c_af is None or abs(c_af - MEASURED) > 1e-6:
                raise Fail(f"after the refusal the plant publishes C_Af = {c_af}, not the measured {MEASURED}")
            if "disturbance.applied" in run.log("plant"):
                raise Fail("the plant applied a disturbance to a measured feed")
            stop_loop(run)
            print(f"field_io_analyser: measured C_Af = {MEASURED} published; disturb {REQUESTED} refused "
                  f"{refused_s:.2f} s after the request, C_Af still {c_af}; cstrctl exit {ctl.returncode} "
                  f"{answered_s:.2f} s after the request: {answer[-1] if answer else ''}")
            return 0
        except Fail as e:
            return report_failure(run, "field_io_analyser", e)
        finally:
            run.stop_all()


if __name__ == "__main__":
    sys.exit(main())
