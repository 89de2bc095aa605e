#!/usr/bin/python3
"""mutate.py - robustness: mutated versions of the case jobs (values replaced by other types,
huge numbers, empty or wrong-length arrays, objects, deleted members, unknown members) go
through `hsusim resolve` (or `run`); every one must end with exit 0, 1 or 2 and one JSON
document on stdout, and no sanitizer report on stderr. Deterministic (seeded).

usage: mutate.py HSUSIM CASES_DIR SEED COUNT [resolve|run]
"""
import json, os, random, subprocess, sys
random.seed(int(sys.argv[3]) if len(sys.argv) > 3 else 1)
bin_, cases = sys.argv[1], sys.argv[2]
jobs = []
for n in sorted(os.listdir(cases)):
    p = os.path.join(cases, n, "job.json")
    try:
        jobs.append(json.load(open(p)))
    except Exception:
        pass
repl = [None, True, "x", [], {}, [1, "a"], 1e308, -1e308, 0, -1, 2**62, 0.5, [0.1] * 13, {"preset": "bmp1"}, {"type": "hsu"}, "auto", [3, 2, 1]]
def paths(v, pre=()):
    yield pre
    if isinstance(v, dict):
        for k, x in v.items():
            yield from paths(x, pre + (k,))
    elif isinstance(v, list):
        for i, x in enumerate(v[:4]):
            yield from paths(x, pre + (i,))
def setp(v, path, new):
    for k in path[:-1]:
        v = v[k]
    if new == "DELETE":
        if isinstance(v, dict): v.pop(path[-1], None)
        else: v.pop(path[-1])
    else:
        v[path[-1]] = new
bad = 0
N = int(sys.argv[4]) if len(sys.argv) > 4 else 300
for it in range(N):
    job = json.loads(json.dumps(random.choice(jobs)))
    if not isinstance(job, dict): continue
    for _ in range(random.randint(1, 3)):
        ps = [p for p in paths(job) if p]
        if not ps: break
        p = random.choice(ps)
        r = random.random()
        new = "DELETE" if r < 0.2 else json.loads(json.dumps(random.choice(repl)))
        try:
            setp(job, p, new)
        except Exception:
            pass
        if random.random() < 0.1 and isinstance(job.get("inputs"), dict):
            job["inputs"]["zz_" + str(it)] = 1
    txt = json.dumps(job)
    pr = subprocess.run([bin_, sys.argv[5] if len(sys.argv) > 5 else "resolve", "-"], input=txt, capture_output=True, text=True, timeout=120)
    ok = pr.returncode in (0, 1, 2) and "ERROR: AddressSanitizer" not in pr.stderr and "runtime error" not in pr.stderr
    if ok:
        try:
            json.loads(pr.stdout)
        except Exception:
            ok = False
    if not ok:
        bad += 1
        print("BAD rc=%d job=%s\n%s" % (pr.returncode, txt[:500], pr.stderr[-1500:]))
print("mutate: %d runs, %d bad" % (N, bad))
sys.exit(1 if bad else 0)
