#!/usr/bin/env python3
"""cstr-hmi's API against real services on a private domain (ctest hmi.api): 401 without or with
a wrong token, 403 for a viewer's POST (and nothing changes), cross origin and foreign Host
refused, 422 with the supervisor's reason for an unreachable setpoint, 4xx naming the field and
the range for bad input (malformed JSON, wrong types, NaN, huge bodies, unknown loops, path
tricks, slow clients), the trend and the live stream, and an operator's action as an Event
naming the user. Usage: api_test.py BIN_DIR"""
import http.client
import json
import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from hmi_loop import Loop, check, failures  # noqa: E402


def expect(loop, name, method, path, status, error=None, **kw):
    s, body = loop.request(method, path, **kw)
    msg = body.get("error", "") if isinstance(body, dict) else str(body)
    check(name, s == status and (error is None or error in msg), f"{method} {path} -> {s} {body}")
    return body


def raw(loop, data, read=True):
    """Bytes as they are (paths http.client would not send), the status line back."""
    s = socket.create_connection(("127.0.0.1", loop.port), timeout=10)
    try:
        s.sendall(data)
        if not read:
            return s
        out = b""
        while b"\r\n\r\n" not in out:
            chunk = s.recv(4096)
            if not chunk:
                break
            out += chunk
        return out.decode("latin-1")
    finally:
        if read:
            s.close()


