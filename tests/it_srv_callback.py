#!/usr/bin/python3
"""it_srv_callback.py - callbacks (OGC API - Processes, class callback) against receivers on
loopback started here.

Usage: it_srv_callback.py BIN_DIR SOURCE_DIR WORK_DIR

Receivers are Python HTTP servers on 127.0.0.1 that record every request. Checked:
  1. successUri gets the results document, byte for byte GET /jobs/{id}/results (JSON
     compared as bytes), as application/json, once;
  2. failedUri gets the problem document of a stroke_exceeded run, byte for byte the job's
     results (application/problem+json), and the success receiver nothing for it;
  3. inProgressUri gets status documents of the running job, at most one per 10 % of progress
     (progress // 10 strictly increasing, at most 11), then the success callback;
  4. a receiver that is down for 5 s and then comes back still gets its delivery (retries with
     backoff: connection refused, then delivered on a later attempt);
  5. hsusimd killed (SIGKILL) with a delivery pending and started again on the same database
     delivers it once the receiver is up;
  6. a subscriber URL outside --callback-allow is refused with 400 naming
     /subscriber/successUri, and no job is created; a server without --callback-allow refuses
     every subscriber with 400 at /subscriber; a prefix does not admit a longer host name;
  7. a 307 redirect to a target outside the allow list is not followed (that target gets no
     request; the delivery is given up), and a receiver answering 500 past
     --callback-retry-for is given up: both counted in /metrics.
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (servers are killed at exit)
from srvlib import WORK, check, free_port, wait_for  # noqa: E402


def Receiver(port=None, start=True):
    """srvlib's receiver recording each POST's Content-Type (the checks here are on it)."""
    return srvlib.Receiver(port, start, header="Content-Type")


def delivery(s, jid, cols):
    """The columns cols of job jid's row in the server's deliveries table, or None."""
    rows = srvlib.db_rows(s.db, "SELECT %s FROM deliveries WHERE job_id = ?" % cols, (jid,))
    return rows[0] if rows else None


def submit(s, process, inputs, sub):
    return s.js("POST", "/processes/%s/execution" % process, {"inputs": inputs, "subscriber": sub},
                {"Prefer": "respond-async"})


def job_done(s, jid):
    return s.js("GET", "/jobs/" + jid)[1]["status"] in ("successful", "failed", "dismissed")


SINE, STROKE = srvlib.CB_SINE, srvlib.CB_STROKE
# a ride long enough to report progress several times: 1,200 s of road (1.3 s on an idle core)
RIDE = srvlib.cb_ride(1200)


def main():
    os.makedirs(WORK, exist_ok=True)
    rx = Receiver()
    late_port = free_port()
    s = srvlib.Server("callback", "--workers", "2", "--callback-allow", rx.url("/"),
                      "--callback-allow", "http://127.0.0.1:%d/" % late_port)

    # 1. success
    st, d = submit(s, "hsu-sine", SINE, {"successUri": rx.url("/ok1"),
                                         "failedUri": rx.url("/fail1")})
    check(st == 201, "a job with a subscriber is accepted (201)")
    j1 = d["jobID"]
    check(wait_for(lambda: rx.at("/ok1")), "successUri called")
    st, res = s.req("GET", "/jobs/%s/results" % j1)
    got = rx.at("/ok1")
    check(len(got) == 1 and got[0][2] == res and got[0][1] == "application/json",
          "success callback: the results document, byte for byte GET .../results "
          "(%d bytes), application/json, once" % len(res))
    time.sleep(0.3)
    check(not rx.at("/fail1") and len(rx.at("/ok1")) == 1, "no failure callback for a success")

    # 2. failure: stroke_exceeded
    st, d = submit(s, "hsu-sine", STROKE, {"successUri": rx.url("/ok2"),
                                           "failedUri": rx.url("/fail2")})
    j2 = d["jobID"]
    check(wait_for(lambda: rx.at("/fail2")), "failedUri called")
    st, res = s.req("GET", "/jobs/%s/results" % j2)
    got = rx.at("/fail2")
    doc = json.loads(got[0][2]) if got else {}
    check(len(got) == 1 and got[0][2] == res and doc.get("error") == "stroke_exceeded" and
          got[0][1] == "application/problem+json",
          "failure callback: the stroke_exceeded problem document, byte for byte the job's, "
          "application/problem+json")
    check(not rx.at("/ok2"), "no success callback for a failure")

    # 3. in progress: at most one per 10 %
    st, d = submit(s, "ride", RIDE, {"inProgressUri": rx.url("/prog3"),
                                     "successUri": rx.url("/ok3")})
    j3 = d["jobID"]
    check(wait_for(lambda: rx.at("/ok3"), timeout=120), "long ride: success callback")
    prog = [json.loads(g[2]) for g in rx.at("/prog3")]
    dec = [p["progress"] // 10 for p in prog]
    check(len(prog) >= 2 and all(p["jobID"] == j3 and p["status"] == "running" for p in prog)
          and all(a < b for a, b in zip(dec, dec[1:])) and len(prog) <= 11,
          "in-progress callbacks: %d status documents, progress %s (one per tenth at most)" % (
              len(prog), [p["progress"] for p in prog]))
    last_prog = max(g.time for g in rx.at("/prog3")) if prog else 0
    check(rx.at("/ok3") and rx.at("/ok3")[0].time >= last_prog,
          "the success callback comes after the in-progress ones")

    # 4. a receiver down for 5 s, then back
    late = Receiver(late_port, start=False)
    t0 = time.time()
    st, d = submit(s, "hsu-sine", SINE, {"successUri": late.url("/late")})
    j4 = d["jobID"]
    check(wait_for(lambda: job_done(s, j4)), "job of the late receiver finished")
    time.sleep(max(0.0, 5.0 - (time.time() - t0)))
    late.start()
    check(wait_for(lambda: late.at("/late"), timeout=40),
          "receiver down for 5 s and back: delivered %.1f s after submission" % (
              time.time() - t0))
    st, res = s.req("GET", "/jobs/%s/results" % j4)
    check(late.at("/late") and late.at("/late")[0][2] == res, "late delivery is the results")
    # the sender marks the row delivered after the receiver's reply, which comes after the
    # receiver has recorded the POST: wait for the row rather than read it at once (a race
    # seen under load)
    def late_row():
        return delivery(s, j4, "attempts, state")
    wait_for(lambda: (late_row() or (0, ""))[1] == "delivered", timeout=20)
    row = late_row()
    check(row and row[0] >= 2 and row[1] == "delivered",
          "the late delivery took %s attempts (refused ones retried)" % (row[0] if row else "?"))

    # 6. outside the allow list: 400 at submission, no job
    outside = Receiver()
    n_before = s.js("GET", "/jobs?limit=1")[1]["numberMatched"]
    for url, what in ((outside.url("/x"), "another port"),
                      ("http://127.0.0.1:%d.evil.example/x" % rx.port, "a longer host name"),
                      ("ftp://127.0.0.1:%d/x" % rx.port, "another scheme")):
        st, d = submit(s, "hsu-sine", SINE, {"successUri": url})
        ptrs = [e["pointer"] for e in d.get("errors", [])] if st == 400 else []
        check(st == 400 and "/subscriber/successUri" in ptrs,
              "target outside --callback-allow (%s): 400 at /subscriber/successUri" % what)
    st, d = submit(s, "hsu-sine", SINE, {"successUri": rx.url("/y"), "bogus": rx.url("/z")})
    check(st == 400 and "/subscriber/bogus" in [e["pointer"] for e in d["errors"]],
          "unknown subscriber member: 400 naming it")
    check(s.js("GET", "/jobs?limit=1")[1]["numberMatched"] == n_before,
          "no job created by a refused submission")

    # 7. a redirect outside the allow list is not followed
    rx.redirect_to = outside.url("/stolen")
    st, d = submit(s, "hsu-sine", SINE, {"successUri": rx.url("/redirect7")})
    j7 = d["jobID"]
    check(wait_for(lambda: rx.at("/redirect7")), "redirecting receiver called")
    time.sleep(1.5)
    check(not outside.got, "the redirect target outside the allow list got no request")
    row = delivery(s, j7, "state, last_error")
    check(row and row[0] == "failed" and "redirect" in (row[1] or "") and
          len(rx.at("/redirect7")) == 1,
          "redirect not followed: delivery given up (%s), no retry" % (row,))
    check(s.metric('hsusim_callback_deliveries_total{kind="success",outcome="failed"}') >= 1 and
          s.metric('hsusim_callback_deliveries_total{kind="success",outcome="delivered"}') >= 3,
          "metrics count delivered and failed callbacks")
    s.proc.terminate()
    check(s.proc.wait(60) == 0, "SIGTERM: exit status 0")

    # 5. restart with a delivery pending
    gone_port = free_port()
    s2 = srvlib.Server("callback-restart", "--workers", "1", "--callback-allow",
                       "http://127.0.0.1:%d/" % gone_port)
    st, d = submit(s2, "hsu-sine", SINE, {"successUri": "http://127.0.0.1:%d/after" % gone_port})
    j5 = d["jobID"]
    check(wait_for(lambda: job_done(s2, j5)), "job finished with its receiver down")

    def pending():
        return delivery(s2, j5, "state, attempts")

    check(wait_for(lambda: (pending() or ("", 0))[1] >= 1), "delivery attempted and pending: %s"
          % (pending(),))
    s2.proc.kill()
    s2.proc.wait()
    back = Receiver(gone_port)
    s2.start()
    check(wait_for(lambda: back.at("/after"), timeout=90),
          "restarted hsusimd delivers the pending callback")
    st, res = s2.req("GET", "/jobs/%s/results" % j5)
    check(back.at("/after") and back.at("/after")[0][2] == res, "it is the results document")

    # retry window: a receiver answering 500 is given up after --callback-retry-for
    s2.proc.terminate()
    s2.proc.wait(60)
    s3 = srvlib.Server("callback-retry", "--workers", "1", "--callback-allow", rx.url("/"),
                       "--callback-retry-for", "2.5")
    st, d = submit(s3, "hsu-sine", SINE, {"successUri": rx.url("/error8")})
    j8 = d["jobID"]
    check(wait_for(lambda: s3.metric(
        'hsusim_callback_deliveries_total{kind="success",outcome="failed"}') == 1, 30),
        "a receiver answering 500 is given up after --callback-retry-for 2.5 s")
    n8 = len(rx.at("/error8"))
    times = [g.time for g in rx.at("/error8")]
    gaps = [round(b - a, 1) for a, b in zip(times, times[1:])]
    check(2 <= n8 <= 3 and all(g >= 0.9 for g in gaps),
          "500s retried with backoff: %d attempts, gaps %s s" % (n8, gaps))
    s3.proc.terminate()
    check(s3.proc.wait(60) == 0, "SIGTERM: exit status 0")

    # a server without --callback-allow refuses subscribers
    s4 = srvlib.Server("callback-off", "--workers", "1")
    st, d = submit(s4, "hsu-sine", SINE, {"successUri": rx.url("/off")})
    check(st == 400 and d["errors"][0]["pointer"] == "/subscriber",
          "no --callback-allow: subscriber refused with 400 at /subscriber")
    st, conf = s4.js("GET", "/conformance")
    check(any(c.endswith("/conf/callback") for c in conf["conformsTo"]),
          "conformance lists callback")
    s4.proc.terminate()
    s4.proc.wait(60)
    for r in (rx, late, outside, back):
        r.stop()
    print("it_srv_callback: %d failures" % len(srvlib.failures))
    return 1 if srvlib.failures else 0


if __name__ == "__main__":
    sys.exit(main())
