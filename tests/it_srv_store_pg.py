#!/usr/bin/python3
"""it_srv_store_pg.py - the store's unit tests (test_srv_store) on PostgreSQL as well as SQLite.

Usage: it_srv_store_pg.py BIN_DIR SOURCE_DIR WORK_DIR

Starts a PostgreSQL server of its own (tests/pglib.py: initdb in WORK_DIR, a free loopback
port), creates a fresh database and runs BIN_DIR/../tests/test_srv_store with
HSUSIM_TEST_PG_URI set to it: the same checks run on both backends. Stops the server after.
"""
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pglib import Postgres  # noqa: E402

BIN, SRC, WORK = sys.argv[1], sys.argv[2], sys.argv[3]
os.makedirs(WORK, exist_ok=True)
pg = Postgres(WORK)
env = dict(os.environ, HSUSIM_TEST_PG_URI=pg.createdb("store"))
test = os.path.join(os.path.dirname(os.path.abspath(BIN)), "tests", "test_srv_store")
p = subprocess.run([test], env=env, cwd=os.path.join(SRC, "tests"), stdout=subprocess.PIPE,
                   stderr=subprocess.STDOUT)
out = p.stdout.decode(errors="replace")
print(out)
pg.destroy()
if p.returncode != 0 or "backend: PostgreSQL" not in out:
    print("FAIL test_srv_store on PostgreSQL (exit %d)" % p.returncode)
    sys.exit(1)
print("all checks passed (SQLite and PostgreSQL)")
