#!/usr/bin/env python3
"""The command-line grammar every executable shares (docs/operations.md), checked case by case.

Each case runs one command and asserts its exit code and what it printed. Run by ctest as
cli.contract with the build's bin/ directory; no supervisor runs, so cstrctl's requests time out.
"""
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

BIN = Path(sys.argv[1])
failures = []


def run(exe, *args, cwd=None):
    r = subprocess.run([str(BIN / exe), *args], capture_output=True, text=True, timeout=60, cwd=cwd)
    return r.returncode, r.stdout, r.stderr


def check(name, ok, detail=""):
    print(("ok    " if ok else "FAIL  ") + name)
    if not ok:
        failures.append(name)
        print("      " + detail.replace("\n", "\n      ")[:2000])


def expect(name, exe, args, code, stdout=None, stderr=None, one_json=False):
    """Runs exe args; checks the exit code, regexes on stdout/stderr, and that stdout is one JSON
    document whose "code" is the exit code. Returns the parsed document (or None)."""
    rc, out, err = run(exe, *args)
    detail = f"$ {exe} {' '.join(args)}\nexit {rc}\nstdout: {out}\nstderr: {err}"
    good = rc == code
    good = good and (stdout is None or re.search(stdout, out, re.S) is not None)
    good = good and (stderr is None or re.search(stderr, err, re.S) is not None)
    doc = None
    if one_json:
        try:
            doc = json.loads(out)  # raises on no document, and on two documents
            good = good and doc.get("code") == rc and doc.get("ok") is (rc == 0)
        except (json.JSONDecodeError, AttributeError):
            good = False
    check(name, good, detail)
    return doc


def expect_doc(name, exe, args, code, **fields):
    """Runs exe args; checks the exit code and that stdout is exactly one JSON document holding
    `fields` (a value, or a regex for a string). Returns the document (or None)."""
    rc, out, err = run(exe, *args)
    doc = None
    try:
        doc = json.loads(out)  # raises on no document, and on two documents
        good = rc == code and isinstance(doc, dict)
        for k, v in fields.items():
            got = doc.get(k) if isinstance(doc, dict) else None
            good = good and (re.search(v, got) is not None if isinstance(v, str) and isinstance(got, str) else got == v)
    except json.JSONDecodeError:
        good = False
    check(name, good, f"$ {exe} {' '.join(args)}\nexit {rc}\nstdout: {out}\nstderr: {err}")
    return doc


def one_line(text):
    return len(text.strip().splitlines()) == 1


