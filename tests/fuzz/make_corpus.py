#!/usr/bin/python3
"""make_corpus.py - writes the seed corpora of the fuzz harnesses under corpus/<harness>/.

Usage: make_corpus.py SOURCE_DIR   (run by `make fuzz` before the harnesses; idempotent)

Seeds come from the project's own documents: every job of examples/ and tests/cases/ (the
valid ones and every error case, bad-* included, malformed JSON too), the parameter sets of
examples/, the presets (`hsusim presets` is not needed: their names are in the seeds), hand
written documents for the processes no case covers (hsu-validate, hsu-calibrate), and, for the
HTTP harness, a structured request for every route of the server's route table with and
without the token, every error status of API.md, path escapes encoded and not, and raw
(RAW\\n) requests for libmicrohttpd's parser. File names are content hashes, so re-running
never duplicates a seed.
"""
import glob
import hashlib
import json
import os
import struct
import sys

SRC = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..")
OUT = os.path.join(SRC, "tests", "fuzz", "corpus")


def put(harness, data):
    if isinstance(data, str):
        data = data.encode()
    d = os.path.join(OUT, harness)
    os.makedirs(d, exist_ok=True)
    name = hashlib.sha1(data).hexdigest()[:16]
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


jobs = []
for path in sorted(glob.glob(os.path.join(SRC, "examples", "*.json")) +
                   glob.glob(os.path.join(SRC, "tests", "cases", "*", "job.json"))):
    with open(path, "rb") as f:
        raw = f.read()
    put("fuzz_job", raw)
    try:
        doc = json.loads(raw)
    except ValueError:
        continue
    if isinstance(doc, dict) and "kind" in doc and "values" in doc:
        put("fuzz_pset", raw)
    elif isinstance(doc, dict):
        jobs.append(doc)

RECORD = {"t": [i * 0.01 for i in range(401)],
          "z": [0.05 * __import__("math").sin(2 * 3.141592653589793 * i * 0.01) for i in range(401)],
          "force": [1000.0 * __import__("math").sin(2 * 3.141592653589793 * i * 0.01 + 0.3)
                    for i in range(401)], "frequency": 1.0}
extra_jobs = [
    {"process": "hsu-validate", "inputs": {"data": RECORD, "data_units": {"length": "m",
     "force": "N", "time": "s"}, "velocity_sign": "compression"}},
    {"process": "hsu-validate", "inputs": {"records": [dict(RECORD, name="r1")],
     "velocity_sign": "rebound", "data_units": {"length": "mm", "force": "kN", "time": "ms"}}},
    {"process": "hsu-calibrate", "inputs": {"records": [RECORD], "free": {"orifice_area":
     [1e-6, 1e-5]}, "max_iterations": 5}},
    {"process": "ride-modes", "inputs": {}},
    {"process": "ride-modes", "inputs": {"vehicle": {"parameter_set": "ps-vehicle"}}},
    {"process": "hsu-sine", "inputs": {"unit": {"parameter_set": "ps-unit"}}},
    {"process": "hsu-sine", "inputs": {"unit": {"parameter_set": "ps-loop"}}},
    {"process": "ride", "inputs": {"road": {"parameter_set": "ps-road"}}},
    {"process": "ride", "inputs": {"vehicle": {"preset": "bmp1", "suspension": {"type": "hsu"}},
     "road": {"type": "sine_time", "amplitude": 0.01, "frequency": 1, "speed": 5}}},
    {"process": "ride", "inputs": {"vehicle": {"preset": "bmp1", "suspension": {"type":
     "hsu_polynomial", "coefficients": [0, 1e5, 0, 1e6]}}, "road": {"type": "iso8608",
     "gd0": 1e-5, "speed": 5}}},
    {"process": "hsu-fit", "inputs": {"data": {"z": [0, 1], "force": [0, 1]}, "degree": 9}},
]
for j in extra_jobs:
    put("fuzz_job", json.dumps(j))
# Limits and non-JSON numbers: over-limit shapes the validator must refuse.
for text in ['{"process":"hsu-sine","inputs":{"samples_per_cycle":1e308}}',
             '{"process":"hsu-sine","inputs":{"unit":{"piston_area":NaN}}}',
             '{"process":"hsu-sine","inputs":{"unit":{"piston_area":Infinity}}}',
             '{"process":"hsu-sweep","inputs":{"amplitudes":[' + ",".join(["0.05"] * 101) + ']}}',
             '{"process":"ride","inputs":{"duration":1e9,"output_rate":1e9}}',
             '[' * 300 + ']' * 300,
             '{"process":"ride-compare","inputs":{"vehicles":[' + ",".join(['{"name":"%s"}' % ("v" * 300)] * 3) + ']}}']:
    put("fuzz_job", text)

