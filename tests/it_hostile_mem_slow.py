#!/usr/bin/python3
"""it_hostile_mem_slow.py - hsusimd's memory and store stay bounded under load (issue 10).

Usage: it_hostile_mem_slow.py BIN_DIR SOURCE_DIR WORK_DIR [PART ...]   (default: every part)

Sizes measured here (RSS, the WAL file) mean nothing under AddressSanitizer (its quarantine keeps
freed memory, its speed changes the load), hence `_slow`: the release pass runs it, the
sanitizer pass skips it (tests/CMakeLists.txt). `bodies` is it_hostile_http.py's part (its doc).

wal     12 to 30 s of saturation (on until the database grew by twice the bound) (4 clients submitting hsu-sine jobs whose results carry 10,000
        samples of series, as fast as the server answers, 2 workers, queue capacity 20):
        the WAL file never passes 48 MiB (STORE_WAL_BOUND 16 MiB plus what 0.25 s of writes
        adds before the next check, with margin), it is reset several times during the run,
        and once idle it shrinks to at most 1 MiB within 5 s. The old store grew it linearly
        (105 MB after 5 s, 664 MB after 30 s in the break-test; 75.7 MB after 12 s of uploads,
        93 MB still when idle) and never shrank it. 12 s (up to 30 s on a loaded machine) and not always 30 s: the old store passes the
        bound's 48 MiB within 8 s of this load, and the new one resets the WAL each time it passes the bound,
        so 12 s hold several reset cycles; growth over the run is checked too (the last third of
        the samples never above the first third's maximum plus the bound).
results 40 clients ask for a 31 MB result (hsu-sine, 198,001 samples of series; 11.6 MB
        stored as gzip) without Accept-Encoding and never read the reply: RSS (VmRSS of
        /proc/PID/status, sampled) rises by less than 100 MB over its level before (the old
        server inflated the whole result per connection: 1.38 GB for 40 readers, 1.07 GB still
        resident afterwards), and by less than 100 MB once they are gone; a full read of the
        same result, with and without gzip, is byte for byte `hsusim run`'s document.
"""
import gzip
import http.client
import socket
import subprocess
import json
import os
import re
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import it_srv_crash as srvlib  # noqa: E402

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


def series_inputs(i):
    # a small request whose result carries its series (10,000 samples of 8 arrays: about 1.6 MB
    # of JSON, 0.6 MB stored): each job writes most of a megabyte of WAL
    return {"excitation": {"type": "sine", "amplitude": 0.04 + 0.001 * (i % 20), "frequency": 2.0,
                           "cycles": 20, "settle_cycles": 0}, "samples_per_cycle": 500,
            "series": True}


