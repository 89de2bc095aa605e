#!/usr/bin/python3
"""it_srv_openapi.py - GET /api, the service's OpenAPI 3.0 document, checked by independent tools.

Usage: it_srv_openapi.py BIN_DIR SOURCE_DIR WORK_DIR

1. OWSLib (Debian's python3-owslib, a generic OGC API client) reads the landing page,
   the conformance classes, the process list, every process description and, through the
   landing page's service-desc link, the OpenAPI document (`api()`); what it gets equals
   what the server serves.
2. @apidevtools/swagger-cli (npm, test-only, pinned by tests/openapi/package-lock.json,
   installed with `npm ci` when missing) validates the document against the OpenAPI 3.0
   specification.
3. Every example job under examples/ validates (python3-jsonschema, draft 4 semantics as
   OpenAPI 3.0's Schema Object) against the request schema the document gives for its
   process; the same job with a misspelt field and with an out-of-range value is refused by
   that schema (so the check can fail), and by the server with 400.
4. The document is complete: each route of the server's route table (read from
   server/srv_http.c) is a path of the document; every problem type literal in server/*.c
   and every api error name is in components.x-problem-types with its status; each
   process's inputs schema equals the one GET /processes/{id} publishes input by input; each
   execute request schema names the process's inputs; the conformance has oas30; the
   service-doc page is HTML and names every path.
"""
import glob
import json
import os
import re
import subprocess
import sys

import jsonschema

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (Server, check; servers are killed at exit)

BIN, SRC, WORK = sys.argv[1], sys.argv[2], sys.argv[3]
check = srvlib.check
OAS = "application/vnd.oai.openapi+json;version=3.0"
CONF = "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/"
os.environ["NO_PROXY"] = "127.0.0.1,localhost"  # OWSLib uses requests: never a proxy here


def owslib_checks(s, doc):
    from owslib.ogcapi.processes import Processes
    base = "http://127.0.0.1:%d" % s.port
    p = Processes(base)
    check(any(l["rel"] == "service-desc" and l["type"] == OAS for l in p.links),
          "OWSLib: landing page has a service-desc link of type " + OAS)
    conf = p.conformance()
    check(CONF + "oas30" in conf["conformsTo"], "OWSLib: conformance lists oas30")
    procs = p.processes()["processes"]
    st, mine = s.js("GET", "/processes")
    check(len(procs) == len(mine["processes"]) >= 9, "OWSLib: %d processes" % len(procs))
    n_ok = 0
    for item in procs:
        d = p.process(item["id"])
        st, d2 = s.js("GET", "/processes/" + item["id"])
        n_ok += d == d2 and d["id"] == item["id"] and len(d["inputs"]) > 0
    check(n_ok == len(procs), "OWSLib: every process description read (%d/%d)" % (n_ok,
                                                                                 len(procs)))
    api = p.api()
    check(api == doc, "OWSLib api() via service-desc returns the document of GET /api")


def swagger_validate(path):
    d = os.path.join(SRC, "tests", "openapi")
    lock = json.load(open(os.path.join(d, "package-lock.json")))
    want = lock["packages"]["node_modules/@apidevtools/swagger-cli"]["version"]
    have = None
    try:
        have = json.load(open(os.path.join(d, "node_modules", "@apidevtools", "swagger-cli",
                                           "package.json")))["version"]
    except (OSError, ValueError):
        pass
    if want != have:
        r = subprocess.run(["npm", "ci", "--no-audit", "--no-fund", "--loglevel=error"], cwd=d)
        if not check(r.returncode == 0, "npm ci in tests/openapi"):
            return
    cli = os.path.join(d, "node_modules", ".bin", "swagger-cli")
    r = subprocess.run([cli, "validate", path], capture_output=True, text=True)
    print("     swagger-cli:", (r.stdout + r.stderr).strip()[:400])
    check(r.returncode == 0 and "is valid" in r.stdout,
          "swagger-cli %s validate: the document is valid OpenAPI 3.0" % want)
    # The validator can fail: a document with a broken $ref is refused.
    bad = json.load(open(path))
    bad["paths"]["/jobs"]["get"]["responses"]["200"]["content"]["application/json"][
        "schema"] = {"$ref": "#/components/schemas/noSuchSchema"}
    bp = os.path.join(WORK, "api-broken.json")
    json.dump(bad, open(bp, "w"))
    r = subprocess.run([cli, "validate", bp], capture_output=True, text=True)
    check(r.returncode != 0, "swagger-cli refuses a document with a dangling $ref")


