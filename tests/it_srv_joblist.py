#!/usr/bin/python3
"""it_srv_joblist.py - GET /jobs with every parameter of OGC API - Processes - Part 1's job list.

Usage: it_srv_joblist.py BIN_DIR SOURCE_DIR WORK_DIR

250 jobs are made (hsu-sine and ride-modes, tags "a"/"b", some failing with stroke_exceeded,
some dismissed), then 1 long running job and 3 queued behind it (one worker). The reference
is each job's own status document (GET /jobs/{id}): for every query the expected set of jobs
is computed here from those documents, so the list is checked against an independent filter,
not against itself. Checked:
  - each filter alone (type, processID one and several, repeated and comma-separated, the
    older process, status one and several, tag, datetime as an instant, a closed interval and
    open intervals both ways, minDuration, maxDuration) and combined: the exact set of jobs,
    newest first, and numberMatched equal to the expected count;
  - paging across all 254 jobs with limit 7 along the next links (no job twice, none missing,
    numberMatched on every page), then back along the prev links (the same pages reversed);
    a filtered listing paged the same way;
  - bad values: 400 with the parameter named in errors[0].parameter;
  - the migration's indexes exist in the database (schema/002_job_list.sql).
"""
import json
import os
import sqlite3
import sys
import time
import urllib.parse
from datetime import datetime, timezone

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (Server, check; servers are killed at exit)

BIN, SRC, WORK = sys.argv[1], sys.argv[2], sys.argv[3]
check = srvlib.check


def ms(t):
    return int(round(datetime.strptime(t, "%Y-%m-%dT%H:%M:%S.%fZ").replace(
        tzinfo=timezone.utc).timestamp() * 1000))


def sine(i):
    amp = 0.2 if i % 17 == 0 else 0.02 + 0.01 * (i % 4)  # 0.2 m: stroke_exceeded
    return {"excitation": {"type": "sine", "amplitude": amp, "frequency": 2.0, "cycles": 2,
                           "settle_cycles": 1}, "samples_per_cycle": 40}


def wait_all(s, ids, done=("successful", "failed", "dismissed"), timeout=300):
    t0 = time.time()
    while time.time() - t0 < timeout:
        st = [s.js("GET", "/jobs/" + j)[1]["status"] for j in ids]
        if all(x in done for x in st):
            return True
        time.sleep(0.2)
    return False


def listing(s, query):
    st, d = s.js("GET", "/jobs?" + query)
    return st, d


def all_pages(s, query):
    """Follows next links; returns (ids in order, pages, numberMatched values)."""
    ids, pages, matched = [], [], set()
    url = "/jobs?" + query
    while url and len(pages) < 1000:
        st, d = s.js("GET", url)
        if st != 200:
            return None, None, None
        pages.append(d)
        ids += [j["jobID"] for j in d["jobs"]]
        matched.add(d["numberMatched"])
        url = next((l["href"] for l in d["links"] if l["rel"] == "next"), None)
    return ids, pages, matched


