#!/usr/bin/python3
"""it_srv_pg.py - hsusimd on PostgreSQL, the fast part (issue 15; the failure run is it_srv_pg_slow).

Usage: it_srv_pg.py BIN_DIR SOURCE_DIR WORK_DIR

A PostgreSQL server of the test's own (tests/pglib.py). Small enough for the sanitizer pass.
1. An api node alone (--role api): 12 submissions acknowledged, all still `accepted` 1.5 s later;
   a queued job dismissed on the api node stays dismissed.
2. A worker node (--lease 2) joins: the api node's jobs end `successful` (attempts 1), results
   byte-equal to `hsusim run` of the stored inputs; a synchronous execution on the api node is
   answered with the worker's result; the job list filters and pages in SQL on PostgreSQL
   (status and processID filters, next links, numberMatched).
3. Fencing over HTTP: the worker is SIGSTOPped while it runs a long job, past its lease; a
   second worker's reaper re-queues it and runs it; the first is thawed: its late write is
   refused (its log says so) and the job is successful once, attempts 2.
4. PostgreSQL stopped: /readyz is 503 on both nodes, a submission is refused (503, nothing
   acknowledged), a parameter-set list is refused with the database's message in the log;
   started again: /readyz 200 and new jobs run.
5. Lost replies (fault hook HSUSIM_FAULT_REPLY_LOST=1 on a third worker, which then claims in
   batches whatever the runs' length): 4 jobs queued before it starts are claimed in one
   batch; the first reply of every outcome transaction is dropped after its COMMIT landed, so
   the batch's fallback writes each outcome again on its own, a no-op that succeeds: 3
   successful jobs and a failed one each end once (attempts 1, one "job finished" each, no
   "outcome refused"), the results byte-equal to `hsusim run`.
"""
import json
import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import HSUSIM, WORK, Server, check  # noqa: E402
from pglib import Postgres  # noqa: E402


def short(i):
    return {"excitation": {"type": "sine", "amplitude": 0.04 + 0.01 * (i % 3), "frequency": 2.0,
                           "cycles": 2, "settle_cycles": 0}, "samples_per_cycle": 40}


LONG = {"excitation": {"type": "sine", "amplitude": 0.05, "frequency": 2.0, "cycles": 150,
                       "settle_cycles": 0}, "samples_per_cycle": 60}


def node(name, uri, role, *extra):
    return Server(name, "--db", uri, "--role", role, "--workers", "1", "--lease", "2",
                  "--log-level", "info", *extra)


def cli_bytes(doc):
    p = subprocess.run([HSUSIM, "run", "-"], input=doc, stdout=subprocess.PIPE)
    return p.stdout.rstrip(b"\n")


