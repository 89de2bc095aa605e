#!/usr/bin/python3
"""client.py - submit-and-poll client of bench/load (loopback only, bounded in count and time).

Usage:
  client.py overload PORT CAPACITY   submits 3 x CAPACITY async jobs from 8 threads as fast as
                                     they go; every reply must come (no hang) and be 201 or 503
                                     with Retry-After; then polls every accepted job to its end.
  client.py seed PORT N FILE         submits N small jobs, waits for them, writes their ids to
                                     FILE (the read targets of mixed.lua).
  client.py soak PORT SECONDS        for SECONDS: submits ~20 jobs/s, polls them to the end,
                                     fetches results, dismisses every 10th while queued.
Prints one line of figures; exits 1 on a broken promise (other status, missing Retry-After,
lost job, hang).
"""
import http.client
import json
import sys
import threading
import time

MODE, PORT = sys.argv[1], int(sys.argv[2])
SMALL = {"inputs": {"excitation": {"type": "sine", "amplitude": 0.04, "frequency": 2.0,
                                   "cycles": 2, "settle_cycles": 1}, "samples_per_cycle": 200}}


def req(conn, method, path, body=None, headers=None):
    h = dict(headers or {})
    if body is not None:
        body = json.dumps(body).encode()
        h["Content-Type"] = "application/json"
    conn.request(method, path, body=body, headers=h)
    r = conn.getresponse()
    data = r.read()
    return r.status, {k.lower(): v for k, v in r.getheaders()}, data


def conn():
    return http.client.HTTPConnection("127.0.0.1", PORT, timeout=30)


def wait_all(ids, deadline):
    c = conn()
    left = set(ids)
    states = {}
    while left and time.time() < deadline:
        for jid in list(left):
            st, _, data = req(c, "GET", "/jobs/" + jid)
            d = json.loads(data)
            if d["status"] in ("successful", "failed", "dismissed"):
                states[d["status"]] = states.get(d["status"], 0) + 1
                left.discard(jid)
        time.sleep(0.05)
    return left, states


def overload(capacity):
    total = 3 * capacity
    lock = threading.Lock()
    acc, n503, other, no_retry, lat = [], [0], [], [0], []
    todo = list(range(total))

    def worker():
        c = conn()
        while True:
            with lock:
                if not todo:
                    return
                todo.pop()
            t0 = time.time()
            st, h, data = req(c, "POST", "/processes/hsu-sine/execution", SMALL,
                              {"Prefer": "respond-async"})
            with lock:
                lat.append(time.time() - t0)
                if st == 201:
                    acc.append(json.loads(data)["jobID"])
                elif st == 503:
                    n503[0] += 1
                    if "retry-after" not in h:
                        no_retry[0] += 1
                else:
                    other.append(st)

    t0 = time.time()
    ts = [threading.Thread(target=worker) for _ in range(8)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    sub = time.time() - t0
    lat.sort()
    left, states = wait_all(acc, time.time() + 300)
    drain = time.time() - t0
    print("OVERLOAD submitted=%d accepted=%d rejected_503=%d other=%d missing_retry_after=%d "
          "submit_s=%.2f p50_ms=%.2f p99_ms=%.2f max_ms=%.2f all_done_s=%.1f unfinished=%d "
          "states=%s" % (total, len(acc), n503[0], len(other), no_retry[0], sub,
                         1000 * lat[len(lat) // 2], 1000 * lat[int(len(lat) * 0.99)],
                         1000 * lat[-1], drain, len(left), json.dumps(states)))
    return 0 if (not other and not no_retry[0] and not left and n503[0] > 0 and
                 states.get("successful", 0) == len(acc)) else 1


def soak(seconds):
    end = time.time() + seconds
    c = conn()
    n = ok = dismissed = bad = 0
    pending = []
    while time.time() < end:
        t0 = time.time()
        st, h, data = req(c, "POST", "/processes/hsu-sine/execution", SMALL,
                          {"Prefer": "respond-async"})
        if st == 201:
            jid = json.loads(data)["jobID"]
            n += 1
            if n % 10 == 0:
                st2, _, _ = req(c, "DELETE", "/jobs/" + jid)
                dismissed += st2 == 200
            else:
                pending.append(jid)
        elif st != 503:
            bad += 1
        for jid in list(pending):
            st, _, data = req(c, "GET", "/jobs/" + jid)
            d = json.loads(data)
            if d["status"] == "successful":
                st, _, _ = req(c, "GET", "/jobs/%s/results" % jid, None,
                               {"Accept-Encoding": "gzip"})
                ok += st == 200
                pending.remove(jid)
            elif d["status"] in ("failed", "dismissed"):
                bad += 1
                pending.remove(jid)
        time.sleep(max(0, 0.05 - (time.time() - t0)))
    left, states = wait_all(pending, time.time() + 60)
    ok += states.get("successful", 0)
    print("SOAK submitted=%d successful=%d dismissed=%d bad=%d unfinished=%d" %
          (n, ok, dismissed, bad, len(left)))
    return 0 if not bad and not left else 1


def seed(n, path):
    c = conn()
    ids = []
    for _ in range(n):
        st, _, data = req(c, "POST", "/processes/hsu-sine/execution", SMALL,
                          {"Prefer": "respond-async"})
        if st == 201:
            ids.append(json.loads(data)["jobID"])
    left, states = wait_all(ids, time.time() + 120)
    with open(path, "w") as f:
        f.write("\n".join(ids) + "\n")
    print("SEED jobs=%d states=%s" % (len(ids), json.dumps(states)))
    return 0 if not left else 1


if __name__ == "__main__":
    if MODE == "seed":
        sys.exit(seed(int(sys.argv[3]), sys.argv[4]))
    sys.exit(overload(int(sys.argv[3])) if MODE == "overload" else soak(float(sys.argv[3])))
