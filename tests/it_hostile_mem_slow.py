#!/usr/bin/python3
"""it_hostile_mem_slow.py - hsusimd's memory and store stay bounded under load (issue 10).

Usage: it_hostile_mem_slow.py BIN_DIR SOURCE_DIR WORK_DIR [PART ...]   (default: every part)

Sizes measured here (RSS, the WAL file) mean nothing under AddressSanitizer (its quarantine keeps
freed memory, its speed changes the load), hence `_slow`: the release pass runs it, the
sanitizer pass skips it (tests/CMakeLists.txt). `bodies` is it_hostile_http.py's part (its doc).

wal     30 s of sustained submissions, the break-test's load: 2 clients submitting small
        hsu-sine jobs and 4 uploading 3,000-point hsu-fit data sets (60 KB bodies), each as fast
        as the server answers, and 2 clients polling job status and the job list all along
        (readers, which keep a passive checkpoint from ever restarting the WAL), on an api node
        (--role api: it stores the jobs and runs none, so the machine's time goes to the writes
        and the store is idle as soon as the clients stop). Checked: the database grows by more
        than the bound (every page it gains came through the WAL, so more than the bound was
        written to it), yet the WAL file (sampled every 0.2 s) stays below 48 MiB
        (STORE_WAL_BOUND 16 MiB, plus what 0.25 s of writes adds before the next check, with
        margin) and does not grow over the run (the last third's maximum at most the first
        third's plus the bound); idle, it shrinks to at most 1 MiB within 5 s. The old store
        under this load (hsusimd of main before issue 10's items 5-8, 2-core machine at load
        ~15): 2,730 jobs, WAL 149.2 MB after 30 s and rising, 150.4 MB still when idle; the new
        one: 1,395 jobs, database +26.6 MB, WAL max 15.6 MB, 0 bytes 0.6 s after the load.
results 40 clients ask for a 31 MB result (hsu-sine, 198,001 samples of series; 11.6 MB
        stored as gzip) without Accept-Encoding and never read the reply: RSS (VmRSS of
        /proc/PID/status, sampled) rises by less than 100 MB over its level before (the old
        server inflated the whole result per connection: 1.38 GB for 40 readers, 1.07 GB still
        resident afterwards), and by less than 100 MB once they are gone; a full read of the
        same result, with and without gzip, is byte for byte `hsusim run`'s document.
        Then 40 such clients ask for it as CSV (29 MB): RSS rises by less than 300 MB (one
        rendering: the document's text and tree, the table and its gzip) and by less than 100 MB
        once they are gone; the plain and gzip reads made while they hold the shared copy are
        byte for byte `hsusim run --csv`. The old server built a table per connection: +685 MB
        after 600 s with 12 of the 40 answered (each holding its 29 MB table; all 40: ~1.2 GB),
        the new one +98 MB with all 40 answered after 34 s (2-core machine at load ~20).
"""
import gzip
import http.client
import socket
import subprocess
import json
import os
import random
import re
import select
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
import it_srv_crash  # noqa: E402  (variant: the crash test's small jobs)

SRC = sys.argv[2]
check = srvlib.check
MiB = 1024 * 1024


def define(path, name):
    with open(os.path.join(SRC, path)) as f:
        m = re.search(r"#define\s+%s\s+\(?([0-9]+)LL \* 1024 \* 1024" % name, f.read())
    if not m:
        raise SystemExit("%s not defined in %s" % (name, path))
    return int(m.group(1)) * MiB


WAL_BOUND = define("server/store.c", "STORE_WAL_BOUND")


def wal_size(s):
    try:
        return os.path.getsize(s.db + "-wal")
    except OSError:
        return 0


def fit_upload(k):
    # 3,000 random points (random, so they do not compress to nothing): a 60 KB body
    r = random.Random(k)
    z = [round(r.uniform(0.0, 0.05), 6) for _ in range(3000)]
    f = [round(1000.0 * v + 3.0 * v * v + r.gauss(0.0, 1.0), 4) for v in z]
    return json.dumps({"inputs": {"data": {"z": z, "force": f}, "degree": 3}}).encode()


SINE = json.dumps({"inputs": {"excitation": {"type": "sine", "amplitude": 0.04, "frequency": 2.0,
                                             "cycles": 1, "settle_cycles": 0},
                              "samples_per_cycle": 20}}).encode()


