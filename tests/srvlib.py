"""srvlib.py - the helpers hsusimd's Python tests share (imported, never run by itself).

Every tests/it_*.py that talks to a server does `import srvlib` (tests/ on sys.path): it reads
BIN_DIR SOURCE_DIR WORK_DIR from the test's command line, starts hsusimd on an ephemeral port
(`Server`: requests, submit, wait, metrics, results, SIGKILL, SIGTERM), runs the CLI on the
same job (`run_cli`), reads the server's SQLite file (`db_rows`), counts checks (`check`,
`failures`), records callbacks (`Receiver`, on a `free_port`), polls (`wait_for`), holds the
checks several tests make alike (`check_bad_inputs`, `check_dismiss_stops`, `check_resumed`,
`Client.same_as_cli`, `successful_once`), the callback tests' jobs (`CB_SINE`, `CB_STROKE`,
`cb_ride`), podman for the container tests (`Podman`), and kills every server it started at exit.
"""
import sqlite3
import atexit
import fcntl
import http.client
import http.server
import json
import os
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

from pglib import free_port  # noqa: F401  (a leaf module; srvlib's users take it from here)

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


def define(path, *names):
    """The number a C #define in the source file path (below SOURCE_DIR) gives each of names
    (one name: that number; several: a tuple in their order): tests read their limits from
    the code instead of repeating them."""
    with open(os.path.join(SRC, path)) as f:
        text = f.read()
    out = []
    for name in names:
        m = re.search(r"#define\s+%s\s+\(?([0-9]+)" % name, text)
        if not m:
            raise SystemExit("%s not defined in %s" % (name, path))
        out.append(int(m.group(1)))
    return out[0] if len(out) == 1 else tuple(out)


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


class Client:
    """Requests to an hsusimd at 127.0.0.1:port (a server this script started, a container's
    published port): replies, job submission and waiting, results, metrics."""

    def __init__(self, port):
        self.port = port

    def exchange(self, method, path, body=None, headers=None, timeout=60):
        """One request: (status, headers with lower-case names, body bytes). body: bytes or
        str sent as they are, anything else (a dict, a list) as JSON with Content-Type
        application/json unless headers name one. Raises OSError when nothing answers."""
        h = dict(headers or {})
        if isinstance(body, str):
            body = body.encode()
        elif body is not None and not isinstance(body, bytes):
            body = json.dumps(body).encode()
            h.setdefault("Content-Type", "application/json")
        c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            c.request(method, path, body=body, headers=h)
            r = c.getresponse()
            data = r.read()
            return r.status, {k.lower(): v for k, v in r.getheaders()}, data
        finally:
            c.close()

    def req(self, method, path, body=None, headers=None):
        """(status, body bytes)."""
        st, _, data = self.exchange(method, path, body, headers)
        return st, data

    def _js(self, method, path, body=None, headers=None):
        """(status, the JSON body, None when empty)."""
        st, _, data = self.exchange(method, path, body, headers)
        return st, json.loads(data) if data else None

    # js is the name a test's subclass may answer differently (it_srv_api's answers the
    # headers too); the client's own methods call _js
    js = _js

    def submit(self, process, inputs):
        return self._js("POST", "/processes/%s/execution" % process, {"inputs": inputs},
                        {"Prefer": "respond-async"})

    def status(self, jid):
        return self._js("GET", "/jobs/" + jid)[1]

    def wait(self, jid, states=("successful", "failed", "dismissed"), timeout=180):
        end = time.time() + timeout
        while time.time() < end:
            d = self.status(jid)
            if d and d["status"] in states:
                return d
            time.sleep(0.02)
        raise SystemExit("job %s did not reach %s" % (jid, states))

    def progress_until_done(self, jid, timeout, step):
        """Polls job jid every step seconds until it has ended (or timeout seconds have
        passed): (its last status document, the progress values seen while it ran, in
        order)."""
        seen = []
        end = time.time() + timeout
        while time.time() < end:
            doc = self.status(jid)
            if doc["status"] in ("successful", "failed", "dismissed"):
                break
            seen.append(doc["progress"])
            time.sleep(step)
        return doc, seen

    def result_bytes(self, jid, csv=False):
        """(status, the result's bytes without a final newline), JSON or CSV."""
        st, _, data = self.exchange("GET", "/jobs/%s/results%s" % (jid, "?format=csv" if csv
                                                                   else ""))
        return st, data.rstrip(b"\n")

    def wait_all(self, ids, timeout):
        """Polls the jobs ids until each has ended or timeout seconds have passed, riding out
        a node or database that does not answer for a while (refused connections, 503s):
        {id: its final status} for the jobs that ended."""
        done = {}
        end = time.time() + timeout
        while time.time() < end and len(done) < len(ids):
            for j in ids:
                if j in done:
                    continue
                try:
                    st, doc = self._js("GET", "/jobs/" + j)
                except (OSError, ValueError):
                    continue
                if st == 200 and doc["status"] in ("successful", "failed", "dismissed"):
                    done[j] = doc["status"]
            time.sleep(0.5)
        return done

    def same_as_cli(self, ids):
        """How many of the jobs ids are successful with results byte for byte those of
        `hsusim run` on their stored inputs (GET /jobs/{id}/inputs): the check that a job
        ran whole, on whichever node, and once."""
        same, cli = 0, {}
        for j in ids:
            st_i, doc = self.req("GET", "/jobs/%s/inputs" % j)
            st_r, res = self.result_bytes(j)
            if doc not in cli:
                cli[doc] = subprocess.run([HSUSIM, "run", "-"], input=doc,
                                          stdout=subprocess.PIPE).stdout.rstrip(b"\n")
            same += st_i == 200 and st_r == 200 and res == cli[doc] and \
                (self.status(j) or {}).get("status") == "successful"
        return same

    def metric(self, name):
        """The value of an unlabelled metric in /metrics (or a labelled one, name with its
        labels as the server writes them), or None."""
        st, _, data = self.exchange("GET", "/metrics")
        for line in data.decode().splitlines():
            if line.startswith(name + " "):
                return float(line.split()[1])
        return None


