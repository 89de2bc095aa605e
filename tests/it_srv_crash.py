#!/usr/bin/python3
"""it_srv_crash.py - hsusimd's crash safety, drain and timeouts (issue 4, item 5).

Usage: it_srv_crash.py BIN_DIR SOURCE_DIR WORK_DIR

1. 200 small jobs are submitted, the server is killed with SIGKILL while they run, then
   restarted on the same database: every acknowledged job ends `successful`, with a result
   byte for byte equal to an uninterrupted run of the same job (`hsusim run`).
2. With --max-attempts 1, a job running at a SIGKILL is failed at the restart with the reason
   (abandoned), and its results are that problem document.
3. SIGTERM with a long grace lets the running job finish (one attempt, successful) and exits 0.
4. --job-timeout: a job running past it fails with error `timeout`.
5. A job dismissed between its claim and its start (the fault hook HSUSIM_FAULT_CLAIM_PAUSE_MS
   holds the worker after the claim, before the job is registered, so the dismissal finds no
   task to stop): the worker reads the job's status before running it and never runs it; the
   job stays dismissed, with no result (SQLite; on PostgreSQL the fenced outcome write refuses
   it instead, it_srv_pg).
"""
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import HSUSIM, Server, check  # noqa: E402  (servers are killed at exit)


def variant(i):
    # 10 cycles (~10 ms of CPU): long enough that the 200 jobs cannot all finish while they are
    # being submitted, short enough for the whole test to stay within seconds.
    return {"excitation": {"type": "sine", "amplitude": 0.04 + 0.01 * (i % 4), "frequency": 2.0,
                           "cycles": 10, "settle_cycles": 0}, "samples_per_cycle": 60}


def cli(inputs):
    p = subprocess.run([HSUSIM, "run", "-"], input=json.dumps({"process": "hsu-sine", "inputs": inputs}).encode(),
                       stdout=subprocess.PIPE)
    return p.stdout.rstrip(b"\n")


def crash_200():
    expect = {i: cli(variant(i)) for i in range(4)}
    s = Server("crash", "--workers", "2")
    ids = []
    for i in range(200):
        st, d = s.submit("hsu-sine", variant(i))
        if st == 201:
            ids.append((d["jobID"], i % 4))
    check(len(ids) == 200, "200 jobs acknowledged")
    # kill mid-run: some finished, some not
    end = time.time() + 60
    while time.time() < end:
        st, doc = s.js("GET", "/jobs?status=successful&limit=1000")
        if len(doc["jobs"]) >= 10:
            break
        time.sleep(0.01)
    s.kill9()
    print("     killed with %d of 200 successful" % len(doc["jobs"]))
    s.start()
    st, doc = s.js("GET", "/jobs?limit=1000")
    before = {j["jobID"]: j["status"] for j in doc["jobs"]}
    check(all(j in before for j, _ in ids), "after SIGKILL and restart every acknowledged job is stored")
    unfinished = sum(1 for v in before.values() if v != "successful")
    check(unfinished > 0, "the kill interrupted the run (%d jobs unfinished at restart)" % unfinished)
    ok = same = 0
    retried = 0
    for jid, v in ids:
        d = s.wait(jid)
        ok += d["status"] == "successful"
        retried += d["attempts"] > 1
        st, data = s.req("GET", "/jobs/%s/results" % jid)
        same += st == 200 and data == expect[v]
    check(ok == 200, "all 200 jobs successful after the restart (%d)" % ok)
    check(same == 200, "all 200 results byte for byte equal to uninterrupted `hsusim run` (%d)" % same)
    print("     %d jobs ran a second time" % retried)
    st, doc = s.js("GET", "/jobs?limit=1000")
    check(len(doc["jobs"]) == 200 and len({j["jobID"] for j in doc["jobs"]}) == 200,
          "no job duplicated by the restart")
    check(s.stop() == 0, "restarted server exits 0 on SIGTERM")


def max_attempts():
    s = Server("attempts", "--workers", "1", "--max-attempts", "1")
    st, d = s.submit("hsu-sweep", {"cycles": 10})  # seconds of work: surely running at the kill
    s.wait(d["jobID"], states=("running",))
    s.kill9()
    s.start()
    d = s.status(d["jobID"])
    check(d["status"] == "failed" and "abandoned" in d["message"],
          "--max-attempts 1: job running at SIGKILL fails at restart (%s)" % d["message"])
    st, doc = s.js("GET", "/jobs/%s/results" % d["jobID"])
    check(st >= 400 and doc.get("error") == "abandoned", "its results are the problem document")
    check(s.stop() == 0, "exit 0")


def drain_with_grace():
    s = Server("grace", "--workers", "1", "--grace", "60")
    st, d = s.submit("hsu-sweep", {})
    s.wait(d["jobID"], states=("running",))
    rc = s.stop()
    check(rc == 0, "SIGTERM during a sweep: exit 0 after the drain")
    s.start()
    d = s.status(d["jobID"])
    check(d["status"] == "successful" and d["attempts"] == 1,
          "the running sweep finished within the grace period (one attempt)")
    check(s.stop() == 0, "exit 0")


def job_timeout():
    s = Server("timeout", "--workers", "2", "--job-timeout", "0.05")
    st, d = s.submit("hsu-sweep", {})
    d = s.wait(d["jobID"])
    st, doc = s.js("GET", "/jobs/%s/results" % d["jobID"])
    check(d["status"] == "failed" and doc.get("error") == "timeout",
          "--job-timeout 0.05: sweep fails with error timeout")
    check(s.stop() == 0, "exit 0")


def dismissed_before_start():
    os.environ["HSUSIM_FAULT_CLAIM_PAUSE_MS"] = "1500"
    s = Server("claimdismiss", "--workers", "1", "--log-level", "info")
    del os.environ["HSUSIM_FAULT_CLAIM_PAUSE_MS"]
    st, d = s.submit("hsu-sine", variant(0))
    jid = d["jobID"]
    s.wait(jid, states=("running",), timeout=30)  # claimed; the worker sleeps in the hook
    st, _ = s.req("DELETE", "/jobs/%s" % jid)
    check(st == 200, "the claimed job is dismissed while its worker pauses (%d)" % st)
    def outcomes():
        return [e.get("outcome") for e in s.log_events("job finished") if e.get("job") == jid]
    srvlib.wait_for(outcomes, timeout=30)
    time.sleep(0.2)  # a second line (a bug) would follow at once
    fin = outcomes()
    check(fin == ["dismissed"], "its worker never runs it: outcome %s (not refused, not "
          "successful)" % fin)
    st, _ = s.req("GET", "/jobs/%s/results" % jid)
    check(s.status(jid)["status"] == "dismissed" and st != 200,
          "the job stays dismissed, no result (%d)" % st)
    check(s.stop() == 0, "exit 0")


if __name__ == "__main__":
    srvlib.run_tests(crash_200, max_attempts, drain_with_grace, job_timeout,
                     dismissed_before_start)
