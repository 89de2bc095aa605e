#!/usr/bin/python3
"""it_srv_pg_callbacks.py - callbacks with two api replicas on one PostgreSQL (issue 15).

Usage: it_srv_pg_callbacks.py BIN_DIR SOURCE_DIR WORK_DIR [steady|faults ...] (default: steady;
it_srv_pg_callbacks_faults_slow.py runs faults)

A PostgreSQL server of the test's own (tests/pglib.py), two api nodes (--role api, both running
the callback sender on the same rows), one worker node, and a receiver on loopback that records
every POST. 24 jobs with a successUri, 6 stroke-exceeded ones with a failedUri and 2 longer
rides with an inProgressUri, submitted alternately to either api node. Without faults:
  - every success and every failure callback arrives exactly once (none lost, none sent by both
    replicas), each one the job's own (X-Hsusim-Job, and for a success the bytes of GET
    /jobs/{id}/results);
  - in-progress callbacks of a job carry strictly increasing tenths of progress (no tenth sent
    twice, none out of order: a job's deliveries are claimed oldest first, one at a time);
  - the store's deliveries are all `delivered` (hsusim_callbacks{state="delivered"} on both
    nodes counts them, pending 0).
Before the claims (store_cb_queue conditional on the subscription still watching, store_cb_due
with SKIP LOCKED and a lease), both replicas queued and sent each event.

Part "faults" (the same setup, two worker threads, --callback-timeout 2): 4 rides with an
inProgressUri and a successUri, 6 short jobs with a successUri and 3 stroke-exceeded ones with a
failedUri, alternately on either api node, while the receiver answers 503 (3 s), then closes
every connection unanswered (3 s), then is down (4 s); when it is back, it holds the first
request it gets and the api node sending it is killed with SIGKILL mid-delivery (the receiver
finds the sender by its TCP port in /proc). A request counts as delivered when the receiver
answered 204 to a sender still connected (`acked`). Checked, with the other api node alone
after the kill:
  - each job's final callback (successUri or failedUri) delivered at least once and, as the
    store records a delivery, not delivered twice; none given up, none pending at the end;
  - in-progress callbacks: each tenth of a job delivered at most once;
  - nothing arrives for a job after its final callback was delivered;
  - retries as API.md says: the attempts of one callback (job, kind, tenth) that reached the
    receiver are spaced by at least the doubling backoff (1, 2, 4, ... s from the first
    retry: an attempt refused while the receiver was down is not seen, which only widens the
    gaps), and the 503s, the dropped connections and the refused ones were all retried;
  - the killed node's claimed deliveries are sent by the other node once their lease ends.
"""
import json
import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import WORK, Receiver, Server, check, metric, wait_for  # noqa: E402
from pglib import Postgres  # noqa: E402

SINE, STROKE, RIDE = srvlib.CB_SINE, srvlib.CB_STROKE, srvlib.cb_ride(600)


_pg = []


def database(name):
    """A fresh database of the test's PostgreSQL (started once, for both parts)."""
    if not _pg:
        _pg.append(Postgres(WORK))
    return _pg[0].createdb(name)


def steady():
    uri = database("callbacks")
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
        # a job's deliveries are claimed one at a time, oldest first (store_cb_due), so the two
        # replicas send its tenths in order (before that, seen [.., 6, 8, 7, 9])
        check(all(a < b for a, b in zip(tenths, tenths[1:])),
              "in-progress callbacks of a ride: tenths in order, none twice (%s)" % tenths)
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


def sender_pid(port, pids):
    """Which of the processes pids has the TCP socket of local port `port` on loopback (the
    sending end of a callback the receiver holds), or None."""
    inodes = set()
    for line in open("/proc/net/tcp").readlines()[1:]:
        f = line.split()
        if int(f[1].split(":")[1], 16) == port:
            inodes.add("socket:[%s]" % f[9])
    for pid in pids:
        try:
            fds = os.listdir("/proc/%d/fd" % pid)
        except OSError:
            continue
        for fd in fds:
            try:
                if os.readlink("/proc/%d/fd/%s" % (pid, fd)) in inodes:
                    return pid
            except OSError:
                pass
    return None


def retried(api, what):
    """How many failed callback attempts the api nodes logged with `what` in their error."""
    return sum(what in e.get("error", "") for a in api
               for e in a.log_events("callback failed, will retry"))


def refused(api):
    return retried(api, "Couldn't connect") > 0


