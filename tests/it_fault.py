#!/usr/bin/python3
"""it_fault.py - faults cost nothing that was acknowledged (issue 6, "Faults").

Usage: it_fault.py BIN_DIR SOURCE_DIR WORK_DIR

1. Crash loop: 20 rounds of (start, a client submitting jobs, `kill -9` at a random moment
   while jobs are queued and running, restart). Afterwards every acknowledged job (201) is
   `successful` exactly once (one row per id, no duplicate id, no extra job), each result byte
   for byte `hsusim run` of the same job (an independent door on the same inputs), and the
   database passes PRAGMA integrity_check.
2. Storage faults, each while the server runs or at its start:
   - nearly full filesystem: the database on a small tmpfs (mounted by this test as root,
     unmounted at the end) filled to the last byte: submissions 503 with Retry-After,
     /readyz 503, acknowledged results still readable, no crash; space freed: the service
     accepts and finishes jobs again by itself;
   - another process holding the write lock for 10 s (sqlite3 BEGIN EXCLUSIVE): the same, and
     a sweep that finishes while the lock is held ends successful once it is released;
   - a corrupted file at start-up (header and a page overwritten): no crash (exit status 1
     with a message naming the database, not a signal); the good file back: every
     acknowledged job is there;
   - a read-only database file at start-up (chattr +i: root ignores mode bits): the same.
3. Worker failures: a run that fails (stroke exceeded) and runs past --job-timeout (an HSU
   sweep, a ride on hydro-gas units) end `failed` with the reason in message and error, and
   free their worker: busy workers back to 0 and the next job runs.
"""
import http.client
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (the server helpers: Server, check, failures;
#                                   every server it starts is killed at exit)

BIN, SRC, WORK = sys.argv[1], sys.argv[2], sys.argv[3]
HSUSIM = os.path.join(BIN, "hsusim")
check = srvlib.check
random.seed(6)


def variant(i):
    return {"excitation": {"type": "sine", "amplitude": 0.03 + 0.01 * (i % 5), "frequency": 1.5,
                           "cycles": 2, "settle_cycles": 1}, "samples_per_cycle": 100}


def cli(inputs, process="hsu-sine"):
    p = subprocess.run([HSUSIM, "run", "-"], input=json.dumps(
        {"process": process, "inputs": inputs}).encode(), stdout=subprocess.PIPE)
    return p.stdout.rstrip(b"\n")


def try_req(s, method, path, body=None, headers=None, timeout=10):
    """(status, headers, data) or (0, {}, b"") when the connection fails."""
    try:
        return s.exchange(method, path, body, headers, timeout)
    except (OSError, http.client.HTTPException):
        return 0, {}, b""


def submit(s, inputs, process="hsu-sine"):
    st, h, data = try_req(s, "POST", "/processes/%s/execution" % process, {"inputs": inputs},
                          {"Prefer": "respond-async"})
    doc = json.loads(data) if data else None
    return st, h, doc


def three_jobs(s):
    """Submits three jobs and waits until each has ended: their ids."""
    acked = []
    for i in range(3):
        st, _, doc = submit(s, variant(i))
        acked.append(doc["jobID"])
    for jid in acked:
        s.wait(jid)
    return acked


def integrity(db):
    c = sqlite3.connect(db)
    r = c.execute("PRAGMA integrity_check").fetchall()
    rows = c.execute("SELECT id, count(*) FROM jobs GROUP BY id HAVING count(*) > 1").fetchall()
    c.close()
    return r == [("ok",)], rows


# ---- 1. crash loop

def crash_loop(rounds=20):
    expect = {v: cli(variant(v)) for v in range(5)}
    s = srvlib.Server("fault-crashloop", "--workers", "2", "--max-attempts", "100")
    acked = {}
    for rnd in range(rounds):
        stop = threading.Event()

        def client():
            i = 0
            while not stop.is_set():
                v = random.randrange(5)
                st, _, doc = submit(s, variant(v))
                if st == 201:
                    acked[doc["jobID"]] = v
                i += 1

        t = threading.Thread(target=client)
        t.start()
        time.sleep(random.uniform(0.05, 0.6))
        s.proc.kill()  # kill -9 at a random moment, the client still submitting
        s.proc.wait()
        stop.set()
        t.join()
        s.errf.close()
        s.start()
    print("     %d jobs acknowledged over %d kill -9 rounds" % (len(acked), rounds))
    check(len(acked) > 50, "the client had jobs acknowledged in the crash loop (%d)" % len(acked))
    ok = same = 0
    for jid, v in acked.items():
        d = s.wait(jid, timeout=300)
        ok += d["status"] == "successful"
        st, data = s.req("GET", "/jobs/%s/results" % jid)
        same += st == 200 and data == expect[v]
    check(ok == len(acked), "every acknowledged job successful after 20 kill -9 (%d of %d)" %
          (ok, len(acked)))
    check(same == len(acked), "every result byte for byte `hsusim run` (%d of %d)" %
          (same, len(acked)))
    # Jobs stored but not acknowledged when a kill came are run too, and may still be queued
    # when the acknowledged ones are done (seen under ASan on a loaded machine): what must not
    # happen is a job that stays queued or running, so wait for the queue to drain.
    deadline = time.time() + 120
    while True:
        st, doc = s.js("GET", "/jobs?limit=1000&status=accepted")
        st2, doc2 = s.js("GET", "/jobs?limit=1000&status=running")
        if (not doc["jobs"] and not doc2["jobs"]) or time.time() > deadline:
            break
        time.sleep(0.2)
    check(not doc["jobs"] and not doc2["jobs"], "nothing left queued or running (%d, %d)" %
          (len(doc["jobs"]), len(doc2["jobs"])))
    check(s.stop() == 0, "exit 0 after the crash loop")
    good, dups = integrity(s.db)
    check(good, "PRAGMA integrity_check ok after 20 kill -9")
    check(not dups, "no job id stored twice %s" % dups)
    c = sqlite3.connect(s.db)
    ids = [r[0] for r in c.execute("SELECT id FROM jobs")]
    succ = c.execute("SELECT count(*) FROM jobs WHERE status = 'successful'").fetchone()[0]
    c.close()
    extra = set(ids) - set(acked)
    check(succ == len(ids), "every stored job successful, each once (%d rows, %d successful; "
          "%d stored but unacknowledged when the kill came)" % (len(ids), succ, len(extra)))


# ---- 2. storage faults

def ready(s):
    st, _, _ = try_req(s, "GET", "/readyz", timeout=5)
    return st


def fault_window(s, what, inputs):
    """During a fault: submissions 503 + Retry-After, /readyz 503, reads of acknowledged
    jobs fine, the process alive."""
    st, h, doc = submit(s, inputs)
    check(st == 503 and "retry-after" in h and doc and doc.get("status") == 503,
          "%s: submission -> 503 with Retry-After (%s)" % (what, st))
    check(ready(s) == 503, "%s: /readyz 503" % what)
    check(s.proc.poll() is None, "%s: no crash" % what)


def recovered(s, what, inputs, acked, timeout=20):
    end = time.time() + timeout
    st = 0
    while time.time() < end:
        if ready(s) == 200:
            st, _, doc = submit(s, inputs)
            if st == 201:
                break
        time.sleep(0.2)
    check(st == 201, "%s gone: the service accepts jobs again by itself" % what)
    if st == 201:
        acked.append(doc["jobID"])
    n = 0
    for jid in acked:
        d = s.wait(jid, timeout=60)
        n += d["status"] == "successful"
    check(n == len(acked), "%s: every acknowledged job successful (%d of %d)" %
          (what, n, len(acked)))


def big_inputs(n=4000):
    # samples excitation of n points: a submission that needs new pages in the database
    t = [i * 0.001 for i in range(n)]
    z = [0.02 * __import__("math").sin(2 * 3.141592653589793 * x) for x in t]
    return {"excitation": {"type": "samples", "t": t, "z": z}, "samples_per_cycle": 20}


def disk_full():
    if os.geteuid() != 0:
        print("     skipped: not root (cannot mount a tmpfs)")
        return
    mnt = os.path.join(WORK, "small-fs")
    os.makedirs(mnt, exist_ok=True)
    subprocess.run(["umount", mnt], stderr=subprocess.DEVNULL)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", mnt])
    if r.returncode != 0:
        check(False, "root but cannot mount a tmpfs for the full-disk fault")
        return
    try:
        s = srvlib.Server("fault-full", "--workers", "1")
        s.db = os.path.join(mnt, "jobs.db")
        s.proc.kill()
        s.proc.wait()
        s.errf.close()
        s.start()
        acked = three_jobs(s)
        # Empty the WAL first: a WAL the server's checkpoint has restarted keeps its file size,
        # and a commit that fits in its old frames needs no new space, so with a full disk the
        # submission below was accepted (201) in 3 of 5 runs and the readiness probe's one-page
        # commit succeeded. With the WAL truncated to 0 bytes every commit needs new space.
        for _ in range(50):
            db = sqlite3.connect(s.db)
            busy = db.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()[0]
            db.close()
            if busy == 0 and os.path.getsize(s.db + "-wal") == 0:
                break
            time.sleep(0.1)
        check(os.path.getsize(s.db + "-wal") == 0, "full filesystem: the WAL truncated before the "
              "disk fills (%d bytes)" % os.path.getsize(s.db + "-wal"))
        filler = os.path.join(mnt, "filler")
        with open(filler, "wb", buffering=0) as f:
            try:
                while True:
                    f.write(b"\0" * 65536)
                    f.flush()
            except OSError:
                pass
            try:
                while True:
                    f.write(b"\0" * 512)
                    f.flush()
            except OSError:
                pass
        fault_window(s, "full filesystem", big_inputs())
        st, data = s.req("GET", "/jobs/%s/results" % acked[0])
        check(st == 200 and data == cli(variant(0)), "full filesystem: an acknowledged result "
              "is still served")
        os.unlink(filler)
        recovered(s, "full filesystem", variant(1), acked)
        check(s.stop() == 0, "full filesystem: exit 0")
        good, dups = integrity(s.db)
        check(good and not dups, "full filesystem: integrity_check ok, no duplicate")
    finally:
        subprocess.run(["umount", "-l", mnt])


def lock_holder():
    s = srvlib.Server("fault-lock", "--workers", "1")
    acked = []
    st, _, doc = submit(s, variant(0))
    acked.append(doc["jobID"])
    s.wait(acked[0])
    # a job running when the lock is taken, which finishes while it is held
    st, _, doc = submit(s, {}, "hsu-sweep")
    running = doc["jobID"]
    s.wait(running, states=("running", "successful"))
    held = threading.Event()
    release = threading.Event()

    def hold():
        # timeout 10 s: the server writes while the sweep runs (progress, each finished case
        # in job_cases), so the lock is taken between two of its writes, not at one instant
        c = sqlite3.connect(s.db, timeout=10, isolation_level=None)
        c.execute("BEGIN EXCLUSIVE")
        held.set()
        release.wait(10)
        c.execute("ROLLBACK")
        c.close()

    t0 = time.time()
    t = threading.Thread(target=hold)
    t.start()
    check(held.wait(15), "the test took the write lock")
    fault_window(s, "write lock held by another process", variant(2))
    st, data = s.req("GET", "/jobs/%s/results" % acked[0])
    check(st == 200, "write lock held: an acknowledged result is still served")
    t.join()
    print("     lock held %.1f s" % (time.time() - t0))
    recovered(s, "write lock", variant(3), acked)
    d = s.wait(running, timeout=30)
    check(d["status"] == "successful",
          "write lock: the job that finished while the lock was held ends successful (%s)" %
          d["status"])
    check(s.stop() == 0, "write lock: exit 0")


def start_fault(name, spoil, restore):
    s = srvlib.Server("fault-" + name, "--workers", "1")
    acked = three_jobs(s)
    check(s.stop() == 0, "%s: first run exits 0" % name)
    good = s.db + ".good"
    shutil.copy(s.db, good)
    spoil(s.db)
    errf = open(os.path.join(s.dir, "stderr-fault.log"), "wb")
    p = subprocess.Popen([os.path.join(BIN, "hsusimd"), "--listen", "127.0.0.1:0", "--db", s.db,
                          "--log-level", "warn"], stdout=subprocess.PIPE, stderr=errf)
    try:
        line = p.stdout.readline().decode()
        if "listening" in line:  # started degraded: must say not ready
            port = int(line.rsplit(":", 1)[1])
            s.port = port
            st = ready(s)
            check(st == 503, "%s at start-up: started, /readyz 503 (%s)" % (name, st))
            p.send_signal(signal.SIGTERM)
        rc = p.wait(30)
    except subprocess.TimeoutExpired:
        p.kill()
        rc = p.wait()
    errf.close()
    with open(errf.name, "rb") as f:
        msg = f.read().decode(errors="replace")
    check(rc >= 0, "%s at start-up: no crash (exit status %d, not a signal)" % (name, rc))
    check(rc != 0 and (s.db in msg or "database" in msg),
          "%s at start-up: refused with a message naming the database (%s)" %
          (name, msg.strip().splitlines()[-1][:160] if msg.strip() else "no message"))
    restore(s.db, good)
    s.start()
    n = sum(s.wait(j)["status"] == "successful" for j in acked)
    check(n == len(acked), "%s gone: every acknowledged job is there (%d of %d)" %
          (name, n, len(acked)))
    check(s.stop() == 0, "%s: exit 0" % name)


def corrupt(db):
    for f in (db + "-wal", db + "-shm"):
        if os.path.exists(f):
            os.unlink(f)
    with open(db, "r+b") as f:
        f.seek(0)
        f.write(b"this is not a database!")
        f.seek(4096 + 100)
        f.write(os.urandom(2000))


def restore_copy(db, good):
    shutil.copy(good, db)


def make_readonly(db):
    subprocess.run(["chattr", "+i", db], check=True)


def undo_readonly(db, good):
    subprocess.run(["chattr", "-i", db], check=True)


# ---- 3. worker failures

def worker_failures():
    # 3 s: the stroke-exceeded run (0.03 s of CPU in the release build) and the small job
    # after the timeouts must finish inside it under TSan on a loaded machine (with 0.5 s the
    # stroke run passed its deadline at t = 0.025 s under TSan with load 19); the two long
    # jobs take 6 s (sweep) and 14 s (ride) of CPU in the release build, far past it.
    s = srvlib.Server("fault-worker", "--workers", "1", "--job-timeout", "3")
    st, _, doc = submit(s, {"excitation": {"type": "sine", "amplitude": 0.17, "frequency": 1}})
    d = s.wait(doc["jobID"])
    st, data = s.req("GET", "/jobs/%s/results" % doc["jobID"])
    prob = json.loads(data)
    check(d["status"] == "failed" and "stroke" in d["message"] and
          prob.get("error") == "stroke_exceeded" and prob.get("chamber"),
          "stroke exceeded: failed with the reason (%s)" % d["message"][:80])
    for what, process, inputs in [
            # 35 runs of 30 cycles and 200 s of ride: far past the limit in any build
            ("hsu-sweep past --job-timeout 3", "hsu-sweep", {"cycles": 30}),
            ("ride on hydro-gas units past --job-timeout 3", "ride",
             {"vehicle": {"preset": "bmp1", "suspension": {"type": "hsu"}},
              "road": {"type": "iso8608", "class": "C", "speed": 10}, "duration": 200})]:
        t0 = time.time()
        st, _, doc = submit(s, inputs, process)
        d = s.wait(doc["jobID"], timeout=120)
        took = time.time() - t0
        st, data = s.req("GET", "/jobs/%s/results" % doc["jobID"])
        prob = json.loads(data) if data else {}
        check(d["status"] == "failed" and prob.get("error") == "timeout" and d["message"],
              "%s: failed, error timeout, after %.1f s (%s)" % (what, took, d["message"][:60]))
        check(took < 10, "%s: stopped near its time limit (%.1f s)" % (what, took))
    st, _, doc = submit(s, variant(1))
    d = s.wait(doc["jobID"])
    check(d["status"] == "successful", "the worker is free again: the next job succeeds")
    st, _, data = try_req(s, "GET", "/readyz")
    doc = json.loads(data)
    check(st == 200 and doc.get("busy") == 0, "no worker left busy (%s)" % doc.get("busy"))
    check(s.stop() == 0, "worker failures: exit 0")


if __name__ == "__main__":
    t0 = time.time()
    os.makedirs(WORK, exist_ok=True)
    parts = sys.argv[4:] or ["crash", "full", "lock", "corrupt", "readonly", "worker"]
    if "worker" in parts:
        worker_failures()
    if "corrupt" in parts:
        start_fault("corrupted file", corrupt, restore_copy)
    if "readonly" in parts:
        if os.geteuid() == 0:
            start_fault("read-only file", make_readonly, undo_readonly)
        else:
            print("     read-only file: not root, chmod is the fault")
            start_fault("read-only file", lambda db: os.chmod(db, 0o444),
                        lambda db, good: os.chmod(db, 0o644))
    if "lock" in parts:
        lock_holder()
    if "full" in parts:
        disk_full()
    if "crash" in parts:
        crash_loop()
    print("%d failures, %.1f s" % (len(srvlib.failures), time.time() - t0))
    sys.exit(1 if srvlib.failures else 0)
