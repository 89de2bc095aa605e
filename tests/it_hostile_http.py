#!/usr/bin/python3
"""it_hostile_http.py - hsusimd against hostile requests and resource exhaustion (issue 10).

Usage: it_hostile_http.py BIN_DIR SOURCE_DIR WORK_DIR [PART ...]   (default: paths, drain,
       retention)

paths   Invalid UTF-8 in a path (/jobs/%FF, /processes/%FF, /parameter-sets/%FF, a character
        cut in half) is 404 with a problem document (was 500), an id of long multibyte text is
        404 too, and every request's access-log line carries rid, method, path (escaped %XX
        outside printable ASCII) and status. An absolute-form target (GET http://host/healthz)
        is served as its path.
drain   SIGTERM while a multi-megabyte body is being read or parsed, synchronous and
        asynchronous submissions, 10 rounds each: the daemon exits 0 every time (it aborted in
        MHD_stop_daemon with a connection suspended after the drain), each client gets an
        answer or a closed connection, and a job acknowledged 201/200 is stored (found after a
        restart).
retention
        --retention 6: finished jobs are kept 1 s after they finished and removed within
        6 s + one 5 s sweep, results included, each removal logged with the job and the
        reason; --max-results-bytes: with results of known sizes, the oldest finished jobs go
        first and what stays fits in the budget (sum of stored result bytes from the database);
        inputs are stored compactly (gzip): an upload of 20,000 random points is stored in
        fewer bytes than its request body (0.48x; as text the resolved inputs take about the
        body's size here, 2.3x in the break-test whose body had shorter numbers), and
        GET /jobs/{id}/inputs gives back exactly `hsusim resolve`'s document, for it and for
        every example job.
bodies  (run by it_hostile_mem_slow.py: RSS is meaningless under the sanitizers)
        With a token configured, 60 connections announcing 8 MiB bodies without the token
        each get 401 before the body is read: peak RSS (VmHWM of /proc/PID/status) stays below
        a bound far under the 480 MB they announce; with the token, 40 connections holding 6 MiB
        bodies open are bounded by --max-buffered (the ones past it 503 `busy` with
        Retry-After), peak RSS below --max-buffered plus a margin; afterwards a normal job runs.
        Also: a wrong Content-Type is 415 before the body, a body on a route without one is
        not kept.
"""
import http.client
import json
import os
import random
import re
import signal
import socket
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
import it_srv_crash  # noqa: E402  (variant: the crash test's small jobs)

WORK = srvlib.WORK
check = srvlib.check
MiB = 1024 * 1024


