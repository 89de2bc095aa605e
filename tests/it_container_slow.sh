#!/usr/bin/env bash
# it_container_slow.sh: the containerised deployment, end to end (issue 5, CONTAINERS.md).
#
# Builds deploy/Containerfile with podman (base image from debootstrap, made once and cached
# by deploy/podman-env.sh; deploy/build-image.sh), and checks:
#   0. compose.yaml and the Kubernetes manifests agree with the image (paths, port, user,
#      probes, PVC); the systemd unit passes `systemd-analyze verify` and scores at most 2.0
#      on `systemd-analyze security`;
#   then, on a loopback port with a named volume:
#   1. the image: under 150 MB, non-root user, HEALTHCHECK, port 8080, volume, no MPI/PETSc
#      or -dev package inside, every shared library resolved;
#   2. the probes the Kubernetes manifests name (/healthz, /readyz) answer 200 and
#      `podman healthcheck run` passes;
#   3. over HTTP: the paper's sweep (35 cases) and one hsu-sine, submitted async, polled to
#      `successful`; the results checked against the host-built CLI on the same inputs (same
#      code, a second build) and against the second law (every cycle dissipates energy > 0);
#   4. `podman stop` while a job runs: exit code 0, a drain/shutdown log line;
#   5. a NEW container on the same volume, run as compose.yaml runs it (its command, token
#      secret, read-only root, no capabilities): tokens enforced, the jobs and results are
#      still there byte for byte, and the job that was running when stopped ends successful.
# Figures (image size, build time) go to WORK_DIR/container-figures.txt and stdout.
# Usage: bash it_container_slow.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
BIN=$(cd "$1" && pwd); SRC=$(cd "$2" && pwd); WORK=$3
mkdir -p "$WORK"; WORK=$(cd "$WORK" && pwd)
PY=/usr/bin/python3
IMAGE=localhost/hsusim:latest
TAG=hsusim-it-$$
CTR=$TAG; VOL=$TAG-data
pass=0; fail=0
ok()   { pass=$((pass + 1)); echo "ok   - $*"; }
bad()  { fail=$((fail + 1)); echo "FAIL - $*"; }
die()  { echo "FAIL - $*"; echo "0 passed, 1 failed"; exit 1; }
check() { local what=$1; shift; if "$@"; then ok "$what"; else bad "$what"; fi; }

for tool in podman runc debootstrap curl; do
  command -v "$tool" >/dev/null || die "$tool missing (deploy/install-deps.sh test installs it)"
done
[ -x "$BIN/hsusim" ] || die "host CLI $BIN/hsusim not built"
[ -x "$BIN/hsusimd" ] || die "host server $BIN/hsusimd not built"

# shellcheck source=../deploy/podman-env.sh
source "$SRC/deploy/podman-env.sh" || die "podman environment"

cleanup() {
  podman rm -f -t 0 "$CTR" >/dev/null 2>&1 || true
  podman volume rm -f "$VOL" >/dev/null 2>&1 || true
}
trap cleanup EXIT

# ---- 0. the other deployment files agree with the image and with each other
if $PY - "$SRC/deploy" <<'PYEOF'
import sys, yaml
d = sys.argv[1]
fails = []
def need(cond, what):
    if not cond: fails.append(what)
c = yaml.safe_load(open(f"{d}/compose.yaml"))
svc = c["services"]["hsusimd"]
need(any(str(p).startswith("127.0.0.1:") and str(p).endswith(":8080") for p in svc["ports"]), "compose: port 8080 on loopback")
need(any(str(v).endswith(":/var/lib/hsusim") for v in svc["volumes"]), "compose: volume on /var/lib/hsusim")
vol = [str(v).split(":")[0] for v in svc["volumes"]][0]
need(vol in (c.get("volumes") or {}), "compose: named volume declared")
need("hsusim_token" in svc["secrets"] and "hsusim_token" in c["secrets"], "compose: token secret")
cmd = svc["command"]
need(cmd[cmd.index("--token-file") + 1] == "/run/secrets/hsusim_token", "compose: --token-file is the secret's path")
need(cmd[cmd.index("--db") + 1].startswith("/var/lib/hsusim/"), "compose: database on the volume")
docs = {}
for f in ("deployment", "pvc", "service"):
    for doc in yaml.safe_load_all(open(f"{d}/k8s/{f}.yaml")):
        docs[doc["kind"]] = doc
