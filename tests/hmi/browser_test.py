#!/usr/bin/env python3
"""The cstr-hmi page in Debian's chromium (headless, driven by puppeteer-core), against real
services on a private domain (ctest hmi.browser). The steps and their checks are in
browser_test.mjs; this starts and stops the loop. Exit 77 (skipped) when chromium or
puppeteer-core (scripts/setup.sh runs npm ci in tests/hmi) is missing.
Usage: browser_test.py BIN_DIR [SCREENSHOT.png]
The page's files are cstr-hmi's default (share/cstr/web beside BIN_DIR), or the directory in
$HMI_WEB_ROOT (e.g. services/hmi/web of a worktree, with its node_modules/uplot), so a change to the
page can be tried without a rebuild. An engineer user (carol) is added, and the tune form's steps
against the server run, when $HMI_TEST_ENGINEER is 1, or when it is unset and cstr-hmi's --help
names the engineer role; $HMI_TEST_ENGINEER=0 leaves them out."""
import hashlib
import os
import secrets
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from hmi_loop import Loop  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
WEB_ROOT = os.environ.get("HMI_WEB_ROOT", "")


def engineer_role(bin_dir):
    """Whether to add an engineer: $HMI_TEST_ENGINEER, else whether cstr-hmi knows the role."""
    flag = os.environ.get("HMI_TEST_ENGINEER", "")
    if flag:
        return flag == "1"
    r = subprocess.run([str(Path(bin_dir) / "cstr-hmi"), "--help"], capture_output=True, text=True, timeout=30)
    return "engineer" in r.stdout


class PageLoop(Loop):
    """The loop, with every cstr-hmi serving the page from $HMI_WEB_ROOT when it is set, and the
    engineer carol in the users file when the server takes that role."""

    def __init__(self, bin_dir):
        super().__init__(bin_dir)
        self.engineer_token = ""
        if engineer_role(bin_dir):
            self.engineer_token = secrets.token_urlsafe(24)
            with open(self.users, "a") as f:
                f.write(f"carol engineer {hashlib.sha256(self.engineer_token.encode()).hexdigest()}\n")

    def start_hmi(self, *args):
        return super().start_hmi(*(("--web-root", WEB_ROOT) if WEB_ROOT else ()), *args)


def main():
    if not os.access(CHROMIUM, os.X_OK):
        print(f"skipped: {CHROMIUM} is missing (apt-get install chromium; scripts/setup.sh does)")
        return 77
    if not (HERE / "node_modules" / "puppeteer-core").is_dir() or not shutil.which("node"):
        print("skipped: puppeteer-core is not installed in tests/hmi (scripts/setup.sh runs npm ci there)")
        return 77
    shot = sys.argv[2] if len(sys.argv) > 2 else ""
    if shot:
        Path(shot).parent.mkdir(parents=True, exist_ok=True)
    with PageLoop(sys.argv[1]) as loop:
        # A short recording, and a second cstr-hmi reading it, for the review panel's step.
        db = loop.tmp / "review.db"
        subprocess.run([str(loop.bin / "cstr-historian"), "record", "--domain", loop.domain, "--db", str(db),
                        "--seconds", "3", "--log-level", "warn"], check=True, timeout=90)
        _, review_port = loop.start_hmi("--historian-db", str(db))
        env = dict(os.environ, HMI_URL=loop.url, REVIEW_URL=f"http://127.0.0.1:{review_port}/", OPERATOR_TOKEN=loop.operator_token, VIEWER_TOKEN=loop.viewer_token,
                   ENGINEER_TOKEN=loop.engineer_token,
                   CSTRCTL=str(loop.bin / "cstrctl"), DOMAIN=loop.domain, CHROMIUM=CHROMIUM, SCREENSHOT=shot)
        r = subprocess.run(["node", str(HERE / "browser_test.mjs")], env=env, timeout=240)
        return r.returncode


if __name__ == "__main__":
    sys.exit(main())