def wal():
    # --role api: the node takes submissions and runs no job, so the whole machine goes to the
    # writes (a loaded 2-core machine ran 65 jobs in 30 s with workers, too few to reach the
    # bound) and the store is idle as soon as the clients stop
    s = srvlib.Server("wal", "--role", "api", "--queue-capacity", "100000")
    stop = threading.Event()
    counts = {"201": 0, "503": 0, "other": 0}
    ids = []
    lock = threading.Lock()
    fits = [fit_upload(k) for k in range(20)]

    def submitter(process, bodies):
        c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
        i = 0
        while not stop.is_set():
            i += 1
            try:
                c.request("POST", "/processes/%s/execution" % process, body=bodies[i % len(bodies)],
                          headers={"Content-Type": "application/json",
                                   "Prefer": "respond-async"})
                r = c.getresponse()
                data = r.read()
                key = str(r.status) if r.status in (201, 503) else "other"
                if r.status == 201:
                    ids.append(json.loads(data)["jobID"])
            except (OSError, http.client.HTTPException, ValueError):
                c.close()
                c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
                key = "other"
            with lock:
                counts[key] += 1
            if key == "503":
                time.sleep(0.005)  # the queue is full: the workers are the bottleneck

    def poller():
        c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
        while not stop.is_set():
            try:
                c.request("GET", "/jobs/" + (ids[-1] if ids else "none"))
                c.getresponse().read()
                c.request("GET", "/jobs?limit=10")
                c.getresponse().read()
            except (OSError, http.client.HTTPException):
                c.close()
                c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)

    sines = [SINE]
    threads = ([threading.Thread(target=submitter, args=("hsu-sine", sines)) for _ in range(2)] +
               [threading.Thread(target=submitter, args=("hsu-fit", fits)) for _ in range(4)] +
               [threading.Thread(target=poller) for _ in range(2)])
    for t in threads:
        t.start()
    samples = []
    db0 = os.path.getsize(s.db)
    t0 = time.time()
    while time.time() - t0 < 30:
        samples.append(wal_size(s))
        time.sleep(0.2)
    secs = time.time() - t0
    stop.set()
    for t in threads:
        t.join(60)
    peak = max(samples)
    grown = os.path.getsize(s.db) - db0
    print("     %d jobs accepted, %d refused 503, %d other answers; WAL samples: max %.1f MB; "
          "database +%.1f MB" % (counts["201"], counts["503"], counts["other"], peak / MiB,
                                 grown / MiB))
    check(counts["other"] == 0 and counts["201"] > 0,
          "every submission answered 201 or 503 queue-full (%d, %d)" % (counts["201"], counts["503"]))
    # every page the database file gained came through the WAL: more than the bound was written
    check(grown > WAL_BOUND, "the load wrote more than the WAL bound: the database grew by %.1f MB "
          "(> %d MiB)" % (grown / MiB, WAL_BOUND // MiB))
    bound = 3 * WAL_BOUND
    check(peak < bound, "WAL below %d MiB throughout %.0f s of saturation (max %.1f MB)" %
          (bound // MiB, secs, peak / MiB))
    third = len(samples) // 3
    check(max(samples[-third:]) <= max(samples[:third]) + WAL_BOUND,
          "no growth over the run: last third max %.1f MB, first third max %.1f MB" %
          (max(samples[-third:]) / MiB, max(samples[:third]) / MiB))
    # idle: no worker, so nothing writes once the clients stopped; the WAL shrinks
    idle_at = time.time()
    before = wal_size(s)
    while time.time() - idle_at < 5 and wal_size(s) > MiB:
        time.sleep(0.1)
    after = wal_size(s)
    check(after <= MiB, "idle: the WAL shrinks from %.1f MB to %.2f MB within %.1f s" %
          (before / MiB, after / MiB, time.time() - idle_at))
    st, doc = s.js("GET", "/jobs?status=accepted&limit=1")
    check(st == 200 and doc["jobs"], "jobs still readable after the resets")
    check(s.stop() == 0, "exit 0 on SIGTERM")


def rss_kb(pid, field="VmRSS"):
    return srvlib.proc_kb(pid, field)


CSV_OLD = "+685 MB with 12 of 40 answered after 600 s"
BIG = {"excitation": {"type": "sine", "amplitude": 0.05, "frequency": 2.0, "cycles": 99,
                      "settle_cycles": 0}, "samples_per_cycle": 2000, "series": True}


def slow_readers(s, path, what, n=40, wait=600):
    """n clients ask for path without Accept-Encoding and never read the reply (a 4 KB receive
    buffer). RSS (kB) is sampled until every one of them has its first bytes (at most wait s)
    and 2 s more; returns RSS before, at the peak, and the open sockets (the caller closes
    them with readers_gone)."""
    time.sleep(1)
    before = rss_kb(s.proc.pid)
    socks = []
    for _ in range(n):
        k = socket.create_connection(("127.0.0.1", s.port))
        k.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        k.sendall(("GET %s HTTP/1.1\r\nHost: x\r\n\r\n" % path).encode())
        socks.append(k)
    peak = before
    t0 = time.time()
    answered, since = set(), None
    while time.time() - t0 < wait and (since is None or time.time() - since < 2):
        peak = max(peak, rss_kb(s.proc.pid))
        ready = select.select([k for k in socks if k not in answered], [], [], 0.05)[0]
        answered.update(ready)
        if since is None and len(answered) == n:
            since = time.time()
    first = socks[0].recv(200)
    check(first.startswith(b"HTTP/1.1 200") and len(answered) == n,
          "the %d slow readers of %s are being answered 200 (%d answered after %.1f s)"
          % (n, what, len(answered), time.time() - t0))
    print("     %s: RSS before %.1f MB, peak with %d slow readers %.1f MB"
          % (what, before / 1024, n, peak / 1024))
    return before, peak, socks


def readers_gone(s, socks, what):
    """Closes the slow readers; RSS (kB) 1.5 s later."""
    for k in socks:
        k.close()
    time.sleep(1.5)
    after = rss_kb(s.proc.pid)
    print("     %s: RSS after they are gone %.1f MB" % (what, after / 1024))
    return after


def full_reads(s, path, expect, what):
    """path read whole, plain and with gzip, is expect byte for byte."""
    st, data = s.req("GET", path)
    check(st == 200 and data == expect, "%s read whole equals `hsusim run` (%.1f MB)"
          % (what, len(data) / 1e6))
    c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
    c.request("GET", path, headers={"Accept-Encoding": "gzip"})
    r = c.getresponse()
    gz = r.read()
    c.close()
    check(r.status == 200 and r.getheader("Content-Encoding") == "gzip" and gzip.decompress(gz) == expect,
          "%s with gzip: %.1f MB, inflating to the same document" % (what, len(gz) / 1e6))


def results():
    s = srvlib.Server("results", "--workers", "1", "--threads", "4", "--connection-limit", "200")
    st, d = s.submit("hsu-sine", BIG)
    jid = d["jobID"]
    d = s.wait(jid)
    check(d["status"] == "successful", "the 31 MB job ran (%s)" % d["status"])
    job = json.dumps({"process": "hsu-sine", "inputs": BIG}).encode()
    expect = subprocess.run([srvlib.HSUSIM, "run", "-"], stdout=subprocess.PIPE,
                            input=job).stdout.rstrip(b"\n")
    full_reads(s, "/jobs/%s/results" % jid, expect, "the result")
    del expect
    before, peak, socks = slow_readers(s, "/jobs/%s/results" % jid, "JSON")
    after = readers_gone(s, socks, "JSON")
    # bound: a few copies of the stored 11.6 MB (the shared one, and the loads of the first
    # readers arriving together on the HTTP threads) plus well under 1 MB per reader
    check(peak - before < 100 * 1024, "40 slow readers of the 31 MB result: RSS +%.1f MB (bound "
          "100 MB; the old server: +1.3 GB)" % ((peak - before) / 1024))
    # what stays is allocator memory of the HTTP threads, not a result copy: the shared copy is
    # freed (and malloc_trim run) when the last reader goes; +3 to +70 MB seen in 5 runs
    check(after - before < 100 * 1024, "after they are gone: RSS +%.1f MB (bound 100 MB; the old "
          "server: +1.07 GB)" % ((after - before) / 1024))
    # CSV (29 MB): rendered once per (job, ETag) and shared as gzip like the stored result, so
    # the full reads made while the slow readers hold the copy render nothing again
    before, peak, socks = slow_readers(s, "/jobs/%s/results?format=csv" % jid, "CSV")
    csv = subprocess.run([srvlib.HSUSIM, "run", "--csv", "-"], stdout=subprocess.PIPE,
                         input=job).stdout
    full_reads(s, "/jobs/%s/results?format=csv" % jid, csv, "the CSV")
    del csv
    after = readers_gone(s, socks, "CSV")
    # bound: the one rendering (the document's text and tree, the table and its gzip: freed
    # and trimmed once shared) plus well under 1 MB per reader
    check(peak - before < 300 * 1024, "40 slow readers of the result as CSV: RSS +%.1f MB (bound "
          "300 MB; the old server, a table per connection: %s)" % ((peak - before) / 1024, CSV_OLD))
    check(after - before < 100 * 1024, "after they are gone: RSS +%.1f MB (bound 100 MB)"
          % ((after - before) / 1024))
    st, _ = s.js("GET", "/healthz")
    check(st == 200, "server alive")
    check(s.stop() == 0, "exit 0 on SIGTERM")


import it_hostile_http  # noqa: E402  (bodies: same argv)

PARTS = {"bodies": it_hostile_http.bodies, "wal": wal, "results": results}

if __name__ == "__main__":
    srvlib.run_parts(PARTS, list(PARTS))
