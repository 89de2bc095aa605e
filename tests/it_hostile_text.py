#!/usr/bin/python3
"""it_hostile_text.py - multibyte text never crashes hsusimd nor slips past validation (issue 10).

Usage: it_hostile_text.py BIN_DIR SOURCE_DIR WORK_DIR

Messages and JSON Pointers are built in fixed buffers (API_PTR_MAX for pointers, 400 bytes for
messages, API_CLIP_MAX for quoted client text). A cut in the middle of a 2-, 3- or 4-byte UTF-8
character once made jansson refuse the error text, the error was dropped, resolution went on as
if the input were valid and a later check dereferenced what was not there (SIGSEGV), or the job
was accepted (201) and failed with `internal`. Property checked here, over real HTTP:

  for every example job and parameter set under examples/, and every object inside it
  (the body, inputs, nested objects, objects in arrays):
    - an unknown member whose name is made of c = "é" (2 bytes), "€" (3), "𝄞" (4), at every
      alignment of a character across each buffer boundary, is refused with 400, and the
      error's pointer is the member's pointer (whole, or a prefix of it cut at a character
      boundary when it is longer than the buffer) with a non-empty message;
    - an existing `type` or `preset` replaced by such text is refused with 400 at exactly
      that member's pointer;
  and the server never dies (it is the same process at the end, /healthz 200, no job stored).
The same jobs through `hsusim resolve` (the CLI door) exit 2 with the pointer, for one length
per character width (each run is a process start).
"""
import http.client
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402

BIN, SRC = sys.argv[1], sys.argv[2]
check = srvlib.check


define = srvlib.define


PTR_MAX = define("api/api.h", "API_PTR_MAX")
CLIP_MAX = define("api/api.h", "API_CLIP_MAX")
MSG_MAX = 400  # api_ctx_error's message buffer (api/api_fields.c)
CHARS = ["\u00e9", "\u20ac", "\U0001d11e"]  # 2, 3 and 4 bytes in UTF-8


def esc(key):
    return key.replace("~", "~0").replace("/", "~1")