def main():
    pg = Postgres(WORK)
    uri = pg.createdb("fast")
    api = node("pgf-api", uri, "api")
    ids = []
    for i in range(12):
        st, d = api.submit("hsu-sine", short(i))
        if st == 201:
            ids.append(d["jobID"])
    check(len(ids) == 12, "api node alone: 12 submissions acknowledged")
    gone = ids.pop()
    check(api.req("DELETE", "/jobs/" + gone)[0] == 200, "a queued job dismissed on the api node")
    time.sleep(1.5)
    states = {api.status(j)["status"] for j in ids}
    check(states == {"accepted"}, "api node alone: every job still accepted (%s)" % states)
    # the autoscaling metric counts what workers claim: a queued 7-case study is 7 units of
    # work (its cases are claimed one by one), the 11 queued plain jobs one each
    st, d = api.submit("study", {"process": "hsu-sine", "base": short(0),
                                 "vary": [{"pointer": "/excitation/amplitude",
                                           "values": [0.03 + 0.005 * k for k in range(7)]}]})
    check(st == 201, "a 7-case study acknowledged by the api node (%d)" % st)
    study = d["jobID"] if st == 201 else None
    units, depth = api.metric("hsusim_queue_units"), api.metric("hsusim_queue_depth")
    check(units == 18 and depth == 12, "before any worker runs, /metrics counts the study as its "
          "7 cases: hsusim_queue_units %s (11 + 7), hsusim_queue_depth %s jobs" % (units, depth))

    w1 = node("pgf-w1", uri, "worker")
    done = [api.wait(j, timeout=300) for j in ids]
    check(all(d["status"] == "successful" and d["attempts"] == 1 for d in done),
          "the worker ran every job once")
    same = 0
    for j in ids:
        st_i, doc = api.req("GET", "/jobs/%s/inputs" % j)
        st_r, res = api.req("GET", "/jobs/%s/results" % j)
        same += st_i == 200 and st_r == 200 and res.rstrip(b"\n") == cli_bytes(doc)
    check(same == len(ids), "results byte-equal to `hsusim run` of the stored inputs (%d of %d)"
          % (same, len(ids)))
    check(api.status(gone)["status"] == "dismissed", "the dismissed job stayed dismissed")
    sd = api.wait(study, timeout=300) if study else {}
    units_w = w1.metric("hsusim_queue_units")
    check(sd.get("status") == "successful" and units_w == 0,
          "the study ran (%s); the worker's /metrics shows the queue empty (%s units)"
          % (sd.get("status"), units_w))
    st, body = api.req("POST", "/processes/hsu-sine/execution", {"inputs": short(0)})
    check(st == 200 and body.rstrip(b"\n") == cli_bytes(json.dumps(
        {"process": "hsu-sine", "inputs": short(0)}).encode()),
        "synchronous execution on the api node answered by the worker (%d)" % st)

    # the job list in SQL on PostgreSQL: 11 successful hsu-sine jobs + the sync one
    st, doc = api.js("GET", "/jobs?status=successful&processID=hsu-sine&limit=5")
    n_match = doc.get("numberMatched") if doc else None
    seen = [j["jobID"] for j in doc["jobs"]] if doc else []
    pages = 1
    nxt = [l["href"] for l in doc.get("links", []) if l.get("rel") == "next"] if doc else []
    while nxt and pages < 10:
        path = nxt[0][nxt[0].index("/jobs"):]
        st, doc = api.js("GET", path)
        seen += [j["jobID"] for j in doc["jobs"]]
        nxt = [l["href"] for l in doc.get("links", []) if l.get("rel") == "next"]
        pages += 1
    check(n_match == 12 and len(seen) == 12 and len(set(seen)) == 12 and pages == 3,
          "job list on PostgreSQL: 12 matched, 3 pages of <= 5, no repeats (%s, %d, %d)"
          % (n_match, len(seen), pages))
    st, doc = api.js("GET", "/jobs?status=dismissed")
    check(st == 200 and [j["jobID"] for j in doc["jobs"]] == [gone],
          "job list: status=dismissed finds the one dismissed job")

    # fencing: freeze the worker on a long job past its lease
    st, d = api.submit("hsu-sine", LONG)
    jl = d["jobID"]
    end = time.time() + 120
    while time.time() < end and api.status(jl)["status"] != "running":
        time.sleep(0.02)
    w1.proc.send_signal(signal.SIGSTOP)
    w2 = node("pgf-w2", uri, "worker")
    end = time.time() + 120
    while time.time() < end and api.status(jl)["attempts"] < 2:
        time.sleep(0.05)
    check(api.status(jl)["attempts"] == 2, "frozen worker's job re-queued past the lease and "
          "claimed again")
    w1.proc.send_signal(signal.SIGCONT)
    d = api.wait(jl, timeout=300)
    end = time.time() + 10
    refused = False
    while time.time() < end and not refused:
        refused = bool(w1.log_events("lease lost", prefix=True) or
                       w1.log_events("outcome refused", prefix=True))
        time.sleep(0.1)
    check(d["status"] == "successful" and d["attempts"] == 2,
          "the long job successful once (attempts %d)" % d["attempts"])
    check(refused, "the thawed worker's late write refused and logged")

    # the database stopped and started again
    pg.stop("immediate")
    time.sleep(0.3)
    check(api.req("GET", "/readyz")[0] == 503 and w2.req("GET", "/readyz")[0] == 503,
          "/readyz 503 on both nodes while PostgreSQL is down")
    st, _ = api.submit("hsu-sine", short(1))
    check(st == 503, "a submission while PostgreSQL is down is refused (%d)" % st)
    st, _ = api.req("GET", "/parameter-sets")
    logged = [e.get("error", "") for e in api.log_events("database error")]
    check(st == 503 and logged and logged[-1].startswith("database"),  # the store's text
          "a parameter-set list is refused (%d), the database's message logged (%s)"
          % (st, logged[-1:]))
    pg.start()
    end = time.time() + 30
    while time.time() < end and api.req("GET", "/readyz")[0] != 200:
        time.sleep(0.1)
    check(api.req("GET", "/readyz")[0] == 200, "/readyz 200 again once PostgreSQL is back")
    st, d = api.submit("hsu-sine", short(2))
    check(st == 201 and api.wait(d["jobID"], timeout=120)["status"] == "successful",
          "a new job runs after the restart")

    # a lost reply: each outcome transaction's COMMIT lands but its first reply is reported
    # lost (the fault hook HSUSIM_FAULT_REPLY_LOST); the jobs are queued before the worker
    # starts, so its first claim takes all 4 and their outcomes go in batches (the first
    # holds at least two: OUTCOME_HOLD runs from the first job's end); each outcome written
    # again on its own finds itself stored (succeed and fail are idempotent for the lease
    # holder) and the job ends once, counted once
    for x in (w1, w2):
        check(x.stop() == 0, "%s stops cleanly on SIGTERM" % os.path.basename(x.dir))
    ids = [api.submit("hsu-sine", short(i))[1]["jobID"] for i in range(3)]
    bad = api.submit("hsu-sine", {"excitation": {"type": "sine", "amplitude": 0.17,
                                                 "frequency": 1}})[1]["jobID"]
    os.environ["HSUSIM_FAULT_REPLY_LOST"] = "1"
    w3 = node("pgf-w3", uri, "worker")
    del os.environ["HSUSIM_FAULT_REPLY_LOST"]
    docs = [api.wait(j, timeout=120) for j in ids + [bad]]
    check([d["status"] for d in docs] == ["successful"] * 3 + ["failed"] and
          all(d["attempts"] == 1 for d in docs) and "stroke" in docs[3]["message"],
          "lost replies: 3 jobs successful and a stroke-exceeded one failed, each attempt 1")
    end = time.time() + 10  # the log line follows the store write
    while time.time() < end and len(w3.log_events("job finished")) < 4:
        time.sleep(0.05)
    hooks = w3.log_events("fault hook: the outcome's commit landed, its reply is dropped")
    again = w3.log_events("outcomes' transaction failed: each outcome is written again on its own")
    fin = [e.get("outcome") for e in w3.log_events("job finished")]
    check(sum(e.get("jobs", 0) for e in hooks) == 4 and again and again[0].get("jobs", 0) >= 2,
          "one claim, outcomes in batches: every reply dropped once (%s), a batch's fallback "
          "reached (%s)" % ([e.get("jobs") for e in hooks], [e.get("jobs") for e in again]))
    check(sorted(fin) == ["failed"] + ["successful"] * 3 and
          not w3.log_events("outcome refused: the job is no longer held under this claim; "
                            "outcome dropped"),
          "each job finished once as stored, none refused (%s)" % fin)
    same = 0
    for j in ids:
        st_i, doc = api.req("GET", "/jobs/%s/inputs" % j)
        st_r, res = api.req("GET", "/jobs/%s/results" % j)
        same += st_i == 200 and st_r == 200 and res.rstrip(b"\n") == cli_bytes(doc)
    check(same == 3, "lost replies: results byte-equal to `hsusim run` (%d of 3)" % same)
    for x in (w3, api):
        check(x.stop() == 0, "%s stops cleanly on SIGTERM" % os.path.basename(x.dir))
    pg.destroy()


srvlib.run_tests(main)
