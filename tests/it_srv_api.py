#!/usr/bin/python3
"""it_srv_api.py - hsusimd driven over real HTTP (issue 4, "How it must be verified").

Usage: it_srv_api.py BIN_DIR SOURCE_DIR WORK_DIR

Starts hsusimd on an ephemeral port (--listen 127.0.0.1:0; the port is read from its first
stdout line) with a temporary database, and checks every resource and every error status of
API.md against independent references:
  - the official OGC JSON Schemas (vendored in tests/ogc/schemas, $refs between the sibling YAML
    files resolved) for the landing page, conformance, process list and descriptions,
    statusInfo, jobList and exception documents;
  - the command line: a job's result from the server is byte for byte `hsusim run` on the same
    job document, its CSV byte for byte `hsusim run --csv`;
  - gzip: the decompressed body equals the identity body; ETag / If-None-Match -> 304;
  - paging through 250 jobs returns each exactly once, newest first;
  - a dismissed running sweep frees its worker (busy workers back to 0) and has no result;
  - tokens on and off, CORS, static files and path escapes, body cap, content types,
    malformed / truncated / deeply nested JSON, huge numbers, NaN, queue capacity (503),
    8 concurrent clients (no job lost or duplicated), SIGTERM exit status 0.
"""
import gzip
import http.client
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
import urllib.parse

import jsonschema
import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (servers are killed at exit)
from srvlib import HSUSIM, HSUSIMD, SRC, WORK, check, failures  # noqa: E402

OGC = "http://www.opengis.net/def/exceptions/ogcapi-processes-1/1.0/"
CONF = "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/"
RFC3339 = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?(Z|[+-]\d\d:\d\d)$")

# ---- OGC schemas

def find_schemas():
    d = os.path.join(SRC, "tests", "ogc", "schemas")
    if not os.path.isfile(os.path.join(d, "statusInfo.yaml")):
        raise SystemExit("OGC schemas not found in the source tree (tests/ogc/schemas)")
    return os.path.abspath(d)


SCHEMA_DIR = find_schemas()
STORE = {}
for f in os.listdir(SCHEMA_DIR):
    if f.endswith(".yaml"):
        with open(os.path.join(SCHEMA_DIR, f)) as fh:
            STORE["file://" + os.path.join(SCHEMA_DIR, f)] = yaml.safe_load(fh)


def validate(doc, name, what):
    uri = "file://" + os.path.join(SCHEMA_DIR, name + ".yaml")
    resolver = jsonschema.RefResolver(uri, STORE[uri], store=STORE)
    try:
        jsonschema.validate(doc, STORE[uri], resolver=resolver)
        ok = True
    except jsonschema.ValidationError as e:
        print("     schema error:", e.message, list(e.path))
        ok = False
    return check(ok, what + " validates against " + name + ".yaml")


def check_status_info(doc, what):
    validate(doc, "statusInfo", what)
    for k in ("created", "started", "finished", "updated"):
        if k in doc:
            check(RFC3339.match(doc[k]) is not None, what + ": " + k + " is RFC 3339")


# ---- the server

class Server(srvlib.Server):
    """srvlib's server whose replies carry the headers, which these checks read: req answers
    (status, headers, body), js (status, headers, JSON or None when the body is not JSON),
    submit js's reply to an (async_) execution with optional tags."""

    def req(self, method, path, body=None, headers=None, timeout=60):
        return self.exchange(method, path, body, headers, timeout)

    def js(self, method, path, body=None, headers=None):
        st, h, data = self.exchange(method, path, body, headers)
        try:
            doc = json.loads(data) if data else None
        except ValueError:
            doc = None
        return st, h, doc

    def submit(self, process, inputs, tags=None, async_=True):
        body = {"inputs": inputs}
        if tags:
            body["tags"] = tags
        return self.js("POST", "/processes/%s/execution" % process, body,
                       {"Prefer": "respond-async"} if async_ else {})


def cli(job, csv=False):
    args = [HSUSIM, "run"] + (["--csv"] if csv else []) + ["-"]
    p = subprocess.run(args, input=json.dumps(job).encode(), stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE)
    return p.returncode, p.stdout


# The paper's matrix at 10 cycles a run: seconds of work, so that it is surely still running
# when the tests dismiss it or fill the queue behind it.
LONG_SWEEP = {"cycles": 10}


def small(amplitude=0.04, frequency=2.0):
    return {"excitation": {"type": "sine", "amplitude": amplitude, "frequency": frequency,
                           "cycles": 1, "settle_cycles": 0}, "samples_per_cycle": 50}