class Server(Client):
    """An hsusimd of this script's: WORK/name holds its database jobs.db and stderr.log; args
    are its options (after --listen 127.0.0.1:0 --db ... --log-level warn, so they may
    override the log level)."""

    def __init__(self, name, *args):
        self.dir = os.path.join(WORK, name)
        shutil.rmtree(self.dir, ignore_errors=True)
        os.makedirs(self.dir)
        self.db = os.path.join(self.dir, "jobs.db")
        self.args = list(args)
        self.start()

    def start(self, *extra):
        """Starts the server (again), extra options after args; the port is read from its
        first line on stdout."""
        self.errf = open(os.path.join(self.dir, "stderr.log"), "a")
        self.proc = subprocess.Popen(
            [HSUSIMD, "--listen", "127.0.0.1:0", "--db", self.db, "--log-level", "warn"]
            + self.args + list(extra), stdout=subprocess.PIPE, stderr=self.errf)
        _started.append(self.proc)
        line = self.proc.stdout.readline().decode()
        m = re.search(r":(\d+)\s*$", line)
        if not m:
            raise SystemExit("hsusimd did not start: " + line + open(self.errf.name).read())
        self.port = int(m.group(1))

    def job_seq(self, jid):
        """The job's row number in the store (the key of its case rows)."""
        return db_rows(self.db, "SELECT seq FROM jobs WHERE id = ?", (jid,))[0][0]

    def log_events(self, msg, prefix=False):
        """The server's log lines (JSON objects) with this message (prefix: whose message
        starts with msg)."""
        ev = log_events(os.path.join(self.dir, "stderr.log"), msg)
        return ev if prefix else [e for e in ev if e.get("msg") == msg]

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


# Server.metric as a function of the server, metric(s, name), for scripts that pass servers around
metric = Client.metric


def log_events(path, prefix=""):
    """The JSON lines of the log file path (a server's stderr.log) whose "msg" starts with
    prefix (every one for ""); lines that are not JSON (a sanitizer's report) are passed over."""
    out = []
    with open(path, errors="replace") as f:
        for line in f:
            try:
                e = json.loads(line)
            except ValueError:
                continue
            if isinstance(e, dict) and e.get("msg", "").startswith(prefix):
                out.append(e)
    return out


def wait_for(pred, timeout=60, step=0.05):
    """Polls pred() every step seconds until it is true (True) or timeout seconds have passed
    (False)."""
    end = time.time() + timeout
    while time.time() < end:
        if pred():
            return True
        time.sleep(step)
    return False


class Post(tuple):
    """One request a Receiver got: the tuple (path, the recorded header's value, body) and
    `time`, when it arrived (time.time())."""