for p in [{"kind": "hsu_unit", "values": {"preset": "paper-test-unit"}},
          {"kind": "hsu_unit", "values": {"preset": "bmp1-station-unit", "bulk_modulus": 1.5e9}},
          {"kind": "vehicle", "values": {"preset": "bmp1", "suspension": {"type": "hsu"}}},
          {"kind": "vehicle", "values": {"preset": "bmp1-torsion-bar"}},
          {"kind": "suspension", "values": {"type": "torsion_bar"}},
          {"kind": "road", "values": {"type": "profile", "x": [0, 1, 2], "z": [0, 0.1, 0],
                                      "speed": 3}},
          {"kind": "road", "values": {"type": "iso8608", "class": "C", "speed": 10}},
          {"kind": "rig_data", "values": dict(RECORD, data_units={"length": "mm"})},
          {"kind": "hsu_unit", "values": {"parameter_set": "ps-unit", "piston_area": -1}},
          {"kind": "nonsense", "values": {}}]:
    put("fuzz_pset", json.dumps(p))

# Multibyte text at every truncation length (issue 10): unknown members, variant types and
# presets made of 2-, 3- and 4-byte characters, longer than each fixed buffer (API_CLIP_MAX 68,
# API_PTR_MAX 160, 400-byte messages) in every alignment, in an example job of each vehicle
# process and in parameter sets. The dictionaries fuzz_job.dict / fuzz_pset.dict carry the
# characters (whole, cut, escaped) for the mutator.
MB = ["\u00e9", "\u20ac", "\U0001d11e"]


