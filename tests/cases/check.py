#!/usr/bin/python3
"""check.py - checks a `hsusim run` output against a case's expect.json.

usage: check.py CASE_DIR OUTPUT_FILE EXIT_CODE

expect.json: {"exit": N, "checks": [CHECK, ...]} where a CHECK names a JSON Pointer into the
output document ("pointer") and one condition: "equals", "contains" (substring of a string),
"lt", "gt" (numbers), "exists" (true/false), "len" (array length), "finite" (every number
below the pointer is finite), or {"error_at": POINTER, "contains": TEXT} (some entry of the
problem document's errors array has that pointer and a message containing TEXT).
Prints one line per failed check and exits 1 if any failed.
"""
import json
import math
import sys


def resolve(doc, pointer):
    if pointer == "":
        return doc
    cur = doc
    for tok in pointer.lstrip("/").split("/"):
        tok = tok.replace("~1", "/").replace("~0", "~")
        if isinstance(cur, list):
            cur = cur[int(tok)]
        else:
            cur = cur[tok]
    return cur


def all_finite(v):
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return True
    if isinstance(v, (int, float)):
        return math.isfinite(v)
    if isinstance(v, list):
        return all(all_finite(x) for x in v)
    return all(all_finite(x) for x in v.values())


def main():
    case, out, code = sys.argv[1], sys.argv[2], int(sys.argv[3])
    with open(case + "/expect.json") as f:
        expect = json.load(f)
    bad = []
    if code != expect["exit"]:
        bad.append("exit %d, expected %d" % (code, expect["exit"]))
    try:
        with open(out) as f:
            doc = json.load(f)
    except ValueError as e:
        print("%s: output is not one JSON document: %s" % (case, e))
        return 1
    for c in expect.get("checks", []):
        if "error_at" in c:
            errs = doc.get("errors", [])
            ok = any(e["pointer"] == c["error_at"] and c.get("contains", "") in e["message"]
                     for e in errs)
            if not ok:
                bad.append("no error at %s containing %r: %s" % (c["error_at"], c.get("contains"),
                                                                json.dumps(errs)[:400]))
            continue
        p = c["pointer"]
        try:
            v = resolve(doc, p)
        except (KeyError, IndexError, ValueError, TypeError):
            if c.get("exists") is False:
                continue
            bad.append("%s: missing" % p)
            continue
        if "exists" in c and not c["exists"]:
            bad.append("%s: present, expected absent" % p)
        if "equals" in c and v != c["equals"]:
            bad.append("%s = %r, expected %r" % (p, v, c["equals"]))
        if "contains" in c and (not isinstance(v, str) or c["contains"] not in v):
            bad.append("%s = %r does not contain %r" % (p, v, c["contains"]))
        if "lt" in c and not (isinstance(v, (int, float)) and v < c["lt"]):
            bad.append("%s = %r, expected < %r" % (p, v, c["lt"]))
        if "gt" in c and not (isinstance(v, (int, float)) and v > c["gt"]):
            bad.append("%s = %r, expected > %r" % (p, v, c["gt"]))
        if "len" in c and (not isinstance(v, list) or len(v) != c["len"]):
            bad.append("%s has %s entries, expected %d" % (p, len(v) if isinstance(v, list) else "no",
                                                          c["len"]))
        if c.get("finite") and not all_finite(v):
            bad.append("%s: non-finite number" % p)
    for b in bad:
        print("%s: %s" % (case, b))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