def main():
    with Loop(sys.argv[1]) as loop:
        url = "/api/v1/loops/R1"
        # Who may ask.
        expect(loop, "no token: 401", "GET", url, 401, "no Authorization header", token=None)
        expect(loop, "wrong token: 401", "GET", url, 401, "not one of the --users file's", token="nope")
        expect(loop, "viewer may read", "GET", url, 200, token="viewer")
        before = loop.cstrctl_status()["active"]["id"]
        expect(loop, "viewer's swap: 403", "POST", url + "/swap", 403, "user 'bob' is a viewer",
               body={"controller": "hybrid"}, token="viewer")
        time.sleep(1.0)  # a swap, had it gone through, is applied within a few samples
        check("viewer's swap changed nothing (cstrctl status over DDS)", loop.cstrctl_status()["active"]["id"] == before)
        expect(loop, "cross origin: 403", "POST", url + "/setpoint", 403, "cross-origin request from 'http://evil.example'",
               body={"c_b": 1.0}, headers={"Origin": "http://evil.example"})
        expect(loop, "foreign Host (DNS rebinding): 403", "GET", url, 403, "Host 'evil.example:80' is not this server",
               headers={"Host": "evil.example:80"})
        expect(loop, "form content type: 415", "POST", url + "/setpoint", 415, "allowed: application/json",
               raw_body=b"c_b=1.0", headers={"Content-Type": "application/x-www-form-urlencoded"})

        # Bad input: 4xx naming the field and the range.
        expect(loop, "malformed JSON: 400", "POST", url + "/setpoint", 400, "body is not JSON",
               raw_body=b'{"c_b": 1.', headers={"Content-Type": "application/json"})
        expect(loop, "NaN: 400", "POST", url + "/setpoint", 400, "body is not JSON",
               raw_body=b'{"c_b": NaN}', headers={"Content-Type": "application/json"})
        expect(loop, "1e999: 400", "POST", url + "/setpoint", 400, "beyond the range of a double",
               raw_body=b'{"c_b": 1e999}', headers={"Content-Type": "application/json"})
        expect(loop, "string for a number: 400", "POST", url + "/setpoint", 400,
               "field 'c_b' = \"1.2\" is not a number; allowed: a number in [0, reachable] mol/L", body={"c_b": "1.2"})
        expect(loop, "negative setpoint: 400", "POST", url + "/setpoint", 400,
               "field 'c_b' = -1 is out of range; allowed: >= 0 mol/L", body={"c_b": -1})
        expect(loop, "C_Af out of range: 400", "POST", url + "/disturbance", 400,
               "field 'c_af' = 250 is out of range; allowed: [0, 100] mol/L", body={"c_af": 250})
        expect(loop, "unknown field: 400", "POST", url + "/disturbance", 400, "field 'caf' is unknown; allowed: c_af",
               body={"caf": 11})
        expect(loop, "huge body: 413", "POST", url + "/setpoint", 413, "allowed: 0..4096 bytes",
               raw_body=b'{"c_b": 1.0, "pad": "' + b"x" * 100000 + b'"}', headers={"Content-Type": "application/json"})
        expect(loop, "unknown loop: 404", "GET", "/api/v1/loops/R9", 404, "loop 'R9' is unknown; known: R1")
        expect(loop, "unknown controller: refused with the supervisor's reason", "POST", url + "/swap", 409,
               "controller 'fuzzy' is unknown on loop R1; known:", body={"controller": "fuzzy"})
        expect(loop, "ack of no such alarm: refused with the supervisor's reason", "POST", url + "/alarms/999/ack", 409,
               "no standing alarm '999' on loop R1; standing:", raw_body=b"", headers={"Content-Type": "application/json"})
        expect(loop, "trend seconds out of range: 400", "GET", url + "/trend?seconds=99999", 400,
               "seconds = 99999 is out of range; allowed: [1, 1800]")
        for trick in (b"/../../etc/passwd", b"/%2e%2e/%2e%2e/etc/passwd", b"/api/v1/loops/R1/..%2f..%2fx",
                      b"/vendor/..%5c..%5cpackage.json"):
            line = raw(loop, b"GET " + trick + b" HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").split("\r\n")[0]
            check(f"path trick {trick.decode()}: 4xx", line.startswith("HTTP/1.1 4"), line)
        line = raw(loop, b"GET /node_modules/uplot/package.json HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").split("\r\n")[0]
        check("files outside the page's list: 404", line.startswith("HTTP/1.1 404"), line)

        tok = loop.operator_token.encode()
        chunked = raw(loop, b"POST /api/v1/loops/R1/setpoint HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + tok +
                      b"\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n5\r\n{\"c_b\r\n0\r\n\r\n")
        check("chunked body (no Content-Length): 411", chunked.startswith("HTTP/1.1 411"), chunked.split("\r\n")[0])
        for garbage in (b"\x00\xff\xfe GARBAGE\r\n\r\n", b"GET\r\n\r\n", b"GET / HTTP/9.9\r\n" + b"X: y\r\n" * 200 + b"\r\n",
                        b"GET /" + b"a" * 20000 + b" HTTP/1.1\r\n\r\n"):
            try:
                raw(loop, garbage)
            except OSError:
                pass
        check("malformed requests leave cstr-hmi running", loop.alive() and loop.request("GET", url)[0] == 200)

        # A slow client holds only its own connection: others are served meanwhile.
        slow = raw(loop, b"GET /api/v1/loops HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthor", read=False)
        t0 = time.monotonic()
        s, _ = loop.request("GET", url)
        check("served while a slow client dawdles", s == 200 and time.monotonic() - t0 < 5, s)
        slow.close()

        # What an operator sees and does.
        # Once cstr-hmi has heard 5 s of the plant: the window holds every sample of the last 5 s.
        deadline = time.monotonic() + 15
        while True:
            s, trend = loop.request("GET", url + "/trend?seconds=5")
            span = trend["t"][-1] - trend["t"][0] if s == 200 and trend.get("t") else 0.0
            if span >= 4.9 or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        seq = trend.get("seq", []) if s == 200 else []
        check("trend of 5 s: every sample of the window, in order, 5 s wide",
              len(seq) > 100 and seq == list(range(seq[0], seq[0] + len(seq))) and 4.9 <= span <= 5.0,
              f"{s} n={len(seq)} span={span:.3f} s first={seq[:1]} last={seq[-1:]}")
        c = http.client.HTTPConnection("127.0.0.1", loop.port, timeout=10)
        c.request("GET", url + "/live", headers={"Authorization": "Bearer " + loop.operator_token,
                                                   "Host": f"127.0.0.1:{loop.port}"})
        r = c.getresponse()
        samples, t0 = [], time.monotonic()
        buf = b""
        while time.monotonic() - t0 < 1.0:
            buf += r.fp.read1(65536)
            while b"\n\n" in buf:
                chunk, buf = buf.split(b"\n\n", 1)
                if chunk.startswith(b"data: "):
                    samples += json.loads(chunk[6:])["seq"]
        c.close()
        check("live stream: >= 50 new samples in 1 s, none twice", len(samples) >= 50 and
              len(samples) == len(set(samples)) and samples == sorted(samples),
              f"{r.status} {r.getheader('Content-Type')} {len(samples)}")

        # Tuning is an engineer's: the same checks and refusals as cstrctl tune.
        expect(loop, "operator's tune: 403", "POST", url + "/tune", 403, "user 'alice' is an operator; only an engineer",
               body={"controller": "pid", "parameters": {"ki": 1.0}})
        expect(loop, "unsafe tune: 409 with the controller's bound", "POST", url + "/tune", 409, "refused",
               body={"controller": "pid", "parameters": {"kp": 1000}}, token="engineer")
        expect(loop, "engineer's tune: 200", "POST", url + "/tune", 200,
               body={"controller": "pid", "parameters": {"ki": 1.0}}, token="engineer")
        pid = next(c for c in loop.cstrctl_status()["controllers"] if c["id"] == "pid")
        check("the tuning is in force (cstrctl status over DDS)", abs(pid["parameters"]["ki"] - 1.0) < 1e-9, pid)
        s, who = loop.request("GET", "/api/v1/loops", token="engineer")
        check("/api/v1/loops names the user and role", who.get("user") == {"name": "carol", "role": "engineer"}, who)

        body = expect(loop, "unreachable setpoint: 422", "POST", url + "/setpoint", 422,
                      "setpoint C_B = 1.5 mol/L is unreachable at C_Af = ", body={"c_b": 1.5})
        check("422 carries the supervisor's reachable range", "allowed: [" in body.get("error", ""), body)
        body = expect(loop, "reachable setpoint: 200", "POST", url + "/setpoint", 200, body={"c_b": 1.0})
        check("setpoint in force in the plant (cstrctl status)",
              abs(loop.cstrctl_status()["plant"]["setpoint"] - 1.0) < 1e-9, body)
        # The supervisor records who asked: the HMI writes no events (its permissions forbid it).
        # Unsecured, the identity is marked so.
        deadline, found = time.monotonic() + 10, {}
        while time.monotonic() < deadline and not found:
            s, ev = loop.request("GET", url + "/events")
            for e in ev.get("events", []) if s == 200 else []:
                if e["code"] == "setpoint.requested" and "by alice via cstr-hmi (unauthenticated)" in e["text"]:
                    found["supervisor"] = e
                if e["source"] == "cstr-hmi":
                    found["hmi"] = e
            time.sleep(0.3)
        check("the action is the supervisor's Event naming the user and the tool, none from cstr-hmi",
              list(found) == ["supervisor"], found)
        check("cstr-hmi still running after all that", loop.alive())
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
