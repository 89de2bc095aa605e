"""srvlib.py - the helpers hsusimd's Python tests share (imported, never run by itself).

Every tests/it_*.py that talks to a server does `import srvlib` (tests/ on sys.path): it reads
BIN_DIR SOURCE_DIR WORK_DIR from the test's command line, starts hsusimd on an ephemeral port
(`Server`: requests, submit, wait, metrics, results, SIGKILL, SIGTERM), runs the CLI on the
same job (`run_cli`), reads the server's SQLite file (`db_rows`), counts checks (`check`,
`failures`), holds the checks several tests make alike (`check_bad_inputs`,
`check_dismiss_stops`, `check_resumed`) and kills every server it started at exit.
"""
import sqlite3
import atexit
import http.client
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

BIN, SRC, WORK = sys.argv[1], sys.argv[2], sys.argv[3]
HSUSIMD = os.path.join(BIN, "hsusimd")
HSUSIM = os.path.join(BIN, "hsusim")
failures = []
# Every server started by a script that imports this module: a check that raises (SystemExit from a wait) must not leave one behind.
_started = []
atexit.register(lambda: [p.kill() for p in _started if p.poll() is None])


def check(cond, what):
    print("ok  " if cond else "FAIL", what)
    if not cond:
        failures.append(what)
    return cond


def define(path, name):
    """The number a C #define in the source file path (below SOURCE_DIR) gives name: tests
    read their limits from the code instead of repeating them."""
    with open(os.path.join(SRC, path)) as f:
        m = re.search(r"#define\s+%s\s+\(?([0-9]+)" % name, f.read())
    if not m:
        raise SystemExit("%s not defined in %s" % (name, path))
    return int(m.group(1))