def request_validator(doc, process):
    path = "/processes/%s/execution" % process
    op = doc["paths"][path]["post"]
    schema = op["requestBody"]["content"]["application/json"]["schema"]
    resolver = jsonschema.RefResolver("", doc)
    return jsonschema.Draft4Validator(schema, resolver=resolver)


def examples(s, doc):
    files = sorted(glob.glob(os.path.join(SRC, "examples", "*.json")))
    n = 0
    for f in files:
        job = json.load(open(f))
        name = os.path.basename(f)
        if "process" not in job:  # a parameter-set document
            sc = doc["components"]["schemas"]["parameterSetCreate"]
            errs = list(jsonschema.Draft4Validator(sc).iter_errors(job))
            check(not errs, "%s validates against parameterSetCreate%s" % (
                name, (": " + errs[0].message) if errs else ""))
            continue
        v = request_validator(doc, job["process"])
        body = {"inputs": job["inputs"]}
        errs = sorted(v.iter_errors(body), key=lambda e: list(e.path))
        check(not errs, "%s validates against execute-%s%s" % (
            name, job["process"], (": " + errs[0].message[:200]) if errs else ""))
        n += 1
    check(n >= 9, "%d example jobs checked" % n)
    # The schema refuses what the server refuses.
    v = request_validator(doc, "hsu-sine")
    bad1 = {"inputs": {"unit": {"preset": "paper-test-unit", "orifice_aera": 2e-6}}}
    bad2 = {"inputs": {"excitation": {"type": "sine", "amplitude": -0.06, "frequency": 1.0}}}
    bad3 = {"inputs": {}, "priority": 1000}
    for b, what in ((bad1, "misspelt unit field"), (bad2, "negative amplitude"),
                    (bad3, "priority over 100")):
        errs = list(v.iter_errors(b))
        st, _ = s.js("POST", "/processes/hsu-sine/execution", b, {"Prefer": "respond-async"})
        check(errs and st == 400, "%s: refused by the document's schema (%d errors) and the "
              "server (%d)" % (what, len(errs), st))


def route_table():
    text = open(os.path.join(SRC, "server", "srv_http.c")).read()
    return re.findall(r'\{"(GET|POST|DELETE)", "([^"]+)", srv_h_', text)


