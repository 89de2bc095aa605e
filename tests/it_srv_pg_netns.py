#!/usr/bin/python3
"""it_srv_pg_netns.py - a worker on another "host" (a network namespace) cut off past its lease.

Usage: it_srv_pg_netns.py BIN_DIR SOURCE_DIR WORK_DIR

Needs root and `ip netns` (iproute2); without them it says so and exits 77 (ctest: skipped).
A network namespace with a veth pair to the root namespace (10.231.N.0/30); PostgreSQL
(tests/pglib.py) listens on loopback and on the host end. Worker A runs inside the namespace
(--lease 3), reaching the database over the veth; the api node and, later, worker B run in the
root namespace.
1. A claims a long job (~2 s CPU); the link is cut (veth down) for 9 s, three leases.
2. B starts meanwhile; a reaper re-queues A's job when its lease expires; B runs it and the 20
   short jobs submitted during the cut.
3. The link comes back: A's late write (its heartbeat or the finished outcome, retried while the
   database was unreachable) is refused and logged; the long job is successful once (attempts 2,
   only B logged it successful); every job is successful, results byte-equal to `hsusim run`.
4. With B stopped, A (reconnected) runs 5 new jobs: nothing lost, nothing run twice to completion.
"""
import atexit
import os
import re
import shutil
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import HSUSIMD, WORK, Server, check  # noqa: E402
from pglib import Postgres  # noqa: E402

N = os.getpid() % 250
NS, VH, VW = "hsw%d" % os.getpid(), "hvh%d" % (os.getpid() % 100000), "hvw%d" % (os.getpid() % 100000)
HOST, PEER, NET = "10.231.%d.1" % N, "10.231.%d.2" % N, "10.231.%d.0/30" % N
LEASE = 3


def sh(*cmd, check_rc=True):
    p = subprocess.run(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    if check_rc and p.returncode != 0:
        raise SystemExit("%s: %s" % (" ".join(cmd), p.stdout.decode()))
    return p.returncode


def netns_up():
    if os.getuid() != 0 or not shutil.which("ip") or sh("ip", "netns", "add", NS, check_rc=False):
        return False
    atexit.register(lambda: sh("ip", "netns", "del", NS, check_rc=False))
    sh("ip", "link", "add", VH, "type", "veth", "peer", "name", VW)
    atexit.register(lambda: sh("ip", "link", "del", VH, check_rc=False))
    sh("ip", "link", "set", VW, "netns", NS)
    sh("ip", "addr", "add", HOST + "/30", "dev", VH)
    sh("ip", "link", "set", VH, "up")
    sh("ip", "netns", "exec", NS, "ip", "addr", "add", PEER + "/30", "dev", VW)
    sh("ip", "netns", "exec", NS, "ip", "link", "set", VW, "up")
    sh("ip", "netns", "exec", NS, "ip", "link", "set", "lo", "up")
    return True


class NsWorker:
    """hsusimd --role worker inside the namespace (its HTTP port is the namespace's own)."""

    def __init__(self, uri):
        self.dir = os.path.join(WORK, "ns-worker")
        shutil.rmtree(self.dir, ignore_errors=True)
        os.makedirs(self.dir)
        self.errf = open(os.path.join(self.dir, "stderr.log"), "a")
        self.proc = subprocess.Popen(
            ["ip", "netns", "exec", NS, HSUSIMD, "--listen", "127.0.0.1:0", "--db", uri,
             "--role", "worker", "--workers", "1", "--lease", str(LEASE), "--log-level", "info"],
            stdout=subprocess.PIPE, stderr=self.errf)
        srvlib._started.append(self.proc)
        line = self.proc.stdout.readline().decode()
        if not re.search(r":(\d+)\s*$", line):
            raise SystemExit("worker in the namespace did not start: " + line)

    def stop(self):
        self.proc.terminate()
        rc = self.proc.wait(120)
        self.errf.close()
        return rc


def short(i):
    return {"excitation": {"type": "sine", "amplitude": 0.04 + 0.01 * (i % 3), "frequency": 2.0,
                           "cycles": 2, "settle_cycles": 0}, "samples_per_cycle": 40}


LONG = {"excitation": {"type": "sine", "amplitude": 0.05, "frequency": 2.0, "cycles": 600,
                       "settle_cycles": 0}, "samples_per_cycle": 60}


def main():
    if not netns_up():
        print("SKIP: needs root and `ip netns add` (network namespaces); not run")
        sys.exit(77)
    os.makedirs(WORK, exist_ok=True)
    pg = Postgres(WORK, also=[(HOST, NET)])
    uri = pg.createdb("netns")
    api = Server("ns-api", "--db", uri, "--role", "api", "--log-level", "info")
    a = NsWorker(pg.uri_for("netns", host=HOST))
    st, d = api.submit("hsu-sine", LONG)
    jl = d["jobID"]
    end = time.time() + 120
    while time.time() < end and api.status(jl)["status"] != "running":
        time.sleep(0.02)
    check(api.status(jl)["status"] == "running", "the worker in the namespace claimed the long job")
    sh("ip", "link", "set", VH, "down")
    t_cut = time.time()
    b = Server("ns-wb", "--db", uri, "--role", "worker", "--workers", "1", "--lease", str(LEASE),
               "--log-level", "info")
    ids = []
    for i in range(20):
        st, d = api.submit("hsu-sine", short(i))
        if st == 201:
            ids.append(d["jobID"])
    time.sleep(max(0, 3 * LEASE - (time.time() - t_cut)))
    sh("ip", "link", "set", VH, "up")
    print("     link cut for %.1f s (lease %d s)" % (time.time() - t_cut, LEASE))
    d = api.wait(jl, timeout=300)
    check(d["status"] == "successful" and d["attempts"] == 2,
          "the cut-off worker's job re-queued and run elsewhere (attempts %d)" % d["attempts"])
    for j in ids:
        api.wait(j, timeout=300)
    refused = []
    end = time.time() + 30  # A's retries back off to 1 s; tcp_user_timeout bounds a hung call
    while time.time() < end and not refused:
        refused = (srvlib.log_events(os.path.join(a.dir, "stderr.log"), "outcome refused") +
                   srvlib.log_events(os.path.join(a.dir, "stderr.log"), "lease lost"))
        time.sleep(0.2)
    check(bool(refused), "the cut-off worker's late write refused and logged (%s)" %
          [e["msg"][:20] for e in refused[:2]])
    check(b.stop() == 0, "worker B stops cleanly")
    more = []
    for i in range(5):
        st, d = api.submit("hsu-sine", short(i + 1))
        if st == 201:
            more.append(d["jobID"])
    done = [api.wait(j, timeout=300) for j in more]
    check(len(more) == 5 and all(x["status"] == "successful" for x in done),
          "the reconnected worker in the namespace runs new jobs")
    check(a.stop() == 0, "worker A stops cleanly")
    allj = [jl] + ids + more
    same = api.same_as_cli(allj)
    check(same == len(allj), "every job successful, byte-equal to `hsusim run` (%d of %d)"
          % (same, len(allj)))
    once, odd = srvlib.successful_once([line for x in (a, b) for line in open(
        os.path.join(x.dir, "stderr.log"), errors="replace")], allj)
    check(once, "each job reported successful exactly once (otherwise: %s)" % odd)
    check(api.stop() == 0, "api node stops cleanly")
    pg.destroy()


srvlib.run_tests(main)