dep, pvc, svc2 = docs["Deployment"], docs["PersistentVolumeClaim"], docs["Service"]
spec = dep["spec"]
need(spec["replicas"] == 1, "k8s: one replica (SQLite has one writer)")
need(spec["strategy"]["type"] == "Recreate", "k8s: Recreate strategy")
pod = spec["template"]["spec"]
ctr = pod["containers"][0]
vols = {v["name"]: v for v in pod["volumes"]}
mounts = {m["mountPath"]: m["name"] for m in ctr["volumeMounts"]}
need(vols[mounts["/var/lib/hsusim"]]["persistentVolumeClaim"]["claimName"] == pvc["metadata"]["name"], "k8s: the PVC is mounted on /var/lib/hsusim")
need(pod["securityContext"]["runAsUser"] == 10001 and pod["securityContext"]["runAsNonRoot"], "k8s: runs as the image's user 10001")
args = ctr["args"]
need(args[args.index("--db") + 1].startswith("/var/lib/hsusim/"), "k8s: database on the PVC")
tok = args[args.index("--token-file") + 1]
need(any(tok.startswith(p + "/") for p in mounts), "k8s: --token-file inside a mounted volume")
need(ctr["readinessProbe"]["httpGet"]["path"] == "/readyz" and ctr["livenessProbe"]["httpGet"]["path"] == "/healthz", "k8s: probes on /readyz and /healthz")
need(svc2["spec"]["selector"] == spec["selector"]["matchLabels"], "k8s: the Service selects the Deployment's pods")
ports = {p["name"]: p["containerPort"] for p in ctr["ports"]}
need(ports.get(svc2["spec"]["ports"][0]["targetPort"]) == 8080, "k8s: the Service targets port 8080")
for f in fails: print("   ", f)
sys.exit(1 if fails else 0)
PYEOF
then ok "compose.yaml and the Kubernetes manifests agree with the image and each other"
else bad "compose.yaml / Kubernetes manifests consistency"; fi
if command -v systemd-analyze >/dev/null; then
  sed "s|/usr/local/bin/hsusimd|$BIN/hsusimd|g" "$SRC/deploy/hsusimd.service" >"$WORK/hsusimd.service"
  check "systemd-analyze verify accepts hsusimd.service" systemd-analyze verify "$WORK/hsusimd.service"
  exposure=$(systemd-analyze security --offline=yes "$WORK/hsusimd.service" 2>/dev/null | awk '/Overall exposure level/ {print $(NF-2)}')
  echo "systemd exposure level of hsusimd.service: $exposure" | tee -a "$WORK/container-figures.txt"
  # systemd's scale is 0 (best) to 10; up to 2.0 it calls "OK". The unit scores about 1.1.
  quiet() { "$@" >/dev/null 2>&1; }
  check "hsusimd.service hardening: exposure $exposure at most 2.0" \
    quiet systemd-analyze security --offline=yes --threshold=20 "$WORK/hsusimd.service"
else
  bad "systemd-analyze missing: the systemd unit is not checked"
fi

# ---- 1. build (deploy/build-image.sh stages a fixed-mtime context so the layer cache works)
t0=$(date +%s.%N)
new_id=$(HSUSIM_BUILD_LOG="$WORK/build.log" bash "$SRC/deploy/build-image.sh" "$SRC" "$IMAGE") \
  || die "podman build (log: $WORK/build.log)"
