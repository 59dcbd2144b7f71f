#!/usr/bin/env python3
"""Called by scripts/multihost.sh: one field of cstrctl's JSON reply (a Python expression on `r`); empty when absent."""
import json, sys
try:
    r = json.load(open(sys.argv[2]))
    v = eval(sys.argv[1], {}, {"r": r})
    print("" if v is None else v)
except Exception:
    print("")
