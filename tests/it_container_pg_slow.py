#!/usr/bin/python3
"""it_container_pg_slow.py - api, workers and PostgreSQL as containers in one podman pod (issue 15).

Usage: it_container_pg_slow.py BIN_DIR SOURCE_DIR WORK_DIR

Builds the hsusim image (deploy/build-image.sh) and the PostgreSQL image
(deploy/Containerfile.postgres, Debian's postgresql-15) with the project's podman environment
(deploy/podman-env.sh), then runs in one pod (one network namespace, published on a loopback
port): PostgreSQL with its data on a named volume and its password from a file, an api node
and two worker nodes (--lease 3), all as the compose file runs them (PGPASSWORD from the
secret file). Checks:
1. 40 jobs submitted through the api container are acknowledged;
2. a worker container is restarted with SIGKILL (podman restart -t 0) and the database
   container too (-t 0: no clean shutdown) while the jobs run;
3. every acknowledged job ends `successful`, its result byte for byte the host-built
   `hsusim run` of its stored inputs (the same sources, a second build), none lost.
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from srvlib import Client, Podman, check, failures, free_port  # noqa: E402

BIN, SRC, WORK = (os.path.abspath(a) for a in sys.argv[1:4])
os.makedirs(WORK, exist_ok=True)
TAG = "hsusim-pgpod-%d" % os.getpid()
podman = Podman()


def cleanup():
    podman("pod", "rm", "-f", "-t", "0", TAG, check_rc=False)
    podman("volume", "rm", "-f", TAG + "-pgdata", check_rc=False)


def short(i):
    return {"excitation": {"type": "sine", "amplitude": 0.04 + 0.01 * (i % 3), "frequency": 2.0,
                           "cycles": 20, "settle_cycles": 0}, "samples_per_cycle": 60}


def node(name, role, port, pw):
    cmd = ("PGPASSWORD=$(cat /run/secrets/pw) exec hsusimd --role %s --listen 0.0.0.0:%d "
           "--db postgresql://hsusim@127.0.0.1:5432/hsusim --workers 1 --lease 3" % (role, port))
    podman("run", "-d", "--pod", TAG, "--name", "%s-%s" % (TAG, name), "--read-only",
           "--tmpfs", "/tmp", "--cap-drop", "ALL", "--health-cmd", "none",
           "-v", "%s:/run/secrets/pw:ro" % pw, "--entrypoint", "/usr/bin/catatonit",
           "localhost/hsusim:latest", "--", "/bin/sh", "-c", cmd)


def main():
    podman.build_images()
    cleanup()
    pw = os.path.join(WORK, "db-password")
    with open(pw, "w") as f:
        f.write("pod-%d\n" % os.getpid())
    os.chmod(pw, 0o644)
    port = free_port()
    podman("pod", "create", "--name", TAG, "-p", "127.0.0.1:%d:8080" % port)
    podman("run", "-d", "--pod", TAG, "--name", TAG + "-pg", "--health-cmd", "none",
           "-e", "POSTGRES_PASSWORD_FILE=/run/secrets/pw", "-v", "%s:/run/secrets/pw:ro" % pw,
           "-v", "%s-pgdata:/var/lib/postgresql/data" % TAG, "localhost/hsusim-postgres:15")
    end = time.time() + 120
    while time.time() < end and "accepting connections" not in podman(
            "exec", TAG + "-pg", "pg_isready", "-h", "127.0.0.1", check_rc=False):
        time.sleep(0.5)
    node("api", "api", 8080, pw)
    node("w1", "worker", 8081, pw)
    node("w2", "worker", 8082, pw)
    api = Client(port)
    end = time.time() + 60
    while time.time() < end:
        try:
            if api.req("GET", "/readyz")[0] == 200:
                break
        except OSError:
            pass
        time.sleep(0.3)
    check(api.req("GET", "/readyz")[0] == 200, "api container ready on PostgreSQL")
    ids = []
    for i in range(40):
        st, d = api.req("POST", "/processes/hsu-sine/execution", {"inputs": short(i)},
                        {"Prefer": "respond-async"})
        if st == 201:
            ids.append(json.loads(d)["jobID"])
    check(len(ids) == 40, "40 jobs acknowledged (%d)" % len(ids))
    time.sleep(1)
    podman("restart", "-t", "0", TAG + "-w1")
    podman("restart", "-t", "0", TAG + "-pg")
    print("     restarted a worker container and the database container")
    done = api.wait_all(ids, 600)
    ok = sum(v == "successful" for v in done.values())
    check(ok == 40, "every acknowledged job successful after the restarts (%d)" % ok)
    same = api.same_as_cli(ids)
    check(same == 40, "results byte-equal to the host-built `hsusim run` (%d of 40)" % same)


try:
    main()
finally:
    cleanup()
if failures:
    print("%d check(s) failed" % len(failures))
    sys.exit(1)
print("all checks passed")
