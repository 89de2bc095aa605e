#!/usr/bin/python3
"""it_limits.py - limits that keep one request from taking the machine (issue 6, "Bad input").

Usage: it_limits.py BIN_DIR SOURCE_DIR WORK_DIR

Over real HTTP against hsusimd (started with the helpers of srvlib.py), every over-limit
input is answered 400 or 413 with a problem document that names the limit (its number appears
in the message of the error at the offending JSON Pointer, or in the 413's detail and `limit`),
and the server is still alive afterwards. The limit values are read from the headers that
define them (core/ride.h, core/hsu.h, api/api_internal.h, api/api_hsu.c, server/*.c), so the
test follows a deliberate change of a limit and fails on a limit that is not enforced:
  - body size (--max-body): announced Content-Length over it (413 before the body is read),
    a chunked body that passes it, and one byte under it accepted for parsing;
  - JSON nesting depth (server MAX_JSON_DEPTH);
  - series length: hsu-sine cycles x samples_per_cycle, ride duration x output_rate, a ride
    series over its per-document limit;
  - sweep size: amplitudes over their array limit, amplitudes x frequencies over the case limit;
  - array lengths: frequency-response frequencies, station arrays, ride-compare vehicles, tags;
  - string lengths: a tag, a parameter-set name, a ride-compare vehicle name;
  - numbers out of physical range: negative area, zero mass, 1e308, and the tokens NaN,
    Infinity, -Infinity, 1e400 (not JSON): 400, never a job.
"""
import json
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (the server helpers: Server, check, failures;
#                                   every server it starts is killed at exit)

SRC = sys.argv[2]
check = srvlib.check


define = srvlib.define


RIDE_MAX_SAMPLES, RIDE_MAX_SERIES, RIDE_MAX_FREQ, RIDE_MAX_STATIONS = define(
    "core/ride.h", "RIDE_MAX_SAMPLES", "RIDE_MAX_SERIES_SAMPLES", "RIDE_MAX_FREQUENCIES",
    "RIDE_MAX_STATIONS")
HSU_SAMPLES, SWEEP_VALUES, COMPARE_VEHICLES = define(
    "api/api_internal.h", "API_MAX_HSU_SAMPLES", "API_MAX_SWEEP_VALUES",
    "API_MAX_COMPARE_VEHICLES")
SWEEP_CASES = define("api/api_hsu.c", "API_MAX_SWEEP_CASES")
MAX_DEPTH, MAX_TAGS, MAX_TAG_LEN, MAX_PSET_NAME = define(
    "server/srv_handlers.c", "MAX_JSON_DEPTH", "MAX_TAGS", "MAX_TAG_LEN", "MAX_PSET_NAME")
MAX_BODY = 64 * 1024


def post_raw(s, path, body, headers=None):
    h = {"Content-Type": "application/json", "Prefer": "respond-async"}
    h.update(headers or {})
    st, data = s.req_raw("POST", path, body, h)
    try:
        doc = json.loads(data)
    except ValueError:
        doc = None
    return st, doc


def names_limit(doc, pointer, number):
    """The problem document has an error at pointer (prefix match) whose message names the
    number (as digits, or in %g form), or names it in its detail."""
    if not isinstance(doc, dict):
        return False
    forms = {str(number), "%g" % number}
    for e in doc.get("errors", []):
        p = e.get("pointer") or e.get("parameter") or ""
        if p.startswith(pointer) and any(f in e.get("message", "") for f in forms):
            return True
    return any(f in doc.get("detail", "") for f in forms) and pointer == ""


def over(s, what, process, inputs, pointer, number, extra=None, status=400):
    body = {"inputs": inputs}
    body.update(extra or {})
    st, doc = post_raw(s, "/processes/%s/execution" % process, json.dumps(body).encode())
    ok = st == status and names_limit(doc, pointer, number)
    if not ok:
        print("     got", st, json.dumps(doc)[:400] if doc else doc)
    check(ok, "%s -> %d naming the limit %s at %s" % (what, status, number, pointer or "(body)"))


def main():
    os.makedirs(srvlib.WORK, exist_ok=True)
    s = srvlib.Server("limits", "--workers", "1", "--max-body", "64k")

    def req_raw(method, path, body, headers):
        import http.client
        c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
        c.request(method, path, body=body, headers=headers,
                  encode_chunked=headers.get("Transfer-Encoding") == "chunked")
        r = c.getresponse()
        data = r.read()
        c.close()
        return r.status, data
    s.req_raw = req_raw
    sine = {"type": "sine", "amplitude": 0.05, "frequency": 1.0}
    flat = {"type": "flat", "speed": 5}

    # -- body size
    big = b'{"inputs": {"x": "' + b"a" * (MAX_BODY + 10) + b'"}}'
    st, doc = post_raw(s, "/processes/hsu-sine/execution", big)
    check(st == 413 and doc and doc.get("limit") == MAX_BODY and str(MAX_BODY) in doc["detail"],
          "body over --max-body (Content-Length) -> 413 naming %d" % MAX_BODY)

    def chunks():
        yield b'{"inputs": {"x": "'
        for _ in range((MAX_BODY // 4096) + 4):
            yield b"a" * 4096
        yield b'"}}'
    st, doc = post_raw(s, "/processes/hsu-sine/execution", chunks(),
                       {"Transfer-Encoding": "chunked"})
    check(st == 413 and doc and doc.get("limit") == MAX_BODY,
          "chunked body passing --max-body -> 413 naming %d" % MAX_BODY)
    under = b'{"inputs": {"unit": {"preset": "paper-test-unit", "bogus": "' + \
        b"a" * (MAX_BODY - 200) + b'"}}}'
    st, doc = post_raw(s, "/processes/hsu-sine/execution", under)
    check(st == 400 and doc and any(e["pointer"] == "/inputs/unit/bogus" for e in doc["errors"]),
          "a body just under --max-body is read and validated (400 at the unknown field)")

    # -- nesting depth
    deep = b'{"inputs": {"x": ' + b"[" * MAX_DEPTH + b"]" * MAX_DEPTH + b"}}"
    st, doc = post_raw(s, "/processes/hsu-sine/execution", deep)
    check(st == 400 and doc and doc.get("limit") == MAX_DEPTH and str(MAX_DEPTH) in doc["detail"],
          "JSON nested %d deep (limit %d) -> 400 naming the limit" % (MAX_DEPTH + 2, MAX_DEPTH))
    ok_depth = b'{"inputs": {"x": ' + b"[" * (MAX_DEPTH - 3) + b"]" * (MAX_DEPTH - 3) + b"}}"
    st, doc = post_raw(s, "/processes/hsu-sine/execution", ok_depth)
    check(st == 400 and doc and doc["errors"][0]["pointer"] == "/inputs/x",
          "JSON nested exactly %d deep is parsed (400 for the unknown field only)" % MAX_DEPTH)
    deep_str = json.dumps({"inputs": {"excitation": sine}, "tags": ["[" * 100]}).encode()
    st, doc = post_raw(s, "/processes/hsu-sine/execution", deep_str)
    check(st == 400 and doc and doc["errors"][0]["pointer"] == "/tags/0",
          "brackets inside strings do not count as nesting")

    # -- series length
    over(s, "hsu-sine cycles x samples_per_cycle", "hsu-sine",
         {"excitation": dict(sine, cycles=1000), "samples_per_cycle": HSU_SAMPLES // 1000 + 1},
         "/inputs/samples_per_cycle", HSU_SAMPLES)
    over(s, "ride duration x output_rate", "ride",
         {"road": flat, "duration": RIDE_MAX_SAMPLES / 1000.0 + 1, "output_rate": 1000},
         "/inputs/duration", RIDE_MAX_SAMPLES)
    over(s, "ride series over its per-document limit", "ride",
         {"road": flat, "duration": RIDE_MAX_SERIES / 1000.0 + 1, "output_rate": 1000,
          "series": True}, "/inputs", RIDE_MAX_SERIES)

    # -- sweep size
    over(s, "sweep amplitudes array", "hsu-sweep",
         {"amplitudes": [0.05] * (SWEEP_VALUES + 1), "frequencies": [1]},
         "/inputs/amplitudes", SWEEP_VALUES)
    n = SWEEP_VALUES
    over(s, "sweep amplitudes x frequencies", "hsu-sweep",
         {"amplitudes": [0.01 + 0.0001 * i for i in range(n)],
          "frequencies": [0.5 + 0.01 * i for i in range(n)], "cycles": 1, "settle_cycles": 0,
          "samples_per_cycle": 10}, "/inputs", SWEEP_CASES)

    # -- array lengths
    over(s, "frequency-response frequencies", "ride-frequency-response",
         {"frequencies": [1.0 + 0.001 * i for i in range(RIDE_MAX_FREQ + 1)], "in_phase": True},
         "/inputs/frequencies", RIDE_MAX_FREQ)
    over(s, "station array", "ride",
         {"vehicle": {"preset": "bmp1", "suspension": {"stiffness": [1e5] * (RIDE_MAX_STATIONS + 1)}},
          "road": flat}, "/inputs/vehicle/suspension/stiffness", RIDE_MAX_STATIONS)
    over(s, "ride-compare vehicles", "ride-compare",
         {"vehicles": [{"name": "v%d" % i, "preset": "bmp1"} for i in range(COMPARE_VEHICLES + 1)],
          "road": flat}, "/inputs/vehicles", COMPARE_VEHICLES)
    over(s, "tags", "hsu-sine", {"excitation": sine}, "/tags", MAX_TAGS,
         {"tags": ["t%d" % i for i in range(MAX_TAGS + 1)]})

    # -- string lengths
    over(s, "tag length", "hsu-sine", {"excitation": sine}, "/tags/0", MAX_TAG_LEN,
         {"tags": ["a" * (MAX_TAG_LEN + 1)]})
    over(s, "ride-compare vehicle name", "ride-compare",
         {"vehicles": [{"name": "n" * 300, "preset": "bmp1"}], "road": flat},
         "/inputs/vehicles/0/name", 64)
    st, doc = post_raw(s, "/parameter-sets", json.dumps(
        {"kind": "hsu_unit", "name": "n" * (MAX_PSET_NAME + 1),
         "values": {"preset": "paper-test-unit"}}).encode())
    check(st == 400 and names_limit(doc, "/name", MAX_PSET_NAME),
          "parameter-set name over %d bytes -> 400 naming the limit" % MAX_PSET_NAME)
    st, doc = post_raw(s, "/processes/hsu-sine/execution",
                       json.dumps({"inputs": {"k" * 5000: 1}}).encode())
    print("     problem document of %d bytes" % len(json.dumps(doc)))
    check(st == 400 and doc and len(json.dumps(doc)) < 4000 and
          doc["errors"][0]["pointer"].startswith("/inputs/kkkk"),
          "a 5000-byte unknown member name is refused and not echoed whole")

    # -- numbers out of physical range: errors naming the field and its range, never a job
    unit = {"preset": "paper-test-unit"}
    for what, process, inputs, pointer in [
            ("negative piston area", "hsu-sine", {"unit": dict(unit, piston_area=-1e-3)},
             "/inputs/unit/piston_area"),
            ("zero orifice area", "hsu-sine", {"unit": dict(unit, orifice_area=0)},
             "/inputs/unit/orifice_area"),
            ("zero body mass", "ride", {"vehicle": {"preset": "bmp1", "body_mass": 0},
                                        "road": flat}, "/inputs/vehicle/body_mass"),
            ("1e308 body mass", "ride", {"vehicle": {"preset": "bmp1", "body_mass": 1e308},
                                         "road": flat}, "/inputs/vehicle/body_mass"),
            ("1e308 amplitude", "hsu-sine", {"excitation": dict(sine, amplitude=1e308)},
             "/inputs/excitation/amplitude"),
            ("negative speed", "ride", {"road": {"type": "flat", "speed": -5}},
             "/inputs/road/speed")]:
        st, doc = post_raw(s, "/processes/%s/execution" % process,
                           json.dumps({"inputs": inputs}).encode())
        msg = [e["message"] for e in (doc or {}).get("errors", []) if e["pointer"] == pointer]
        check(st == 400 and msg and "range" in msg[0] and re.search(r"[\[(].*,.*[\])]", msg[0]),
              "%s -> 400 at %s with its range (%s)" % (what, pointer, msg[0] if msg else st))
    for token in [b"NaN", b"Infinity", b"-Infinity", b"1e400", b"-1e400", b"nan", b"inf"]:
        st, doc = post_raw(s, "/processes/hsu-sine/execution",
                           b'{"inputs": {"unit": {"preset": "paper-test-unit", "piston_area": ' +
                           token + b"}}}")
        check(st == 400 and doc and doc["type"].endswith("invalid-json"),
              "%s (not JSON) -> 400 malformed JSON, no job" % token.decode())
    st, doc = s.js("GET", "/jobs?limit=1000")
    check(st == 200 and len(doc["jobs"]) == 0, "none of the refused documents became a job")
    st, _ = s.js("GET", "/healthz")
    check(st == 200, "server alive after every over-limit input")
    check(s.stop() == 0, "exit 0 on SIGTERM")


if __name__ == "__main__":
    srvlib.run_tests(main)