def main():
    os.makedirs(WORK, exist_ok=True)
    s = srvlib.Server("joblist", "--workers", "1", "--queue-capacity", "1000")
    ids = []
    for i in range(250):
        if i % 5 == 4:
            st, d = s.submit("ride-modes", {})
            tag = None
        else:
            body = {"inputs": sine(i), "tags": ["a" if i % 2 else "b"]}
            st, d = s.js("POST", "/processes/hsu-sine/execution", body,
                         {"Prefer": "respond-async"})
        ids.append(d["jobID"])
        if i % 3 == 0:
            time.sleep(0.004)  # spread `created` over several milliseconds
    check(wait_all(s, ids), "250 jobs finished")
    for j in ids[10:250:23]:
        s.js("DELETE", "/jobs/" + j)  # dismissed after finishing: result deleted
    # one long job running and three queued behind it (one worker)
    st, d = s.submit("ride", {"duration": 1500, "road": {"type": "sine", "amplitude": 0.02,
                                                         "wavelength": 8, "speed": 5}})
    long_id = d["jobID"]
    t0 = time.time()
    while s.js("GET", "/jobs/" + long_id)[1]["status"] != "running" and time.time() - t0 < 30:
        time.sleep(0.05)
    queued = [s.submit("ride-modes", {}, )[1]["jobID"] for _ in range(3)]
    ids += [long_id] + queued

    docs = {j: s.js("GET", "/jobs/" + j)[1] for j in ids}
    check(docs[long_id]["status"] == "running" and
          all(docs[q]["status"] == "accepted" for q in queued),
          "one job running, three queued")
    order = list(reversed(ids))  # newest first

    def expect(pred):
        return [j for j in order if pred(docs[j])]

    def dur(d):
        return ms(d["finished"]) - ms(d["started"]) if "finished" in d and "started" in d \
            else None

    def same(query, pred, what):
        st, d = listing(s, query + "&limit=1000")
        want = expect(pred)
        got = [j["jobID"] for j in d["jobs"]] if st == 200 else None
        check(st == 200 and got == want and d["numberMatched"] == len(want),
              "%s: %d jobs, numberMatched %s (%s)" % (
                  what, len(want), d.get("numberMatched") if st == 200 else st, query))

    created = sorted(ms(d["created"]) for d in docs.values())
    t_a, t_b = created[40], created[180]
    fmt = lambda t: datetime.fromtimestamp(t / 1000, timezone.utc).strftime(  # noqa: E731
        "%Y-%m-%dT%H:%M:%S.") + "%03dZ" % (t % 1000)
    durs = sorted(x for x in (dur(d) for d in docs.values()) if x is not None)
    d_lo, d_hi = durs[len(durs) // 4], durs[3 * len(durs) // 4]
    check(d_lo < d_hi, "durations spread: quartiles %d ms and %d ms" % (d_lo, d_hi))
    stat_counts = {}
    for d in docs.values():
        stat_counts[d["status"]] = stat_counts.get(d["status"], 0) + 1
    print("     statuses:", stat_counts)

    same("type=process", lambda d: True, "type=process")
    same("processID=ride-modes", lambda d: d["processID"] == "ride-modes", "processID")
    same("processID=ride-modes&processID=ride", lambda d: d["processID"] in ("ride-modes", "ride"),
         "processID repeated")
    same("processID=ride-modes,hsu-sine", lambda d: d["processID"] in ("ride-modes", "hsu-sine"),
         "processID comma-separated")
    same("process=hsu-sine", lambda d: d["processID"] == "hsu-sine", "process (older filter)")
    same("status=failed", lambda d: d["status"] == "failed", "status")
    same("status=failed&status=dismissed", lambda d: d["status"] in ("failed", "dismissed"),
         "status repeated")
    same("status=running,accepted", lambda d: d["status"] in ("running", "accepted"),
         "status running + accepted")
    same("tag=a", lambda d: "a" in d["tags"], "tag")
    same("datetime=" + fmt(t_a), lambda d: ms(d["created"]) == t_a, "datetime instant")
    same("datetime=%s/%s" % (fmt(t_a), fmt(t_b)), lambda d: t_a <= ms(d["created"]) <= t_b,
         "datetime closed interval")
    same("datetime=../" + fmt(t_a), lambda d: ms(d["created"]) <= t_a, "datetime ../end")
    same("datetime=%s/.." % fmt(t_b), lambda d: ms(d["created"]) >= t_b, "datetime start/..")
    same("datetime=%s/" % fmt(t_b), lambda d: ms(d["created"]) >= t_b, "datetime start/")
    same("datetime=/" + fmt(t_a), lambda d: ms(d["created"]) <= t_a, "datetime /end")
    off = datetime.fromtimestamp(t_a / 1000 + 3600, timezone.utc).strftime(
        "%Y-%m-%dT%H:%M:%S.") + "%03d+01:00" % (t_a % 1000)
    same("datetime=" + urllib.parse.quote(off), lambda d: ms(d["created"]) == t_a,
         "datetime instant with a +01:00 offset")
    same("minDuration=%.3f" % (d_hi / 1000), lambda d: dur(d) is not None and dur(d) >= d_hi,
         "minDuration")
    same("maxDuration=%.3f" % (d_lo / 1000), lambda d: dur(d) is not None and dur(d) <= d_lo,
         "maxDuration")
    same("minDuration=0", lambda d: dur(d) is not None, "minDuration=0: finished jobs only")
    same("processID=hsu-sine&status=successful,failed&tag=b&datetime=%s/%s&minDuration=%.3f"
         "&maxDuration=%.3f" % (fmt(t_a), fmt(t_b), d_lo / 1000, d_hi / 1000),
         lambda d: d["processID"] == "hsu-sine" and d["status"] in ("successful", "failed") and
         "b" in d["tags"] and t_a <= ms(d["created"]) <= t_b and dur(d) is not None and
         d_lo <= dur(d) <= d_hi, "all filters combined")
    same("status=dismissed&process=hsu-sine&processID=ride-modes",
         lambda d: d["status"] == "dismissed" and d["processID"] in ("hsu-sine", "ride-modes"),
         "status + process + processID")

    # paging across all jobs: forward along next, back along prev
    got, pages, matched = all_pages(s, "limit=7")
    check(got == order and matched == {len(order)},
          "paging with limit 7: %d pages, %d jobs, none twice, none missing, newest first, "
          "numberMatched %s" % (len(pages), len(got or []), matched))
    check(len(pages) == (len(order) + 6) // 7 and
          not any(l["rel"] == "next" for l in pages[-1]["links"]) and
          not any(l["rel"] == "prev" for l in pages[0]["links"]),
          "no prev link on the first page, no next link on the last")
    back, url = [], next((l["href"] for l in pages[-1]["links"] if l["rel"] == "prev"), None)
    while url and len(back) < 100:
        d = s.js("GET", url)[1]
        back.append([j["jobID"] for j in d["jobs"]])
        url = next((l["href"] for l in d["links"] if l["rel"] == "prev"), None)
    fwd = [[j["jobID"] for j in p["jobs"]] for p in pages]
    check(back == list(reversed(fwd[:-1])), "prev links walk the same %d pages back" % len(back))
    got, pages, matched = all_pages(s, "status=successful&tag=a&limit=9")
    want = expect(lambda d: d["status"] == "successful" and "a" in d["tags"])
    check(got == want and matched == {len(want)},
          "filtered paging (status + tag, limit 9): %d jobs over %d pages" % (len(want),
                                                                              len(pages)))

    # bad values name the parameter
    bad = [("type=wps", "type"), ("processID=no-such", "processID"), ("process=x", "process"),
           ("processID=", "processID"), ("status=bogus", "status"), ("status=running,", "status"),
           ("datetime=yesterday", "datetime"), ("datetime=2026-13-01T00:00:00Z", "datetime"),
           ("datetime=2026-02-30T00:00:00Z", "datetime"),
           ("datetime=2026-12-01T00:00:00Z/2026-11-01T00:00:00Z", "datetime"),
           ("datetime=/", "datetime"), ("datetime=2026-12-01T00:00:00", "datetime"),
           ("minDuration=-1", "minDuration"), ("minDuration=abc", "minDuration"),
           ("maxDuration=nan", "maxDuration"), ("maxDuration=1e3", "maxDuration"),
           ("minDuration=5&maxDuration=1", "maxDuration"), ("limit=0", "limit"),
           ("limit=1001", "limit"), ("limit=x", "limit"), ("before=abc", "before"),
           ("after=0", "after"), ("before=5&after=3", "after"), ("tag=a&tag=b", "tag")]
    nbad = 0
    for q, name in bad:
        st, d = listing(s, q)
        ok = st == 400 and d["errors"][0]["parameter"] == name
        nbad += ok
        if not ok:
            print("     %s -> %d %s" % (q, st, d))
    check(nbad == len(bad), "%d/%d bad values: 400 naming the parameter" % (nbad, len(bad)))

    for j in [long_id] + queued:
        s.js("DELETE", "/jobs/" + j)
    s.proc.terminate()
    check(s.proc.wait(60) == 0, "SIGTERM: exit status 0 (with ASan: no leak)")
    db = sqlite3.connect(s.db)
    idx = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'index'")}
    ver = db.execute("PRAGMA user_version").fetchone()[0]
    check({"jobs_status_seq", "jobs_created", "jobs_process"} <= idx and
          ver >= 2, "job-list indexes in the database (user_version %d)" % ver)
    print("it_srv_joblist: %d failures" % len(srvlib.failures))
    return 1 if srvlib.failures else 0


if __name__ == "__main__":
    sys.exit(main())