def objects(doc, ptr=""):
    """Every object in doc with its JSON Pointer."""
    if isinstance(doc, dict):
        yield ptr, doc
        for k, v in doc.items():
            yield from objects(v, ptr + "/" + esc(k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from objects(v, ptr + "/" + str(i))


def get(doc, ptr):
    for part in ptr.split("/")[1:]:
        part = part.replace("~1", "/").replace("~0", "~")
        doc = doc[int(part)] if isinstance(doc, list) else doc[part]
    return doc


def texts():
    """Multibyte texts longer than each buffer, in every alignment: whatever precedes the text
    in a buffer (a pointer prefix, a message's opening words), one of the `pad` values puts
    the buffer's end at each byte offset inside a character."""
    out = []
    for c in CHARS:
        w = len(c.encode())
        for bound in (CLIP_MAX, PTR_MAX, MSG_MAX):
            for pad in range(w):
                out.append("a" * pad + c * (bound // w + 2))
    return out


def post(s, path, body):
    c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
    try:
        c.request("POST", path, body=json.dumps(body, ensure_ascii=False).encode(),
                  headers={"Content-Type": "application/json", "Prefer": "respond-async"})
        r = c.getresponse()
        data = r.read()
    except (OSError, http.client.HTTPException) as e:  # the server died
        return 0, {"exception": str(e)}
    finally:
        c.close()
    try:
        return r.status, json.loads(data)
    except ValueError:
        return r.status, None


def refused_at(st, doc, want, exact):
    """400 with an error at pointer `want` (or, when not exact, a prefix of it cut at a character
    boundary that still reaches into the last member's name)."""
    if st != 400 or not doc:
        return False
    for e in doc.get("errors", []):
        p, m = e.get("pointer"), e.get("message")
        if not isinstance(m, str) or not m:
            continue
        if p == want:
            return True
        if not exact and want.startswith(p) and len(p.encode()) >= PTR_MAX - 8 and \
                p.rsplit("/", 1)[0] == want.rsplit("/", 1)[0]:
            return True
    return False


def cases():
    """(name, request path, body, kind) for every example."""
    out = []
    for f, doc in srvlib.examples():
        if "process" in doc:
            out.append((f, "/processes/%s/execution" % doc["process"], {"inputs": doc["inputs"]}))
        elif "kind" in doc:
            out.append((f, "/parameter-sets", doc))
    # the issue's own reproduction cases: a vehicle with a variant suspension, as a job of each
    # vehicle process and as a parameter set of kind vehicle
    veh = {"preset": "bmp1", "suspension": {"type": "hsu"}}
    for p in ("ride-modes", "ride", "ride-compare"):
        inputs = {"vehicles": [dict(veh, name="a")]} if p == "ride-compare" else {"vehicle": veh}
        out.append(("vehicle in " + p, "/processes/%s/execution" % p, {"inputs": inputs}))
    out.append(("vehicle set", "/parameter-sets", {"kind": "vehicle", "name": "v", "values": veh}))
    return out


def main():
    s = srvlib.Server("text", "--workers", "1")
    pid = s.proc.pid
    n = bad = 0
    mutated = set()
    for name, path, body in cases():
        for optr, obj in list(objects(body)):
            # an unknown member
            for key in texts():
                b = json.loads(json.dumps(body))
                get(b, optr)[key] = 1
                st, doc = post(s, path, b)
                n += 1
                if st == 0:
                    break
                if not refused_at(st, doc, optr + "/" + esc(key), exact=False):
                    bad += 1
                    if bad <= 10:
                        print("     %s: unknown member of %d bytes at %s -> %d %s" %
                              (name, len(key.encode()), optr or "(body)", st,
                               json.dumps(doc)[:300]))
            # a variant type or a preset made of multibyte text
            for member in ("type", "preset"):
                if not isinstance(obj.get(member), str):
                    continue
                mutated.add(member)
                want = optr + "/" + member
                for text in texts():
                    b = json.loads(json.dumps(body))
                    get(b, optr)[member] = text
                    st, doc = post(s, path, b)
                    n += 1
                    if st == 0:
                        break
                    if not refused_at(st, doc, want, exact=True):
                        bad += 1
                        if bad <= 10:
                            print("     %s: %s of %d bytes at %s -> %d %s" %
                                  (name, member, len(text.encode()), want, st,
                                   json.dumps(doc)[:300]))
            if s.proc.poll() is not None:
                break
    check(mutated == {"type", "preset"}, "the examples exercise both a variant type and a preset")
    # n >= 2000: the check must not pass on a sweep that sent little (2,160 when written)
    check(bad == 0 and n >= 2000, "%d mutated documents (unknown members, multibyte types and presets around "
          "%d-, %d- and %d-byte buffers) all refused with 400 at their pointer (%d not)" %
          (n, CLIP_MAX, PTR_MAX, MSG_MAX, bad))
    alive = s.proc.poll() is None and s.proc.pid == pid
    check(alive, "the server never crashed (same process at the end)")
    if alive:
        st, _ = s.js("GET", "/healthz")
        check(st == 200, "/healthz 200 afterwards")
        st, doc = s.js("GET", "/jobs?limit=10")
        check(st == 200 and doc["jobs"] == [], "no mutated document became a job")
        st, doc = s.js("GET", "/parameter-sets")
        stored = [p for p in doc.get("parameter_sets", []) if not p.get("read_only")]
        check(st == 200 and stored == [], "no mutated document became a parameter set")
        check(s.stop() == 0, "exit 0 on SIGTERM")

    # the CLI door: hsusim resolve, one text per character width, longer than every buffer
    hsusim = os.path.join(BIN, "hsusim")
    for c in CHARS:
        text = "a" + c * (MSG_MAX // len(c.encode()) + 2)  # cuts the message and the pointer
        job = {"process": "ride-modes",
               "inputs": {"vehicle": {"preset": "bmp1", "suspension": {"type": text}}}}
        p = subprocess.run([hsusim, "resolve", "-"], input=json.dumps(job).encode(),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            doc = json.loads(p.stdout)
        except ValueError:
            doc = None
        ok = p.returncode == 2 and doc and any(
            e["pointer"] == "/inputs/vehicle/suspension/type" for e in doc.get("errors", []))
        check(ok, "hsusim resolve with a %d-byte character type: exit 2 at its pointer (exit %d)"
              % (len(c.encode()), p.returncode))


if __name__ == "__main__":
    srvlib.run_tests(main)
