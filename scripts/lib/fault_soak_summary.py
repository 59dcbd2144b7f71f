#!/usr/bin/env python3
"""Called by scripts/fault_soak.sh: takeover and recovery times per fault kind from the soak's CSV report."""
import csv, sys
from benchstat import pct as q
rows = list(csv.DictReader(open(sys.argv[1])))
print(f"fault soak: {len(rows)} faults in {sys.argv[2]} s")
kinds = {}
for r in rows:
    k = r["kind"].split("(")[0] if r["kind"].startswith("controller") else r["kind"]
    kinds.setdefault(k, []).append(r)
print(f"{'kind':<34}{'n':>5}{'time min':>10}{'p50':>9}{'p90':>9}{'max':>9}{'|bump| max':>12}{'fail-safe':>11}{'hist. missing':>15}")
for k, rs in sorted(kinds.items()):
    t = [float(r["takeover_ms"]) for r in rs]
    b = [abs(float(r["bump"])) for r in rs]
    f = sum(int(r["failsafe_samples"]) for r in rs)
    hm = [int(r["historian_missing"]) for r in rs if int(r["historian_missing"]) >= 0]
    print(f"{k:<34}{len(rs):>5}{min(t):>10.1f}{q(t, .5):>9.1f}{q(t, .9):>9.1f}{max(t):>9.1f}{max(b):>12.2e}{f:>11}"
          f"{(str(sum(hm)) if hm else '-'):>15}")
print("time: controller = kill -9 to the first sample under the standby [ms]; supervisor/historian = restart to "
      "recovered; net.cut = cut to the first fail-safe sample. historian.missing: samples the historian lacks per "
      "downtime.")
