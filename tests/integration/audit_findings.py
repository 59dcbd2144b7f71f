#!/usr/bin/env python3
"""The audit of a recording with a real disagreement (ctest integration.audit_findings;
docs/historian.md, "Audit").

The loop (plant, pid, hybrid, supervisor) runs on a private domain with the plant's test fault
--fault-ignore-epoch-periods 150: after the swap to hybrid the plant keeps applying pid's command
for 150 samples. The supervisor sees the plant apply another controller than the one it named
and raises active.not-applied after its 1 s grace; the alarm clears when the plant follows, and
the test acknowledges it with cstrctl as user 'auditor'. The historian joins the running loop
after a setpoint, and records all the rest.

The audit must then exit 5 (PASS WITH FINDINGS) and show, on its first page and in audit.json,
the alarm with its acknowledgement and clear, the disagreement as a finding with its times, and
the record's true start: the setpoint and the choice of pid, received on joining, marked apart.
Every process is killed by pid and reaped, also on failure. Exit 0 on success, 1 with the reason.

Usage: audit_findings.py BIN_DIR
"""
import json
import os
import sqlite3
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from historian_disk_full import Fail, Run, measurement_rows, wait_for  # noqa: E402

FAULT_SAMPLES = 150  # above the audit's grace (100) and the supervisor's 1 s, below its 3 s follow
AUDIT_FINDINGS = 5   # cstr-historian audit: PASS WITH FINDINGS
JOINED_SETPOINT = "1.05"  # mol/L, requested before the historian starts


def query(db, sql):
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as c:
            return c.execute(sql).fetchall()
    except sqlite3.Error:
        return []


def alarm_events(db, code):
    return query(db, f"SELECT code FROM event WHERE code = '{code}' AND text LIKE 'active.not-applied%'")


def cstrctl(run, *args, check=True):
    """Its output; with check=False, whether it succeeded."""
    r = subprocess.run([str(run.bin / "cstrctl"), "--domain", run.domain, "--user", "auditor", *args],
                       capture_output=True, text=True, timeout=30)
    if not check:
        return r.returncode == 0
    if r.returncode != 0:
        raise Fail(f"cstrctl {' '.join(args)} exited {r.returncode}: {r.stdout}{r.stderr}")
    return r.stdout


def record(run, db):
    """The loop with the fault, a swap that the plant carries out late, the alarm acknowledged."""
    run.start("plant", "cstr-plant", "--fault-ignore-epoch-periods", str(FAULT_SAMPLES))
    run.start("pid", "cstr-controller", "--id", "pid", "--algorithm", "pid", "--priority", "10")
    run.start("supervisor", "cstr-supervisor", "--initial-controller", "pid")
    # A decision made before the recording: the historian joins a running loop and receives the
    # setpoint and the supervisor's choice of pid as durable history, not as recorded time.
    wait_for(f"the supervisor puts setpoint {JOINED_SETPOINT} in force before the historian starts",
             lambda: cstrctl(run, "setpoint", JOINED_SETPOINT, check=False), 60)
    run.start("historian", "cstr-historian", "record", "--db", str(db))
    wait_for("the historian records pid in charge",
             lambda: query(db, "SELECT 1 FROM measurement WHERE applied_controller = 'pid' LIMIT 1"), 60)
    # Only now: a controller commanding first and named second would meet the fault at start-up.
    run.start("hybrid", "cstr-controller", "--id", "hybrid", "--algorithm", "hybrid", "--priority", "5", "--set",
              "switching=sat", "--set", "phi=0.5")
    wait_for("the historian records hybrid's status",
             lambda: query(db, "SELECT 1 FROM controller_status WHERE controller_id = 'hybrid' LIMIT 1"), 30)
    cstrctl(run, "swap", "hybrid")
    wait_for("the plant applies hybrid",
             lambda: query(db, "SELECT 1 FROM measurement WHERE applied_controller = 'hybrid' LIMIT 1"), 20)
    wait_for("the supervisor raises active.not-applied", lambda: alarm_events(db, "alarm.raised"), 10)
    wait_for("active.not-applied clears", lambda: alarm_events(db, "alarm.cleared"), 10)
    cstrctl(run, "ack", "active.not-applied")
    wait_for("the acknowledgement is recorded", lambda: alarm_events(db, "alarm.acknowledged"), 10)
    rows = measurement_rows(db)
    wait_for("one more second of the loop", lambda: measurement_rows(db) > rows + 100, 10)
    run.stop_loop()
    for name in ("hybrid",):
        run.stop(name)