def completeness(s, doc):
    procs = [p["id"] for p in s.js("GET", "/processes")[1]["processes"]]
    paths = doc["paths"]
    missing = []
    for method, pat in route_table():
        if pat == "/processes/{}/execution":
            cand = ["/processes/%s/execution" % p for p in procs]
        else:
            cand = [re.sub(r"\{\}", "{X}", pat)]
        for c in cand:
            found = any(re.sub(r"\{[^}]+\}", "{X}", k) == c and method.lower() in v
                        for k, v in paths.items())
            if not found:
                missing.append(method + " " + c)
    check(not missing and len(route_table()) >= 19,
          "every route of srv_http.c is in the document (%d routes)%s" % (
              len(route_table()), (": missing " + ", ".join(missing)) if missing else ""))
    # every operation: operationId unique, responses, parameters resolvable
    ids = [o["operationId"] for v in paths.values() for o in v.values()]
    check(len(ids) == len(set(ids)), "%d operations, operationIds unique" % len(ids))
    # problem types
    listed = {t["type"]: t["status"] for t in doc["components"]["x-problem-types"]}
    srcs = "".join(open(f).read() for f in glob.glob(os.path.join(SRC, "server", "*.c")))
    srcs = re.sub(r"\s+", " ", srcs)
    found = set()
    for st, typ in re.findall(r'srv_(?:reply_)?problem\((?:r, )?(\d{3}), (?:OGC_EXC )?"([^"]+)"',
                              srcs):
        uri = typ if ":" in typ else "urn:hsusim:problem:" + typ
        if 'OGC_EXC "' + typ in srcs:
            uri = "http://www.opengis.net/def/exceptions/ogcapi-processes-1/1.0/" + typ
        found.add((uri, int(st)))
    for typ in re.findall(r'urn:hsusim:problem:([a-z_-]+)\\?"', srcs):
        found.add(("urn:hsusim:problem:" + typ, None))
    bad = [u for u, st in found if u not in listed or (st is not None and listed[u] != st
                                                        and u != "urn:hsusim:problem:run-failed")]
    check(len(found) >= 20 and not bad, "all %d problem types used in server/ are listed with "
          "their status%s" % (len(found), (": " + ", ".join(bad)) if bad else ""))
    for e in ("stroke_exceeded", "invalid_pressure", "solver_failure", "cancelled", "timeout",
              "invalid_input", "limit_exceeded"):
        check("urn:hsusim:problem:" + e in listed, "problem type of api error " + e + " listed")
    # the inputs schemas are those of the process descriptions
    same = 0
    for p in procs:
        d = s.js("GET", "/processes/" + p)[1]
        sc = doc["components"]["schemas"]["inputs-" + p]
        same += all(sc["properties"].get(k) == v["schema"] for k, v in d["inputs"].items()) and \
            set(sc["properties"]) == set(d["inputs"])
    check(same == len(procs), "inputs schemas equal GET /processes/{id}'s, input by input "
          "(%d/%d processes)" % (same, len(procs)))
    params = doc["components"]["parameters"]
    jobp = {params[r["$ref"].split("/")[-1]]["name"]
            for r in paths["/jobs"]["get"]["parameters"]}
    check({"status", "processID", "limit", "process", "tag"} <= jobp,
          "GET /jobs parameters: " + ", ".join(sorted(jobp)))
    st, conf = s.js("GET", "/conformance")
    check(CONF + "oas30" in conf["conformsTo"], "conformance: oas30")
    st, landing = s.js("GET", "/")
    doc_link = [l for l in landing["links"] if l["rel"] == "service-doc"]
    check(len(doc_link) == 1 and doc_link[0]["type"] == "text/html", "service-doc link, text/html")
    st, html = s.req("GET", "/api.html")
    html = html.decode()
    check(st == 200 and html.startswith("<!doctype html>") and
          all(("%s" % k.replace("&", "&amp;")) in html for k in paths),
          "service-doc page: HTML naming all %d paths" % len(paths))


def main():
    os.makedirs(WORK, exist_ok=True)
    s = srvlib.Server("openapi", "--workers", "2")
    st, raw = s.req("GET", "/api")
    check(st == 200, "GET /api -> 200")
    doc = json.loads(raw)
    check(doc.get("openapi", "").startswith("3.0."), "openapi " + doc.get("openapi", "?"))
    path = os.path.join(WORK, "api.json")
    open(path, "wb").write(raw)
    owslib_checks(s, doc)
    swagger_validate(path)
    examples(s, doc)
    completeness(s, doc)
    s.proc.terminate()
    check(s.proc.wait(60) == 0, "SIGTERM: exit status 0 (with ASan: no leak)")
    print("it_srv_openapi: %d failures" % len(srvlib.failures))
    return 1 if srvlib.failures else 0


if __name__ == "__main__":
    sys.exit(main())