def mb_texts():
    for c in MB:
        w = len(c.encode())
        for bound in (68, 160, 400):
            for pad in range(w):
                yield "a" * pad + c * (bound // w + 2)


veh = {"preset": "bmp1", "suspension": {"type": "hsu"}}
for t in mb_texts():
    for p in ("ride-modes", "ride", "ride-compare"):
        def job(v):
            ins = {"vehicles": [dict(v, name="a")]} if p == "ride-compare" else {"vehicle": v}
            return {"process": p, "inputs": ins}
        put("fuzz_job", json.dumps(job({"preset": "bmp1", "suspension": {"type": t}}),
                                   ensure_ascii=False))
        put("fuzz_job", json.dumps(job({"preset": t}), ensure_ascii=False))
        put("fuzz_job", json.dumps(job(dict(veh, **{t: 1})), ensure_ascii=False))
    put("fuzz_job", json.dumps({"process": "hsu-sine", "inputs": {"unit": {"preset":
        "paper-test-unit", t: 1}}}, ensure_ascii=False))
    put("fuzz_job", json.dumps({"process": "hsu-sine", "inputs": {t: 1}}, ensure_ascii=False))
    put("fuzz_pset", json.dumps({"kind": "vehicle", "values": {"preset": "bmp1", "suspension":
        {"type": t}}}, ensure_ascii=False))
    put("fuzz_pset", json.dumps({"kind": "hsu_unit", "values": {"preset": t}}, ensure_ascii=False))
    put("fuzz_pset", json.dumps({"kind": "hsu_unit", "values": {"preset": "paper-test-unit",
        t: 1}}, ensure_ascii=False))
    put("fuzz_pset", json.dumps({"kind": t, "values": {}}, ensure_ascii=False))

# fuzz_series: byte 0 reader, byte 1 split, then (int16, exponent) triples.
def series(which, split, vals):
    b = bytes([which, split])
    for m, e in vals:
        b += struct.pack("<hB", m, e)
    return b

ramp = [(i * 100, 10) for i in range(40)]
wave = [(int(3000 * __import__("math").sin(i / 3.0)), 8) for i in range(40)]
for which in range(4):
    put("fuzz_series", series(which, 127, ramp + wave))
    put("fuzz_series", series(which, 90, ramp[:20] + wave[:20] + wave[20:]))
    put("fuzz_series", series(which, 127, [(0, 10)] * 10 + [(1, 10)] * 10))
    put("fuzz_series", series(which, 200, ramp[::-1] + wave))

# fuzz_http: structured requests (method, target, headers, empty line, body).
TOKEN = "Authorization: Bearer fuzz-token"


def http(method, target, headers=(), body=""):
    if not isinstance(body, str):
        body = json.dumps(body)
    return "%s\n%s\n%s\n%s" % (method, target, "".join(h + "\n" for h in headers), body)


for target in ["/", "/?f=html", "/conformance", "/processes", "/processes/hsu-sine",
               "/processes/nope", "/jobs", "/jobs?limit=2", "/jobs?status=successful&limit=1000",
               "/jobs?limit=0", "/jobs?before=abc", "/jobs?process=ride&tag=x",
               "/jobs/00000000-0000-4000-8000-000000000000",
               "/jobs/00000000-0000-4000-8000-000000000000/results?format=csv",
               "/parameter-sets", "/parameter-sets?kind=vehicle", "/parameter-sets/bmp1",
               "/parameter-sets/ps-0000", "/healthz", "/readyz", "/metrics", "/index.html",
               "/../secret", "/%2e%2e/secret", "/%2E%2E%2Fsecret", "/%252e%252e/secret",
               "/..%5csecret", "/.\\./secret", "/static/../../etc/passwd", "/javascript/../x",
               "/a/./b", "//etc/passwd"]:
    put("fuzz_http", http("GET", target))
    put("fuzz_http", http("GET", target, [TOKEN, "Accept: text/csv", "Accept-Encoding: gzip"]))
for target in ["/jobs", "/processes", "/healthz", "/parameter-sets/bmp1"]:
    for m in ["POST", "PUT", "PATCH", "OPTIONS", "HEAD", "DELETE", "TRACE"]:
        put("fuzz_http", http(m, target, ["Origin: http://fuzz.example"]))
put("fuzz_http", http("DELETE", "/jobs/00000000-0000-4000-8000-000000000000", [TOKEN]))
put("fuzz_http", http("DELETE", "/parameter-sets/bmp1", [TOKEN]))
put("fuzz_http", http("DELETE", "/parameter-sets/ps-0000", ["Authorization: Bearer wrong"]))
for j in jobs + extra_jobs:
    proc = j.get("process", "hsu-sine")
    body = {"inputs": j.get("inputs", {})}
    put("fuzz_http", http("POST", "/processes/%s/execution" % proc,
                          [TOKEN, "Content-Type: application/json", "Prefer: respond-async"], body))
    put("fuzz_http", http("POST", "/processes/%s/execution" % proc,
                          [TOKEN, "Content-Type: application/json", "Prefer: wait=0"],
                          dict(body, tags=["a", "b"], priority=5)))
put("fuzz_http", http("POST", "/processes/hsu-sine/execution",
                      ["Content-Type: application/json"], {"inputs": {}}))
put("fuzz_http", http("POST", "/processes/hsu-sine/execution",
                      [TOKEN, "Content-Type: text/plain"], {"inputs": {}}))
put("fuzz_http", http("POST", "/processes/hsu-sine/execution",
                      [TOKEN, "Content-Type: application/json"], '{"inputs": {'))
put("fuzz_http", http("POST", "/processes/hsu-sine/execution",
                      [TOKEN, "Content-Type: application/json", "Content-Length: 99999999"], "{}"))
put("fuzz_http", http("POST", "/processes/hsu-sine/execution",
                      [TOKEN, "Content-Type: application/json"], "[" * 5000))
put("fuzz_http", http("POST", "/parameter-sets", [TOKEN, "Content-Type: application/json"],
                      {"kind": "hsu_unit", "name": "u", "values": {"preset": "paper-test-unit"}}))
put("fuzz_http", http("POST", "/parameter-sets", [TOKEN, "Content-Type: application/json"],
                      {"kind": "road", "name": "", "values": 3, "extra": 1}))
put("fuzz_http", http("GET", "/jobs/x/results", [TOKEN, "If-None-Match: W/\"abc-gz\", *"]))
for raw in ["GET /healthz HTTP/1.1\r\nHost: a\r\n\r\n",
            "GET /healthz HTTP/1.0\r\n\r\n",
            "POST /processes/hsu-sine/execution HTTP/1.1\r\nHost: a\r\n" + TOKEN + "\r\n"
            "Content-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n"
            "5\r\n{\"inp\r\n8\r\nuts\":{}}\r\n0\r\n\r\n",
            "GET /jobs HTTP/1.1\r\nHost: a\r\n\r\nGET /metrics HTTP/1.1\r\nHost: a\r\n\r\n",
            "GET /" + "a" * 3000 + " HTTP/1.1\r\n\r\n",
            "GET / HTTP/1.1\r\nX: " + "b" * 3000 + "\r\n\r\n",
            "\r\n\r\n", "GET\r\n"]:
    put("fuzz_http", "RAW\n" + raw)
# fuzz_rig_csv: byte 0 the options, then a rig export.
import math
rows = ["%.4f,%.6f,%.2f,%.5f" % (i * 0.01, 0.05 * math.sin(2 * math.pi * i * 0.01),
                                  800 * math.sin(2 * math.pi * i * 0.01 + 0.4),
                                  0.05 * 2 * math.pi * math.cos(2 * math.pi * i * 0.01))
        for i in range(301)]
for opts, text in [(0, "t,z,force,velocity\n" + "\n".join(rows)),
                   (1, "# MTS export\n\ntime [s];disp_mm;load_kN\n" +
                    "\n".join(r.replace(",", ";") for r in rows[:120])),
                   (2, "\n".join(r.replace(",", "\t") for r in rows[:80])),
                   (3, "\n".join(r.replace(",", "   ") for r in rows[:80])),
                   (4, "Time,Disp,Load,Vel\r\n" + "\r\n".join(rows[:60])),
                   (8 | 16 | 32 | 64, "t,z,force\n0,1,nan\n1,,3\n2,3\n3,4,5,6,7\nx,y,z"),
                   (5, "t,z,force\n" + "\n".join(rows[:5]) + "\n1e400,0,0\n-inf,1,2"),
                   (128 | 4, "t,z,force\n" + "\n".join(rows))]:
    put("fuzz_rig_csv", bytes([opts]) + text.encode())
print("corpus written under", OUT)
