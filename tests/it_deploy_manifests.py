#!/usr/bin/python3
"""it_deploy_manifests.py - the deployment files parse and agree with each other and with hsusimd.

Usage: it_deploy_manifests.py BIN_DIR SOURCE_DIR WORK_DIR   (~1 s; python3-yaml)

No cluster and no container engine here: the Kubernetes manifests (deploy/k8s/, scale-out/)
and the compose files are parsed (YAML) and cross-checked, which catches what a typo would
break without a cluster to apply them to:
1. Every manifest document has apiVersion, kind and metadata.name; every Deployment's
   selector matches its pod template's labels; every Service selects a Deployment's pods and
   its targetPort names a port of that Deployment's container; probes name declared ports.
2. Every secretKeyRef names a Secret and key defined in the manifests; every hsusimd container
   runs `hsusimd` with a --role the server knows and only options `hsusimd --help` lists.
3. The worker HPA scales the worker Deployment on an external metric that hsusimd's /metrics
   really exposes (an api node started here on SQLite, a 5-case study queued and no worker:
   the metric counts 5), and its prometheus-adapter rule in the comments names the same series.
4. compose-pg.yaml: PostgreSQL, two api nodes on distinct host ports, three workers, every
   node's HSUSIM_DB pointing at the postgres service; compose.yaml: one node.
"""
import os
import re
import subprocess
import sys

import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import srvlib  # noqa: E402
from srvlib import BIN, SRC, WORK, Server, check  # noqa: E402

DEPLOY = os.path.join(SRC, "deploy")


def load_all(path):
    with open(path) as f:
        return [d for d in yaml.safe_load_all(f) if d]


def hsusimd_options():
    """The long options `hsusimd --help` lists, and the roles it names."""
    out = subprocess.run([os.path.join(BIN, "hsusimd"), "--help"], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT).stdout.decode()
    return set(re.findall(r"(--[a-z][a-z-]+)", out))


def manifests():
    docs = []
    for root, _, files in os.walk(os.path.join(DEPLOY, "k8s")):
        for f in sorted(files):
            if f.endswith(".yaml"):
                for d in load_all(os.path.join(root, f)):
                    docs.append((os.path.relpath(os.path.join(root, f), DEPLOY), d))
    return docs


def containers(doc):
    spec = doc.get("spec", {}).get("template", {}).get("spec", {})
    return spec.get("containers", [])


def check_k8s(options):
    docs = manifests()
    check(len(docs) >= 8, "%d Kubernetes documents parsed" % len(docs))
    bad = [f for f, d in docs if not (d.get("apiVersion") and d.get("kind")
                                      and d.get("metadata", {}).get("name"))]
    check(not bad, "every document has apiVersion, kind, metadata.name (%s)" % bad)
    by_kind = {}
    for f, d in docs:
        by_kind.setdefault(d["kind"], {})[(f.split("/")[1] if f.count("/") > 1 else "",
                                           d["metadata"]["name"])] = d
    deps = dict(by_kind.get("Deployment", {}))
    deps.update(by_kind.get("StatefulSet", {}))
    for key, d in deps.items():
        sel = d["spec"]["selector"]["matchLabels"]
        labels = d["spec"]["template"]["metadata"]["labels"]
        check(all(labels.get(k) == v for k, v in sel.items()),
              "%s %s: the selector matches its pods' labels" % (d["kind"], key))
        for c in containers(d):
            ports = {p.get("name") for p in c.get("ports", [])} | \
                    {p.get("containerPort") for p in c.get("ports", [])}
            for probe in ("readinessProbe", "livenessProbe"):
                pr = c.get(probe, {})
                port = (pr.get("httpGet") or pr.get("tcpSocket") or {}).get("port")
                if pr and port is not None:
                    check(port in ports, "%s %s: %s port %s declared" % (key, c["name"], probe,
                                                                         port))
    for key, svc in by_kind.get("Service", {}).items():
        sel = svc["spec"].get("selector", {})
        target = [d for k, d in deps.items() if k[0] == key[0] and all(
            d["spec"]["template"]["metadata"]["labels"].get(a) == b for a, b in sel.items())]
        check(len(target) == 1, "Service %s selects one workload's pods" % (key,))
        if target:
            names = {p.get("name") for c in containers(target[0]) for p in c.get("ports", [])}
            nums = {p.get("containerPort") for c in containers(target[0])
                    for p in c.get("ports", [])}
            for p in svc["spec"]["ports"]:
                t = p.get("targetPort", p["port"])
                check(t in names or t in nums, "Service %s: targetPort %s is a container port"
                      % (key, t))
    secrets = {}
    for key, s in by_kind.get("Secret", {}).items():
        secrets[key[1]] = set(s.get("stringData", {})) | set(s.get("data", {}))
    roles = {}
    for key, d in deps.items():
        for c in containers(d):
            for e in c.get("env", []):
                ref = e.get("valueFrom", {}).get("secretKeyRef")
                if ref:
                    check(ref["key"] in secrets.get(ref["name"], ()),
                          "%s: secret %s key %s defined" % (key, ref["name"], ref["key"]))
            args = c.get("args") or c.get("command") or []
            if args and args[0] == "hsusimd":
                unknown = [a for a in args if a.startswith("--") and a not in options]
                check(not unknown, "%s: every hsusimd option is one --help lists (%s)"
                      % (key, unknown))
                role = args[args.index("--role") + 1] if "--role" in args else "all"
                check(role in ("api", "worker", "all"), "%s: role %s" % (key, role))
                roles[key] = role
    check(sorted(r for k, r in roles.items() if k[0] == "scale-out") == ["api", "worker"],
          "scale-out: one api and one worker Deployment (%s)" % roles)
    hpas = list(by_kind.get("HorizontalPodAutoscaler", {}).values())
    check(len(hpas) == 1, "one HorizontalPodAutoscaler")
    hpa = hpas[0]
    ref = hpa["spec"]["scaleTargetRef"]
    worker = [d for k, d in deps.items() if roles.get(k) == "worker"]
    check(ref["kind"] == "Deployment" and worker and ref["name"] ==
          worker[0]["metadata"]["name"], "the HPA scales the worker Deployment (%s)"
          % ref["name"])
    metric = hpa["spec"]["metrics"][0]["external"]["metric"]["name"]
    with open(os.path.join(DEPLOY, "k8s", "scale-out", "worker-hpa.yaml")) as f:
        rule = re.search(r"seriesQuery: '([a-z_]+)'", f.read())
    return metric, rule.group(1) if rule else None


