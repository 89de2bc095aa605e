#!/usr/bin/python3
"""it_srv_ride_limit.py - ride-limit in hsusimd (issue 14): its curve points are cases spread
over the workers, stored as they finish, resumed after a crash.

Usage: it_srv_ride_limit.py BIN_DIR SOURCE_DIR WORK_DIR

1. A 6-point study on 2 workers: the result bytes equal `hsusim run` of the same job; the
   progress seen while it runs rises through values strictly between 0 and 100.
2. kill -9 while the study runs on 1 worker, with K >= 1 points finished (rows of job_cases),
   then a restart: the job resumes with exactly those K points done (the server's log says
   so) and ends with the same bytes as the CLI.
3. Dismissing a running study stops its remaining runs: every worker is idle again at once
   (within a few seconds, where the rest of the study takes tens), no case row is left.
4. Bad inputs: 400 naming the field by JSON Pointer (and the CLI exits 2 naming it too).
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402  (Server, check, failures; kills servers at exit)

from srvlib import WORK, Server, check, db_rows, run_cli  # noqa: E402

# Six curve points on the torsion-bar BMP-1, each limited inside the listed speeds (so that
# each search bisects): 4.2 s of CPU in all in the release build (measured), so that on 2
# workers the job runs long enough for several of the job holder's progress writes (twice a
# second): with a 60 m course and a 0.25 m/s tolerance (0.66 s) the idle machine showed one
# intermediate value. The sanitizer pass runs this test too, a few times slower.
STUDY = {"vehicle": {"preset": "bmp1"}, "roughness": [0.0508, 0.0762, 0.1016],
         "obstacles": [0.4, 0.5, 0.6], "course_length": 600,
         "speeds": [2, 4, 6, 8, 10, 12, 14, 16], "speed_tolerance": 0.05}


def case_rows(db, seq=None):
    if seq is None:
        return db_rows(db, "SELECT seq, idx, finished FROM job_cases ORDER BY idx")
    return db_rows(db, "SELECT idx, finished FROM job_cases WHERE seq = ? ORDER BY idx", (seq,))


def spread(expect):
    s, jid, seen, mid = srvlib.run_watched("ride-limit", STUDY, 600, 0.05)
    check(len(mid) >= 3, "progress rises through intermediate values %s" % mid)
    st, got = s.result_bytes(jid)
    check(st == 200 and got == expect, "2 workers: result bytes equal the CLI's (%d bytes)" % len(got))
    check(case_rows(s.db) == [], "no case rows left once the job succeeded")
    check(s.stop() == 0, "SIGTERM: exit 0")


def crash(expect):
    s, jid, seq, rows = srvlib.crash_midway("crash", "ride-limit", STUDY, case_rows, 2)
    k = len(rows)
    check(1 <= k < 6, "killed with %d of 6 points finished and stored" % k)
    s.start("--workers", "2", "--log-level", "info")
    d = s.wait(jid, timeout=600)
    check(d["status"] == "successful", "after the restart the study succeeds (%s)" % d["status"])
    srvlib.check_resumed(s, k, 6, "points")
    st, got = s.result_bytes(jid)
    check(st == 200 and got == expect, "after kill -9 and restart: the CLI's bytes")
    check(s.stop() == 0, "SIGTERM: exit 0")


def dismiss():
    s = Server("dismiss", "--workers", "2")
    st, d = s.submit("ride-limit", STUDY)
    jid = d["jobID"]
    s.wait(jid, states=("running",), timeout=60)
    time.sleep(0.5)  # inside the first runs of two points
    srvlib.check_dismiss_stops(s, jid, "runs")
    check(case_rows(s.db) == [], "no case rows kept for a dismissed job")
    check(s.stop() == 0, "SIGTERM: exit 0")


def invalid():
    s = Server("invalid", "--workers", "1")
    srvlib.check_bad_inputs(s, "ride-limit", (
        (dict(STUDY, roughness=[0]), "/inputs/roughness/0"),
        (dict(STUDY, obstacles=[0.2, 1.5]), "/inputs/obstacles/1"),
        (dict(STUDY, speeds=[1, 3, 2]), "/inputs/speeds/2"),
        (dict(STUDY, absorbed_power_limit=0), "/inputs/absorbed_power_limit"),
        (dict(STUDY, peak_acceleration_limit=-1), "/inputs/peak_acceleration_limit")))
    check(s.stop() == 0, "SIGTERM: exit 0")


def main():
    rc, expect, err = run_cli("ride-limit", STUDY)
    check(rc == 0 and expect.startswith(b'{"roughness"'), "the CLI runs the study")
    invalid()
    spread(expect)
    crash(expect)
    dismiss()


if __name__ == "__main__":
    srvlib.run_tests(main)
