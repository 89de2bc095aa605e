#!/usr/bin/python3
"""it_srv_pg_slow.py - api and worker nodes on one PostgreSQL database, through failures (issue 15).

Usage: it_srv_pg_slow.py BIN_DIR SOURCE_DIR WORK_DIR

A PostgreSQL 15 server of the test's own (tests/pglib.py: initdb in WORK_DIR, a free loopback
port). Nodes are hsusimd processes with --db postgresql://..., one worker thread each,
--lease 4 (heartbeat every 1.3 s).
1. An api node alone: 20 submissions acknowledged (201) stay `accepted` (nobody runs them).
2. Three workers join; 300 jobs in all (the 20, 6 long hsu-sine runs of ~1 s CPU, the paper's
   hsu-sweep (its cases spread over the claiming node's threads), 273 short hsu-sine runs).
   While they run: worker 1 is SIGKILLed while busy; worker 2 is SIGSTOPped while busy, past
   its lease; a fourth worker joins; PostgreSQL is stopped with -m immediate (the api node's
   /readyz answers 503 meanwhile) and started again; then worker 2 is thawed with SIGCONT.
3. Every acknowledged job ends `successful`; its result is byte for byte `hsusim run` of its
   stored inputs (GET /jobs/{id}/inputs); across the logs of every worker, each job was
   reported finished `successful` exactly once (a write is logged only once the store took it);
   jobs of the killed and the frozen worker ran again (attempts > 1); the frozen worker's late
   write was refused (its log: lease lost, or outcome refused) and no job was lost.
"""
import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import HSUSIM, WORK, Server, check  # noqa: E402
from pglib import Postgres  # noqa: E402

LEASE = 4


def short(i):
    return {"excitation": {"type": "sine", "amplitude": 0.04 + 0.01 * (i % 4), "frequency": 2.0,
                           "cycles": 10, "settle_cycles": 0}, "samples_per_cycle": 60}


def long_(i):
    return {"excitation": {"type": "sine", "amplitude": 0.05 + 0.01 * (i % 2), "frequency": 2.0,
                           "cycles": 400, "settle_cycles": 0}, "samples_per_cycle": 60}


def node(name, uri, role, *extra):
    return Server(name, "--db", uri, "--role", role, "--workers", "1", "--lease", str(LEASE),
                  "--log-level", "info", *extra)


def gauge(srv, name):
    try:
        st, data = srv.req("GET", "/metrics")
    except OSError:
        return None
    for line in data.decode().splitlines():
        if line.startswith(name + " "):
            return float(line.split()[1])
    return None


def wait_busy(w, timeout=120):
    end = time.time() + timeout
    while time.time() < end:
        if gauge(w, "hsusim_workers_busy") == 1:
            return True
        time.sleep(0.02)
    return False


def main():
    pg = Postgres(WORK)
    uri = pg.createdb("e2e")
    api = node("pg-api", uri, "api")
    ids = []

    def submit(proc, inputs):
        for _ in range(50):  # a 503 while the database restarts is not an acknowledgement
            st, d = api.submit(proc, inputs)
            if st == 201:
                ids.append(d["jobID"])
                return True
            time.sleep(0.1)
        return False

    for i in range(20):
        submit("hsu-sine", short(i))
    check(len(ids) == 20, "api node alone: 20 submissions acknowledged")
    time.sleep(1.5)
    states = {api.status(j)["status"] for j in ids}
    check(states == {"accepted"}, "api node alone: every job still accepted (%s)" % states)
    check(api.req("GET", "/readyz")[0] == 200, "api node: /readyz 200 with the database up")

    for i in range(6):
        submit("hsu-sine", long_(i))
    submit("hsu-sweep", {})
    for i in range(273):
        submit("hsu-sine", short(i))
    check(len(ids) == 300, "300 jobs acknowledged (%d)" % len(ids))
    w = [node("pg-w%d" % k, uri, "worker") for k in (1, 2, 3)]
    for j in ids[:20]:  # the queue is in submission order: the long jobs come next
        api.wait(j, timeout=300)

    check(wait_busy(w[0]), "worker 1 busy")
    w[0].kill9()
    check(wait_busy(w[1]), "worker 2 busy")
    w[1].proc.send_signal(signal.SIGSTOP)
    t_stop = time.time()
    w4 = node("pg-w4", uri, "worker")
    time.sleep(LEASE + 2)  # past the frozen worker's lease, and a reaper period
    pg.stop("immediate")
    time.sleep(0.5)
    st_down = api.req("GET", "/readyz")[0]
    check(st_down == 503, "api node: /readyz 503 while PostgreSQL is down (%d)" % st_down)
    time.sleep(1.5)
    pg.start()
    end = time.time() + 30
    while time.time() < end and api.req("GET", "/readyz")[0] != 200:
        time.sleep(0.1)
    check(api.req("GET", "/readyz")[0] == 200, "api node: /readyz 200 again after the restart")
    frozen = time.time() - t_stop
    w[1].proc.send_signal(signal.SIGCONT)
    print("     worker 2 frozen %.1f s (lease %d s)" % (frozen, LEASE))

    done = [api.wait(j, timeout=600) for j in ids]
    ok = sum(d["status"] == "successful" for d in done)
    check(ok == 300, "every acknowledged job successful (%d of 300)" % ok)
    rerun = sum(d["attempts"] > 1 for d in done)
    check(rerun >= 2, "jobs of the killed and the frozen worker ran again (%d with attempts > 1)" % rerun)

    expect = {}
    same = 0
    for j in ids:
        st_i, doc = api.req("GET", "/jobs/%s/inputs" % j)
        st_r, res = api.req("GET", "/jobs/%s/results" % j)
        if doc not in expect:
            p = subprocess.run([HSUSIM, "run", "-"], input=doc, stdout=subprocess.PIPE)
            expect[doc] = p.stdout.rstrip(b"\n")
        same += st_i == 200 and st_r == 200 and res.rstrip(b"\n") == expect[doc]
    check(same == 300, "results byte-equal to `hsusim run` of the stored inputs (%d of 300)" % same)

    time.sleep(LEASE)  # the thawed worker's heartbeat or outcome write has come back by now
    for x in w[1:] + [w4]:
        x.stop()
    finished = {}
    for x in w + [w4]:
        for e in srvlib.log_events(os.path.join(x.dir, "stderr.log")):
            if e.get("msg") == "job finished" and e.get("outcome") == "successful":
                finished[e["job"]] = finished.get(e["job"], 0) + 1
    once = sum(finished.get(j, 0) == 1 for j in ids)
    twice = [j for j in ids if finished.get(j, 0) > 1]
    check(once == 300 and not twice,
          "each job reported successful exactly once across the workers' logs (%d once, %d more)"
          % (once, len(twice)))
    w2 = srvlib.log_events(os.path.join(w[1].dir, "stderr.log"))
    refused = [e for e in w2 if e.get("msg", "").startswith(("lease lost", "outcome refused"))]
    check(len(refused) >= 1, "the frozen worker's late write refused (%s)" %
          [e.get("msg") for e in refused][:2])
    st, doc = api.js("GET", "/jobs?limit=1000")
    check(len(doc["jobs"]) == 300, "no job lost or duplicated (%d listed)" % len(doc["jobs"]))
    check(api.stop() == 0, "api node stops cleanly")
    pg.destroy()


srvlib.run_tests(main)
