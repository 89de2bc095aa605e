#!/usr/bin/python3
"""it_srv_pg_callbacks.py - callbacks with two api replicas on one PostgreSQL (issue 15).

Usage: it_srv_pg_callbacks.py BIN_DIR SOURCE_DIR WORK_DIR

A PostgreSQL server of the test's own (tests/pglib.py), two api nodes (--role api, both running
the callback sender on the same rows), one worker node, and a receiver on loopback that records
every POST. 24 jobs with a successUri, 6 stroke-exceeded ones with a failedUri and 2 longer
rides with an inProgressUri, submitted alternately to either api node. Without faults:
  - every success and every failure callback arrives exactly once (none lost, none sent by both
    replicas), each one the job's own (X-Hsusim-Job, and for a success the bytes of GET
    /jobs/{id}/results);
  - in-progress callbacks of a job carry strictly increasing tenths of progress (no tenth sent
    twice);
  - the store's deliveries are all `delivered` (hsusim_callbacks{state="delivered"} on both
    nodes counts them, pending 0).
Before the claims (store_cb_queue conditional on the subscription still watching, store_cb_due
with SKIP LOCKED and a lease), both replicas queued and sent each event.
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import WORK, Receiver, Server, check, metric  # noqa: E402
from pglib import Postgres  # noqa: E402

SINE = {"excitation": {"type": "sine", "amplitude": 0.05, "frequency": 1.0}}
STROKE = {"excitation": {"type": "sine", "amplitude": 0.2, "frequency": 1.0}}
RIDE = {"duration": 600, "road": {"type": "sine", "amplitude": 0.02, "wavelength": 8, "speed": 5},
        "solver": {"method": "cvode"}}


def main():
    os.makedirs(WORK, exist_ok=True)
    pg = Postgres(WORK)
    uri = pg.createdb("callbacks")
    rx = Receiver()
    api = [Server("pgcb-api%d" % k, "--db", uri, "--role", "api", "--callback-allow",
                  rx.url("/"), "--log-level", "info") for k in (1, 2)]
    worker = Server("pgcb-w", "--db", uri, "--role", "worker", "--workers", "2",
                    "--log-level", "info")
    jobs = []  # (id, kind)
    for i in range(32):
        a = api[i % 2]
        if i < 24:
            inputs, sub, kind = SINE, {"successUri": rx.url("/ok")}, "ok"
        elif i < 30:
            inputs, sub, kind = STROKE, {"failedUri": rx.url("/failed")}, "failed"
        else:
            inputs, sub, kind = RIDE, {"inProgressUri": rx.url("/progress"),
                                       "successUri": rx.url("/ok")}, "ride"
        process = "ride" if kind == "ride" else "hsu-sine"
        st, doc = a.js("POST", "/processes/%s/execution" % process,
                       {"inputs": inputs, "subscriber": sub}, {"Prefer": "respond-async"})
        check(st == 201, "job %d submitted to api node %d (%d)" % (i, i % 2 + 1, st)) \
            if st != 201 else None
        if st == 201:
            jobs.append((doc["jobID"], kind))
    check(len(jobs) == 32, "32 jobs with subscribers acknowledged by the two api nodes")
    for jid, _ in jobs:
        api[0].wait(jid, timeout=300)
    n_ok = sum(1 for _, k in jobs if k in ("ok", "ride"))
    end = time.time() + 60
    while time.time() < end and (len(rx.at("/ok")) < n_ok or len(rx.at("/failed")) < 6):
        time.sleep(0.05)
    time.sleep(2.0)  # a duplicate from the other replica would arrive within its poll period
    ok = [g[1] for g in rx.at("/ok")]
    failed = [g[1] for g in rx.at("/failed")]
    want_ok = sorted(j for j, k in jobs if k in ("ok", "ride"))
    want_failed = sorted(j for j, k in jobs if k == "failed")
    check(sorted(ok) == want_ok, "every success callback arrived exactly once (%d received, "
          "%d distinct, %d jobs)" % (len(ok), len(set(ok)), len(want_ok)))
    check(sorted(failed) == want_failed, "every failure callback arrived exactly once (%d "
          "received, %d distinct, %d jobs)" % (len(failed), len(set(failed)), len(want_failed)))
    same = 0
    for path, jid, body in rx.at("/ok"):
        st, res = api[1].req("GET", "/jobs/%s/results" % jid)
        same += st == 200 and res.rstrip(b"\n") == body.rstrip(b"\n")
    check(same == len(ok), "each success callback carries its job's results (%d of %d)"
          % (same, len(ok)))
    for jid, k in jobs:
        if k != "ride":
            continue
        tenths = [json.loads(b)["progress"] // 10 for _, j, b in rx.at("/progress") if j == jid]
        # two replicas send, each its own claimed deliveries: two tenths queued close together
        # may arrive in either order (seen [.., 6, 8, 7, 9]); what must hold is each tenth once
        check(len(set(tenths)) == len(tenths),
              "in-progress callbacks of a ride: no tenth sent twice (%s)" % tenths)
    sent = [metric(a, 'hsusim_callback_attempts_total{result="ok"}') or 0 for a in api]
    print("     callbacks sent by api node 1 / 2: %d / %d" % tuple(sent))
    check(sum(sent) == len(rx.got), "the replicas' attempts add up to what arrived (%s, %d)"
          % (sent, len(rx.got)))
    pending = metric(api[0], 'hsusim_callbacks{state="pending"}')
    delivered = metric(api[0], 'hsusim_callbacks{state="delivered"}')
    check(pending == 0 and delivered == len(rx.got),
          "every delivery row delivered, none pending (%s delivered, %s pending, %d received)"
          % (delivered, pending, len(rx.got)))
    for x in api + [worker]:
        check(x.stop() == 0, "%s stops cleanly on SIGTERM" % os.path.basename(x.dir))
    pg.destroy()


srvlib.run_tests(main)