def wal():
    s = srvlib.Server("wal", "--workers", "2", "--queue-capacity", "20")
    stop = threading.Event()
    counts = {"201": 0, "503": 0, "other": 0}
    lock = threading.Lock()

    def client(k):
        c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
        i = k
        while not stop.is_set():
            body = bodies[i % len(bodies)]
            try:
                c.request("POST", "/processes/hsu-sine/execution", body=body,
                          headers={"Content-Type": "application/json",
                                   "Prefer": "respond-async"})
                r = c.getresponse()
                r.read()
                key = str(r.status) if r.status in (201, 503) else "other"
            except (OSError, http.client.HTTPException):
                c.close()
                c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
                key = "other"
            with lock:
                counts[key] += 1
            i += 4
            if key == "503":
                time.sleep(0.005)

    bodies = [json.dumps({"inputs": series_inputs(i)}).encode() for i in range(20)]
    threads = [threading.Thread(target=client, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    samples = []
    t0 = time.time()
    # at least 12 s, and on until the database grew by twice the bound (a loaded machine runs
    # fewer jobs), 30 s at most
    while time.time() - t0 < 30 and (time.time() - t0 < 12 or os.path.getsize(s.db) < 2 * WAL_BOUND):
        samples.append(wal_size(s))
        time.sleep(0.2)
    secs = time.time() - t0
    stop.set()
    for t in threads:
        t.join(30)
    peak = max(samples)
    drops = sum(1 for a, b in zip(samples, samples[1:]) if b < a)
    print("     %d jobs accepted, %d refused 503 (queue full), %d other; WAL samples: max "
          "%.1f MB, %d resets seen; DB %.1f MB" % (counts["201"], counts["503"], counts["other"],
                                                   peak / MiB, drops, os.path.getsize(s.db) / MiB))
    dbsize = os.path.getsize(s.db)
    check(dbsize > WAL_BOUND, "the load wrote more than the WAL bound: the database grew to %.1f MB "
          "(%d jobs)" % (dbsize / MiB, counts["201"]))
    bound = 3 * WAL_BOUND
    check(peak < bound, "WAL below %d MiB throughout %.0f s of saturation (max %.1f MB)" %
          (bound // MiB, secs, peak / MiB))
    check(drops >= 3, "the WAL was reset during the load (%d drops seen)" % drops)
    third = len(samples) // 3
    check(max(samples[-third:]) <= max(samples[:third]) + WAL_BOUND,
          "no growth over the run: last third max %.1f MB, first third max %.1f MB" %
          (max(samples[-third:]) / MiB, max(samples[:third]) / MiB))
    # idle: the backlog runs out, then the WAL shrinks
    end = time.time() + 60
    while time.time() < end:
        st, doc = s.js("GET", "/jobs?status=accepted&limit=1")
        st2, doc2 = s.js("GET", "/jobs?status=running&limit=1")
        if not doc["jobs"] and not doc2["jobs"]:
            break
        time.sleep(0.2)
    idle_at = time.time()
    before = wal_size(s)
    while time.time() - idle_at < 5 and wal_size(s) > MiB:
        time.sleep(0.1)
    after = wal_size(s)
    check(after <= MiB, "idle: the WAL shrinks from %.1f MB to %.2f MB within %.1f s" %
          (before / MiB, after / MiB, time.time() - idle_at))
    st, doc = s.js("GET", "/jobs?status=successful&limit=1")
    check(st == 200 and doc["jobs"], "jobs still readable after the resets")
    check(s.stop() == 0, "exit 0 on SIGTERM")


def rss_kb(pid, field="VmRSS"):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


BIG = {"excitation": {"type": "sine", "amplitude": 0.05, "frequency": 2.0, "cycles": 99,
                      "settle_cycles": 0}, "samples_per_cycle": 2000, "series": True}


def results():
    s = srvlib.Server("results", "--workers", "1", "--threads", "4", "--connection-limit", "200")
    st, d = s.submit("hsu-sine", BIG)
    jid = d["jobID"]
    d = s.wait(jid)
    check(d["status"] == "successful", "the 31 MB job ran (%s)" % d["status"])
    expect = subprocess.run([srvlib.HSUSIM, "run", "-"], stdout=subprocess.PIPE,
                            input=json.dumps({"process": "hsu-sine", "inputs": BIG}).encode()).stdout.rstrip(b"\n")
    st, data = s.req("GET", "/jobs/%s/results" % jid)
    check(st == 200 and data == expect, "the result read whole equals `hsusim run` (%.1f MB)"
          % (len(data) / 1e6))
    c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
    c.request("GET", "/jobs/%s/results" % jid, headers={"Accept-Encoding": "gzip"})
    r = c.getresponse()
    gz = r.read()
    c.close()
    check(r.status == 200 and r.getheader("Content-Encoding") == "gzip" and gzip.decompress(gz) == expect,
          "with gzip: the stored bytes (%.1f MB), inflating to the same document" % (len(gz) / 1e6))
    del data, gz
    time.sleep(1)
    before = rss_kb(s.proc.pid)
    socks = []
    for _ in range(40):
        k = socket.create_connection(("127.0.0.1", s.port))
        k.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        k.sendall(("GET /jobs/%s/results HTTP/1.1\r\nHost: x\r\n\r\n" % jid).encode())
        socks.append(k)
    peak = before
    t0 = time.time()
    while time.time() - t0 < 4:
        peak = max(peak, rss_kb(s.proc.pid))
        time.sleep(0.05)
    first = socks[0].recv(200)
    check(first.startswith(b"HTTP/1.1 200"), "the slow readers are being answered 200")
    for k in socks:
        k.close()
    time.sleep(1.5)
    after = rss_kb(s.proc.pid)
    print("     RSS before %.1f MB, peak with 40 slow readers %.1f MB, after %.1f MB"
          % (before / 1024, peak / 1024, after / 1024))
    # bound: a few copies of the stored 11.6 MB (the shared one, and the loads of the first
    # readers arriving together on the HTTP threads) plus well under 1 MB per reader
    check(peak - before < 100 * 1024, "40 slow readers of the 31 MB result: RSS +%.1f MB (bound "
          "100 MB; the old server: +1.3 GB)" % ((peak - before) / 1024))
    # what stays is allocator memory of the HTTP threads, not a result copy: the shared copy is
    # freed (and malloc_trim run) when the last reader goes; +3 to +70 MB seen in 5 runs
    check(after - before < 100 * 1024, "after they are gone: RSS +%.1f MB (bound 100 MB; the old "
          "server: +1.07 GB)" % ((after - before) / 1024))
    st, _ = s.js("GET", "/healthz")
    check(st == 200, "server alive")
    check(s.stop() == 0, "exit 0 on SIGTERM")


import it_hostile_http  # noqa: E402  (bodies: same argv)

PARTS = {"bodies": it_hostile_http.bodies, "wal": wal, "results": results}

if __name__ == "__main__":
    t0 = time.time()
    for name in sys.argv[4:] or list(PARTS):
        print("--", name)
        t = time.time()
        PARTS[name]()
        print("   %s: %.1f s" % (name, time.time() - t))
    print("%d failures, %.1f s" % (len(srvlib.failures), time.time() - t0))
    sys.exit(1 if srvlib.failures else 0)
