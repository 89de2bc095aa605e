"""pglib.py - a throw-away PostgreSQL server for hsusim's tests (imported, or run as a wrapper).

`Postgres(workdir)` runs Debian's postgresql-15 binaries (initdb, pg_ctl) as the `postgres`
user when the test runs as root (the server refuses to run as root; its folder is then a fresh
one in the system's temporary directory, no host folder's mode is changed), else as the current
user: a new cluster in a temporary folder, listening on a free loopback port (and a Unix socket
in the same folder, nowhere else). Authentication is `trust` for local and loopback
connections: the cluster holds only test data, lives for one test and listens on loopback only
(a test that moves a worker into a network namespace gives it a veth address of its own); a
machine shared with untrusted local users should not run the PostgreSQL tests. fsync is off
unless fsync=True (the benchmarks): the tests kill and restart the server process
(-m immediate), which the OS page cache survives; fsync only matters for a power loss. `uri` is the libpq connection URI;
`stop(mode)`, `start()`, `createdb(name)`; the cluster is removed at exit.

As a wrapper (how test_srv_store runs against PostgreSQL):
    python3 pglib.py WORKDIR -- COMMAND ARGS...
starts a cluster, runs COMMAND with HSUSIM_TEST_PG_URI set to a fresh database's URI, stops
the cluster and exits with COMMAND's status.
"""
import atexit
import glob
import os
import pwd
import shutil
import socket
import subprocess
import sys
import tempfile
import time


def pg_bindir():
    """The newest installed PostgreSQL's binaries (Debian: /usr/lib/postgresql/N/bin)."""
    dirs = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"),
                  key=lambda p: int(p.split("/")[-3]) if p.split("/")[-3].isdigit() else 0)
    if not dirs:
        raise SystemExit("pglib: no PostgreSQL server binaries (install postgresql-15)")
    return os.path.dirname(dirs[-1])


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Postgres:
    def __init__(self, workdir=None, port=None, listen="127.0.0.1", fsync=False, also=()):
        self.bin = pg_bindir()
        self.port = port or free_port()
        self.listen = listen
        self.user = None
        if os.getuid() == 0:
            # the server runs as postgres, which must reach its folder: a fresh folder in the
            # system's temporary directory (world-searchable), so that no folder of the host
            # (the work dir's parents) has its mode changed
            self.user = "postgres"
            pw = pwd.getpwnam("postgres")
            self.dir = tempfile.mkdtemp(prefix="hsusim-pg-")
            os.chown(self.dir, pw.pw_uid, pw.pw_gid)
        else:
            os.makedirs(workdir or tempfile.gettempdir(), exist_ok=True)
            self.dir = os.path.abspath(tempfile.mkdtemp(prefix="pg-", dir=workdir))
        self.data = os.path.join(self.dir, "data")
        self._run("initdb", "-D", self.data, "-A", "trust", "-U", "postgres", "--no-sync",
                  "-E", "UTF8", "--locale", "C")
        with open(os.path.join(self.data, "postgresql.conf"), "a") as f:
            f.write("listen_addresses = '%s'\nport = %d\nunix_socket_directories = '%s'\n"
                    "fsync = %s\nfull_page_writes = %s\nmax_connections = 200\n"
                    "log_min_messages = warning\n" % (",".join([listen] + [a for a, _ in also]),
                                                      self.port, self.dir,
                                                      "on" if fsync else "off",
                                                      "on" if fsync else "off"))
        # also: (address, network) pairs to listen on too and to trust clients from
        with open(os.path.join(self.data, "pg_hba.conf"), "a") as f:
            for _, net in also:
                f.write("host all all %s trust\n" % net)
        atexit.register(self.destroy)
        self.start()

    def _run(self, prog, *args, check=True):
        cmd = [os.path.join(self.bin, prog)] + list(args)
        if self.user:
            cmd = ["runuser", "-u", self.user, "--"] + cmd
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=self.dir)
        if check and p.returncode != 0:
            raise SystemExit("pglib: %s failed:\n%s" % (prog, p.stdout.decode(errors="replace")))
        return p

    @property
    def uri(self):
        return self.uri_for("postgres")

    def uri_for(self, db, host=None):
        return "postgresql://postgres@%s:%d/%s" % (host or self.listen, self.port, db)

    def start(self):
        self._run("pg_ctl", "-D", self.data, "-l", os.path.join(self.dir, "server.log"),
                  "-w", "-t", "60", "start")

    def stop(self, mode="fast"):
        self._run("pg_ctl", "-D", self.data, "-m", mode, "-w", "-t", "60", "stop", check=False)

    def psql(self, sql, db="postgres"):
        p = self._run("psql", "-h", self.dir, "-p", str(self.port), "-U", "postgres", "-d", db,
                      "-At", "-v", "ON_ERROR_STOP=1", "-c", sql)
        return p.stdout.decode().strip()

    def createdb(self, name):
        self.psql('CREATE DATABASE "%s"' % name)
        return self.uri_for(name)

    def destroy(self):
        if os.path.isdir(self.data):
            self.stop("immediate")
        shutil.rmtree(self.dir, ignore_errors=True)


def main():
    if len(sys.argv) < 4 or sys.argv[2] != "--":
        raise SystemExit("usage: pglib.py WORKDIR -- COMMAND ARGS...")
    pg = Postgres(sys.argv[1])
    env = dict(os.environ, HSUSIM_TEST_PG_URI=pg.createdb("t%d" % int(time.time() * 1000)))
    rc = subprocess.call(sys.argv[3:], env=env)
    pg.destroy()
    sys.exit(rc)


if __name__ == "__main__":
    main()
