#!/bin/bash
# bench_ride_limit.sh - ride-limit's default study (issue 14 "Speed"); not a test: it prints
# measurements.
#
# Usage: bench/bench_ride_limit.sh [BIN_DIR] [torsion|hydro|hydro-server|both] (default
# build/bin, both; hydro-server: step 2's server part only).
# Needs curl and python3.
#   1. the default study (6 roughness levels, 6 obstacle heights) for the torsion-bar BMP-1
#      (preset bmp1-torsion-bar) with `hsusim run` on one core: wall and CPU time (target
#      < 10 s on one core);
#   2. the same study for the hydro-gas BMP-1 (preset bmp1-station-unit) on hsusimd with 2
#      workers: submit to successful, wall time (target < 120 s on 2 workers), the server's
#      CPU time over the job (its utime + stime from /proc) and each worker thread's (the
#      busier one is the wall time the job's cases need when each worker has a free core), and
#      the same job with `hsusim run` on one core for its CPU time.
# Each prints the runs made and the seconds simulated (the result's solver member) and the
# curves.
set -euo pipefail
BIN=${1:-build/bin}
BIN=$(cd "$BIN" && pwd)
WHICH=${2:-both}
tmp=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill "$pid" 2>/dev/null; wait 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT

summary() { # summary RESULT.json: runs, simulated seconds, the curves
  python3 - "$1" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
s = d["solver"]
print("  runs %d, simulated %.0f s, steps %d, rhs %d" % (s["runs"], s["simulated_time"],
      s["steps"], s["rhs_evaluations"]))
for curve, x in (("roughness", "rms"), ("obstacles", "height")):
    print("  %-10s" % curve + "  ".join("%g:%s%s" % (p[x], "-" if p["limit_speed"] is None else
          "%.2f" % p["limit_speed"], "+" if p["limited_by"] == "max_speed" else "")
          for p in d[curve]))
EOF
}

echo "machine: $(nproc) cores, $(uname -r), $(date -u +%Y-%m-%dT%H:%MZ), load average $(cut -d' ' -f1-3 /proc/loadavg)"

cli_run() { # cli_run PRESET [SOLVER_JSON]: one core
  local solver=""
  [ -n "${2:-}" ] && solver=", \"solver\": $2"
  echo "{\"process\": \"ride-limit\", \"inputs\": {\"vehicle\": {\"preset\": \"$1\"}$solver}}" >"$tmp/job.json"
  /usr/bin/time -f "%e %U %S" -o "$tmp/time" "$BIN/hsusim" run --jobs 1 "$tmp/job.json" >"$tmp/res.json"
  read -r wall user sys <"$tmp/time"
  echo "$1${2:+ $2}, hsusim run (one core): wall ${wall} s, CPU $(python3 -c "print('%.2f' % ($user + $sys))") s"
  summary "$tmp/res.json"
}

if [ "$WHICH" = torsion ] || [ "$WHICH" = both ]; then
  # before (CVODE, the integrator before core/ride_lti.c) and after (the default: exact)
  cli_run bmp1-torsion-bar '{"method": "cvode"}'
  cli_run bmp1-torsion-bar
fi

cpu_of() { # cpu_of PID: user + system CPU seconds of the process (all its threads)
  python3 -c "import os,sys; f=open('/proc/%s/stat' % sys.argv[1]).read().rsplit(')',1)[1].split(); print((int(f[11]) + int(f[12])) / os.sysconf('SC_CLK_TCK'))" "$1"
}

threads_of() { # threads_of PID: TID:CPU-seconds of each thread
  python3 -c "import os,sys
for t in os.listdir('/proc/%s/task' % sys.argv[1]):
    f = open('/proc/%s/task/%s/stat' % (sys.argv[1], t)).read().rsplit(')', 1)[1].split()
    print('%s:%g' % (t, (int(f[11]) + int(f[12])) / os.sysconf('SC_CLK_TCK')), end=' ')" "$1"
}

if [ "$WHICH" != torsion ]; then
  "$BIN/hsusimd" --listen 127.0.0.1:0 --db "$tmp/bench.db" --log-level warn --workers 2 \
    >"$tmp/out" 2>>"$tmp/err" &
  pid=$!
  port=""
  for _ in $(seq 100); do
    port=$(sed -n 's/.*:\([0-9]*\)$/\1/p' "$tmp/out")
    [ -n "$port" ] && break
    sleep 0.05
  done
  [ -n "$port" ] || { echo "hsusimd did not start" >&2; exit 1; }
  t0=$(date +%s.%N)
  cpu0=$(cpu_of "$pid")
  threads0=$(threads_of "$pid")
  jid=$(curl -s -X POST -H 'Content-Type: application/json' -H 'Prefer: respond-async' \
    -d '{"inputs": {"vehicle": {"preset": "bmp1-station-unit"}}}' \
    "http://127.0.0.1:$port/processes/ride-limit/execution" |
    python3 -c 'import json,sys; print(json.load(sys.stdin)["jobID"])')
  while :; do
    st=$(curl -s "http://127.0.0.1:$port/jobs/$jid" | python3 -c 'import json,sys; print(json.load(sys.stdin)["status"])')
    [ "$st" = running ] || [ "$st" = accepted ] || break
    sleep 0.2
  done
  t1=$(date +%s.%N)
  cpu1=$(cpu_of "$pid")
  threads=$(threads_of "$pid")
  curl -s "http://127.0.0.1:$port/jobs/$jid/results" >"$tmp/res.json"
  echo "bmp1-station-unit, hsusimd --workers 2: $st, submit to result $(python3 -c "print('%.1f' % ($t1 - $t0))") s, server CPU $(python3 -c "print('%.1f' % ($cpu1 - $cpu0))") s"
  # the two busiest threads are the workers: their CPU over the job is the wall time the case
  # schedule needs on two free cores (a loaded machine only adds waiting for a core)
  echo "  worker threads' CPU (s): $(python3 -c "import sys; a=dict(x.split(':') for x in sys.argv[1].split()); b=dict(x.split(':') for x in sys.argv[2].split()); d=sorted((float(b[k])-float(a.get(k,0)) for k in b), reverse=True); print(' '.join('%.1f' % x for x in d[:2]), '(the schedule on two free cores: %.1f s)' % d[0])" "$threads0" "$threads")"
  summary "$tmp/res.json"
  kill -TERM "$pid"; wait "$pid" || true; pid=""
  [ "$WHICH" = hydro-server ] || cli_run bmp1-station-unit
fi