def run_cli(process, inputs, *args):
    """`hsusim run ARGS -` on {"process", "inputs"}: (exit status, stdout without its final
    newline, stderr)."""
    p = subprocess.run([HSUSIM, "run"] + list(args) + ["-"],
                       input=json.dumps({"process": process, "inputs": inputs}).encode(),
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return p.returncode, p.stdout.rstrip(b"\n"), p.stderr


def db_rows(db, sql, args=()):
    """All rows of one query on a server's SQLite file (read while the server may write)."""
    c = sqlite3.connect(db, timeout=10)
    try:
        return c.execute(sql, args).fetchall()
    finally:
        c.close()


class Server:
    def __init__(self, name, *args):
        self.dir = os.path.join(WORK, name)
        shutil.rmtree(self.dir, ignore_errors=True)
        os.makedirs(self.dir)
        self.db = os.path.join(self.dir, "jobs.db")
        self.args = list(args)
        self.start()

    def start(self, *extra):
        self.errf = open(os.path.join(self.dir, "stderr.log"), "a")
        self.proc = subprocess.Popen(
            [HSUSIMD, "--listen", "127.0.0.1:0", "--db", self.db, "--log-level", "warn"]
            + self.args + list(extra), stdout=subprocess.PIPE, stderr=self.errf)
        _started.append(self.proc)
        line = self.proc.stdout.readline().decode()
        m = re.search(r":(\d+)\s*$", line)
        if not m:
            raise SystemExit("hsusimd did not start: " + line)
        self.port = int(m.group(1))

    def req(self, method, path, body=None, headers=None):
        h = dict(headers or {})
        if body is not None:
            body = json.dumps(body).encode()
            h["Content-Type"] = "application/json"
        c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        c.request(method, path, body=body, headers=h)
        r = c.getresponse()
        data = r.read()
        c.close()
        return r.status, data

    def js(self, method, path, body=None, headers=None):
        st, data = self.req(method, path, body, headers)
        return st, json.loads(data) if data else None

    def submit(self, process, inputs):
        return self.js("POST", "/processes/%s/execution" % process, {"inputs": inputs},
                       {"Prefer": "respond-async"})

    def status(self, jid):
        return self.js("GET", "/jobs/" + jid)[1]

    def wait(self, jid, states=("successful", "failed", "dismissed"), timeout=180):
        end = time.time() + timeout
        while time.time() < end:
            d = self.status(jid)
            if d and d["status"] in states:
                return d
            time.sleep(0.02)
        raise SystemExit("job %s did not reach %s" % (jid, states))

    def result_bytes(self, jid, csv=False):
        """(status, the result's bytes without a final newline), JSON or CSV."""
        st, data = self.req("GET", "/jobs/%s/results%s" % (jid, "?format=csv" if csv else ""))
        return st, data.rstrip(b"\n")

    def metric(self, name):
        """The value of an unlabelled metric in /metrics, or None."""
        st, data = self.req("GET", "/metrics")
        for line in data.decode().splitlines():
            if line.startswith(name + " "):
                return float(line.split()[1])
        return None

    def job_seq(self, jid):
        """The job's row number in the store (the key of its case rows)."""
        return db_rows(self.db, "SELECT seq FROM jobs WHERE id = ?", (jid,))[0][0]

    def log_events(self, msg):
        """The server's log lines (JSON objects) with this message."""
        log = open(os.path.join(self.dir, "stderr.log")).read()
        return [json.loads(l) for l in log.splitlines() if '"%s"' % msg in l]

    def kill9(self):
        self.proc.kill()
        self.proc.wait()
        self.errf.close()

    def stop(self, timeout=120):
        self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        self.errf.close()
        return rc


def kill9_after(s, rows, count, timeout=300):
    """Polls rows() (a job's case rows) until it holds count of them, SIGKILLs the server and
    returns the rows as the killed server left them."""
    end = time.time() + timeout
    while time.time() < end and len(rows()) < count:
        time.sleep(0.01)
    s.kill9()
    return rows()


def check_bad_inputs(s, process, cases):
    """Each (inputs, pointer) of cases: the server answers 400 naming the pointer among its
    errors, and `hsusim run` exits 2 naming it too."""
    for inputs, ptr in cases:
        st, doc = s.submit(process, inputs)
        ptrs = [e["pointer"] for e in (doc or {}).get("errors", [])]
        check(st == 400 and ptr in ptrs, "400 naming %s (got %d %s)" % (ptr, st, ptrs))
        rc, out, err = run_cli(process, inputs)
        check(rc == 2 and ptr.encode() in out, "CLI exit 2 naming %s (got %d)" % (ptr, rc))


def check_dismiss_stops(s, jid, what):
    """Dismissing the running job jid (both of two workers busy on it) stops what is left of
    it (what: "cases", "runs"): every worker idle within 10 s, the job stays dismissed."""
    check(s.metric("hsusim_workers_busy") == 2, "both workers busy on the study")
    st, doc = s.js("DELETE", "/jobs/" + jid)
    check(st == 200 and doc["status"] == "dismissed", "dismissed (200)")
    end = time.time() + 10
    while time.time() < end and s.metric("hsusim_workers_busy") != 0:
        time.sleep(0.05)
    check(s.metric("hsusim_workers_busy") == 0,
          "every worker idle within 10 s of the dismissal (the remaining %s stopped)" % what)
    check(s.status(jid)["status"] == "dismissed", "still dismissed")


def check_resumed(s, k, n, what):
    """The restarted server logged one "job resumed" with k of its n cases (what) done."""
    resumed = s.log_events("job resumed")
    check(len(resumed) == 1 and resumed[0].get("cases_done") == k and resumed[0].get("cases") == n,
          "resumed with exactly the %d stored %s done: %s" % (k, what, resumed))


def run_tests(*tests):
    """A test script's main: runs the test functions in order (WORK created first), prints
    the number of failed checks and the time taken, and exits 1 if a check failed, else 0."""
    t0 = time.time()
    os.makedirs(WORK, exist_ok=True)
    for t in tests:
        t()
    print("%d failures, %.1f s" % (len(failures), time.time() - t0))
    sys.exit(1 if failures else 0)
