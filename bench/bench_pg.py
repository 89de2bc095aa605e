#!/usr/bin/python3
"""bench_pg.py - hsusimd on PostgreSQL: throughput, claim latency, a 1,000-case sweep (issue 15).

Usage: python3 bench/bench_pg.py [BIN_DIR] [--fsync-off] [--only throughput|latency|sweep]
                                 [--study ride-modes|hsu-sine] [--profile] [--old OLD_BIN_DIR]
       (default build/bin; not a test: it prints figures; BENCH_PG_JOBS sets M, default 3000)
--profile loads pg_stat_statements and prints, after each throughput run and the first
PostgreSQL study run, the statements that took the server's time (total execution ms per job
or case, calls per job or case, mean ms): where the PostgreSQL server's share of the CPU goes.

Starts its own PostgreSQL (tests/pglib.py; fsync on, as a real deployment, unless
--fsync-off) and hsusimd nodes on free ports, --log-level warn.
1. Throughput: N = 1, 2, 4 worker processes (--role worker --workers 1) and one api node;
   the workers are SIGSTOPped, M small jobs (ride-modes of the torsion-bar BMP-1, well under a
   millisecond of computing) are submitted, the workers are resumed; jobs/s = M over the span
   from the first claim to the last outcome (the store's `started` and `finished`).
2. Claim latency with idle workers: 4 worker processes idle for 3 s (their polling backed off
   to 1 s), then 200 jobs submitted one by one, 20-70 ms apart; latency = started - created
   (store times, ms), p50 and p99. With NOTIFY it is milliseconds; the SQLite row (api and
   worker nodes on one file, polling only) is the comparison.
3. 1,000-case studies on one node (--role all --workers 2), PostgreSQL vs SQLite, submit to
   `successful`, best of 3 (the runs alternate between the backends, and with --old between
   the old and the new binary): ride-modes over the torsion bar's stiffness (~1 ms a case)
   and hsu-sine over the amplitude (5 cycles, ~10 ms a case).
"""
import http.client
import json
import os
import random
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
from pglib import Postgres  # noqa: E402

BIN = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 and not sys.argv[1].startswith("--")
                      else "build/bin")
HSUSIMD = os.path.join(BIN, "hsusimd")
SMALL = {"vehicle": {"preset": "bmp1-torsion-bar"}}
M = int(os.environ.get("BENCH_PG_JOBS", "3000"))
PROFILE = "--profile" in sys.argv
procs = []


