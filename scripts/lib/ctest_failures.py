#!/usr/bin/env python3
"""The last lines of each failed test's output, from ctest's own logs (scripts/check.sh prints them
last, after ctest's summary): a CI log that keeps only its head and tail still says why.

Usage: ctest_failures.py BUILD_DIR [LINES]"""
import sys
from pathlib import Path


def outputs(log):
    """{test name: its output lines} from LastTest.log."""
    out, name, lines = {}, None, None
    for line in log.splitlines():
        if lines is None and " Test: " in line and line.split(" Test: ", 1)[0].replace("/", "").isdigit():
            name = line.split(" Test: ", 1)[1].strip()
        elif name and line == "Output:":
            lines = []
        elif lines is not None and line.startswith("<end of output>"):
            out[name], name, lines = lines, None, None
        elif lines is not None and not line.startswith("-" * 20):
            lines.append(line)
    return out


def main():
    build, keep = Path(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 25
    failed_log = build / "Testing" / "Temporary" / "LastTestsFailed.log"
    if not failed_log.exists():
        return 0
    failed = [line.split(":", 1)[1] for line in failed_log.read_text().splitlines() if ":" in line]
    logs = outputs((build / "Testing" / "Temporary" / "LastTest.log").read_text(errors="replace"))
    for name in failed:
        lines = logs.get(name, [])
        print(f"\n==== {name}: the last {min(keep, len(lines))} of {len(lines)} lines of its output")
        print("\n".join(line[:400] for line in lines[-keep:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