def raw(port, data, timeout=10, read=True):
    """Sends bytes on a fresh socket; returns (status, headers+body text) or (0, error)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    try:
        s.sendall(data)
        if not read:
            return s
        out = b""
        while True:
            b = s.recv(65536)
            if not b:
                break
            out += b
    except OSError as e:
        return 0, str(e)
    finally:
        if read:
            s.close()
    m = re.match(rb"HTTP/1\.[01] (\d{3})", out)
    return (int(m.group(1)) if m else 0), out.decode("utf-8", "replace")


def body_json(text):
    i = text.find("\r\n\r\n")
    try:
        return json.loads(text[i + 4:])
    except ValueError:
        return None


def rss_kb(pid, field="VmHWM"):
    return srvlib.proc_kb(pid, field)


def log_lines(s):
    s.errf.flush()
    with open(os.path.join(s.dir, "stderr.log"), encoding="utf-8", errors="replace") as f:
        out = []
        for line in f:
            try:
                out.append(json.loads(line))
            except ValueError:
                out.append({"unparsed": line})
        return out


# ---- paths

def paths():
    s = srvlib.Server("paths", "--log-level", "info")
    cases = [("/jobs/%FF", b"/jobs/%FF"), ("/processes/%FF", b"/processes/%FF"),
             ("/parameter-sets/%FF", b"/parameter-sets/%FF"), ("/jobs/%FF/results", None),
             ("/jobs/a%C3", b"/jobs/a%C3"), ("/processes/%E2%82", None),
             ("/jobs/" + "%C3%A9" * 70, None), ("/processes/" + "%E2%82%AC" * 50, None),
             ("/%FF", None)]
    for target, _ in cases:
        st, text = raw(s.port, ("GET %s HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
                                % target).encode())
        doc = body_json(text)
        check(st == 404 and doc and doc.get("status") == 404 and "type" in doc
              and "application/problem+json" in text.split("\r\n\r\n")[0],
              "GET %s -> 404 problem document (%d)" % (target[:40], st))
    for method, target in [("DELETE", "/jobs/%FF"), ("POST", "/processes/%FF/execution")]:
        st, text = raw(s.port, ("%s %s HTTP/1.1\r\nHost: x\r\nConnection: close\r\n"
                                "Content-Length: 0\r\n\r\n" % (method, target)).encode())
        check(st == 404 and body_json(text), "%s %s -> 404 problem document (%d)" %
              (method, target, st))
    st, text = raw(s.port, b"GET http://example.org/healthz HTTP/1.1\r\nHost: example.org\r\n"
                           b"Connection: close\r\n\r\n")
    check(st == 200 and (body_json(text) or {}).get("status") == "ok",
          "absolute-form GET http://example.org/healthz -> 200 (%d)" % st)
    st, text = raw(s.port, b"GET http://example.org/processes HTTP/1.1\r\nHost: x\r\n"
                           b"Connection: close\r\n\r\n")
    check(st == 200 and "processes" in (body_json(text) or {}),
          "absolute-form GET http://example.org/processes -> 200 (%d)" % st)
    time.sleep(0.3)
    lines = [l for l in log_lines(s) if l.get("msg") == "request"]
    n_req = len(cases) + 4
    check(len(lines) == n_req, "one access-log line per request (%d of %d)" % (len(lines), n_req))
    complete = [l for l in lines if l.get("rid") and l.get("method") and l.get("path", "").startswith("/")
                and isinstance(l.get("status"), int) and l["status"] > 0]
    check(len(complete) == len(lines), "every access-log line has rid, method, path and status "
          "(%d of %d)" % (len(complete), len(lines)))
    paths_logged = {l.get("path") for l in lines}
    for target, want in cases:
        if want:
            check(want.decode() in paths_logged, "log path of %s is escaped: %s" % (target, want.decode()))
    check("/healthz" in paths_logged, "the absolute-form request is logged with its path")
    check(all(p.isascii() for p in paths_logged if p), "logged paths are ASCII (escaped)")
    check(s.stop() == 0, "exit 0 on SIGTERM")


# ---- drain

def fit_body(points):
    z = [0.05 * ((i * 7919) % 1000) / 1000.0 for i in range(points)]
    f = [1000.0 * v + 3.0 * v * v for v in z]
    return json.dumps({"inputs": {"data": {"z": z, "force": f}, "degree": 3}}).encode()


def drain():
    body = fit_body(160000)  # about 5 MB
    print("     body %.1f MB" % (len(body) / 1e6))
    rounds_ok = 0
    acked = []
    answers = {}
    s = srvlib.Server("drain", "--max-body", "16M", "--grace", "1", "--workers", "1")
    for rnd in range(20):
        sync = rnd % 2 == 0
        result = {}

        def client():
            try:
                c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
                h = {"Content-Type": "application/json"}
                if not sync:
                    h["Prefer"] = "respond-async"
                c.request("POST", "/processes/hsu-fit/execution", body=body, headers=h)
                r = c.getresponse()
                data = r.read()
                result["status"] = r.status
                if r.status in (200, 201):
                    result["id"] = r.getheader("Location", "").rsplit("/", 1)[-1]
                elif data:
                    result["type"] = json.loads(data).get("type", "")
            except (OSError, http.client.HTTPException, ValueError) as e:
                result["status"] = "closed (%s)" % type(e).__name__

        t = threading.Thread(target=client)
        t.start()
        # spread over the submission's life (about 1.7 s async, 3.5 s sync on the 2-core test
        # machine: sending, reading, parsing, resolving, storing 5 MB, then the run)
        span = 3.2 if sync else 1.9
        time.sleep(span * (rnd // 2 + random.random()) / 10)
        s.proc.send_signal(signal.SIGTERM)
        try:
            rc = s.proc.wait(60)
        except subprocess.TimeoutExpired:
            s.proc.kill()
            rc = s.proc.wait()
        s.errf.close()
        t.join(60)
        st = result.get("status")
        key = str(st) + ("" if st != 503 else " " + result.get("type", "").rsplit(":", 1)[-1])
        answers[key] = answers.get(key, 0) + 1
        if rc == 0:
            rounds_ok += 1
        else:
            print("     round %d (%s): exit %s, client %s" % (rnd, "sync" if sync else "async", rc, st))
        if result.get("id"):
            acked.append(result["id"])
        s.start()
    check(rounds_ok == 20, "SIGTERM during a %.1f MB submission: exit 0 in %d of 20 rounds "
          "(10 synchronous, 10 asynchronous)" % (len(body) / 1e6, rounds_ok))
    print("     client answers: %s" % answers)
    check(all(k in ("200", "201", "503 shutting-down") for k in answers),
          "every client is answered: 200/201 (acknowledged) or 503 shutting-down")
    found = sum(1 for j in acked if s.js("GET", "/jobs/" + j)[0] == 200)
    check(found == len(acked), "every acknowledged job (%d) is stored after the restarts (%d)"
          % (len(acked), found))
    check(s.stop() == 0, "exit 0 on the last SIGTERM")


# ---- bodies

def hold(port, headers, nbytes, chunk=256 * 1024):
    """Opens a connection, sends headers and nbytes of body, keeps it open; returns the socket
    and whatever the server answered meanwhile."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(headers)
    sent = 0
    block = b" " * chunk
    try:
        s.settimeout(5)
        while sent < nbytes:
            s.sendall(block[:min(chunk, nbytes - sent)])
            sent += min(chunk, nbytes - sent)
    except OSError:
        pass
    return s


