#!/usr/bin/python3
"""it_srv_study.py - process study in hsusimd (issue 18): each case a claimable unit of work.

Usage: it_srv_study.py BIN_DIR SOURCE_DIR WORK_DIR

1. A 24-case Latin-hypercube ride study on 2 workers: the result bytes (JSON and CSV) equal
   `hsusim run` of the same job; progress rises through values strictly between 0 and 100.
2. GET /jobs/{id}/cases/{k}/inputs is a full job document; submitted alone it gives exactly
   the outputs of case k; an index out of range, a non-index, a job that is not a study: 404.
3. kill -9 while the study runs on 1 worker with K >= 1 cases finished (rows of job_cases,
   each holding only the case's requested outputs), then a restart: the job resumes with
   exactly those K cases done (the log says so), their stored rows are never rewritten (no case
   runs to completion twice), and the result is the CLI's bytes.
4. Dismissing a running study stops the remaining cases: every worker idle within 10 s.
5. Bad inputs: 400 naming the field (unknown pointer, array index out of range, a vary entry
   that makes every case invalid, more than max_cases, a study of a study).
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (Server, check, failures; kills servers at exit)

from srvlib import WORK, Server, check, db_rows, run_cli  # noqa: E402

OUTPUTS = ["/summary/seat_absorbed_power", "/summary/body_acceleration_rms",
           "/stations/0/deflection_max"]
N = 24
STUDY = srvlib.ride_study(N, 5, 2, 12, OUTPUTS)
# The study whose progress is watched: 100 s of road per case, 1.9 s of CPU in all in the
# release build (measured). The job holder writes progress twice a second, and STUDY's
# 0.34 s of CPU ended between two writes on the idle machine (seen: no intermediate value).
LONG = dict(STUDY, base=dict(STUDY["base"], duration=100))


def cli(inputs, *args):
    return run_cli("study", inputs, *args)


def case_rows(db, seq=None):
    if seq is None:
        return db_rows(db, "SELECT seq, idx, finished, part FROM job_cases")
    return db_rows(db, "SELECT idx, finished, part FROM job_cases WHERE seq = ? ORDER BY idx",
                   (seq,))


def spread(expect, expect_csv):
    s, jid, seen, mid = srvlib.run_watched("study", LONG, 300, 0.02)
    check(all(a <= b for a, b in zip(seen, seen[1:])), "progress never goes back")
    # at least one value between 0 and 100 shows that progress counts cases (LONG, above)
    check(len(mid) >= 1, "progress passes through intermediate values %s" % mid)
    st, got = s.result_bytes(jid)
    check(st == 200 and got == expect, "2 workers: result bytes equal the CLI's (%d bytes)" % len(got))
    st, got = s.result_bytes(jid, csv=True)
    check(st == 200 and got == expect_csv, "2 workers: CSV equals the CLI's --csv")
    res = json.loads(expect)
    # a case's job document, submitted alone: the same outputs, exactly
    for k in (0, 13, N - 1):
        st, job = s.js("GET", "/jobs/%s/cases/%d/inputs" % (jid, k))
        check(st == 200 and job["process"] == "ride" and "vehicle" in job["inputs"],
              "case %d: GET .../cases/%d/inputs is a full job document" % (k, k))
        st, alone = s.js("POST", "/processes/ride/execution", {"inputs": job["inputs"]})
        case = res["cases"][k]
        same = st == 200 and all(
            alone["summary"][p.split("/")[2]] == case["outputs"][p] for p in OUTPUTS[:2]) and \
            alone["stations"][0]["deflection_max"] == case["outputs"][OUTPUTS[2]]
        check(same, "case %d submitted alone: the same outputs to the last bit" % k)
        vals = case["values"]
        check(job["inputs"]["road"]["speed"] == vals["/road/speed"] and
              job["inputs"]["vehicle"]["suspension"]["stiffness"] ==
              vals["/vehicle/suspension/stiffness"], "case %d's document holds its values" % k)
    for bad in ("%d" % N, "x", "01", "-1"):
        st, doc = s.js("GET", "/jobs/%s/cases/%s/inputs" % (jid, bad))
        check(st == 404 and doc["type"] == "urn:hsusim:problem:no-such-case",
              "case %s: 404 no-such-case" % bad)
    st, doc = s.js("GET", "/jobs/nope/cases/0/inputs")
    check(st == 404 and doc["type"].endswith("no-such-job"), "unknown job: 404 no-such-job")
    st, d = s.js("POST", "/processes/ride-modes/execution", {"inputs": {}})
    st, d = s.js("GET", "/jobs?limit=1")
    other = d["jobs"][0]["jobID"]
    st, doc = s.js("GET", "/jobs/%s/cases/0/inputs" % other)
    check(st == 404 and doc["type"] == "urn:hsusim:problem:no-such-case",
          "a job that is not a study: 404 no-such-case")
    check(case_rows(s.db) == [], "no case rows left once the job succeeded")
    check(s.stop() == 0, "SIGTERM: exit 0")


def crash(expect):
    s, jid, seq, rows = srvlib.crash_midway("crash", "study", STUDY, case_rows, 3)
    k = len(rows)
    check(1 <= k < N, "killed with %d of %d cases finished and stored" % (k, N))
    parts = [json.loads(r[2]) for r in rows]
    check(all(set(p) == {"index", "values", "outputs", "error"} and
              list(p["outputs"]) == OUTPUTS for p in parts),
          "a stored case holds only its values and requested outputs (%d bytes at most)" %
          max(len(r[2]) for r in rows))
    before = {r[0]: r[1] for r in rows}
    s.start("--workers", "1", "--log-level", "info")
    # while it runs: the cases stored before the kill keep their rows (never run again)
    rewritten = set()
    end = time.time() + 300
    while time.time() < end:
        now = {r[0]: r[1] for r in case_rows(s.db, seq)}
        rewritten |= {i for i in before if i in now and now[i] != before[i]}
        if s.status(jid)["status"] in ("successful", "failed", "dismissed"):
            break
        time.sleep(0.01)
    d = s.wait(jid, timeout=300)
    check(d["status"] == "successful", "after the restart the study succeeds (%s)" % d["status"])
    check(not rewritten, "no case stored before the kill ran to completion again %s" %
          sorted(rewritten))
    srvlib.check_resumed(s, k, N, "cases")
    st, got = s.result_bytes(jid)
    check(st == 200 and got == expect, "after kill -9 and restart: the CLI's bytes")
    check(s.stop() == 0, "SIGTERM: exit 0")


def dismiss():
    big = dict(STUDY, design={"type": "latin_hypercube", "samples": 400, "seed": 1})
    s = Server("dismiss", "--workers", "2")
    st, d = s.submit("study", big)
    jid = d["jobID"]
    s.wait(jid, states=("running",), timeout=60)
    time.sleep(0.5)
    srvlib.check_dismiss_stops(s, jid, "cases")
    check(s.stop() == 0, "SIGTERM: exit 0")


def invalid():
    s = Server("invalid", "--workers", "1")
    base = {"process": "ride-modes"}
    srvlib.check_bad_inputs(s, "study", (
        (dict(base, vary=[{"pointer": "/vehicle/suspension/stifness", "values": [1]}]),
         "/inputs/vary/0/pointer"),
        (dict(base, vary=[{"pointer": "/vehicle/station_positions/6", "values": [1]}]),
         "/inputs/vary/0/pointer"),
        (dict(base, vary=[{"pointer": "/vehicle/body_mass", "values": [-1, -2]}]),
         "/inputs/vary/0/values/1"),
        (dict(base, max_cases=10, vary=[{"pointer": "/vehicle/body_mass",
                                         "range": [4000, 8000], "count": 11}]),
         "/inputs/max_cases"),
        (dict(base, process="study", vary=[{"pointer": "/x", "values": [1]}]),
         "/inputs/process")))
    check(s.stop() == 0, "SIGTERM: exit 0")


def main():
    rc, expect, err = cli(STUDY, "--jobs", "1")
    check(rc == 0 and expect.startswith(b'{"design"'), "the CLI runs the study")
    rc, long_expect, err = cli(LONG, "--jobs", "2")
    check(rc == 0 and long_expect.startswith(b'{"design"'), "the CLI runs the longer study")
    rc, long_csv, err = cli(LONG, "--jobs", "2", "--csv")
    check(rc == 0 and long_csv.startswith(b"index,"), "the CLI's CSV")
    invalid()
    spread(long_expect, long_csv)
    crash(expect)
    dismiss()


if __name__ == "__main__":
    srvlib.run_tests(main)
