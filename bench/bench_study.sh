#!/bin/bash
# bench_study.sh - process study end to end through hsusimd (issue 18 "Speed"); not a test: it
# prints measurements.
#
# Usage: bench/bench_study.sh [BIN_DIR] [SAMPLES] (default build/bin, 1000). Needs curl.
#   1. a SAMPLES-case Latin-hypercube study of the torsion-bar BMP-1 over 10 s of ISO 8608
#      class C road (stiffness 5e4..2e5 N/m, damping 2e3..3e4 N s/m log, speed 5..20 m/s),
#      submitted to hsusimd with 2 workers: submission time (every case validated), time to the
#      result, cases per second, and the server's CPU time per case (utime + stime of the
#      process, /proc/PID/stat: other load on a shared machine does not count in it);
#   2. the overhead per case beyond the simulation: the same study over 0.2 s of road (the
#      simulation nearly free, the machinery the same): the server's CPU per case minus the CPU
#      of the same cases' jobs run alone in process (bench_api_study, thread CPU clock), and
#      the in-process split (case document + resolution, output extraction).
set -euo pipefail
BIN=${1:-build/bin}
BIN=$(cd "$BIN" && pwd)
N=${2:-1000}
. "$(dirname "$0")/srv_common.sh" # tmp, start, stop, url
TICK=$(getconf CLK_TCK)

cpu_s() { awk -v t="$TICK" '{print ($14 + $15) / t}' "/proc/$pid/stat"; }
now() { date +%s.%N; }

study() { # study DURATION -> job document
  cat <<JSON
{"process": "study", "inputs": {"process": "ride",
 "base": {"vehicle": {"preset": "bmp1"},
          "road": {"type": "iso8608", "class": "C", "speed": 10, "seed": 1}, "duration": $1},
 "vary": [{"pointer": "/vehicle/suspension/stiffness", "range": [5e4, 2e5]},
          {"pointer": "/vehicle/suspension/damping", "range": [2e3, 3e4], "scale": "log"},
          {"pointer": "/road/speed", "range": [5, 20]}],
 "design": {"type": "latin_hypercube", "samples": $N, "seed": 1},
 "outputs": ["/summary/seat_absorbed_power", "/summary/seat_acceleration_wk_rms",
             "/summary/body_acceleration_rms", "/stations/0/deflection_max"]}}
JSON
}

run_study() { # run_study JOBFILE -> prints "submit_s wall_s cpu_s"
  python3 -c 'import json,sys; print(json.dumps({"inputs": json.load(open(sys.argv[1]))["inputs"]}))' \
    "$1" >"$tmp/body.json"
  local c0 t0 t1 t2 id st
  c0=$(cpu_s)
  t0=$(now)
  id=$(curl -s -X POST -H 'Content-Type: application/json' -H 'Prefer: respond-async' \
    --data-binary @"$tmp/body.json" "$(url /processes/study/execution)" |
    sed -n 's/.*"jobID":"\([^"]*\)".*/\1/p')
  t1=$(now)
  [ -n "$id" ] || { echo "submission refused" >&2; exit 1; }
  while :; do
    st=$(curl -s "$(url /jobs/$id)" | sed -n 's/.*"status":"\([a-z]*\)".*/\1/p')
    case "$st" in successful) break ;; failed|dismissed) echo "study $st" >&2; exit 1 ;; esac
    sleep 0.2
  done
  t2=$(now)
  curl -s "$(url /jobs/$id/results)" >"$tmp/result.json"
  echo "$t0 $t1 $t2 $c0 $(cpu_s)" | awk '{printf "%.3f %.3f %.3f\n", $2 - $1, $3 - $1, $5 - $4}'
}

echo "machine: $(nproc) cores, $(uname -r), $(date -u +%Y-%m-%dT%H:%MZ), load average $(cut -d' ' -f1-3 /proc/loadavg)"
study 10 >"$tmp/long.json"
study 0.2 >"$tmp/short.json"

rm -f "$tmp"/bench.db* # each study on a fresh database
start --workers 2
echo "== 1. $N-case Latin hypercube, BMP-1 torsion bar, 10 s ISO 8608 C, 2 workers"
read -r sub wall cpu < <(run_study "$tmp/long.json")
ok=$(python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); print(sum(c["error"] is None for c in d["cases"]), len(d["cases"]))' "$tmp/result.json")
echo "  cases ok/total: $ok"
awk -v n="$N" -v s="$sub" -v w="$wall" -v c="$cpu" 'BEGIN {
  printf "  submission (every case validated): %.3f s\n", s;
  printf "  submit to result: %.1f s = %.2f cases/s (wall; shared machine)\n", w, n / w;
  printf "  server CPU: %.1f s = %.2f ms per case (%.2f cases/s per fully used core)\n", c, 1e3 * c / n, n / c }'
stop

rm -f "$tmp"/bench.db* # each study on a fresh database
start --workers 2
echo "== 2. overhead per case: the same study over 0.2 s of road"
read -r sub wall cpu < <(run_study "$tmp/short.json")
stop
inproc=$("$BIN/bench_api_study" "$tmp/short.json")
echo "  in process: $inproc"
alone=$(echo "$inproc" | sed -n 's/.*"alone_ms": \([0-9.]*\).*/\1/p')
awk -v n="$N" -v c="$cpu" -v a="$alone" -v w="$wall" 'BEGIN {
  printf "  server CPU per case %.3f ms, the job alone in process %.3f ms: overhead %.3f ms per case\n", 1e3 * c / n, a, 1e3 * c / n - a;
  printf "  (submit to result %.1f s wall)\n", w }'
