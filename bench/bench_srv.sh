#!/bin/bash
# bench_srv.sh - hsusimd benchmarks (issue 4 "Speed"); not a test: it prints measurements.
#
# Usage: bench/bench_srv.sh [BIN_DIR] (default build/bin). Needs wrk (deploy/install-deps.sh
# test), curl and sqlite3. Each part starts its own hsusimd on a free port with a temporary
# database, --log-level warn (a log line per request would measure the terminal, not the
# server) and --synchronous full (the default).
#   1. GET /jobs/{id} with wrk, keep-alive, 2 threads x 64 connections, 10 s
#   2. async submission of small hsu-sine jobs (POST + Prefer: respond-async), wrk, 10 s;
#      accepted = 201 replies counted by the server's own metrics
#   3. the paper's 35-run sweep (hsu-sweep defaults) end to end with 2 workers: one synchronous
#      POST, submit to result, best and median of 5
#   4. idle RSS with 10,000 stored jobs (copies of a finished job inserted with sqlite3, then
#      the server restarted and the job list paged through once)
set -euo pipefail
BIN=${1:-build/bin}
BIN=$(cd "$BIN" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
. "$here/srv_common.sh" # tmp, start, stop, url

small='{"inputs":{"excitation":{"type":"sine","amplitude":0.04,"frequency":2.0,"cycles":1,"settle_cycles":0},"samples_per_cycle":50}}'
echo "machine: $(nproc) cores, $(uname -r), $(date -u +%Y-%m-%dT%H:%MZ), load average $(cut -d' ' -f1-3 /proc/loadavg)"

# 1. GET /jobs/{id}
rm -f "$tmp"/bench.db*
start --workers 2
id=$(curl -s -X POST -H 'Content-Type: application/json' -H 'Prefer: respond-async' -d "$small" \
  "$(url /processes/hsu-sine/execution)" | sed -n 's/.*"jobID":"\([^"]*\)".*/\1/p')
sleep 1
echo "== 1. GET /jobs/{id}, wrk -t2 -c64 -d10s (keep-alive)"
wrk -t2 -c64 -d10s --latency "$(url /jobs/$id)" | grep -E "Requests/sec|Latency|99%|Non-2xx"
stop

# 2. async submissions
rm -f "$tmp"/bench.db*
start --workers 2 --queue-capacity 10000000
cat >"$tmp/post.lua" <<LUA
wrk.method = "POST"
wrk.body = '$small'
wrk.headers["Content-Type"] = "application/json"
wrk.headers["Prefer"] = "respond-async"
LUA
echo "== 2. async POST /processes/hsu-sine/execution, wrk -t2 -c32 -d10s (2 workers running them meanwhile)"
wrk -t2 -c32 -d10s -s "$tmp/post.lua" "$(url /processes/hsu-sine/execution)" | grep -E "Requests/sec|Latency|Non-2xx|requests in"
accepted=$(curl -s "$(url /metrics)" | sed -n 's/^hsusim_http_requests_total{route="execute",code="201"} //p')
echo "accepted (201, server metrics): $accepted in 10 s = $((accepted / 10)) jobs/s"
stop

# 3. the paper's sweep end to end
rm -f "$tmp"/bench.db*
start --workers 2
echo "== 3. hsu-sweep defaults (35 runs), synchronous POST with 2 workers, 5 times"
times=()
for _ in 1 2 3 4 5; do
  t=$(curl -s -o "$tmp/sweep.json" -w '%{time_total}' -X POST -H 'Content-Type: application/json' \
    -d '{"inputs":{}}' "$(url /processes/hsu-sweep/execution)")
  times+=("$t")
done
printf '%s\n' "${times[@]}" | sort -n | awk '{a[NR]=$1} END {printf "best %.3f s, median %.3f s\n", a[1], a[3]}'
python3 -c "import json; d=json.load(open('$tmp/sweep.json')); print('cases:', len(d['cases']))"
stop

# 4. idle RSS with 10,000 stored jobs
rm -f "$tmp"/bench.db*
start --workers 2
for f in 2.0 2.5; do
  curl -s -o /dev/null -X POST -H 'Content-Type: application/json' -d "${small/2.0/$f}" \
    "$(url /processes/hsu-sine/execution)"
done
stop
sqlite3 "$tmp/bench.db" <<'SQL'
WITH RECURSIVE n(i) AS (SELECT 1 UNION ALL SELECT i + 1 FROM n WHERE i < 9998)
INSERT INTO jobs (id, process, inputs, tags, priority, status, created, started, finished, updated,
                  progress, attempts, message, result, result_len, etag)
SELECT lower(hex(randomblob(16))), process, inputs, tags, priority, status, created + i, started,
       finished, updated, progress, attempts, message, result, result_len, etag
FROM jobs, n WHERE jobs.seq = 1 + (i % 2);
SQL
echo "== 4. idle RSS with $(sqlite3 "$tmp/bench.db" 'SELECT count(*) FROM jobs') stored jobs ($(du -h "$tmp/bench.db" | cut -f1) database)"
start --workers 2
next="/jobs?limit=1000"
while [ -n "$next" ]; do
  next=$(curl -s "$(url "$next")" | python3 -c 'import json,sys; d=json.load(sys.stdin); print(next((l["href"] for l in d["links"] if l["rel"]=="next"), ""))')
done
curl -s -o /dev/null "$(url /metrics)"
sleep 1
grep -E "VmRSS|VmHWM" /proc/$pid/status
stop