class Node:
    def __init__(self, db, role, workers=1, extra=(), binary=HSUSIMD):
        self.p = subprocess.Popen([binary, "--listen", "127.0.0.1:0", "--db", db, "--role", role,
                                   "--workers", str(workers), "--log-level", "warn",
                                   "--queue-capacity", "1000000"] + list(extra),
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        procs.append(self.p)
        line = self.p.stdout.readline().decode()
        m = re.search(r":(\d+)\s*$", line)
        if not m:
            raise SystemExit("hsusimd did not start: " + line)
        self.port = int(m.group(1))

    def conn(self):
        return http.client.HTTPConnection("127.0.0.1", self.port, timeout=120)

    def stop(self):
        self.p.send_signal(signal.SIGTERM)
        self.p.wait()


def post(c, proc, inputs, wait=False):
    h = {"Content-Type": "application/json"}
    if not wait:
        h["Prefer"] = "respond-async"
    c.request("POST", "/processes/%s/execution" % proc, json.dumps({"inputs": inputs}), h)
    r = c.getresponse()
    body = r.read()
    return r.status, body


def submit_many(node, n, threads=4):
    def run(k):
        c = node.conn()
        for _ in range(k):
            st, _ = post(c, "ride-modes", SMALL)
            if st != 201:
                raise SystemExit("submission refused: %d" % st)
        c.close()
    ts = [threading.Thread(target=run, args=(n // threads + (i < n % threads),))
          for i in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()


def cpu_s(pids):
    """CPU seconds (user + system) used so far by the processes pids (those still alive)."""
    tck = os.sysconf("SC_CLK_TCK")
    tot = 0
    for pid in pids:
        try:
            f = open("/proc/%d/stat" % pid).read().rsplit(")", 1)[1].split()
            tot += int(f[11]) + int(f[12])
        except OSError:
            pass
    return tot / tck


def cpu_by_kind(pids):
    """CPU seconds per kind of PostgreSQL process (its title: "postgres: walwriter", a client
    backend "postgres: USER DB ...", "autovacuum worker"), for --profile."""
    tck = os.sysconf("SC_CLK_TCK")
    out = {}
    for pid in pids:
        try:
            f = open("/proc/%d/stat" % pid).read().rsplit(")", 1)[1].split()
            title = open("/proc/%d/cmdline" % pid).read().replace("\0", " ").split()
        except OSError:
            continue
        kind = " ".join(title[1:3]) if len(title) > 2 else "postmaster"
        if len(title) > 3 and title[1] not in ("autovacuum", "logical", "background"):
            kind = "client backends"
        out[kind] = out.get(kind, 0) + (int(f[11]) + int(f[12])) / tck
    return out


def pg_pids(pg):
    """The PostgreSQL server's processes (the postmaster and its children)."""
    pm = int(open(os.path.join(pg.data, "postmaster.pid")).readline())
    kids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if int(open("/proc/%s/stat" % d).read().rsplit(")", 1)[1].split()[1]) == pm:
                    kids.append(int(d))
            except OSError:
                pass
    return [pm] + kids


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def profile_reset(pg, db):
    """--profile: pg_stat_statements of database db (a URI) from now on."""
    name = db.rsplit("/", 1)[1]
    pg.psql("CREATE EXTENSION IF NOT EXISTS pg_stat_statements", name)
    pg.psql("SELECT pg_stat_statements_reset()", name)


def print_statements(pg, db, per):
    """--profile: the 10 statements of database db that took the server's time, per unit of
    work (per jobs or cases): total execution ms, calls, mean ms."""
    name = db.rsplit("/", 1)[1]
    rows = pg.psql("SELECT round((total_exec_time / %d)::numeric, 3), round((calls::float8 / "
                   "%d)::numeric, 2), round(mean_exec_time::numeric, 3), "
                   "regexp_replace(left(query, 90), '\\s+', ' ', 'g') FROM "
                   "pg_stat_statements s JOIN pg_database d ON d.oid = s.dbid WHERE "
                   "d.datname = '%s' ORDER BY total_exec_time DESC LIMIT 10"
                   % (per, per, name), name)
    print("      server ms/unit  calls/unit  mean ms  statement")
    for r in rows.splitlines():
        f = r.split("|", 3)
        print("      %14s %11s %8s  %s" % tuple(f))


def binaries():
    """[(label, hsusimd)]: this build's, after the old one's with --old OLD_BIN_DIR."""
    bins = [("", HSUSIMD)]
    if "--old" in sys.argv:
        bins.insert(0, ("old ", os.path.join(os.path.abspath(sys.argv[sys.argv.index("--old") + 1]),
                                             "hsusimd")))
    return bins


def throughput(pg):
    print("== 1. jobs/s through PostgreSQL, %d ride-modes jobs (torsion-bar BMP-1)" % M)
    for n, (tag, binary) in [(n, b) for n in (1, 2, 4) for b in binaries()]:
        db = pg.createdb("tp%d%s" % (n, tag.strip()))
        api = Node(db, "api", binary=binary)
        ws = [Node(db, "worker", binary=binary) for _ in range(n)]
        for w in ws:
            w.p.send_signal(signal.SIGSTOP)
        s0, own0 = cpu_s([api.p.pid] + pg_pids(pg)), os.times()
        a0 = cpu_s([api.p.pid])
        t0 = time.time()
        submit_many(api, M)
        t_sub = time.time() - t0
        own1 = os.times()
        a1, s1 = cpu_s([api.p.pid]), cpu_s([api.p.pid] + pg_pids(pg))
        own = own1.user + own1.system - own0.user - own0.system
        print("      submission CPU ms/job: api node %.2f, PostgreSQL %.2f, this client (Python "
              "http.client, 4 threads) %.2f" % (1000.0 * (a1 - a0) / M,
                                                1000.0 * (s1 - s0 - (a1 - a0)) / M,
                                                1000.0 * own / M))
        pids = [w.p.pid for w in ws] + pg_pids(pg)
        c0 = cpu_s(pids)
        k0 = cpu_by_kind(pg_pids(pg))
        if PROFILE:
            profile_reset(pg, db)
        for w in ws:
            w.p.send_signal(signal.SIGCONT)
        # until no job is queued or running: one probe of the index jobs_status_seq (a count of
        # the successful ones, every 0.25 s, took 0.2-0.6 ms of the server's CPU per job)
        while int(pg.psql("SELECT count(*) FROM (SELECT 1 FROM jobs WHERE status IN "
                          "('accepted', 'running') LIMIT 1) x", db.rsplit("/", 1)[1])):
            time.sleep(0.25)
        cw = cpu_s([w.p.pid for w in ws])
        # backends that ended are missed: a lower bound (before 2026-12-18 the PostgreSQL
        # processes were counted twice here, with all their CPU since they started: the CPU per
        # job printed was 1.0-1.5 ms too high)
        cpu = cpu_s(set(pids + pg_pids(pg))) - c0
        print("      worker processes %.2f ms/job" % (1000.0 * cw / M))
        span = float(pg.psql("SELECT max(finished) - min(started) FROM jobs", db.rsplit("/", 1)[1]))
        print("   %s%d worker%s: %6.0f jobs/s (first claim to last outcome %.2f s), CPU %.2f ms/job "
              "(workers + PostgreSQL); submission %6.0f jobs/s" %
              (tag, n, "s" if n > 1 else " ", M / (span / 1000.0), span / 1000.0,
               1000.0 * cpu / M, M / t_sub))
        if PROFILE:
            k1 = cpu_by_kind(pg_pids(pg))
            print("      PostgreSQL CPU ms/job by process: " + ", ".join(
                "%s %.2f" % (k, 1000.0 * (v - k0.get(k, 0)) / M) for k, v in
                sorted(k1.items(), key=lambda kv: -(kv[1] - k0.get(kv[0], 0)))
                if v - k0.get(k, 0) > 0))
            print_statements(pg, db, M)
        for w in ws:
            w.stop()
        api.stop()


def latency(db, label, sqlite_path=None):
    api = Node(db, "api")
    ws = [Node(db, "worker") for _ in range(4 if not sqlite_path else 1)]
    time.sleep(3)
    c = api.conn()
    ids = []
    for _ in range(200):
        st, body = post(c, "ride-modes", SMALL)
        while st != 201:  # SQLite: the worker holds the file's write lock (503), try again
            time.sleep(0.001)
            st, body = post(c, "ride-modes", SMALL)
        ids.append(json.loads(body)["jobID"])
        time.sleep(random.uniform(0.02, 0.07))
    lat = []
    for j in ids:
        while True:
            c.request("GET", "/jobs/" + j)
            d = json.loads(c.getresponse().read())
            if d["status"] == "successful":
                break
            time.sleep(0.02)
        lat.append(d)
    c.close()
    # store times (ms): created at the api node's insert, started at the worker's claim
    rows = []
    if sqlite_path:
        import sqlite3
        con = sqlite3.connect(sqlite_path)
        rows = [r[0] for r in con.execute("SELECT started - created FROM jobs")]
        con.close()
    else:
        rows = [int(x) for x in PG.psql("SELECT started - created FROM jobs",
                                        db.rsplit("/", 1)[1]).split()]
    print("   %-34s p50 %4d ms, p99 %4d ms, max %4d ms (%d jobs)" %
          (label, pct(rows, 0.5), pct(rows, 0.99), max(rows), len(rows)))
    for w in ws:
        w.stop()
    api.stop()


STUDIES = {
    # ~1 ms per case: the store's write per case dominates (the worst case for a networked store)
    "ride-modes": {"process": "ride-modes", "base": SMALL,
                   "vary": [{"pointer": "/vehicle/suspension/stiffness", "range": [5e4, 2e5],
                             "count": 1000}]},
    # ~10 ms per case: 5 cycles of the paper's unit
    "hsu-sine": {"process": "hsu-sine",
                 "base": {"excitation": {"type": "sine", "amplitude": 0.05, "frequency": 2.0,
                                         "cycles": 5, "settle_cycles": 0}},
                 "vary": [{"pointer": "/excitation/amplitude", "range": [0.02, 0.08],
                           "count": 1000}]},
}


def sweep_run(db, label, kind, rep, binary):
    """One study of kind on a fresh node (binary's hsusimd) on db: submit to successful, s."""
    study = STUDIES[kind]
    pgdb = db.startswith("postgresql:")
    node = Node(db, "all", workers=2, binary=binary)
    c = node.conn()
    if PROFILE and pgdb and rep == 0:
        profile_reset(PG, db)
    pids = [node.p.pid] + (pg_pids(PG) if pgdb else [])
    c0 = cpu_s(pids)
    t0 = time.time()
    st, body = post(c, "study", study)
    jid = json.loads(body)["jobID"]
    while True:
        c.request("GET", "/jobs/" + jid)
        d = json.loads(c.getresponse().read())
        if d["status"] in ("successful", "failed"):
            break
        time.sleep(0.01)
    dt = time.time() - t0
    cpu = cpu_s(pids) - c0
    c.close()
    node.stop()
    n = study["vary"][0]["count"]
    print("      %s run %d: %.2f s, CPU %.2f ms/case (hsusimd%s)" %
          (label, rep + 1, dt, 1000.0 * cpu / n, " + PostgreSQL" if pgdb else ""))
    if PROFILE and pgdb and rep == 0:
        print_statements(PG, db, n)
    if d["status"] != "successful":
        raise SystemExit("sweep failed: %s" % d)
    return dt


def sweeps(pg, work, kind):
    """Section 3 for one kind of study: PostgreSQL and SQLite runs alternate (so a change of
    the machine's load hits both alike), 3 of each, with --old OLD_BIN_DIR the old binary's
    in the same rounds; best of 3 each and the PostgreSQL / SQLite ratio."""
    bins = binaries()
    best = {}
    for rep in range(3):
        for tag, binary in bins:
            for label, db in (("PostgreSQL", pg.createdb("sweep%d%s" % (rep, tag.strip()))),
                              ("SQLite", os.path.join(work, "sweep%d%s.db" % (rep, tag.strip())))):
                dt = sweep_run(db, tag + label, kind, rep, binary)
                best[tag + label] = min(best.get(tag + label, dt), dt)
    for tag, _ in bins:
        print("   %sPostgreSQL %.2f s, SQLite %.2f s (best of 3, submit to successful): "
              "PostgreSQL / SQLite = %.2f" % (tag, best[tag + "PostgreSQL"], best[tag + "SQLite"],
                                              best[tag + "PostgreSQL"] / best[tag + "SQLite"]))


def main():
    global PG
    random.seed(1)
    work = tempfile.mkdtemp(prefix="bench_pg-")
    pg = PG = Postgres(work, fsync="--fsync-off" not in sys.argv)
    if PROFILE:
        with open(os.path.join(pg.data, "postgresql.conf"), "a") as f:
            f.write("shared_preload_libraries = 'pg_stat_statements'\n"
                    "pg_stat_statements.track = all\n")
        pg.stop()
        pg.start()
    print("machine: %d cores, load average %s, PostgreSQL %s, fsync %s" %
          (os.cpu_count(), open("/proc/loadavg").read().split()[:3],
           pg.psql("SHOW server_version"), pg.psql("SHOW fsync")))
    only = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None
    if only in (None, "throughput"):
        throughput(pg)
    if only in (None, "latency"):
        print("== 2. claim latency (submit to start), idle workers")
        latency(pg.createdb("lat"), "PostgreSQL, 4 workers (NOTIFY)")
        sq = os.path.join(work, "lat.db")
        latency(sq, "SQLite, 1 worker node (polling)", sqlite_path=sq)
    if only not in (None, "sweep"):
        return
    for kind in STUDIES:
        if "--study" in sys.argv and sys.argv[sys.argv.index("--study") + 1] != kind:
            continue
        print("== 3. 1,000-case study of %s, one node --workers 2" % kind)
        sweeps(pg, work, kind)
    pg.destroy()


try:
    main()
finally:
    for p in procs:
        if p.poll() is None:
            p.kill()