def options():
    p = subprocess.run([HSUSIMD, "--help"], stdout=subprocess.PIPE)
    text = p.stdout.decode()
    flags = ["--listen", "--db", "--workers", "--threads", "--queue-capacity", "--max-body",
             "--token-file", "--token-reads", "--static-dir", "--cors-origin", "--job-timeout",
             "--grace", "--max-attempts", "--sync-wait", "--log-level", "HSUSIM_LISTEN",
             "HSUSIM_DB", "HSUSIM_WORKERS", "HSUSIM_TOKEN_FILE", "HSUSIM_STATIC_DIR"]
    check(p.returncode == 0 and all(f in text for f in flags), "--help documents every option")
    p = subprocess.run([HSUSIMD, "--workers", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    check(p.returncode == 2 and b"--workers" in p.stderr, "bad option -> exit 2 naming it")
    p = subprocess.run([HSUSIMD, "--listen", "127.0.0.1:0", "--db", "/nonexistent/dir/x.db"],
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    check(p.returncode == 1 and b"database" in p.stderr, "unusable database -> exit 1 with the reason")


def main():
    os.makedirs(WORK, exist_ok=True)
    options()
    static = os.path.join(WORK, "static")
    shutil.rmtree(static, ignore_errors=True)
    srvlib.write_file(os.path.join(static, "index.html"),
                      "<!doctype html><title>hsusim test dashboard</title>\n")
    srvlib.write_file(os.path.join(static, "js", "app.js"), "export const x = 1;\n")
    secret = srvlib.write_file(os.path.join(WORK, "secret.txt"), "outside the static root\n")
    os.symlink(secret, os.path.join(static, "leak.txt"))
    jsdir = os.path.join(WORK, "javascript")
    shutil.rmtree(jsdir, ignore_errors=True)
    srvlib.write_file(os.path.join(jsdir, "lib", "lib.min.js"), "var lib = 1;\n")

    s = Server("main", "--workers", "2", "--static-dir", static, "--javascript-dir", jsdir,
               "--cors-origin",
               "http://dash.example", "--max-body", "65536")
    try:
        run_main(s)
    finally:
        rc = s.stop()
        check(rc == 0, "SIGTERM: hsusimd exits 0 (rc=%s)" % rc)
    run_tokens()
    run_queue_and_drain()


def run_main(s):
    # -- landing page, conformance, processes
    st, h, doc = s.js("GET", "/")
    check(st == 200 and h["content-type"] == "application/json", "GET / -> 200 JSON")
    validate(doc, "landingPage", "landing page")
    rels = {l["rel"] for l in doc["links"]}
    check({"self", "http://www.opengis.net/def/rel/ogc/1.0/conformance",
           "http://www.opengis.net/def/rel/ogc/1.0/processes",
           "http://www.opengis.net/def/rel/ogc/1.0/job-list"} <= rels, "landing page links")
    st, h, data = s.req("GET", "/", headers={"Accept": "text/html,application/xhtml+xml,*/*;q=0.8"})
    check(st == 200 and h["content-type"].startswith("text/html") and b"test dashboard" in data,
          "GET / with Accept: text/html serves the dashboard's index.html")
    st, _, doc = s.js("GET", "/conformance")
    validate(doc, "confClasses", "conformance")
    check(all(CONF + c in doc["conformsTo"] for c in
              ("core", "json", "job-list", "dismiss", "ogc-process-description")),
          "conformance lists core, json, job-list, dismiss, ogc-process-description")
    st, _, doc = s.js("GET", "/processes")
    validate(doc, "processList", "process list")
    ids = [p["id"] for p in doc["processes"]]
    cli_list = json.loads(subprocess.run([HSUSIM, "processes"], stdout=subprocess.PIPE).stdout)
    check(ids == [p["id"] for p in cli_list], "process ids equal `hsusim processes`")
    for pid in ids:
        st, _, d = s.js("GET", "/processes/" + pid)
        check(st == 200 and d["id"] == pid and isinstance(d.get("inputs"), dict),
              "GET /processes/%s -> description with inputs" % pid)
        validate(d, "process", "process description " + pid)
    st, h, doc = s.js("GET", "/processes/no-such")
    check(st == 404 and doc["type"] == OGC + "no-such-process" and
          h["content-type"] == "application/problem+json", "unknown process -> 404 no-such-process")
    validate(doc, "exception", "no-such-process problem")

    # -- synchronous execution: byte for byte the CLI's result
    job = {"process": "hsu-sine", "inputs": small()}
    rc, expect = cli(job)
    check(rc == 0, "CLI runs the small job")
    st, h, data = s.req("POST", "/processes/hsu-sine/execution", json.dumps({"inputs": job["inputs"]}),
                        {"Content-Type": "application/json"})
    check(st == 200 and h["content-type"] == "application/json", "sync execution -> 200 JSON")
    check(data == expect.rstrip(b"\n"), "sync result is byte for byte `hsusim run`")
    check(json.loads(data)["summary"] == json.loads(expect)["summary"], "sync summary equals the CLI's")
    check(h.get("location", "").startswith("/jobs/"), "sync reply has Location")
    st, h, data = s.req("POST", "/processes/hsu-sine/execution", json.dumps({"inputs": job["inputs"]}),
                        {"Content-Type": "application/json", "Prefer": "wait=20"})
    check(st == 200 and h.get("preference-applied") == "wait=20" and data == expect.rstrip(b"\n"),
          "Prefer: wait=20 -> 200 with the result and Preference-Applied: wait=20")

    # -- a sweep spread over the workers: byte for byte the CLI's too
    sweep = {"amplitudes": [0.04, 0.08], "frequencies": [1.0, 2.0, 3.0], "cycles": 1,
             "settle_cycles": 0, "samples_per_cycle": 50}
    rc, expect_sweep = cli({"process": "hsu-sweep", "inputs": sweep})
    st, h, data = s.req("POST", "/processes/hsu-sweep/execution", json.dumps({"inputs": sweep}),
                        {"Content-Type": "application/json"})
    check(rc == 0 and st == 200 and data == expect_sweep.rstrip(b"\n"),
          "6-case sweep over 2 workers is byte for byte `hsusim run`")
    st, h, data = s.req("HEAD", "/processes")
    check(st == 200 and data == b"" and h.get("content-length", "0") != "0", "HEAD /processes -> 200, no body")

    # -- asynchronous execution, status, results, ETag, gzip, CSV
    st, h, doc = s.submit("hsu-sine", job["inputs"], tags=["api", "t 1"])
    check(st == 201 and h.get("location") == "/jobs/" + doc["jobID"], "async -> 201 + Location")
    check(h.get("preference-applied") == "respond-async", "Preference-Applied: respond-async")
    check_status_info(doc, "async status body")
    jid = doc["jobID"]
    done = s.wait(jid)
    check(done["status"] == "successful" and done["progress"] == 100, "async job successful, progress 100")
    check_status_info(done, "finished statusInfo")
    check(any(l["rel"].endswith("/results") for l in done["links"]), "status links to results")
    st, h, data = s.req("GET", "/jobs/%s/results" % jid)
    check(st == 200 and data == expect.rstrip(b"\n"), "async result is byte for byte `hsusim run`")
    etag = h.get("etag")
    check(etag is not None and etag.startswith('"'), "finished result has a strong ETag")
    st, h2, data2 = s.req("GET", "/jobs/%s/results" % jid, headers={"If-None-Match": etag})
    check(st == 304 and not data2, "If-None-Match -> 304")
    st, h2, gz = s.req("GET", "/jobs/%s/results" % jid, headers={"Accept-Encoding": "gzip"})
    check(st == 200 and h2.get("content-encoding") == "gzip" and gzip.decompress(gz) == data,
          "gzip result decompresses to the identity body")
    st, h2, _ = s.req("GET", "/jobs/%s/results" % jid,
                      headers={"Accept-Encoding": "gzip", "If-None-Match": h2.get("etag", "x")})
    check(st == 304, "If-None-Match with the gzip ETag -> 304")
    rc, expect_csv = cli(job, csv=True)
    st, h2, csv = s.req("GET", "/jobs/%s/results?format=csv" % jid)
    check(st == 200 and h2["content-type"].startswith("text/csv") and csv == expect_csv,
          "?format=csv is byte for byte `hsusim run --csv`")
    # -- the stored job document: `hsusim run` on it reproduces the result byte for byte
    st, h2, jd = s.js("GET", "/jobs/%s/inputs" % jid)
    check(st == 200 and jd.get("process") == "hsu-sine" and "unit" in jd.get("inputs", {})
          and "preset" not in jd["inputs"]["unit"], "GET /jobs/{id}/inputs: resolved job document")
    check(any(l["href"] == "/jobs/%s/inputs" % jid for l in done["links"]), "status links to the inputs")
    rc, again = cli(jd)
    check(rc == 0 and again.rstrip(b"\n") == data, "`hsusim run` of /jobs/{id}/inputs is byte for byte the result")
    st, _, _ = s.req("GET", "/jobs/nonexistent/inputs")
    check(st == 404, "inputs of an unknown job -> 404")
    st, h2, csv2 = s.req("GET", "/jobs/%s/results" % jid, headers={"Accept": "text/csv"})
    check(st == 200 and csv2 == expect_csv, "Accept: text/csv gives the CSV")
    st, h2, csvgz = s.req("GET", "/jobs/%s/results?format=csv" % jid, headers={"Accept-Encoding": "gzip"})
    check(st == 200 and gzip.decompress(csvgz) == expect_csv, "CSV with gzip")
    st, _, doc = s.js("GET", "/jobs/%s/results?format=xml" % jid)
    check(st == 400, "?format=xml -> 400")
    st, _, doc = s.js("GET", "/jobs/nope")
    check(st == 404 and doc["type"] == OGC + "no-such-job", "unknown job -> 404 no-such-job")
    validate(doc, "exception", "no-such-job problem")
    st, _, doc = s.js("GET", "/jobs/nope/results")
    check(st == 404 and doc["type"] == OGC + "no-such-job", "results of unknown job -> 404")

    # -- a failing run: sync 422 with the problem document, async failed
    bad = small(amplitude=0.3, frequency=1.0)
    rc, cli_prob = cli({"process": "hsu-sine", "inputs": bad})
    st, h, doc = s.js("POST", "/processes/hsu-sine/execution", {"inputs": bad})
    check(st == 422 and h["content-type"] == "application/problem+json" and
          doc.get("error") == "stroke_exceeded", "failed sync run -> 422 stroke_exceeded")
    check(rc == 1 and doc == json.loads(cli_prob), "the 422 problem document equals the CLI's")
    validate(doc, "exception", "run-failure problem")
    st, _, d = s.submit("hsu-sine", bad)
    fin = s.wait(d["jobID"])
    check(fin["status"] == "failed" and "stroke" in fin["message"], "failed async job: status failed + message")
    st, h, doc = s.js("GET", "/jobs/%s/results" % d["jobID"])
    check(st == 422 and doc.get("error") == "stroke_exceeded" and "chamber" in doc,
          "results of a failed job: its problem document")

    # -- invalid inputs: every offending field by JSON Pointer
    st, h, doc = s.js("POST", "/processes/hsu-sine/execution",
                      {"inputs": {"unit": {"preset": "paper-test-unit", "bogus": 1},
                                  "excitation": {"type": "sine", "amplitude": -1, "frequency": 1}},
                       "colour": "red"})
    ptrs = [e["pointer"] for e in doc.get("errors", [])] if doc else []
    check(st == 400 and "/inputs/unit/bogus" in ptrs and "/inputs/excitation/amplitude" in ptrs
          and "/colour" in ptrs, "invalid inputs -> 400 naming every field (%s)" % ptrs)
    validate(doc, "exception", "invalid-input problem")
    st, _, doc = s.js("POST", "/processes/hsu-sine/execution",
                      {"inputs": small(amplitude=1e308)})
    check(st == 400 and any(e["pointer"] == "/inputs/excitation/amplitude" for e in doc["errors"]),
          "amplitude 1e308 -> 400 naming the field")
    st, _, doc = s.js("POST", "/processes/hsu-sine/execution", {"inputs": {}, "tags": ["x" * 65]})
    check(st == 400 and doc["errors"][0]["pointer"] == "/tags/0", "over-long tag -> 400 /tags/0")
    st, _, doc = s.js("POST", "/processes/hsu-sine/execution", {"inputs": [1]})
    check(st == 400 and doc["errors"][0]["pointer"] == "/inputs", "inputs not an object -> 400")

    # -- malformed bodies
    for name, body in [("malformed", b'{"inputs": {'), ("truncated", b'{"inputs": {"samples_per_cycle": 5'),
                       ("not an object", b'[1, 2]'), ("empty", b''),
                       ("duplicate keys", b'{"inputs": {}, "inputs": {}}'),
                       ("NaN literal", b'{"inputs": {"samples_per_cycle": NaN}}'),
                       ("huge real", b'{"inputs": {"samples_per_cycle": 1e400}}'),
                       ("huge integer", b'{"inputs": {"samples_per_cycle": 123456789012345678901234567890}}'),
                       ("deep nesting", b'{"inputs": ' + b'[' * 30000 + b']' * 30000 + b'}'),
                       ("invalid UTF-8", b'{"inputs": {"x\xff": 1}}')]:
        st, h, data = s.req("POST", "/processes/hsu-sine/execution", body,
                            {"Content-Type": "application/json"})
        doc = json.loads(data) if data else {}
        check(st == 400 and h["content-type"] == "application/problem+json" and "errors" in doc,
              "%s body -> 400 problem" % name)
    st, _, _ = s.req("GET", "/healthz")
    check(st == 200, "server alive after the malformed bodies")

    # -- content type, body cap, methods, unknown paths
    st, _, doc = s.js("POST", "/processes/hsu-sine/execution", b'{"inputs": {}}',
                      {"Content-Type": "text/plain"})
    check(st == 415 and doc["status"] == 415, "text/plain body -> 415")
    st, _, doc = s.js("POST", "/processes/hsu-sine/execution", b'{"inputs": {}}')
    check(st == 415, "no Content-Type -> 415")
    big = b'{"inputs": {"pad": "' + b"x" * 70000 + b'"}}'
    st, _, doc = s.js("POST", "/processes/hsu-sine/execution", big, {"Content-Type": "application/json"})
    check(st == 413 and doc["status"] == 413, "body over --max-body (Content-Length) -> 413")
    c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=30)
    c.request("POST", "/processes/hsu-sine/execution", body=iter([big[i:i + 8192] for i in range(0, len(big), 8192)]),
              headers={"Content-Type": "application/json"}, encode_chunked=True)
    r = c.getresponse()
    r.read()
    c.close()
    check(r.status == 413, "chunked body passing the cap -> 413")
    st, h, doc = s.js("PUT", "/jobs")
    check(st == 405 and "GET" in h.get("allow", "") and doc["status"] == 405, "PUT /jobs -> 405 with Allow")
    st, h, doc = s.js("DELETE", "/processes/hsu-sine")
    check(st == 405 and "GET" in h.get("allow", ""), "DELETE /processes/{id} -> 405 with Allow")
    st, h, doc = s.js("GET", "/processes/hsu-sine/execution")
    check(st == 405 and "POST" in h.get("allow", ""), "GET .../execution -> 405 Allow: POST")
    st, h, doc = s.js("GET", "/nothing/here")
    check(st == 404 and h["content-type"] == "application/problem+json", "unknown path -> 404 problem")

    # -- Prefer: wait=0 on a longer job: 201 as if async
    st, h, doc = s.js("POST", "/processes/hsu-sweep/execution", {"inputs": LONG_SWEEP}, {"Prefer": "wait=0"})
    check(st == 201 and h.get("location") and doc["status"] in ("accepted", "running"),
          "Prefer: wait=0 -> 201 with the status")
    sweep_id = doc["jobID"]

    # -- dismissing a running sweep
    doc = s.wait(sweep_id, states=("running",))
    time.sleep(0.2)
    t0 = time.time()
    st, _, doc = s.js("DELETE", "/jobs/" + sweep_id)
    check(st == 200 and doc["status"] == "dismissed" and doc["progress"] < 100,
          "DELETE running sweep -> 200 dismissed (at %d %%)" % doc["progress"])
    check_status_info(doc, "dismiss reply")
    freed = False
    while time.time() - t0 < 5:
        if s.metric("hsusim_workers_busy") == 0:
            freed = True
            break
        time.sleep(0.01)
    check(freed, "dismissed sweep frees its workers (%.3f s)" % (time.time() - t0))
    st, _, doc = s.js("GET", "/jobs/%s/results" % sweep_id)
    check(st == 404 and doc["type"] == OGC + "result-not-ready", "dismissed job: results 404 result-not-ready")
    st, _, doc = s.js("GET", "/jobs/" + sweep_id)
    check(doc["status"] == "dismissed", "dismissed stays dismissed")
    # a finished job's result is deleted
    st, _, doc = s.js("DELETE", "/jobs/" + jid)
    check(st == 200 and doc["status"] == "dismissed", "DELETE finished job -> dismissed")
    st, _, doc = s.js("GET", "/jobs/%s/results" % jid)
    check(st == 404, "finished job dismissed: result deleted")
    st, _, doc = s.js("DELETE", "/jobs/nope")
    check(st == 404 and doc["type"] == OGC + "no-such-job", "DELETE unknown job -> 404")
    # result not ready while queued/running
    st, _, d = s.submit("hsu-sweep", {})
    st, _, doc = s.js("GET", "/jobs/%s/results" % d["jobID"])
    check(st == 404 and doc["type"] == OGC + "result-not-ready", "unfinished job: 404 result-not-ready")
    s.js("DELETE", "/jobs/" + d["jobID"])

    # -- parameter sets
    st, h, doc = s.js("POST", "/parameter-sets",
                      {"kind": "hsu_unit", "name": "stiff oil",
                       "values": {"preset": "paper-test-unit", "bulk_modulus": 1.5e9}})
    check(st == 201 and doc["id"] and h.get("location") == "/parameter-sets/" + doc["id"],
          "POST /parameter-sets -> 201 + Location")
    check(doc["values"].get("bulk_modulus") == 1.5e9 and "preset" not in doc["values"],
          "parameter set stored resolved")
    psid = doc["id"]
    st, _, doc = s.js("GET", "/parameter-sets")
    ids = {p["id"]: p for p in doc["parameter_sets"]}
    check(psid in ids and ids.get("paper-test-unit", {}).get("read_only") is True,
          "list: stored set and read-only presets")
    st, _, doc = s.js("GET", "/parameter-sets/" + psid)
    check(st == 200 and doc["name"] == "stiff oil", "GET parameter set")
    st, _, doc = s.js("GET", "/parameter-sets/paper-test-unit")
    check(st == 200 and doc["read_only"] is True, "GET preset as parameter set")
    inline = dict(small(), unit={"preset": "paper-test-unit", "bulk_modulus": 1.5e9})
    byref = dict(small(), unit={"parameter_set": psid})
    st, _, a = s.js("POST", "/processes/hsu-sine/execution", {"inputs": inline})
    st2, _, b = s.js("POST", "/processes/hsu-sine/execution", {"inputs": byref})
    check(st == 200 and st2 == 200 and a == b, "a job on a parameter set equals the inline override")
    st, _, doc = s.js("DELETE", "/parameter-sets/paper-test-unit")
    check(st in (403, 405) and doc["status"] in (403, 405), "DELETE preset -> %d" % st)
    st, _, _ = s.req("DELETE", "/parameter-sets/" + psid)
    check(st == 204, "DELETE parameter set -> 204")
    st, _, doc = s.js("GET", "/parameter-sets/" + psid)
    check(st == 404, "deleted parameter set -> 404")
    st, _, doc = s.js("POST", "/processes/hsu-sine/execution", {"inputs": byref})
    check(st == 400 and any(e["pointer"].startswith("/inputs/unit") for e in doc["errors"]),
          "job on a deleted parameter set -> 400 naming /inputs/unit")
    st, _, doc = s.js("POST", "/parameter-sets", {"kind": "hsu_unit", "name": "x",
                                                  "values": {"preset": "paper-test-unit", "bulk_modulus": -3}})
    check(st == 400 and [e["pointer"] for e in doc["errors"]] == ["/values/bulk_modulus"],
          "invalid parameter set values -> 400 at /values/bulk_modulus (%s)" % doc.get("errors"))
    st, _, doc = s.js("POST", "/parameter-sets", {"name": "x", "values": {}})
    check(st == 400 and any(e["pointer"] == "/kind" for e in doc["errors"]), "missing kind -> 400 /kind")

    # -- job list: filters and paging through 250 jobs
    submitted = []
    for i in range(250):
        st, _, d = s.submit("hsu-sine", small(frequency=2.0 + (i % 5) * 0.1), tags=["page"])
        if st != 201:
            break
        submitted.append(d["jobID"])
    check(len(submitted) == 250, "250 jobs accepted")
    seen, pages, path = [], 0, "/jobs?tag=page&limit=40"
    while path and pages < 20:
        st, _, doc = s.js("GET", path)
        if pages == 0:
            validate(doc, "jobList", "job list")
        seen += [j["jobID"] for j in doc["jobs"]]
        nxt = [l["href"] for l in doc["links"] if l["rel"] == "next"]
        path = nxt[0] if nxt else None
        pages += 1
    check(seen == submitted[::-1], "paging: 250 jobs once each, newest first, %d pages" % pages)
    st, _, doc = s.js("GET", "/jobs?process=hsu-sweep&limit=1000")
    check(st == 200 and doc["jobs"] and all(j["processID"] == "hsu-sweep" for j in doc["jobs"]),
          "?process= filter")
    st, _, doc = s.js("GET", "/jobs?status=dismissed&limit=1000")
    check(st == 200 and doc["jobs"] and all(j["status"] == "dismissed" for j in doc["jobs"]),
          "?status= filter")
    st, _, doc = s.js("GET", "/jobs?tag=" + urllib.parse.quote("t 1"))
    check(st == 200 and [j["jobID"] for j in doc["jobs"]] == [jid], "?tag= filter (encoded)")
    for q in ("status=bogus", "limit=0", "limit=abc", "limit=1001", "process=nope", "before=x"):
        st, _, doc = s.js("GET", "/jobs?" + q)
        check(st == 400 and doc["status"] == 400, "GET /jobs?%s -> 400" % q)
    for j in submitted:
        s.wait(j)

    # -- concurrency: 8 clients submitting and polling at once
    results, errors = {}, []

    def client(k):
        try:
            for i in range(12):
                st, _, d = s.submit("hsu-sine", small(frequency=1.5 + 0.1 * (i % 3)), tags=["conc"])
                if st != 201:
                    errors.append(st)
                    continue
                results.setdefault(k, []).append(d["jobID"])
                s.wait(d["jobID"])
        except Exception as e:  # noqa: BLE001 - reported as a failure below
            errors.append(repr(e))

    th = [threading.Thread(target=client, args=(k,)) for k in range(8)]
    for t in th:
        t.start()
    for t in th:
        t.join()
    allids = [j for v in results.values() for j in v]
    st, _, doc = s.js("GET", "/jobs?tag=conc&limit=1000")
    listed = [j["jobID"] for j in doc["jobs"]]
    check(not errors and len(allids) == 96 and len(set(allids)) == 96,
          "8 concurrent clients: 96 distinct jobs accepted (%s)" % errors[:3])
    check(sorted(listed) == sorted(allids) and all(j["status"] == "successful" for j in doc["jobs"]),
          "no job lost or duplicated; all successful")

    # -- probes, metrics
    st, _, doc = s.js("GET", "/healthz")
    check(st == 200 and doc["status"] == "ok", "/healthz -> 200")
    st, _, doc = s.js("GET", "/readyz")
    check(st == 200 and doc["workers"] == 2, "/readyz -> 200 with 2 workers")
    st, h, data = s.req("GET", "/metrics")
    text = data.decode()
    check(st == 200 and h["content-type"].startswith("text/plain"), "/metrics -> text/plain")
    for name in ("hsusim_http_requests_total{route=\"execute\",code=\"201\"}",
                 "hsusim_jobs_total{process=\"hsu-sine\",outcome=\"successful\"}",
                 "hsusim_job_duration_seconds_bucket{process=\"hsu-sine\",le=\"+Inf\"}",
                 "hsusim_jobs{state=\"dismissed\"}", "hsusim_queue_depth", "hsusim_workers_busy"):
        check(name in text, "metrics has " + name)
    m = re.search(r'hsusim_jobs_total\{process="hsu-sine",outcome="successful"\} (\d+)', text)
    check(m and int(m.group(1)) >= 250 + 96, "metrics count the successful hsu-sine jobs")

    # -- CORS
    st, h, _ = s.req("GET", "/jobs?limit=1", headers={"Origin": "http://dash.example"})
    check(h.get("access-control-allow-origin") == "http://dash.example", "CORS: allowed origin echoed")
    st, h, _ = s.req("GET", "/jobs?limit=1", headers={"Origin": "http://evil.example"})
    check("access-control-allow-origin" not in h, "CORS: other origins get no ACAO")
    st, h, _ = s.req("OPTIONS", "/processes/hsu-sine/execution",
                     headers={"Origin": "http://dash.example", "Access-Control-Request-Method": "POST"})
    check(st == 204 and "POST" in h.get("access-control-allow-methods", ""), "CORS preflight -> 204")

    # -- static files and path escapes
    st, h, data = s.req("GET", "/js/app.js")
    check(st == 200 and h["content-type"].startswith("text/javascript") and b"export" in data,
          "static file served with its type")
    for p in ("/../secret.txt", "/js/../../secret.txt", "/%2e%2e/secret.txt", "/js/%2E%2E/%2e%2e/secret.txt",
              "/..%2fsecret.txt", "/leak.txt", "/js/..\\..\\secret.txt", "/%2e%2e%2f%2e%2e%2fetc/passwd"):
        st, h, data = s.req("GET", p)
        check(st in (403, 404) and b"outside the static root" not in data and b"root:" not in data,
              "path escape %s refused (%d)" % (p, st))
    st, h, data = s.req("GET", "/javascript/lib/lib.min.js")
    check(st == 200 and data == b"var lib = 1;\n", "--javascript-dir served at /javascript/")
    for p in ("/javascript/../secret.txt", "/javascript/%2e%2e/secret.txt", "/javascript/lib/../../secret.txt"):
        st, h, data = s.req("GET", p)
        check(st in (403, 404) and b"outside" not in data, "path escape %s refused (%d)" % (p, st))
    st, _, _ = s.req("GET", "/missing.js")
    check(st == 404, "missing static file -> 404")


def run_tokens():
    tokfile = os.path.join(WORK, "tokens.txt")
    with open(tokfile, "w") as f:
        f.write("# tokens\nsecret-one\n  secret-two  \n")
    s = Server("tokens", "--workers", "1", "--token-file", tokfile)
    try:
        st, h, doc = s.js("POST", "/processes/hsu-sine/execution", {"inputs": small()},
                          {"Prefer": "respond-async"})
        check(st == 401 and h.get("www-authenticate", "").startswith("Bearer"), "tokens on: write without token -> 401 + WWW-Authenticate")
        validate(doc, "exception", "401 problem")
        st, _, _ = s.js("POST", "/processes/hsu-sine/execution", {"inputs": small()},
                        {"Prefer": "respond-async", "Authorization": "Bearer secret-on"})
        check(st == 401, "wrong token -> 401")
        st, _, d = s.js("POST", "/processes/hsu-sine/execution", {"inputs": small()},
                        {"Prefer": "respond-async", "Authorization": "Bearer secret-two"})
        check(st == 201, "second token of the file -> 201")
        st, _, _ = s.js("DELETE", "/jobs/" + d["jobID"])
        check(st == 401, "DELETE without token -> 401")
        st, _, _ = s.js("GET", "/jobs/" + d["jobID"])
        check(st == 200, "reads open without --token-reads")
    finally:
        check(s.stop() == 0, "tokens server exits 0")
    s = Server("tokens-reads", "--workers", "1", "--token-file", tokfile, "--token-reads")
    try:
        st, _, _ = s.js("GET", "/jobs")
        check(st == 401, "--token-reads: GET /jobs without token -> 401")
        st, _, _ = s.js("GET", "/jobs", headers={"Authorization": "Bearer secret-one"})
        check(st == 200, "--token-reads: with token -> 200")
        st, _, _ = s.js("GET", "/healthz")
        check(st == 200, "--token-reads: /healthz stays open")
    finally:
        check(s.stop() == 0, "token-reads server exits 0")
    s = Server("tokens-off", "--workers", "1")
    try:
        st, _, _ = s.js("POST", "/processes/hsu-sine/execution", {"inputs": small()},
                        {"Prefer": "respond-async"})
        check(st == 201, "tokens off: write without token -> 201")
    finally:
        s.stop()
    log = open(os.path.join(WORK, "tokens", "stderr.log")).read()
    check("secret-one" not in log and "secret-two" not in log, "tokens never logged")


def run_queue_and_drain():
    s = Server("queue", "--workers", "1", "--queue-capacity", "2", "--grace", "0",
               "--log-level", "info")
    ids = []
    try:
        st, _, d = s.submit("hsu-sweep", LONG_SWEEP)
        ids.append(d["jobID"])
        s.wait(d["jobID"], states=("running",))
        for _ in range(2):
            st, _, d = s.submit("hsu-sweep", LONG_SWEEP)
            check(st == 201, "queue below capacity -> 201")
            ids.append(d["jobID"])
        st, h, doc = s.js("POST", "/processes/hsu-sweep/execution", {"inputs": LONG_SWEEP}, {"Prefer": "respond-async"})
        check(st == 503 and h.get("retry-after") and doc["status"] == 503, "queue over capacity -> 503 + Retry-After")
    finally:
        rc = s.stop()
    check(rc == 0, "SIGTERM with --grace 0 while a sweep runs: exit 0")
    log = open(os.path.join(WORK, "queue", "stderr.log")).read()
    lines = [json.loads(l) for l in log.splitlines() if l.startswith("{")]
    check(all("ts" in l and "level" in l and "msg" in l for l in lines) and lines,
          "stderr is JSON lines with ts, level, msg")
    check(any(l.get("msg") == "request" and "rid" in l for l in lines), "request lines carry a request id")
    check(any(l.get("outcome") == "requeued" for l in lines), "the running sweep was re-queued at SIGTERM")
    # restart: every accepted job is still there and runs to the end
    s.args = ["--workers", "2"]
    s.start()
    try:
        for j in ids:
            d = s.wait(j)
            check(d["status"] == "successful", "after drain + restart job %s successful" % j[:8])
    finally:
        check(s.stop() == 0, "restarted server exits 0")


if __name__ == "__main__":
    t0 = time.time()
    main()
    print("%d failures, %.1f s" % (len(failures), time.time() - t0))
    sys.exit(1 if failures else 0)