class Receiver:
    """A callback receiver: an HTTP server on 127.0.0.1 (port, else a free one) that records
    every POST as a Post in `got`, the value of `header` its second member (X-Hsusim-Job, the
    job a callback is about; Content-Type where a test checks the media type). Paths starting
    /redirect answer 307 to `redirect_to`, /error 500, every other 204. start=False leaves it
    down until start() (a receiver that comes up late); stop() takes it down.
    Faults: `mode` "error" answers 503 to every POST, "drop" closes the connection without an
    answer; `hold`, a function, is called with each Post (its `peer`: the sender's port)
    before the answer, the sender still waiting. A Post's `acked` tells whether it was
    answered 2xx with the sender still connected (a sender killed during a hold never saw the
    answer: at least once allows it to be sent again)."""

    def __init__(self, port=None, start=True, header="X-Hsusim-Job"):
        self.port = port or free_port()
        self.header = header
        self.got = []
        self.lock = threading.Lock()
        self.redirect_to = None
        self.mode = "ok"
        self.hold = None
        self.srv = None
        if start:
            self.start()

    def start(self):
        rec = self

        class H(http.server.BaseHTTPRequestHandler):
            def do_POST(self):
                body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                got = Post((self.path, self.headers.get(rec.header), body))
                got.time = time.time()
                got.peer = self.client_address[1]
                got.acked = False
                with rec.lock:
                    rec.got.append(got)
                if rec.hold:
                    rec.hold(got)
                if rec.mode == "drop":
                    self.close_connection = True
                    return
                code = 503 if rec.mode == "error" else 307 if self.path.startswith(
                    "/redirect") else 500 if self.path.startswith("/error") else 204
                try:
                    # the sender still there: nothing to read, or not its end of stream
                    r = select.select([self.connection], [], [], 0)[0]
                    alive = not r or self.connection.recv(1, socket.MSG_PEEK) != b""
                    self.send_response(code)
                    if code == 307:
                        self.send_header("Location", rec.redirect_to)
                    self.send_header("Content-Length", "0")
                    self.end_headers()
                    got.acked = alive and code == 204
                except OSError:
                    self.close_connection = True

            def log_message(self, *a):
                pass

        self.srv = http.server.ThreadingHTTPServer(("127.0.0.1", self.port), H)
        threading.Thread(target=self.srv.serve_forever, daemon=True).start()

    def stop(self):
        if self.srv:
            self.srv.shutdown()
            self.srv.server_close()
            self.srv = None

    def at(self, path):
        """What was posted to path, in order of arrival."""
        with self.lock:
            return [g for g in self.got if g[0] == path]

    def url(self, path):
        return "http://127.0.0.1:%d%s" % (self.port, path)


