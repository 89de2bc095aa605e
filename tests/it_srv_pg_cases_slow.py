#!/usr/bin/python3
"""it_srv_pg_cases_slow.py - one job's cases split over workers on two "hosts" (issue 15).

Usage: it_srv_pg_cases_slow.py BIN_DIR SOURCE_DIR WORK_DIR

_slow: not in the sanitizer pass (a study of ride runs takes minutes under ASan; the store's
case claims are checked there by test_srv_store on both backends, the pool's by it_srv_study).

A PostgreSQL server of the test's own (tests/pglib.py), one api node and two worker processes
(--role worker, one thread each, --lease 2: two hosts as far as the store can tell; each case
is a claimable row of case_claims, schema/006_case_claims.sql).
1. A 40-case ride study: both workers run cases of it (hsusim_cases_total > 0 on each, read
   from their /metrics) while its progress, which counts finished cases, rises strictly between
   0 and 100; then the worker holding the job is SIGKILLed mid-job. Its job lease and its case
   lease expire, the other worker claims the job again and runs what is left (progress resumes
   from the cases stored, not from 0): the job ends successful, attempts 2, its result byte-equal to `hsusim run` of its stored inputs, and no
   case ran to completion twice (the cases stored by both workers add up to at most 40).
2. Dismissing a running study that a second worker process shares: every worker idle within
   5 s (the case holders' next heartbeat is refused), the job stays dismissed.
"""
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import HSUSIM, WORK, Server, check  # noqa: E402
from pglib import Postgres  # noqa: E402

N = 40
# 150 s of road per case: 6 s of CPU in all (0.4 s with 10 s, which on the idle machine ended
# before the progress after the kill was seen twice)
STUDY = srvlib.ride_study(N, 7, 3, 150, ["/summary/seat_absorbed_power",
                                         "/summary/body_acceleration_rms"])


def node(name, uri, role):
    # debug: a worker logs "job started" for the jobs it claims (which one holds the job)
    return Server(name, "--db", uri, "--role", role, "--workers", "1", "--lease", "2",
                  "--log-level", "debug" if role == "worker" else "info")


def cases_run(w):
    return w.metric("hsusim_cases_total") or 0


def main():
    os.makedirs(WORK, exist_ok=True)
    pg = Postgres(WORK)
    uri = pg.createdb("cases")
    api = node("pgc-api", uri, "api")
    w = [node("pgc-w1", uri, "worker"), node("pgc-w2", uri, "worker")]

    st, d = api.submit("study", STUDY)
    check(st == 201, "study submitted on the api node (%d)" % st)
    jid = d["jobID"]
    progress, both = [], False
    end = time.time() + 300
    while time.time() < end:
        doc = api.status(jid)
        if doc["status"] == "running" and (not progress or doc["progress"] != progress[-1]):
            progress.append(doc["progress"])
        runs = [cases_run(x) for x in w]
        if all(r > 0 for r in runs) and len(progress) >= 2:
            both = True
            break
        if doc["status"] not in ("accepted", "running"):
            break
        time.sleep(0.05)
    check(both, "both worker processes ran cases of the one job (cases %s)" % runs)
    owner = [x for x in w if any(e.get("job") == jid for e in x.log_events("job started"))]
    check(len(owner) == 1, "one worker holds the job (%d)" % len(owner))
    victim = owner[0] if owner else w[0]
    other = w[1] if victim is w[0] else w[0]
    done_before = int(pg.psql("SELECT count(*) FROM job_cases j JOIN jobs s ON s.seq = j.seq "
                              "WHERE s.id = '%s'" % jid, db="cases"))
    killed_runs = cases_run(victim)
    victim.kill9()
    check(0 < done_before < N, "SIGKILLed the job's holder mid-job (%d of %d cases stored)"
          % (done_before, N))
    after = []  # progress once the job runs again (a re-queue resets it to 0 meanwhile)
    while time.time() < end:
        doc = api.status(jid)
        if doc["status"] not in ("accepted", "running"):
            break
        if doc["status"] == "running" and doc["attempts"] == 2 and doc["progress"] > 0 and \
                (not after or doc["progress"] != after[-1]):
            after.append(doc["progress"])
        time.sleep(0.05)
    doc = api.wait(jid, timeout=300)
    check(doc["status"] == "successful" and doc["attempts"] == 2,
          "the job successful after the kill (%s, attempts %d)" % (doc["status"], doc["attempts"]))
    rising = lambda p: all(0 <= a < b < 100 for a, b in zip(p, p[1:]))  # noqa: E731
    check(len(progress) >= 2 and rising(progress) and progress[-1] > 0,
          "progress rose strictly between 0 and 100 before the kill (%s)" % progress)
    check(len(after) >= 2 and rising(after) and after[0] >= int(99 * done_before / N),
          "claimed again, progress resumed from the stored cases (>= %d %%) and rose (%s)"
          % (int(99 * done_before / N), after))
    st_i, inputs = api.req("GET", "/jobs/%s/inputs" % jid)
    st_r, res = api.req("GET", "/jobs/%s/results" % jid)
    cli = subprocess.run([HSUSIM, "run", "-"], input=inputs, stdout=subprocess.PIPE).stdout
    check(st_i == 200 and st_r == 200 and res.rstrip(b"\n") == cli.rstrip(b"\n"),
          "the result byte-equal to `hsusim run` of the stored inputs (%d bytes)" % len(res))
    total = killed_runs + cases_run(other)
    check(total <= N, "no case ran to completion twice (%d stored by both, of %d)" % (total, N))
    check(pg.psql("SELECT count(*) FROM case_claims", db="cases") == "0", "no case claim left")

    # dismissal stops the cases on every worker process
    w2 = node("pgc-w3", uri, "worker")
    st, d = api.submit("study", STUDY)
    jid = d["jobID"]
    end = time.time() + 120
    while time.time() < end and not (other.metric("hsusim_workers_busy") == 1 and
                                      w2.metric("hsusim_workers_busy") == 1 and
                                      api.status(jid)["status"] == "running"):
        time.sleep(0.05)
    check(api.status(jid)["status"] == "running", "a second study running on two workers")
    st, doc = api.js("DELETE", "/jobs/" + jid)
    check(st == 200 and doc["status"] == "dismissed", "dismissed on the api node (200)")
    t0 = time.time()
    while time.time() - t0 < 5 and (other.metric("hsusim_workers_busy") != 0 or
                                    w2.metric("hsusim_workers_busy") != 0):
        time.sleep(0.05)
    idle = other.metric("hsusim_workers_busy") == 0 and w2.metric("hsusim_workers_busy") == 0
    check(idle, "every worker idle within 5 s of the dismissal (%.1f s)" % (time.time() - t0))
    check(api.status(jid)["status"] == "dismissed", "still dismissed")
    for x in (other, w2, api):
        check(x.stop() == 0, "%s stops cleanly on SIGTERM" % os.path.basename(x.dir))
    pg.destroy()


srvlib.run_tests(main)
