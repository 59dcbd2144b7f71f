#!/usr/bin/env python3
"""The cstr-hmi page in Debian's chromium (headless, driven by puppeteer-core), against real
services on a private domain (ctest hmi.browser). The steps and their checks are in
browser_test.mjs; this starts and stops the loop. Exit 77 (skipped) when chromium or
puppeteer-core (scripts/setup.sh runs npm ci in tests/hmi) is missing.
Usage: browser_test.py BIN_DIR [SCREENSHOT.png]
The page's files are cstr-hmi's default (share/cstr/web beside BIN_DIR), or the directory in
$HMI_WEB_ROOT (e.g. services/hmi/web of a worktree, with its node_modules/uplot), so a change to the
page can be tried without a rebuild. The deployment is secured as a plant network is: every
service, cstrctl and cstr-hmi under DDS Security, and the page served over HTTPS, with
certificates from scripts/make_certs.sh: chromium trusts exactly the server's key
(--ignore-certificate-errors-spki-list), node's fetch the CA (NODE_EXTRA_CA_CERTS)."""
import base64
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from hmi_loop import Loop  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
WEB_ROOT = os.environ.get("HMI_WEB_ROOT", "")
REPO = HERE.parents[1]


def tls_material(tmp):
    """Every participant's DDS identity and a server certificate for 127.0.0.1, from CAs made for
    this run; (pki, cert, key, CA, SPKI pin)."""
    pki = tmp / "pki"
    subprocess.run([str(REPO / "scripts" / "make_certs.sh"), str(pki), "--san", "DNS:localhost,IP:127.0.0.1",
                    "plant", "pid", "hybrid", "controller:mpc", "supervisor", "historian", "cstrctl", "cstr-hmi",
                    "tls-server:cstr-hmi"], check=True, capture_output=True, timeout=180)
    cert = pki / "cstr-hmi_tls_cert.pem"
    pub = subprocess.run(["openssl", "x509", "-in", str(cert), "-noout", "-pubkey"], check=True,
                         capture_output=True).stdout
    der = subprocess.run(["openssl", "pkey", "-pubin", "-outform", "der"], input=pub, check=True,
                         capture_output=True).stdout
    pin = base64.b64encode(hashlib.sha256(der).digest()).decode()
    return pki, cert, pki / "cstr-hmi_tls_key.pem", pki / "identity_ca.pem", pin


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
    tmp = Path(tempfile.mkdtemp(prefix="cstr-hmi-browser-"))
    pki, cert, key, ca, pin = tls_material(tmp)
    web = ("--web-root", WEB_ROOT) if WEB_ROOT else ()
    with Loop(sys.argv[1], hmi_args=("--tls-cert", str(cert), "--tls-key", str(key), *web), tls_ca=ca,
              security=pki, extra=[("mpc", "mpc", 3)]) as loop:
        # A short recording, and a second cstr-hmi reading it, for the review panel's step.
        db = loop.tmp / "review.db"
        subprocess.run([str(loop.bin / "cstr-historian"), "record", "--domain", loop.domain, *loop.security,
                        "--db", str(db), "--seconds", "3", "--log-level", "warn"], check=True, timeout=90)
        _, review_port = loop.start_hmi("--historian-db", str(db))
        env = dict(os.environ, HMI_URL=loop.url, REVIEW_URL=f"https://127.0.0.1:{review_port}/",
                   OPERATOR_TOKEN=loop.operator_token, VIEWER_TOKEN=loop.viewer_token,
                   ENGINEER_TOKEN=loop.engineer_token, SPKI_PIN=pin, NODE_EXTRA_CA_CERTS=str(ca),
                   CSTRCTL=str(loop.bin / "cstrctl"), DOMAIN=loop.domain, SECURITY=str(pki), CHROMIUM=CHROMIUM, SCREENSHOT=shot)
        r = subprocess.run(["node", str(HERE / "browser_test.mjs")], env=env, timeout=240)
        if r.returncode != 0:
            loop.print_logs()  # what the services said, for the failed step
    shutil.rmtree(tmp, ignore_errors=True)
    return r.returncode


if __name__ == "__main__":
    sys.exit(main())
