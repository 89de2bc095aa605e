#!/usr/bin/python3
"""it_srv_pg_case_progress.py - a study's progress shows its finished cases promptly, without a
write per case, on both backends (issue 15).

Usage: it_srv_pg_case_progress.py BIN_DIR SOURCE_DIR WORK_DIR

One node (--role all --workers 2) runs a study of N tiny cases (ride-modes of the torsion-bar
BMP-1, about a millisecond each), on SQLite and on a PostgreSQL server of the test's own
(tests/pglib.py). The job's holder counts the cases its workers store and looks at the store
at most every PROGRESS_INTERVAL (server/srv_pool.c, cases_ended), not once per case. The test
samples, every 20 ms, the node's hsusim_cases_total (cases run and stored here: every case,
one node) and the job's progress:
1. every stored case shows: a sample that saw c cases stored is followed, within BOUND s, by a
   progress of at least floor(99 c / N) (or by the job's end);
2. the progress rises through at least min(5, wall / (2 x PROGRESS_INTERVAL)) values while the
   job runs, and 3 at the least (0, one between, 99: a study of 600 cases took 0.6 s on the idle machine);
3. PostgreSQL: the updates of jobs rows (pg_stat_user_tables, read after the node stopped)
   stay below the job's wall time / PROGRESS_INTERVAL plus a few (claim, outcome, lease
   renewals), far below N: no progress write per case.
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import WORK, Server, check  # noqa: E402
from pglib import Postgres  # noqa: E402

N = 2500  # ride-modes cases of ~1 ms: 2-3 s on the idle machine (600 took 0.6 s, too short to show 5 values)
STUDY = {"process": "ride-modes", "base": {"vehicle": {"preset": "bmp1-torsion-bar"}},
         "vary": [{"pointer": "/vehicle/suspension/stiffness", "range": [5e4, 2e5],
                   "count": N}]}
PROGRESS_INTERVAL = 0.25  # s, server/srv_pool.c: the rate bound on progress writes
# the write comes at most 2 x PROGRESS_INTERVAL after a case is stored (a look held back by
# the bound is asked for again by the lease thread); 0.5 s more for scheduling delays on the
# loaded 2-core machine the tests share
BOUND = 2 * PROGRESS_INTERVAL + 0.5


def follow(s, jid):
    """Samples (time, cases stored, progress, status) every 20 ms until the job ends."""
    out = []
    end = time.time() + 120
    while time.time() < end:
        c = s.metric("hsusim_cases_total") or 0
        d = s.status(jid)
        out.append((time.time(), c, d["progress"], d["status"]))
        if d["status"] not in ("accepted", "running"):
            break
        time.sleep(0.02)
    return out


def study(label, db):
    s = Server("cp-" + label, "--db", db, "--workers", "2")
    st, d = s.submit("study", STUDY)
    check(st == 201, "%s: study submitted (%d)" % (label, st))
    t0 = time.time()
    samples = follow(s, d["jobID"])
    wall = time.time() - t0
    check(samples[-1][3] == "successful", "%s: the study succeeded (%s)" % (label, samples[-1][3]))
    late = []
    for i, (t, c, _, _) in enumerate(samples):
        need = 99 * c // N
        if not any(p >= need or stt == "successful" for (u, _, p, stt) in samples[i:]
                   if u <= t + BOUND):
            late.append((round(t - t0, 2), c, need))
    check(not late, "%s: every stored case in the progress within %.1f s (%d samples; late: %s)"
          % (label, BOUND, len(samples), late[:5]))
    # the progress is written at most every PROGRESS_INTERVAL and at least every 2 x
    # PROGRESS_INTERVAL while cases finish, so a study of wall w s shows about w / (2 x 0.25)
    # values or more: 5 asked of a study long enough for them (on the idle machine N cases
    # take 0.8 s and showed [0, 27, 99]; under load 3-10 s), and at least one between 0 and 99
    seen = sorted({p for (_, _, p, stt) in samples if stt == "running"})
    want = max(3, min(5, int(wall / (2 * PROGRESS_INTERVAL))))
    check(len(seen) >= want, "%s: the progress rose through %d values in %.1f s (%s; at least %d)"
          % (label, len(seen), wall, seen, want))
    s.stop()
    return wall


def main():
    study("sqlite", os.path.join(WORK, "cp.db"))
    pg = Postgres(os.path.join(WORK, "pg"))
    try:
        wall = study("pg", pg.createdb("cp"))
        upd = int(pg.psql("SELECT coalesce(sum(n_tup_upd), 0) FROM pg_stat_user_tables WHERE "
                          "relname = 'jobs'", "cp"))
        cap = wall / PROGRESS_INTERVAL + 10
        # a write per case would update the row once per distinct percent, about 99 times:
        # the bound tells the two apart only while it is below that
        if cap >= 90:
            print("NOTE pg: the study took %.1f s, too long for the update count to tell a write "
                  "per case from a write per interval: not checked (%d updates)" % (wall, upd))
        else:
            check(upd <= cap, "pg: %d updates of jobs rows for %d cases in %.1f s (at most %.0f: no "
                  "write per case)" % (upd, N, wall, cap))
    finally:
        pg.destroy()


srvlib.run_tests(main)