def check_metric(metric, series):
    check(series == metric, "the adapter rule publishes the series %s as %s" % (series, metric))
    s = Server("manifests", "--role", "api")
    try:
        study = {"process": "ride-modes", "base": {"vehicle": {"preset": "bmp1-torsion-bar"}},
                 "vary": [{"pointer": "/vehicle/suspension/stiffness",
                           "range": [1e5, 3e5], "count": 5}]}
        st, _ = s.submit("study", study)
        check(st == 201, "a 5-case study queued on a node without workers (%d)" % st)
        v = s.metric(metric)
        check(v == 5, "/metrics exposes %s, the study counted as its 5 cases (%s)" % (metric, v))
    finally:
        s.stop()


def check_compose():
    with open(os.path.join(DEPLOY, "compose-pg.yaml")) as f:
        # the file's variables at their defaults, as compose reads it with none of them set
        c = yaml.safe_load(re.sub(r"\$\{\w+:-([^}]*)\}", r"\1", f.read()))
    svc = c["services"]
    check("postgres" in svc, "compose-pg: a postgres service")
    role = {}
    for name, s in svc.items():
        ep = " ".join(s.get("entrypoint") or s.get("command") or [])
        m = re.search(r"hsusimd --role (\w+)", ep)
        if m:
            role[name] = m.group(1)
            db = (s.get("environment") or {}).get("HSUSIM_DB", "")
            check(db.startswith("postgresql://") and "@postgres:" in db,
                  "compose-pg %s: HSUSIM_DB names the postgres service (%s)" % (name, db))
            check(s.get("depends_on", {}).get("postgres", {}).get("condition") ==
                  "service_healthy", "compose-pg %s waits for a healthy database" % name)
    apis = [n for n, r in role.items() if r == "api"]
    workers = sum(svc[n].get("deploy", {}).get("replicas", 1) for n, r in role.items()
                  if r == "worker")
    check(len(apis) == 2 and workers == 3, "compose-pg: two api nodes, three workers (%s, %d)"
          % (apis, workers))
    hostports = [p.split(":")[-2] for n in apis for p in svc[n].get("ports", [])]
    check(len(hostports) == 2 and len(set(hostports)) == 2,
          "compose-pg: the api nodes on distinct host ports (%s)" % hostports)
    check("healthcheck" in svc["postgres"] or "HEALTHCHECK" in open(
        os.path.join(DEPLOY, "Containerfile.postgres")).read(),
        "compose-pg: the database has a health check (service_healthy needs one)")
    with open(os.path.join(DEPLOY, "compose.yaml")) as f:
        one = yaml.safe_load(f)
    check(len(one["services"]) == 1, "compose.yaml: one node")


def check_all():
    metric, series = check_k8s(hsusimd_options())
    check_metric(metric, series)
    check_compose()


if __name__ == "__main__":
    srvlib.run_tests(check_all)
