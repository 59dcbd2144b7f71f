#!/usr/bin/env python3
"""Called by scripts/bench_swap.sh: one failover trial's JSON line from the plant's controller.changed log line."""
import datetime, json, re, sys
i, killed, standby, killed_at, line, failsafe = sys.argv[1:]
t_kill = datetime.datetime.fromisoformat(killed_at)
m = re.match(r"(\S+) .*controller\.changed: '([^']+)' replaces '([^']+)' at sample (\d+), bump (\S+) 1/min", line)
r = {"trial": int(i), "killed": killed, "standby": standby, "failsafe_enter_total": int(failsafe)}
if m:
    r.update({"new": m.group(2), "old": m.group(3), "sample": int(m.group(4)), "bump": float(m.group(5)),
              "takeover_ms": (datetime.datetime.fromisoformat(m.group(1)) - t_kill).total_seconds() * 1e3})
print(json.dumps(r))
