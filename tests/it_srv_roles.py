#!/usr/bin/python3
"""it_srv_roles.py - hsusimd --role api|worker|all on one SQLite store (issue 15, item 2).

Usage: it_srv_roles.py BIN_DIR SOURCE_DIR WORK_DIR

1. An api node alone (--role api, no worker anywhere): every submission is acknowledged (201)
   and stays `accepted` (it runs no job), /readyz answers 200, /metrics gauges the queue depth
   read from the store.
2. A worker node (--role worker) on the same database: it answers only /healthz, /readyz and
   /metrics (404 elsewhere), picks up the api's queued jobs by polling the store, and every
   acknowledged job ends `successful` exactly once (attempts 1), its result byte for byte
   equal to `hsusim run` of its stored inputs (GET /jobs/{id}/inputs on the api node); a
   synchronous execution on the api node is answered with the worker's result.
3. --role with another value is refused naming the flag (exit 2).
"""
import os
import re
import sqlite3
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (Server, check, failures; kills servers at exit)
from srvlib import HSUSIM, HSUSIMD, Server, check  # noqa: E402
from it_srv_crash import cli, variant  # noqa: E402

N = 40  # jobs: enough to see the worker drain a queue it did not fill, still seconds


def gauge(srv, name):
    st, data = srv.req("GET", "/metrics")
    m = re.search(r"^%s (\S+)$" % name, data.decode(), re.M)
    return float(m.group(1)) if st == 200 and m else None


def main():
    api = Server("roles", "--role", "api", "--workers", "2")
    ids = []
    for i in range(N):
        st, d = api.submit("hsu-sine", variant(i))
        if st == 201:
            ids.append(d["jobID"])
    check(len(ids) == N, "api node: %d of %d submissions acknowledged" % (len(ids), N))
    time.sleep(1.5)  # longer than the api node's queue depth refresh (1 s)
    states = {api.status(j)["status"] for j in ids}
    check(states == {"accepted"}, "api node alone: every job still accepted (%s)" % states)
    check(api.req("GET", "/readyz")[0] == 200, "api node: /readyz 200")
    check(gauge(api, "hsusim_queue_depth") == N, "api node: queue depth gauge %s" %
          gauge(api, "hsusim_queue_depth"))

    wk = Server("roles-worker", "--role", "worker", "--workers", "2")
    wk.proc.kill()  # the helper made a database of its own: rerun on the api node's one
    wk.proc.wait()
    wk.errf.close()
    wk.db = api.db
    wk.start()
    for path in ("/processes", "/jobs", "/jobs/" + ids[0], "/"):
        check(wk.req("GET", path)[0] == 404, "worker node: GET %s is 404" % path)
    check(wk.js("POST", "/processes/hsu-sine/execution", {"inputs": variant(0)})[0] == 404,
          "worker node: no submissions")
    check(wk.req("GET", "/healthz")[0] == 200 and wk.req("GET", "/readyz")[0] == 200,
          "worker node: /healthz and /readyz 200")
    check(gauge(wk, "hsusim_queue_depth") is not None, "worker node: /metrics has the queue depth")

    done = [api.wait(j, timeout=300) for j in ids]
    check(all(d["status"] == "successful" for d in done), "every job successful through the worker")
    same = 0
    for j in ids:
        st_i, doc = api.req("GET", "/jobs/%s/inputs" % j)
        st_r, res = api.req("GET", "/jobs/%s/results" % j)
        p = subprocess.run([HSUSIM, "run", "-"], input=doc, stdout=subprocess.PIPE)
        if st_i == 200 and st_r == 200 and p.stdout.rstrip(b"\n") == res.rstrip(b"\n"):
            same += 1
    check(same == N, "results byte-equal to `hsusim run` of the stored inputs (%d of %d)" % (same, N))
    db = sqlite3.connect(api.db)
    runs = db.execute("SELECT count(*), sum(attempts = 1) FROM jobs WHERE seq <= ?", (N,)).fetchone()
    db.close()
    check(runs == (N, N), "each job started exactly once (jobs, attempts 1: %s)" % (runs,))
    # a synchronous execution on the api node: the job runs on the worker, the api node sees
    # it end in the store and answers with the result (the CLI's bytes), not at --sync-wait
    st, body = api.req("POST", "/processes/hsu-sine/execution", {"inputs": variant(1)})
    check(st == 200 and body.rstrip(b"\n") == cli(variant(1)),
          "api node: synchronous execution answered with the worker's result (%d)" % st)
    check(gauge(wk, "hsusim_queue_depth") == 0, "worker node: queue depth 0 after the drain")
    check(wk.stop() == 0 and api.stop() == 0, "both nodes stop cleanly on SIGTERM")

    p = subprocess.run([HSUSIMD, "--role", "scheduler"], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE)
    check(p.returncode == 2 and b"--role" in p.stderr, "--role scheduler refused naming --role")


srvlib.run_tests(main)