with tempfile.TemporaryDirectory() as tmp:
    tmp = Path(tmp)
    domain = str(100 + os.getpid() % 100)  # nobody answers on it: cstrctl times out

    # cstr-historian: options in any position, as in cstrctl.
    db = str(tmp / "h.db")
    expect("historian bench makes a chained file", "cstr-historian", ["bench", "--out", db, "--rows", "200"], 0)
    before = expect("historian verify --db X", "cstr-historian", ["verify", "--db", db, "--json"], 0, stdout='"ok": true')
    expect("historian --db X verify (option before the subcommand)", "cstr-historian", ["--db", db, "verify", "--json"],
           0, stdout='"ok": true')
    expect("historian --log-level warn --db X verify", "cstr-historian", ["--log-level", "warn", "--db", db, "verify"], 0)
    expect("historian --domain before record is accepted; one sentence", "cstr-historian",
           ["--domain", domain, "record", "--db", str(tmp / "r.db"), "--seconds", "0.5"], 0,
           stdout=r"^recorded \d+ samples into \S*r\.db: \d+ lost, .* commits \(the longest [\d.]+ ms\)\n$")
    expect_doc("historian record --json is one document", "cstr-historian",
               ["record", "--domain", domain, "--db", str(tmp / "r2.db"), "--seconds", "0.5", "--json"], 0, lost=0)

    # Every subcommand: one sentence on success (stderr where stdout is data), one document with --json.
    expect("historian bench: one sentence", "cstr-historian", ["bench", "--out", str(tmp / "b.db"), "--rows", "50"], 0,
           stdout=r"^wrote \S*b\.db: 50 rows batched \(synchronous normal\) in [\d.]+ s, \d+ rows/s, [\d.]+ CPU-s\n$")
    expect_doc("historian bench --json", "cstr-historian",
               ["bench", "--out", str(tmp / "b2.db"), "--rows", "50", "--json"], 0, rows=50, mode="batched")
    expect("historian verify: one line, OK", "cstr-historian", ["verify", "--db", db], 0,
           stdout=r"^OK: \d+ rows in 1 file\(s\), chain intact; [^\n]*\n$")
    # A wrong anchor: one verdict, FAILED, never OK beside it (exit 1); the document says the same.
    rc, out, err = run("cstr-historian", "verify", "--db", db, "--expect-head", "0" * 64)
    check("historian verify, wrong anchor: FAILED only, exit 1",
          rc == 1 and out.startswith("FAILED: the chain does not match the anchor") and "OK" not in out and one_line(out),
          f"exit {rc}\n{out}{err}")
    expect_doc("historian verify --json, wrong anchor: ok false", "cstr-historian",
               ["verify", "--db", db, "--expect-head", "0" * 64, "--json"], 1, ok=False, expected_head_matches=False)
    span = r"source time \d{4}-\d\d-\d\dT[\d:.]+Z to \d{4}-\d\d-\d\dT[\d:.]+Z"
    expect("historian export --csv FILE: file, rows, time span", "cstr-historian",
           ["export", "--db", db, "--topic", "measurement", "--csv", str(tmp / "m.csv")], 0,
           stdout=rf"^wrote \S*m\.csv: 200 rows of measurement, {span}\n$")
    rc, out, err = run("cstr-historian", "export", "--db", db, "--topic", "measurement", "--csv", "-")
    check("historian export --csv -: the CSV on stdout, the sentence on stderr",
          rc == 0 and out.startswith("src_utc,rid,") and re.search(rf"^wrote standard output: 200 rows of measurement, {span}\n$",
                                                                 err) is not None, f"exit {rc}\n{out[:300]}\n{err}")
    expect("historian export --csv - --json is refused", "cstr-historian",
           ["export", "--db", db, "--topic", "measurement", "--csv", "-", "--json"], 2, stderr="standard output")
    expect("historian export --mcap: file, messages, time span", "cstr-historian",
           ["export", "--db", db, "--mcap", str(tmp / "m.mcap")], 0,
           stdout=rf"^wrote \S*m\.mcap: \d+ messages on \d+ topic\(s\), {span} \(chain verified first\)\n$")
    expect_doc("historian export --mcap --json", "cstr-historian",
               ["export", "--db", db, "--mcap", str(tmp / "m.mcap"), "--overwrite", "--json"], 0, verified=True)
    expect("historian audit: one sentence with the verdict and the files", "cstr-historian",
           ["audit", "--db", db, "--out-dir", str(tmp / "audit"), "--no-png"], 0,
           stdout=r"^audit PASS: chain intact, 0 samples lost, 0 commands unexplained, 0 findings, \d+ alarms; wrote "
                  r"\S*audit\.md, "
                  r"\S*audit\.json\n$")
    expect_doc("historian audit --json", "cstr-historian",
               ["audit", "--db", db, "--out-dir", str(tmp / "audit"), "--no-png", "--json"], 0, verdict="PASS")
    replay = ["replay", "--db", db, "--domain", domain, "--rate", "max", "--probe", "0.3"]
    expect("historian replay: one sentence", "cstr-historian", replay, 0,
           stdout=r"^replayed 200 samples on domain \d+: [\d.]+ s of record in [\d.]+ s \([\d.]+ times the recorded "
                  r"pace\)\n$")
    expect_doc("historian replay --json", "cstr-historian", replay + ["--json"], 0, published=200)
    expect("historian replay: nobody listening within --wait-timeout is exit 4", "cstr-historian",
           replay + ["--wait-readers", "1", "--wait-timeout", "0.5"], 4, stderr=r"fewer than 1 reader\(s\)")
    expect("historian schema: the DDL on stdout, the sentence on stderr", "cstr-historian", ["schema"], 0,
           stdout=r"^-- cstr-historian schema version \d+.*CREATE TABLE", stderr=r"^schema version \d+: \d+ tables\n$")
    expect_doc("historian schema --json", "cstr-historian", ["schema", "--json"], 0, application_id=0x43535452)

    # Config files: read wherever --config stands; a bad key names the file, the key and the keys.
    bad_value = tmp / "bad-value.toml"
    bad_value.write_text("[record]\ncommit-ms = -5\n")
    for where, args in (("before", ["--config", str(bad_value), "record", "--db", db]),
                        ("after", ["record", "--db", db, "--config", str(bad_value)])):
        expect(f"historian --config {where} record is read (a bad value is refused)", "cstr-historian", args, 2,
               stderr=r"commit_ms = -5 is out of range")
    unknown = tmp / "unknown.toml"
    unknown.write_text("[record]\nno-such-key = 1\n")
    expect("historian config: unknown key named with the allowed keys", "cstr-historian",
           ["record", "--config", str(unknown), "--db", db], 2,
           stderr=r"config file '.*unknown\.toml': key 'record\.no-such-key' is unknown; allowed in \[record\]: .*"
                  r"commit-ms.*seconds")
    top = tmp / "top.toml"
    top.write_text("no-such-key = 1\n")
    expect("plant config: unknown key at the top level", "cstr-plant", ["--config", str(top)], 2,
           stderr=r"key 'no-such-key' is unknown; allowed at the top level: .*period")

    # Help texts: what is required has no default to show; the audit names its directory --out-dir.
    expect("historian replay --help shows no default for the required --domain", "cstr-historian",
           ["replay", "--help"], 0, stdout=r"--domain INT:INT in \[0 - 232\] REQUIRED")
    rc, out, _ = run("cstr-historian", "replay", "--help")
    check("historian replay --help: no '=0' on --domain", "=0 REQUIRED" not in out, out)
    expect("historian audit --out-dir", "cstr-historian", ["audit", "--help"], 0, stdout=r"--out-dir,--out")
    expect("historian record --seconds is wall seconds", "cstr-historian", ["record", "--help"], 0,
           stdout=r"--seconds FLOAT.*wall seconds")

    # cstrctl --json: exactly one JSON document on stdout, its code the exit code.
    ctl = ["--domain", domain]
    expect("cstrctl no supervisor: exit 4, JSON code 4", "cstrctl", ctl + ["--timeout", "1", "status", "--json"], 4,
           stderr="no supervisor", one_json=True)
    expect("cstrctl parse error (missing --caf) is JSON", "cstrctl", ctl + ["disturb", "--json"], 2, one_json=True)
    expect("cstrctl bad --timeout is JSON", "cstrctl", ctl + ["--timeout", "0.01", "status", "--json"], 2,
           one_json=True)
    doc = expect("cstrctl --caf 200 is a bad argument (exit 2), one JSON document", "cstrctl",
                 ctl + ["disturb", "--caf", "200", "--json"], 2, stderr=r"allowed: \[0, 100\]", one_json=True)
    check("cstrctl JSON error has the message", doc is not None and "allowed: [0, 100]" in doc.get("message", ""),
          str(doc))
    expect("cstrctl unknown command is JSON", "cstrctl", ["frobnicate", "--json"], 2, one_json=True)
    # Named wherever the options stand (CLI11 alone said "A subcommand is required").
    expect("cstrctl unknown command after options names itself, exit 2", "cstrctl",
           ctl + ["--timeout", "1", "stauts"], 2, stderr=r"unknown command 'stauts'; the commands are status, ")
    expect("cstrctl --json before an unknown command: one document, exit 2", "cstrctl",
           ["--json", "--loop", "R1", "frobnicate"], 2, stderr=r"unknown command 'frobnicate'", one_json=True)
    # disturb's value is positional like setpoint's (or --caf), the error naming what was typed.
    expect("cstrctl disturb 250 names its VALUE", "cstrctl", ctl + ["disturb", "250"], 2,
           stderr=r"disturb VALUE = 250 mol/L is out of range; allowed: \[0, 100\]")
    expect("cstrctl disturb without a value says both forms", "cstrctl", ctl + ["disturb"], 2,
           stderr=r"cstrctl disturb VALUE \(or --caf VALUE\)")
    expect("cstrctl disturb 11 --caf 11 is refused", "cstrctl", ctl + ["disturb", "11", "--caf", "11"], 2,
           stderr=r"excludes --caf")
    expect("cstrctl disturb 11 reaches the request (no supervisor here: exit 4)", "cstrctl",
           ctl + ["--timeout", "1", "disturb", "11"], 4, stderr="no supervisor")
    expect("cstrctl setpoint -1 is invalid, not unreachable", "cstrctl", ctl + ["setpoint", "-1"], 2,
           stderr=r"out of range; allowed: >= 0")
    # Ids: one rule in every executable (cstr/identifiers.hpp), so a dotted id never leaves cstrctl.
    expect("cstrctl swap pid.2 is a bad argument naming the rule", "cstrctl", ctl + ["swap", "pid.2"], 2,
           stderr=r"swap ID = 'pid\.2' is invalid; allowed: 1\.\.32 characters of \[A-Za-z0-9_-\]")
    # The person a request names (cstr/request_identity.hpp): checked before anything is sent.
    expect("cstrctl --user 'a b' is a bad argument naming the rule", "cstrctl", ctl + ["--user", "a b", "status"], 2,
           stderr=r"--user = 'a b' is invalid; allowed: 1\.\.32 characters of \[A-Za-z0-9_\.-\]")

    # cstrctl tune: words for choices, numbers for the rest, the keys in --help.
    expect("cstrctl tune switching=sign passes the client's checks", "cstrctl",
           ctl + ["--timeout", "1", "tune", "hybrid", "switching=sign"], 4, stderr="no supervisor")
    expect("cstrctl tune kp=abc is a bad argument", "cstrctl", ctl + ["tune", "pid", "kp=abc"], 2,
           stderr=r"tune kp = 'abc' is not a number")
    expect("cstrctl tune --help lists the keys", "cstrctl", ["tune", "--help"], 0,
           stdout=r"kp, ki, kd.*lambda.*preset=paper\|derived.*switching=sign\|sat")
    # Each algorithm's own keys (cstr/controller_factory.hpp's one table): pid has no lambda, the
    # cascade no kd, and what only a restart changes is said apart.
    expect("cstrctl tune --help: each algorithm's keys", "cstrctl", ["tune", "--help"], 0,
           stdout=r"\n  pid +kp, ki, kd, n, setpoint_weight, u_min, u_max\n.*"
                  r"\n  cascade-smc +kp, ki, setpoint_weight, u_min, u_max, lambda, eta, phi_ca\n.*"
                  r"  mpc +u_min, u_max, horizon, prediction_step, move_weight, input_weight, terminal_weight, slew, max_yield\n.*"
                  r"Set at start only \(cstr-controller --set\): observer_bandwidth=N, derivative_on=error\|measurement")
    expect("cstr-controller --set lambda on pid lists only pid's keys", "cstr-controller",
           ["--id", "x", "--algorithm", "pid", "--set", "lambda=1"], 2,
           stderr=r"unknown parameter 'lambda' for pid; allowed: kp, ki, kd, n, setpoint_weight, u_min, u_max, "
                  r"derivative_on, anti_windup\n")

if failures:
    print(f"{len(failures)} case(s) failed: " + "; ".join(failures))
    sys.exit(1)
print("all cases passed")
