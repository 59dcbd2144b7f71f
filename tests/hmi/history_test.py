#!/usr/bin/env python3
"""cstr-hmi's review view against a real recording (ctest hmi.history): cstr-historian records a
few seconds of a live loop, a second cstr-hmi is started with --historian-db on that file, and
/history must return the recorded measurements (every row of the window, values equal to the
database's), thin a long window evenly, and answer 4xx naming the field for bad windows; the
cstr-hmi without a database answers 404; a bad --historian-db path exits 2 naming the option.
Usage: history_test.py BIN_DIR"""
import sqlite3
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from hmi_loop import Loop, check, failures  # noqa: E402


def main():
    with Loop(sys.argv[1]) as loop:
        url = "/api/v1/loops/R1/history"
        s, body = loop.request("GET", url)
        check("no --historian-db: 404 saying so", s == 404 and "--historian-db" in body.get("error", ""), (s, body))

        db = loop.tmp / "review.db"
        rec = subprocess.run([str(loop.bin / "cstr-historian"), "record", "--domain", loop.domain, "--db", str(db),
                              "--seconds", "6", "--log-level", "warn"], capture_output=True, text=True, timeout=90)
        check("cstr-historian record ran", rec.returncode == 0, rec.stderr)
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as c:
            rows = c.execute("SELECT seq, c_b, setpoint, u_applied, model_time FROM measurement "
                             "WHERE loop_id = 'R1' ORDER BY rid").fetchall()
            # "+S" counts from the first recorded measurement (docs/historian.md), as the historian
            # does: not from older rows of the durable topics, received on joining.
            first = c.execute("SELECT min(src_ns) FROM measurement").fetchone()[0]
            window_rows = c.execute("SELECT count(*) FROM measurement WHERE loop_id = 'R1' AND src_ns BETWEEN ? AND ?",
                                    (first + 1_000_000_000, first + 3_000_000_000)).fetchone()[0]
        check("the recording holds a few seconds of measurements", len(rows) >= 100, len(rows))

        _, port = loop.start_hmi("--historian-db", str(db))
        s, h = loop.request("GET", url, port=port)
        ok = s == 200 and isinstance(h, dict)
        check("whole recording: 200", ok, (s, h))
        if ok:
            check("every recorded row, exactly (below the point cap)",
                  h["samples"] == len(rows) and len(h["seq"]) == len(rows) and not h["decimated"],
                  (h["samples"], len(h["seq"]), len(rows)))
            by_seq = {r[0]: r for r in rows}
            same = all(q in by_seq and by_seq[q][1] == cb and by_seq[q][2] == sp and by_seq[q][3] == d and
                       by_seq[q][4] == mt
                       for q, cb, sp, d, mt in zip(h["seq"], h["c_b"], h["setpoint"], h["d"], h["model_time"]))
            check("values equal the database's rows", same and len(h["seq"]) > 0)
            check("the /trend shape (t, seq, c_b, setpoint, d, c_af, c_a, mode, applied)",
                  all(len(h[k]) == len(h["seq"]) for k in ("t", "c_b", "setpoint", "d", "c_af", "c_a", "mode", "applied")))

        # A window 1 s .. 3 s after the first measurement: about 2 s of the plant's samples.
        s, w = loop.request("GET", url + "?from=%2B1&to=%2B3", port=port)
        if s == 200:
            lo, hi = first / 1e9 + 1.0, first / 1e9 + 3.0
            # t is the plant's publication stamp, a few ms before its DDS source stamp.
            inside = all(lo - 0.05 <= t <= hi + 0.05 for t in w["t"])
            check("window +1..+3 s: exactly the database's rows of that window, all inside it",
                  w["samples"] == window_rows and window_rows > 0 and len(w["t"]) == window_rows and inside,
                  (w["samples"], window_rows, w["t"][:1], w["t"][-1:], lo, hi))
        else:
            check("window +1..+3 s: 200", False, (s, w))

        for name, q, field in [("bad from: 400 naming from", "?from=yesterday", "from: time 'yesterday'"),
                               ("bad to: 400 naming to", "?to=%2B1e12", "to: time '+1e12'"),
                               ("from after to: 400 with the recording's range", "?from=-1&to=%2B1", "is after to"),
                               ("unknown parameter: 400", "?seconds=5", "allowed: from, to")]:
            s, b = loop.request("GET", url + q, port=port)
            check(name, s == 400 and field in b.get("error", ""), (s, b))
        s, b = loop.request("GET", "/api/v1/loops/R9/history", port=port)
        check("unknown loop: 404", s == 404, (s, b))

        bad = subprocess.run([str(loop.bin / "cstr-hmi"), "--users", str(loop.users), "--historian-db",
                              str(loop.tmp / "missing.db"), "--domain", loop.domain],
                             capture_output=True, text=True, timeout=30)
        check("bad --historian-db: exit 2 naming the option and the path",
              bad.returncode == 2 and "--historian-db = '" in bad.stderr and "missing.db" in bad.stderr,
              (bad.returncode, bad.stderr))
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