def hold_expect(port, headers, nbytes):
    """Like hold, for headers with Expect: 100-continue: the body is sent only after the server's
    "100 Continue". Returns (socket, final status or 0 while the body is being held)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(headers)
    head = b""
    s.settimeout(5)
    try:
        while b"\r\n\r\n" not in head:
            b = s.recv(4096)
            if not b:
                break
            head += b
    except OSError:
        pass
    m = re.match(rb"HTTP/1\.[01] (\d{3})", head)
    st = int(m.group(1)) if m else 0
    if st != 100:
        return s, st
    block = b" " * (256 * 1024)
    sent = 0
    try:
        while sent < nbytes:
            s.sendall(block[:min(len(block), nbytes - sent)])
            sent += min(len(block), nbytes - sent)
    except OSError:
        pass
    return s, 0


def answer(sock, timeout=5):
    sock.settimeout(timeout)
    out = b""
    try:
        while True:
            b = sock.recv(65536)
            if not b:
                break
            out += b
            if b"\r\n\r\n" in out:
                head, _, rest = out.partition(b"\r\n\r\n")
                m = re.search(rb"Content-Length: (\d+)", head, re.I)
                if m and len(rest) >= int(m.group(1)):
                    break
    except OSError:
        pass
    m = re.match(rb"HTTP/1\.[01] (\d{3})", out)
    return int(m.group(1)) if m else 0, out.decode("utf-8", "replace")


def bodies():
    token = "hostile-body-token-3b9"
    tf = os.path.join(WORK, "bodies.tokens")
    os.makedirs(WORK, exist_ok=True)
    with open(tf, "w") as f:
        f.write(token + "\n")
    max_buffered = 48 * MiB
    s = srvlib.Server("bodies", "--token-file", tf, "--max-buffered", str(max_buffered),
                      "--connection-limit", "200", "--threads", "2")
    base = rss_kb(s.proc.pid, "VmRSS")
    hdr = ("POST /processes/hsu-sine/execution HTTP/1.1\r\nHost: x\r\nContent-Type: "
           "application/json\r\nContent-Length: %d\r\n\r\n" % (8 * MiB)).encode()
    # 30 clients send the whole body (dropped unread, 401 at its end), 30 wait for
    # "100 Continue" (401 at once, nothing sent); all at the same time
    socks = [hold(s.port, hdr, 8 * MiB) for _ in range(30)]
    ehdr = hdr.replace(b"Host: x\r\n", b"Host: x\r\nExpect: 100-continue\r\n")
    socks += [hold(s.port, ehdr, 0) for _ in range(30)]
    codes = [answer(k, 5)[0] for k in socks]
    for k in socks:
        k.close()
    peak = rss_kb(s.proc.pid)
    check(codes.count(401) == 60, "60 unauthenticated 8 MiB bodies (30 sent whole, 30 waiting for "
          "100 Continue): 401 each (%s)" % sorted(set(codes)))
    bound1 = base + 40 * 1024
    check(peak < bound1, "peak RSS %.1f MB with 60 x 8 MiB announced (bound: start %.1f MB + 40 MB)"
          % (peak / 1024, base / 1024))
    print("     RSS at start %.1f MB, peak after unauthenticated bodies %.1f MB" %
          (base / 1024, peak / 1024))

    # wrong content type: 415 from the headers
    k = hold(s.port, ehdr.replace(b"application/json", b"text/plain").replace(
        b"Host: x\r\n", b"Host: x\r\nAuthorization: Bearer " + token.encode() + b"\r\n"), 0)
    st, _ = answer(k)
    k.close()
    check(st == 415, "text/plain body with the token: 415 before the body is sent (%d)" % st)

    # authenticated bodies held open: bounded by --max-buffered
    ahdr = hdr.replace(b"Host: x\r\n", b"Host: x\r\nAuthorization: Bearer " + token.encode() +
                       b"\r\n").replace(b"Content-Length: %d" % (8 * MiB),
                                        b"Content-Length: %d" % (6 * MiB))
    ahdr = ahdr.replace(b"Host: x\r\n", b"Host: x\r\nExpect: 100-continue\r\n")
    held = [hold_expect(s.port, ahdr, 5 * MiB) for _ in range(40)]
    time.sleep(0.5)
    peak2 = rss_kb(s.proc.pid)
    codes = [st for _, st in held]
    for k, _ in held:
        k.close()
    held = codes.count(0)  # still reading: no answer yet
    busy = codes.count(503)
    per = 6 * MiB + 1
    check(held == max_buffered // per and busy == 40 - held,
          "40 authenticated 6 MiB bodies with --max-buffered 48 MiB: %d buffered, %d answered "
          "503 busy (others: %s)" % (held, busy, sorted(set(codes) - {0, 503})))
    bound2 = base + (max_buffered + 40 * MiB) // 1024
    check(peak2 < bound2, "peak RSS %.1f MB below --max-buffered + 40 MB over the start (%.1f MB)"
          % (peak2 / 1024, bound2 / 1024))
    print("     peak RSS with authenticated bodies %.1f MB" % (peak2 / 1024))
    time.sleep(0.2)
    st, d = s.js("POST", "/processes/ride-modes/execution", {"inputs": {}},
                 {"Authorization": "Bearer " + token})
    check(st == 200, "a normal synchronous job runs afterwards (%d)" % st)
    # the budget is back: the 503 were not leaked reservations
    held = [hold_expect(s.port, ahdr, 5 * MiB) for _ in range(max_buffered // per)]
    codes = [st for _, st in held]
    for k, _ in held:
        k.close()
    check(codes.count(0) == len(held), "the whole budget is free again (%d of %d buffered)"
          % (codes.count(0), len(held)))
    # a body on a route that takes none is not kept
    k = hold(s.port, b"GET /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: %d\r\n\r\n" % (6 * MiB),
             6 * MiB)
    st, _ = answer(k)
    k.close()
    check(st == 200, "GET /healthz with a 6 MiB body: 200, body dropped (%d)" % st)
    check(s.stop() == 0, "exit 0 on SIGTERM")


# ---- retention and compact inputs

def removed_lines(s):
    return [l for l in log_lines(s) if l.get("msg") == "job removed"]


def retention():
    import sqlite3
    # 6 s: the late job below is submitted and run well inside it even under the sanitizers on
    # a loaded machine (with 3 s, submitting and running it took over 2 s at load 20 and the
    # first jobs were already gone).
    s = srvlib.Server("retention", "--retention", "6", "--log-level", "info", "--workers", "1")
    first = [s.submit("hsu-sine", it_srv_crash.variant(i))[1]["jobID"] for i in range(4)]
    for j in first:
        s.wait(j)
    t_done = time.time()
    time.sleep(1.0)
    late = s.submit("hsu-sine", it_srv_crash.variant(9))[1]["jobID"]
    s.wait(late)
    check(all(s.js("GET", "/jobs/" + j)[0] == 200 for j in first),
          "finished jobs are kept before --retention passes")
    end = t_done + 6 + 5 + 5  # retention, sweep period, slack
    while time.time() < end and any(s.js("GET", "/jobs/" + j)[0] == 200 for j in first):
        time.sleep(0.2)
    gone = [j for j in first if s.js("GET", "/jobs/" + j)[0] == 404]
    check(len(gone) == 4, "after --retention 6 the 4 finished jobs are gone (%d), %.1f s after "
          "they finished" % (len(gone), time.time() - t_done))
    st, _ = s.js("GET", "/jobs/%s/results" % first[0])
    check(st == 404, "their results are gone too (%d)" % st)
    logged = {l.get("job"): l.get("reason") for l in removed_lines(s)}
    check(all(logged.get(j) == "age" for j in first), "each removal is logged with job and reason age")
    check(s.stop() == 0, "exit 0 on SIGTERM")

    # by size: results of known sizes, oldest first
    s = srvlib.Server("retention-size", "--log-level", "info", "--workers", "1")
    ids = []
    for i in range(8):
        jid = s.submit("hsu-sine", it_srv_crash.variant(i))[1]["jobID"]
        s.wait(jid)
        ids.append(jid)
        time.sleep(0.01)
    db = sqlite3.connect(s.db)
    sizes = {r[0]: r[1] + r[2] for r in db.execute(
        "SELECT id, coalesce(length(result), 0), coalesce(length(error), 0) FROM jobs")}
    db.close()
    budget = sum(sizes[j] for j in ids[-3:]) + 1  # room for the newest three
    check(s.stop() == 0, "exit 0 on SIGTERM")
    s.args += ["--max-results-bytes", str(budget)]
    s.start()
    end = time.time() + 15
    while time.time() < end and s.js("GET", "/jobs/" + ids[4])[0] == 200:
        time.sleep(0.2)
    kept = [j for j in ids if s.js("GET", "/jobs/" + j)[0] == 200]
    check(kept == ids[-3:], "--max-results-bytes %d: the newest 3 of 8 jobs are kept, the oldest "
          "5 removed (%d kept)" % (budget, len(kept)))
    db = sqlite3.connect(s.db)
    total = db.execute("SELECT sum(coalesce(length(result), 0) + coalesce(length(error), 0)) "
                       "FROM jobs").fetchone()[0] or 0
    db.close()
    check(total <= budget, "stored result bytes %d within the budget %d" % (total, budget))
    logged = {l.get("job"): l.get("reason") for l in removed_lines(s)}
    check(all(logged.get(j) == "size" for j in ids[:5]), "each removal is logged with reason size")
    check(s.stop() == 0, "exit 0 on SIGTERM")

    # compact inputs
    s = srvlib.Server("inputs", "--workers", "1")
    rnd = random.Random(10)
    z = [rnd.uniform(-0.05, 0.05) for _ in range(20000)]
    up = {"data": {"z": z, "force": [rnd.uniform(-2e4, 2e4) for _ in z]}, "degree": 3}
    body = json.dumps({"inputs": up})
    jobs = [("upload", "hsu-fit", up)]
    jobs += [(f, d["process"], d["inputs"]) for f, d in srvlib.examples() if "process" in d]
    same = 0
    for name, proc, inputs in jobs:
        st, d = s.submit(proc, inputs)
        jid = d["jobID"]
        want = subprocess.run([srvlib.HSUSIM, "resolve", "-"], stdout=subprocess.PIPE,
                              input=json.dumps({"process": proc, "inputs": inputs}).encode()).stdout
        st, got = s.js("GET", "/jobs/%s/inputs" % jid)
        ok = st == 200 and json.loads(want) == got.get("inputs")
        same += ok
        if not ok:
            print("     %s: inputs differ" % name)
        if name == "upload":
            db = sqlite3.connect(s.db)
            stored = db.execute("SELECT length(inputs) FROM jobs WHERE id = ?", (jid,)).fetchone()[0]
            db.close()
            check(stored < len(body), "an upload of 20,000 random points: stored inputs %d bytes, "
                  "body %d bytes (%.2fx; as text %.2fx)" % (stored, len(body), stored / len(body),
                                                            len(want) / len(body)))
    check(same == len(jobs), "GET /jobs/{id}/inputs is `hsusim resolve`'s document for the "
          "upload and every example (%d of %d)" % (same, len(jobs)))
    check(s.stop() == 0, "exit 0 on SIGTERM")


PARTS = {"paths": paths, "drain": drain, "bodies": bodies, "retention": retention}

if __name__ == "__main__":
    srvlib.run_parts(PARTS, ["paths", "drain", "retention"])
