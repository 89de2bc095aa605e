#!/usr/bin/python3
"""schema_check.py - the schemas `hsusim` publishes, checked with python3-jsonschema:

  - `hsusim schema P` is a valid draft 2020-12 schema for every process P;
  - the inputs of every good case under tests/cases (as written, with presets) and their fully
    resolved form (`hsusim resolve`) validate against it;
  - the inputs of the bad cases that a schema can see (unknown field, misspelt name, wrong
    type, out of range) are rejected by it too, so the schema and the validator agree;
  - `hsusim describe P` validates against OGC API - Processes' process.yaml, and
    `hsusim processes` items against processSummary.yaml (the OGC schemas vendored in tests/ogc/schemas).

usage: schema_check.py HSUSIM CASES_DIR OGC_SCHEMA_DIR
"""
import json
import os
import subprocess
import sys

import jsonschema

SCHEMA_BAD = ["bad-unknown-field", "bad-misspelt", "bad-negative-area", "bad-wrong-type",
              "bad-huge-number", "bad-variant-type"]


def run(args, stdin=None):
    p = subprocess.run(args, input=stdin, capture_output=True, text=True)
    return p.returncode, p.stdout


def main():
    hsusim, cases, ogc = sys.argv[1], sys.argv[2], sys.argv[3]
    failures = 0
    rc, out = run([hsusim, "processes"])
    procs = [p["id"] for p in json.loads(out)]
    schemas = {}
    for p in procs:
        rc, out = run([hsusim, "schema", p])
        s = json.loads(out)
        try:
            jsonschema.Draft202012Validator.check_schema(s)
        except jsonschema.SchemaError as e:
            print("FAIL schema %s: not a valid 2020-12 schema: %s" % (p, e.message))
            failures += 1
        schemas[p] = jsonschema.Draft202012Validator(s)
    checked = 0
    for name in sorted(os.listdir(cases)):
        d = os.path.join(cases, name)
        if not os.path.isfile(os.path.join(d, "expect.json")):
            continue
        expect = json.load(open(os.path.join(d, "expect.json")))
        try:
            job = json.load(open(os.path.join(d, "job.json")))
        except ValueError:
            continue
        v = schemas.get(job.get("process"))
        if v is None:
            continue
        errs = list(v.iter_errors(job.get("inputs", {})))
        if expect["exit"] != 2:
            if errs:
                print("FAIL %s: inputs do not validate: %s" % (name, errs[0].message))
                failures += 1
            rc, out = run([hsusim, "resolve", os.path.join(d, "job.json")])
            errs = list(v.iter_errors(json.loads(out)))
            if rc != 0 or errs:
                print("FAIL %s: resolved inputs do not validate: %s" % (
                    name, errs[0].message if errs else "rc %d" % rc))
                failures += 1
            checked += 1
        elif name in SCHEMA_BAD:
            if not errs:
                print("FAIL %s: the schema accepts inputs the validator refuses" % name)
                failures += 1
            checked += 1
    print("schema_check: %d processes, %d cases checked against their schemas" % (len(procs),
                                                                                 checked))
    if ogc and os.path.isdir(ogc):
        import yaml
        store = {}
        for f in os.listdir(ogc):
            if f.endswith(".yaml"):
                store["file://" + os.path.join(os.path.abspath(ogc), f)] = yaml.safe_load(
                    open(os.path.join(ogc, f)))

        def validator(fname):
            uri = "file://" + os.path.join(os.path.abspath(ogc), fname)
            res = jsonschema.RefResolver(base_uri=uri, referrer=store[uri], store=store)
            return jsonschema.Draft4Validator(store[uri], resolver=res)

        pv, sv = validator("process.yaml"), validator("processSummary.yaml")
        for p in procs:
            rc, out = run([hsusim, "describe", p])
            errs = list(pv.iter_errors(json.loads(out)))
            if errs:
                print("FAIL describe %s vs OGC process.yaml: %s at %s" % (
                    p, errs[0].message[:300], list(errs[0].absolute_path)))
                failures += 1
        rc, out = run([hsusim, "processes"])
        for item in json.loads(out):
            errs = list(sv.iter_errors(item))
            if errs:
                print("FAIL processes item %s vs processSummary.yaml: %s" % (item.get("id"),
                                                                            errs[0].message))
                failures += 1
        print("schema_check: process descriptions validated against OGC process.yaml")
    else:
        print("FAIL schema_check: OGC schemas not found (%s)" % ogc)
        failures += 1
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
