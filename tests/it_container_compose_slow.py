#!/usr/bin/python3
"""it_container_compose_slow.py - deploy/compose-pg.yaml as written, with Debian's podman-compose.

Usage: it_container_compose_slow.py BIN_DIR SOURCE_DIR WORK_DIR

Brings the compose project of deploy/compose-pg.yaml up with podman-compose (project name of
the test's own, `--no-build`: the images the container tests build, localhost/hsusim:latest
and localhost/hsusim-postgres:15, from podman's layer cache when another container test built
them in the same run; no registry). The file's variables give the password file (in WORK), the
two api nodes' loopback ports and a 3 s lease (the default 30 s would make the test wait out a
killed worker's lease). PostgreSQL, api-1, api-2 and three workers, as the file has them.
Checks:
1. both api nodes ready; 30 jobs submitted alternately through api-1 and api-2, all
   acknowledged (201);
2. once the first has ended, with others running or queued, a worker container is restarted
   with SIGKILL (podman restart -t 0), then the database container (no clean shutdown);
3. every acknowledged job ends `successful`, seen through either api node, exactly once (the
   "job finished" lines of the three workers' logs), its result byte for byte the host-built
   `hsusim run` of its stored inputs;
4. `podman-compose down -v` and the test's removal of what podman-compose 1.0.3 leaves (its
   network) leave no container, volume or network of the project behind.
Without podman-compose, or when the nodes cannot find the database by name (podman's CNI
backend resolves container names only with the dnsname plugin), it says so and fails.
"""
import os
import shutil
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from srvlib import SRC, WORK, Client, Podman, check, free_port, run_tests, successful_once, wait_for  # noqa: E402

PROJECT = "hsusimct%d" % os.getpid()
COMPOSE = os.path.join(SRC, "deploy", "compose-pg.yaml")
LABEL = "label=io.podman.compose.project=" + PROJECT
podman = Podman()


def compose(*args, check_rc=True):
    return podman.run(["podman-compose", "-p", PROJECT, "-f", COMPOSE] + list(args), check_rc)


def left_behind():
    """The project's containers, volumes and networks podman still has."""
    return (podman("ps", "-a", "-q", "--filter", LABEL).split() +
            podman("volume", "ls", "-q", "--filter", LABEL).split() +
            [n for n in podman("network", "ls", "--format", "{{.Name}}").split()
             if n.startswith(PROJECT + "_")])


def teardown():
    """podman-compose down -v, then what 1.0.3's down does not remove: its network (and any
    container a failed run left restarting)."""
    t0 = time.time()
    compose("down", "-v", "-t", "5", check_rc=False)
    podman("network", "rm", "-f", PROJECT + "_default", check_rc=False)
    for c in podman("ps", "-a", "-q", "--filter", LABEL).split():
        podman("rm", "-f", "-t", "0", c, check_rc=False)
    for v in podman("volume", "ls", "-q", "--filter", LABEL).split():
        podman("volume", "rm", "-f", v, check_rc=False)
    print("     down in %.0f s" % (time.time() - t0))


def job(i):
    """About 0.3 s of computing (120 cycles): 30 of them keep the six worker threads busy for
    seconds, so that the restarts come while jobs run and wait."""
    return {"excitation": {"type": "sine", "amplitude": 0.04 + 0.01 * (i % 3), "frequency": 2.0,
                           "cycles": 120, "settle_cycles": 0}, "samples_per_cycle": 60}


def ended(c, jid):
    return (c.status(jid) or {}).get("status") in ("successful", "failed", "dismissed")


def ready(c):
    try:
        return c.req("GET", "/readyz")[0] == 200
    except OSError:
        return False


def main():
    if not shutil.which("podman-compose"):
        raise SystemExit("podman-compose missing (deploy/install-deps.sh test installs it)")
    print("    ", [l for l in podman.run(["podman-compose", "version"]).splitlines()
                    if "compose" in l][:1])
    podman.build_images()
    pw = os.path.join(WORK, "db-password")
    with open(pw, "w") as f:
        f.write("compose-%d\n" % os.getpid())
    os.chmod(pw, 0o644)
    ports = [free_port(), free_port()]
    podman.env.update(HSUSIM_DB_PASSWORD_FILE=pw, HSUSIM_API1_PORT=str(ports[0]),
                      HSUSIM_API2_PORT=str(ports[1]), HSUSIM_LEASE="3")
    t0 = time.time()
    compose("up", "-d", "--no-build")
    names = podman("ps", "--filter", LABEL, "--format", "{{.Names}}").split()
    print("     up in %.0f s: %s" % (time.time() - t0, " ".join(sorted(names))))
    check(len(names) == 6, "six containers: postgres, api-1, api-2, three workers (%d)" % len(names))
    api = [Client(p) for p in ports]
    both = wait_for(lambda: all(ready(c) for c in api), timeout=120, step=0.5)
    if not both:
        log = podman("logs", "--tail", "3", PROJECT + "_api-1_1", check_rc=False)
        if "could not translate host name" in log:
            print("     the api node cannot resolve \"postgres\": podman's CNI network has no DNS "
                  "without golang-github-containernetworking-plugin-dnsname (install-deps.sh)")
        print(log)
    check(both, "both api nodes ready on PostgreSQL (through the service name `postgres`)")
    ids = []
    for i in range(30):
        st, d = api[i % 2].submit("hsu-sine", job(i))
        if st == 201:
            ids.append(d["jobID"])
    check(len(ids) == 30, "30 jobs acknowledged, alternately by api-1 and api-2 (%d)" % len(ids))
    wait_for(lambda: any(ended(api[0], j) for j in ids), timeout=120, step=0.2)
    podman("restart", "-t", "0", PROJECT + "_worker_1")
    left = sum(not ended(api[0], j) for j in ids)
    podman("restart", "-t", "0", PROJECT + "_postgres_1")
    check(0 < left < len(ids), "worker_1 restarted (SIGKILL) mid-run, then postgres_1: %d of %d "
          "jobs not ended yet" % (left, len(ids)))
    done = api[1].wait_all(ids, 300)
    ok = sum(v == "successful" for v in done.values())
    check(ok == len(ids), "every acknowledged job successful after the restarts (%d)" % ok)
    seen = sum(1 for j in ids if (api[0].status(j) or {}).get("status") == "successful")
    check(seen == len(ids), "api-1 answers for the jobs api-2 acknowledged, and back (%d)" % seen)
    logs = "".join(podman("logs", "%s_worker_%d" % (PROJECT, k), check_rc=False)
                   for k in (1, 2, 3))
    once, odd = successful_once(logs.splitlines(), ids)
    check(once, "each job logged successful exactly once by the three workers (otherwise: %s)"
          % odd)
    same = api[0].same_as_cli(ids)
    check(same == len(ids), "results byte-equal to the host-built `hsusim run` (%d of %d)"
          % (same, len(ids)))
    teardown()
    rest = left_behind()
    check(not rest, "nothing of the project left after down (%s)" % rest)


try:
    run_tests(main)
finally:
    if left_behind():
        teardown()