def faults():
    uri = database("callback_faults")
    rx = Receiver()
    rx.mode = "error"
    opts = ["--db", uri, "--callback-allow", rx.url("/"), "--callback-timeout", "2",
            "--callback-connect-timeout", "1", "--log-level", "info"]
    api = [Server("pgcbf-api%d" % k, "--role", "api", *opts) for k in (1, 2)]
    worker = Server("pgcbf-w", "--db", uri, "--role", "worker", "--workers", "2")
    jobs = {}  # id -> (kind, the final callback's path)
    specs = [("ride", RIDE, {"inProgressUri": rx.url("/progress"), "successUri": rx.url("/ok")},
              "/ok")] * 4 + [("hsu-sine", SINE, {"successUri": rx.url("/ok")}, "/ok")] * 6 + \
        [("hsu-sine", STROKE, {"failedUri": rx.url("/failed")}, "/failed")] * 3
    t0 = time.time()
    for i, (process, inputs, sub, final) in enumerate(specs):
        st, doc = api[i % 2].js("POST", "/processes/%s/execution" % process,
                                {"inputs": inputs, "subscriber": sub}, {"Prefer": "respond-async"})
        if st == 201:
            jobs[doc["jobID"]] = (process, final)
    check(len(jobs) == len(specs), "%d jobs with subscribers acknowledged" % len(jobs))
    killed = []

    def hold(got):
        # the first request after the receiver is back: kill the api node sending it
        if killed or rx.mode != "ok":
            return
        pid = sender_pid(got.peer, [a.proc.pid for a in api])
        if pid:
            victim = next(a for a in api if a.proc.pid == pid)
            os.kill(pid, signal.SIGKILL)
            victim.proc.wait()  # gone, its sockets closed: the answer finds no one
            killed.append((victim, got, time.time()))

    # each fault lasts at least its time and until the receiver has seen 3 requests in it (the
    # senders' backoff spaces them out), the down phase until a node logged a refused attempt
    for mode, secs in (("error", 3.0), ("drop", 3.0), ("down", 4.0)):
        n0, t1 = len(rx.got), time.time()
        if mode == "down":
            rx.stop()
        rx.mode = mode
        wait_for(lambda: refused(api) if mode == "down" else len(rx.got) - n0 >= 3,
                 timeout=60, step=0.1)
        time.sleep(max(0.0, secs - (time.time() - t1)))
        print("     receiver %s for %.1f s: %d requests" % (mode, time.time() - t1,
                                                            len(rx.got) - n0))
    rx.mode = "ok"
    rx.hold = hold
    rx.start()
    t_up = time.time()
    check(wait_for(lambda: killed, timeout=60), "an api node SIGKILLed while it sends a callback")
    if killed:
        victim, held, _ = killed[0]
        victim.errf.close()
        print("     killed %s mid-delivery (%s of job %s)" % (
            os.path.basename(victim.dir), held[0], held[1]))
        check(not held.acked, "the held request unanswered to the killed sender")
    alive = [a for a in api if not killed or a is not killed[0][0]]

    def finals_delivered():
        return all(any(g.acked for g in rx.at(jobs[j][1]) if g[1] == j) for j in jobs)

    for j in jobs:
        alive[0].wait(j, timeout=300)
    # the killed node's claims come due after their lease: 16 x --callback-timeout + 5 s
    check(wait_for(finals_delivered, timeout=120, step=0.2),
          "every job's final callback delivered (%.0f s after the receiver came back)"
          % (time.time() - t_up))
    check(wait_for(lambda: metric(alive[0], 'hsusim_callbacks{state="pending"}') == 0,
                   timeout=120, step=0.5),
          "no delivery pending, the killed node's claims sent after their lease (%.0f s after "
          "the receiver came back)" % (time.time() - t_up))
    time.sleep(2.0)  # anything sent late would come within the senders' poll period
    with rx.lock:
        got = list(rx.got)
    twice, after, tenth_twice, early = [], [], [], []
    for j, (process, final) in jobs.items():
        mine = [g for g in got if g[1] == j]
        acked_final = [g for g in mine if g[0] == final and g.acked]
        if len(acked_final) > 1:
            twice.append(j)
        if acked_final:
            after += [(j, g[0]) for g in mine if g.time > acked_final[0].time]
        tenths = [json.loads(g[2])["progress"] // 10 for g in mine
                  if g[0] == "/progress" and g.acked]
        if len(set(tenths)) != len(tenths):
            tenth_twice.append((j, tenths))
        # attempts of one callback as the receiver saw them, by (path, tenth)
        by = {}
        for g in mine:
            key = (g[0], json.loads(g[2]).get("progress") if g[0] == "/progress" else None)
            by.setdefault(key, []).append(g.time)
        for key, ts in by.items():
            for k, (a, b) in enumerate(zip(ts, ts[1:])):
                if b - a < 2 ** k - 0.05:
                    early.append((j, key, k, round(b - a, 2)))
    check(not twice, "no final callback delivered twice (%s)" % twice)
    check(not after, "nothing arrives for a job after its final callback (%s)" % after[:5])
    check(not tenth_twice, "each tenth of progress delivered at most once (%s)" % tenth_twice)
    check(not early, "retries spaced by at least the doubling backoff (1, 2, 4 ... s) (%s)"
          % early[:5])
    n_prog = sum(1 for g in got if g[0] == "/progress")
    unacked = sum(1 for g in got if not g.acked)
    print("     %d requests, %d in progress, %d not delivered (503, dropped, held)"
          % (len(got), n_prog, unacked))
    kinds = [retried(api, w) for w in ("HTTP 503", "Server returned nothing", "Couldn't connect")]
    check(all(kinds), "503s, connections closed unanswered and refused connections all retried "
          "(%d, %d, %d failed attempts)" % tuple(kinds))
    gave_up = metric(alive[0], 'hsusim_callbacks{state="failed"}')
    check(gave_up == 0, "no delivery given up (%s)" % gave_up)
    for x in alive + [worker]:
        check(x.stop() == 0, "%s stops cleanly on SIGTERM" % os.path.basename(x.dir))
    rx.stop()
    print("     faults part: %.0f s" % (time.time() - t0))


# The faults part runs as it_srv_pg_callbacks_faults_slow.py (release pass only).
srvlib.run_parts({"steady": steady, "faults": faults}, ["steady"])