t1=$(date +%s.%N)
build_s=$($PY -c "print(round($t1 - $t0, 1))")
cached_steps=$(grep -c -- '--> Using cache' "$WORK/build.log" || true)
size=$(podman image inspect --format '{{.Size}}' "$IMAGE")
size_mb=$($PY -c "print(round($size / 1e6, 1))")
{
  echo "image $IMAGE id ${new_id:0:12}"
  echo "image_size_bytes $size"
  echo "image_size_MB $size_mb"
  echo "build_seconds $build_s (steps from cache: $cached_steps)"
} | tee "$WORK/container-figures.txt"
check "image size ${size_mb} MB under 150 MB" [ "$size" -lt 150000000 ]

cfg=$(podman image inspect --format '{{.Config.User}}|{{json .Config.ExposedPorts}}|{{json .Config.Volumes}}' "$IMAGE")
hc=$(podman image inspect --format '{{json .Config.Healthcheck}}' "$IMAGE")
check "image runs as the non-root user hsusim" [ "${cfg%%|*}" = hsusim ]
check "image exposes 8080/tcp" grep -q '8080/tcp' <<<"$cfg"
check "image declares the volume /var/lib/hsusim" grep -q '/var/lib/hsusim' <<<"$cfg"
check "image HEALTHCHECK asks /healthz" grep -q '/healthz' <<<"$hc"

