#!/usr/bin/env python3
"""Shared helpers of the benchmark reports in scripts/ (imported by the scripts/lib/*.py next to it)."""
import subprocess


def pct(values, q):
    """The q-quantile (0..1) of values as the benchmarks report it: the sorted sample at index q*n, no interpolation."""
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def plot(path, script):
    """Writes a gnuplot script to path and runs it; a missing gnuplot leaves the figure out, not the report."""
    with open(path, "w") as f:
        f.write(script)
    subprocess.run(["gnuplot", path], check=False)