def write_file(path, text):
    """Writes text to the file path (its folder created if need be); returns path."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write(text)
    return path


def examples():
    """(file name, document) of every examples/*.json (below SOURCE_DIR), sorted by name: jobs
    ({"process", "inputs"}) and parameter sets ({"kind", ...})."""
    ex = os.path.join(SRC, "examples")
    out = []
    for f in sorted(os.listdir(ex)):
        if f.endswith(".json"):
            with open(os.path.join(ex, f)) as fh:
                out.append((f, json.load(fh)))
    return out


def proc_kb(pid, field):
    """A size field of /proc/PID/status in KiB (VmRSS: resident now, VmHWM: its peak), 0 if
    absent."""
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def kill9_after(s, rows, count, timeout=300):
    """Polls rows() (a job's case rows) until it holds count of them, SIGKILLs the server and
    returns the rows as the killed server left them."""
    end = time.time() + timeout
    while time.time() < end and len(rows()) < count:
        time.sleep(0.01)
    s.kill9()
    return rows()


def crash_midway(name, process, inputs, rows, count):
    """Starts a server WORK/name with one worker on the job (process, inputs) and SIGKILLs it
    once rows(db, seq) (the job's case rows) holds count of them: (the server, down, the job's
    id, its seq, the rows the killed server left)."""
    s = Server(name, "--workers", "1")
    st, d = s.submit(process, inputs)
    jid = d["jobID"]
    seq = s.job_seq(jid)
    return s, jid, seq, kill9_after(s, lambda: rows(s.db, seq), count)


def ride_study(samples, seed, road_seed, duration, outputs):
    """A `study` of `ride` (the torsion-bar bmp1 over an ISO 8608 class C road at 10 m/s, seed
    road_seed, duration s at 250 Hz): a Latin hypercube of samples cases (seed) over the
    suspension's stiffness, its damping (log scale) and the speed; outputs, the pointers kept."""
    return {"process": "ride",
            "base": {"vehicle": {"preset": "bmp1"},
                     "road": {"type": "iso8608", "class": "C", "speed": 10, "seed": road_seed},
                     "duration": duration, "output_rate": 250},
            "vary": [{"pointer": "/vehicle/suspension/stiffness", "range": [5e4, 2e5]},
                     {"pointer": "/vehicle/suspension/damping", "range": [2e3, 3e4],
                      "scale": "log"},
                     {"pointer": "/road/speed", "range": [5, 20]}],
            "design": {"type": "latin_hypercube", "samples": samples, "seed": seed},
            "outputs": outputs}


def run_watched(process, inputs, timeout, step):
    """Runs the job (process, inputs) on a new server WORK/spread with 2 workers, polling it
    every step seconds until it ends (at most timeout s); checks it is accepted (201) and
    succeeds: (the server, the job id, the progress values seen in order, those strictly
    between 0 and 100 sorted and without repeats)."""
    s = Server("spread", "--workers", "2")
    st, d = s.submit(process, inputs)
    check(st == 201, "%s submitted (201)" % process)
    jid = d["jobID"]
    doc, seen = s.progress_until_done(jid, timeout, step)
    check(doc["status"] == "successful", "the study succeeds on 2 workers (%s)" % doc["status"])
    return s, jid, seen, sorted(set(p for p in seen if 0 < p < 100))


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


def run_parts(parts, default):
    """The main of a test made of named parts (parts: name -> function): runs the parts named
    after WORK_DIR on the command line, else those of default, in order, each timed; then ends
    as run_tests does."""
    def timed(name):
        def run():
            print("--", name)
            t = time.time()
            parts[name]()
            print("   %s: %.1f s" % (name, time.time() - t))
        return run
    run_tests(*[timed(name) for name in sys.argv[4:] or default])


def run_tests(*tests):
    """A test script's main: runs the test functions in order (WORK created first), prints
    the number of failed checks and the time taken, and exits 1 if a check failed, else 0."""
    t0 = time.time()
    os.makedirs(WORK, exist_ok=True)
    for t in tests:
        t()
    print("%d failures, %.1f s" % (len(failures), time.time() - t0))
    sys.exit(1 if failures else 0)


def successful_once(lines, ids):
    """Whether each job of ids was logged "job finished" with outcome successful exactly once
    in the log lines (JSON objects, one a line, of all the worker nodes together): (the
    answer, {job: count} of those logged other than once)."""
    n = {}
    for line in lines:
        if '"job finished"' not in line:
            continue
        try:
            e = json.loads(line)
        except ValueError:
            continue
        if e.get("outcome") == "successful":
            n[e["job"]] = n.get(e["job"], 0) + 1
    odd = {j: n.get(j, 0) for j in ids if n.get(j, 0) != 1}
    return not odd, odd


# Callback test jobs (it_srv_callback, it_srv_pg_callbacks): a short sine that succeeds, one
# whose stroke is exceeded (fails), and a ride of `duration` s long enough to report progress
# several times (CVODE; the exact discretisation, the default for the torsion-bar vehicle, runs
# 400 s of road in 0.2 s, done before a second progress callback).
CB_SINE = {"excitation": {"type": "sine", "amplitude": 0.05, "frequency": 1.0}}
CB_STROKE = {"excitation": {"type": "sine", "amplitude": 0.2, "frequency": 1.0}}


def cb_ride(duration):
    return {"duration": duration, "road": {"type": "sine", "amplitude": 0.02, "wavelength": 8,
                                           "speed": 5}, "solver": {"method": "cvode"}}


class Podman:
    """podman in the project's own environment (deploy/podman-env.sh: its storage and
    configuration, runc, explicit ulimits, the debootstrapped base image made once), for the
    container tests. Calling it runs `podman ARGS` and returns its output (SystemExit on
    failure unless check_rc=False)."""

    def __init__(self):
        for tool in ("podman", "runc", "debootstrap"):
            if not shutil.which(tool):
                raise SystemExit("%s missing (deploy/install-deps.sh test installs it)" % tool)
        out = subprocess.run(["bash", "-c", "source '%s/deploy/podman-env.sh' >/dev/null && "
                              "env -0" % SRC], stdout=subprocess.PIPE, check=True).stdout
        self.env = dict(kv.split("=", 1) for kv in out.decode().split("\0") if "=" in kv)

    def __call__(self, *args, check_rc=True):
        return self.run(["podman"] + list(args), check_rc)

    def run(self, cmd, check_rc=True):
        """cmd (a podman-compose, say) in this environment: its output."""
        p = subprocess.run(cmd, env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        if check_rc and p.returncode != 0:
            raise SystemExit("%s: %s" % (" ".join(cmd), p.stdout.decode()[-2000:]))
        return p.stdout.decode()

    def build_images(self):
        """localhost/hsusim:latest (deploy/build-image.sh: podman's layer cache makes a second
        build of the same sources, by another test, a matter of seconds) and
        localhost/hsusim-postgres:15 (deploy/Containerfile.postgres)."""
        t0 = time.time()
        subprocess.run(["bash", os.path.join(SRC, "deploy", "build-image.sh"), SRC],
                       env=self.env, check=True, stdout=subprocess.DEVNULL)
        # the container tests run side by side (ctest -j2): one PostgreSQL image build at a
        # time (build-image.sh takes its own lock, another file, for the hsusim image)
        lock = os.path.join(self.env["HSUSIM_PODMAN_DIR"], "tmp", "build-postgres.lock")
        with open(lock, "w") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            self("build", "--format", "docker", "-f", os.path.join(SRC, "deploy",
                 "Containerfile.postgres"), "-t", "localhost/hsusim-postgres:15",
                 os.path.join(SRC, "deploy"))
        print("     images built in %.0f s" % (time.time() - t0))