inside=$(podman run --rm --entrypoint /bin/sh "$IMAGE" -c \
  'id -u; dpkg-query -W -f "\${Package}\n" | grep -E -- "-dev$|petsc|mpi|^(gcc|cpp|g\+\+|gfortran)(-[0-9]+)?$|^cmake" || true;
   ldd /usr/local/bin/hsusimd /usr/local/bin/hsusim | grep -c "not found" || true;
   test -s /usr/share/javascript/chart.js/chart.min.js && echo chart-ok')
uid=$(sed -n 1p <<<"$inside")
check "container user id is not 0 (got $uid)" [ "$uid" != 0 ]
if grep -qE -- '[a-z]' <<<"$(sed -n '2,$p' <<<"$inside" | grep -v chart-ok)"; then
  bad "runtime image holds build packages: $(sed -n '2,$p' <<<"$inside" | grep -v chart-ok | grep '[a-z]' | tr '\n' ' ')"
else
  ok "runtime image holds no -dev, compiler, MPI or PETSc package"
fi
check "every shared library of hsusimd and hsusim resolves" grep -qx 0 <<<"$(sed -n '2,$p' <<<"$inside" | grep -x '[0-9]*' | tail -1)"
check "Chart.js from libjs-chart.js is installed in the image" grep -q chart-ok <<<"$inside"

# ---- 2. run on a loopback port with a named volume
port=$($PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
URL=http://127.0.0.1:$port
podman volume create "$VOL" >/dev/null
# start_ctr [PODMAN RUN OPTIONS...] [-- COMMAND...]: the image on the volume and the port.
start_ctr() {
  local opts=() cmd=()
  while [ $# -gt 0 ] && [ "$1" != -- ]; do opts+=("$1"); shift; done
  [ "${1:-}" = -- ] && { shift; cmd=("$@"); }
  podman rm -f -t 0 "$CTR" >/dev/null 2>&1 || true
  # No systemd here to schedule the HEALTHCHECK timer: it is run by hand below.
  podman run -d --name "$CTR" --health-interval disable --stop-timeout 60 -p "127.0.0.1:$port:8080" \
    -v "$VOL:/var/lib/hsusim" "${opts[@]}" "$IMAGE" "${cmd[@]}" >/dev/null || return 1
  local i
  for i in $(seq 1 100); do
    if curl -fsS -o /dev/null "$URL/healthz" 2>/dev/null; then return 0; fi
    sleep 0.1
  done
  podman logs "$CTR" | tail -20
  return 1
}
t0=$(date +%s.%N)
start_ctr || die "container did not answer /healthz on $URL"
t1=$(date +%s.%N)
echo "container start to /healthz 200: $($PY -c "print(round($t1 - $t0, 2))") s" | tee -a "$WORK/container-figures.txt"

# The probe paths exactly as the Kubernetes manifest and the compose file name them.
mapfile -t probes < <($PY - "$SRC/deploy/k8s/deployment.yaml" <<'EOF'
import sys, yaml
for doc in yaml.safe_load_all(open(sys.argv[1])):
    for c in doc["spec"]["template"]["spec"]["containers"]:
        for p in ("readinessProbe", "livenessProbe"):
            print(c[p]["httpGet"]["path"])
EOF
)
check "the manifest names a readiness and a liveness probe" [ "${#probes[@]}" -eq 2 ]
for p in "${probes[@]}"; do
  code=""
  for _ in $(seq 1 50); do
    code=$(curl -s -o /dev/null -w '%{http_code}' "$URL$p" || true)
    [ "$code" = 200 ] && break
    sleep 0.1
  done
  check "manifest probe $p answers 200 (got $code)" [ "$code" = 200 ]
done
check "podman healthcheck run passes" podman healthcheck run "$CTR"
code=$(curl -s -o "$WORK/index.html" -w '%{http_code}' -H 'Accept: text/html' "$URL/")
check "GET / for a browser is the dashboard (HTTP $code)" grep -q 'js/app.js' "$WORK/index.html"
code=$(curl -s -o "$WORK/chart.js" -w '%{http_code}' "$URL/javascript/chart.js/chart.min.js")
check "Chart.js is served at /javascript/chart.js/chart.min.js (HTTP $code)" grep -q 'Chart.js v3' "$WORK/chart.js"

# ---- 3. jobs over HTTP
# submit PROCESS INPUTS_JSON -> job id (async; 201 with Location)
submit() {
  local hdr body code
  hdr=$(mktemp -p "$WORK"); body=$(mktemp -p "$WORK")
  code=$(curl -s -o "$body" -D "$hdr" -w '%{http_code}' -X POST \
    -H 'Content-Type: application/json' -H 'Prefer: respond-async' \
    --data-binary "{\"inputs\": $2, \"tags\": [\"it-container\"]}" "$URL/processes/$1/execution")
  if [ "$code" != 201 ]; then
    echo "submit $1: HTTP $code $(head -c 400 "$body")" >&2; rm -f "$hdr" "$body"; return 1
  fi
  $PY -c 'import json,sys; print(json.load(open(sys.argv[1]))["jobID"])' "$body"
  rm -f "$hdr" "$body"
}
# wait JOB SECONDS -> final status
wait_job() {
  local id=$1 limit=$2 st="" i
  for i in $(seq 1 $((limit * 10))); do
    st=$(curl -s "$URL/jobs/$id" | $PY -c 'import json,sys; print(json.load(sys.stdin).get("status",""))' 2>/dev/null || true)
    case "$st" in successful|failed|dismissed) break ;; esac
    sleep 0.1
  done
  echo "$st"
}
SWEEP_INPUTS='{}'
SINE_INPUTS='{"unit": {"preset": "paper-test-unit"}, "excitation": {"type": "sine", "amplitude": 0.06, "frequency": 1.0, "cycles": 3, "settle_cycles": 1}}'
sweep_id=$(submit hsu-sweep "$SWEEP_INPUTS") || die "submit the paper's sweep"
sine_id=$(submit hsu-sine "$SINE_INPUTS") || die "submit hsu-sine"
ok "async submissions accepted (201): sweep $sweep_id, sine $sine_id"
st=$(wait_job "$sweep_id" 300); check "paper sweep ends successful (got $st)" [ "$st" = successful ]
st=$(wait_job "$sine_id" 120); check "hsu-sine ends successful (got $st)" [ "$st" = successful ]
curl -s "$URL/jobs/$sweep_id/results" >"$WORK/sweep.json"
curl -s "$URL/jobs/$sine_id/results" >"$WORK/sine.json"
curl -s "$URL/jobs/$sweep_id/results?format=csv" >"$WORK/sweep.csv"

# The same jobs through the host-built CLI: the container's build must compute the same.
echo "{\"process\": \"hsu-sweep\", \"inputs\": $SWEEP_INPUTS}" >"$WORK/sweep-job.json"
echo "{\"process\": \"hsu-sine\", \"inputs\": $SINE_INPUTS}" >"$WORK/sine-job.json"
"$BIN/hsusim" run "$WORK/sweep-job.json" >"$WORK/sweep-cli.json" || bad "host CLI ran the sweep"
"$BIN/hsusim" run "$WORK/sine-job.json" >"$WORK/sine-cli.json" || bad "host CLI ran hsu-sine"
if $PY - "$WORK" <<'EOF'
import json, math, sys
w = sys.argv[1]
def load(n): return json.load(open(f"{w}/{n}"))
fails = []
sw, swc = load("sweep.json"), load("sweep-cli.json")
cases = sw["cases"]
if len(cases) != 35: fails.append(f"sweep has {len(cases)} cases, not 35")
grid = sorted((c["amplitude"], c["frequency"]) for c in cases)
want = sorted((a, f) for a in [0.04, 0.06, 0.08, 0.10, 0.12] for f in [0.5, 1, 1.5, 2, 2.5, 3, 4])
if grid != want: fails.append("sweep grid is not the paper's 5 amplitudes x 7 frequencies")
def close(a, b):  # same code, second build (host vs image): equal to 1e-9 relative
    return a == b or (isinstance(a, (int, float)) and isinstance(b, (int, float))
                      and abs(a - b) <= 1e-9 * max(abs(a), abs(b)))
def cmp(x, y, path):
    if isinstance(x, dict):
        for k in x:
            if k not in y: fails.append(f"{path}/{k} missing in CLI result"); continue
            cmp(x[k], y[k], f"{path}/{k}")
    elif isinstance(x, list):
        if len(x) != len(y): fails.append(f"{path}: length {len(x)} vs {len(y)}"); return
        for i, (a, b) in enumerate(zip(x, y)): cmp(a, b, f"{path}/{i}")
    elif not close(x, y): fails.append(f"{path}: container {x!r} vs CLI {y!r}")
for n, (a, b) in {"sweep": (sw, swc), "sine": (load("sine.json"), load("sine-cli.json"))}.items():
    sa = a["cases"] if n == "sweep" else [a]
    sb = b["cases"] if n == "sweep" else [b]
    for i, (x, y) in enumerate(zip(sa, sb)): cmp(x["summary"], y["summary"], f"{n}/{i}/summary")
for i, c in enumerate(cases):
    e = c["summary"].get("dissipated_energy_per_cycle")
    if not (isinstance(e, (int, float)) and math.isfinite(e) and e > 0):
        fails.append(f"case {i}: dissipated energy per cycle {e!r} is not > 0 (second law)")
rows = [l for l in open(f"{w}/sweep.csv").read().splitlines() if l.strip()]
if len(rows) != 36: fails.append(f"sweep CSV has {len(rows)} lines, want header + 35")
for f in fails[:20]: print("   ", f)
sys.exit(1 if fails else 0)
EOF
then ok "container results = host CLI results (1e-9), 35-case grid, energy > 0, CSV 35 rows"
else bad "container results against the CLI, the grid, the second law and the CSV"; fi

# ---- 4. stop while a job runs: drain, exit 0
long_id=$(submit hsu-sweep '{"series": true}') || die "submit the long job"
for _ in $(seq 1 50); do
  st=$(curl -s "$URL/jobs/$long_id" | $PY -c 'import json,sys; print(json.load(sys.stdin)["status"])')
  [ "$st" = accepted ] || break
  sleep 0.05
done
echo "   job $long_id is '$st' when podman stop is sent"
t0=$(date +%s.%N)
podman stop -t 60 "$CTR" >/dev/null
t1=$(date +%s.%N)
exit_code=$(podman inspect --format '{{.State.ExitCode}}' "$CTR")
stop_s=$($PY -c "print(round($t1 - $t0, 2))")
echo "podman stop took $stop_s s" | tee -a "$WORK/container-figures.txt"
check "hsusimd exited 0 on SIGTERM (got $exit_code)" [ "$exit_code" = 0 ]
check "podman stop did not wait out its 60 s timeout ($stop_s s)" $PY -c "import sys; sys.exit(0 if $stop_s < 59 else 1)"
podman logs "$CTR" >"$WORK/container.log" 2>&1 || true
check "the log records the drain (SIGTERM/drain/shutdown line)" grep -qiE 'drain|shut ?down|sigterm' "$WORK/container.log"

# ---- 5. a new container on the same volume, hardened and with a token as compose.yaml
# runs it: its command line, read-only root, /tmp on tmpfs, no capabilities, no new
# privileges, the token file mounted where compose puts its secret.
podman rm -f -t 0 "$CTR" >/dev/null
mapfile -t compose_cmd < <($PY -c 'import sys, yaml; print("\n".join(yaml.safe_load(open(sys.argv[1]))["services"]["hsusimd"]["command"]))' "$SRC/deploy/compose.yaml")
TOKEN=$(head -c 24 /dev/urandom | od -An -tx1 | tr -d ' \n')
printf '%s\n' "$TOKEN" >"$WORK/token"; chmod 0644 "$WORK/token"
start_ctr --read-only --tmpfs /tmp --cap-drop ALL --security-opt no-new-privileges \
  -v "$WORK/token:/run/secrets/hsusim_token:ro" -- "${compose_cmd[@]}" \
  || die "second (hardened, token) container on the same volume did not start"
code=$(curl -s -o /dev/null -w '%{http_code}' -X POST -H 'Content-Type: application/json' \
  --data-binary '{"inputs": {}}' "$URL/processes/ride-modes/execution")
check "with the compose token on, a write without the token is refused (HTTP $code)" [ "$code" = 401 ]
code=$(curl -s -o /dev/null -w '%{http_code}' -X POST -H 'Content-Type: application/json' \
  -H "Authorization: Bearer $TOKEN" -H 'Prefer: respond-async' \
  --data-binary '{"inputs": {}}' "$URL/processes/ride-modes/execution")
check "with the token, the write is accepted on a read-only root (HTTP $code)" [ "$code" = 201 ]
curl -s "$URL/jobs/$sweep_id/results" >"$WORK/sweep-after.json"
curl -s "$URL/jobs/$sine_id/results" >"$WORK/sine-after.json"
check "sweep result survived the restart byte for byte" cmp -s "$WORK/sweep.json" "$WORK/sweep-after.json"
check "hsu-sine result survived the restart byte for byte" cmp -s "$WORK/sine.json" "$WORK/sine-after.json"
listed=$(curl -s "$URL/jobs?tag=it-container&limit=50" | $PY -c 'import json,sys; print(" ".join(sorted(j["jobID"] for j in json.load(sys.stdin)["jobs"])))')
for id in "$sweep_id" "$sine_id" "$long_id"; do
  check "job $id is in the job list after the restart" grep -qw -- "$id" <<<"$listed"
done
st=$(wait_job "$long_id" 300)
check "the job running at the stop ends successful after the restart (got $st)" [ "$st" = successful ]
if [ "$st" = successful ]; then
  n=$(curl -s "$URL/jobs/$long_id/results" | $PY -c 'import json,sys; d=json.load(sys.stdin); print(sum(1 for c in d["cases"] if c.get("series")))')
  check "its result has the 35 series it was asked for (got $n)" [ "$n" = 35 ]
fi
podman stop -t 60 "$CTR" >/dev/null
check "second container also exits 0" [ "$(podman inspect --format '{{.State.ExitCode}}' "$CTR")" = 0 ]

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