def check_audit(run, db, out):
    a = subprocess.run([str(run.bin / "cstr-historian"), "audit", "--db", str(db), "--out-dir", str(out),
                        "--no-png"], capture_output=True, text=True, timeout=120)
    if a.returncode != AUDIT_FINDINGS:
        raise Fail(f"audit exited {a.returncode}, not {AUDIT_FINDINGS} (PASS WITH FINDINGS): {a.stdout}{a.stderr}")
    j = json.loads((out / "audit.json").read_text())
    if j["summary"]["verdict"] != "PASS WITH FINDINGS":
        raise Fail(f"verdict {j['summary']['verdict']}")
    dis = [f for f in j["findings"]["items"] if f["kind"] == "controller.disagreement"]
    if len(dis) != 1 or not FAULT_SAMPLES - 5 <= dis[0]["count"] <= FAULT_SAMPLES + 20 or \
            "applied 'pid' while the supervisor named 'hybrid'" not in dis[0]["text"]:
        raise Fail(f"the disagreement is not one finding of about {FAULT_SAMPLES} samples: {dis}")
    alarm = [x for x in j["alarms"]["table"] if x["code"] == "active.not-applied"]
    if len(alarm) != 1 or not alarm[0]["acknowledged_by"].startswith("auditor") or not alarm[0]["cleared_utc"] or \
            not alarm[0]["raised_utc"]:
        raise Fail(f"active.not-applied is not in the alarm table raised, cleared and acknowledged by auditor: {alarm}")
    # The record starts with the recording; what was decided before it is marked, with no delay.
    joined = [e for e in j["loops"]["R1"]["timeline"] if e.get("joined")]
    if j["record"]["rows_received_on_joining"] < 2 or not any(e["kind"] == "setpoint" for e in joined) or \
            not any(e["kind"] == "swap" for e in joined) or any("delay_ms" in e for e in joined):
        raise Fail(f"the setpoint and the choice of pid made before recording are not marked as received on "
                   f"joining, without a delay: record {j['record']}, joined {joined}")
    if not j["record"]["recording_started_utc"] < j["record"]["first_measurement_utc"] or \
            not all(e["time_utc"] < j["record"]["recording_started_utc"] for e in joined):
        raise Fail(f"the record's start is not the recording's: {j['record']}, joined {joined}")
    page = "\n".join((out / "audit.md").read_text().splitlines()[:60])
    for must in ("# Historian audit: PASS WITH FINDINGS", "## Findings", "| controller.disagreement | R1 | " +
                 dis[0]["from_utc"] + " | " + dis[0]["to_utc"], "## Alarms", "active.not-applied",
                 "by " + alarm[0]["acknowledged_by"] + " at " + alarm[0]["acknowledged_utc"]):
        if must not in page:
            raise Fail(f"not on the first page: {must!r}\n{page}")
    if "Record: recorded from " + j["record"]["recording_started_utc"] not in page:
        raise Fail(f"the first page does not give the recording's start\n{page}")
    return (f"audit exit {a.returncode}: {len(joined)} rows received on joining; disagreement of {dis[0]['count']} samples from {dis[0]['from_utc']} to "
            f"{dis[0]['to_utc']}; active.not-applied raised {alarm[0]['raised_utc']}, cleared "
            f"{alarm[0]['cleared_utc']}, acknowledged by {alarm[0]['acknowledged_by']}")


def main():
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    with tempfile.TemporaryDirectory(prefix="audit-findings-") as tmp:
        work = Path(tmp)
        run = Run(sys.argv[1], work)
        try:
            record(run, work / "h.db")
            print("audit_findings: " + check_audit(run, work / "h.db", work / "audit"))
            return 0
        except Fail as e:
            print(f"audit_findings: FAILED: {e}")
            for name in ("plant", "supervisor"):
                log = work / f"{name}.log"
                if log.exists():
                    print(f"--- {name}.log (end)\n{log.read_text(errors='replace')[-1500:]}")
            return 1
        finally:
            run.stop_all()


if __name__ == "__main__":
    sys.exit(main())
