#!/usr/bin/env python3
"""Called by scripts/multihost.sh: the historian's measurement record in one line (count, fail-safe, missing seq)."""
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
modes = [r.get("mode", "") for r in rows]
fs = sum(1 for m in modes if "FAILSAFE" in m.upper() or m == "1")
seqs = sorted(int(r["seq"]) for r in rows)
print(f"{len(rows)} measurements recorded, {fs} in fail-safe, seq {seqs[0]}..{seqs[-1]}, "
      f"{seqs[-1] - seqs[0] + 1 - len(set(seqs))} missing")
