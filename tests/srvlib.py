"""srvlib.py - the helpers hsusimd's Python tests share (imported, never run by itself).

Every tests/it_*.py that talks to a server does `import srvlib` (tests/ on sys.path): it reads
BIN_DIR SOURCE_DIR WORK_DIR from the test's command line, starts hsusimd on an ephemeral port
(`Server`: requests, submit, wait, SIGKILL, SIGTERM), counts checks (`check`, `failures`) and
kills every server it started at exit.
"""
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
