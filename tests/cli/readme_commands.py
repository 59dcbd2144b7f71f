#!/usr/bin/env python3
"""Doc test: every shell code block of README.md runs as written and exits 0.

Each ```sh block runs as one bash script from the repository root (set -euo pipefail). Services a
block starts in the background (`&`) are killed by pid and reaped when it ends, pass or fail. A
block right after a line `<!-- doc-test: skip REASON -->` is not run (the two top-level commands:
they are CI itself and the demo, which ctest's demo.short runs). Figures a command would write into
docs/ go to a scratch directory instead (FIG, OUT).

Usage: tests/cli/readme_commands.py README.md SCRATCH_DIR
"""
import os
import re
import subprocess
import sys
from pathlib import Path

WRAPPER = """set -euo pipefail
cleanup() {{
  for p in $(jobs -p); do kill -TERM "$p" 2>/dev/null || true; done
  for p in $(jobs -p); do wait "$p" 2>/dev/null || true; done
}}
trap cleanup EXIT
{body}
"""


def blocks(text):
    lines = text.splitlines()
    i, skip_next = 0, None
    while i < len(lines):
        m = re.match(r"<!-- doc-test: skip (.*) -->", lines[i].strip())
        if m:
            skip_next = m.group(1)
        if lines[i].startswith("```"):
            lang = lines[i][3:].strip()
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            if lang in ("sh", "bash"):
                yield i + 1, "\n".join(lines[i + 1:j]), skip_next
            skip_next = None
            i = j
        i += 1


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: readme_commands.py README.md SCRATCH_DIR")
    readme, scratch = Path(sys.argv[1]), Path(sys.argv[2])
    root = readme.resolve().parent
    scratch.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, FIG=str(scratch / "figure.png"), OUT=str(scratch / "out"))
    subprocess.run(["fastdds", "shm", "clean"], capture_output=True)
    ran = failed = 0
    for line, body, skip in blocks(readme.read_text()):
        if skip is not None:
            print(f"README.md:{line}: skipped ({skip})")
            continue
        ran += 1
        print(f"README.md:{line}: running\n{body}\n", flush=True)
        try:
            r = subprocess.run(["bash", "-c", WRAPPER.format(body=body)], cwd=root, env=env, timeout=600)
            rc = r.returncode
        except subprocess.TimeoutExpired:
            rc = "timeout"
        if rc != 0:
            failed += 1
            print(f"README.md:{line}: FAILED (exit {rc})", flush=True)
        else:
            print(f"README.md:{line}: ok", flush=True)
    print(f"{ran} block(s) run, {failed} failed")
    sys.exit(1 if failed or ran == 0 else 0)


if __name__ == "__main__":
    main()
