#!/bin/bash
# bench_joblist.sh - GET /jobs over a large store (the OGC job list's filters and paging run in
# SQL, server/store.c store_job_query); not a test: it prints measurements.
#
# Usage: bench/bench_joblist.sh [BIN_DIR] [ROWS]   (defaults build/bin, 100000). Needs curl
# and sqlite3. The server creates the schema, then ROWS finished jobs are inserted with one
# SQL statement (four processes in turn; 1 in 97 failed, 1 in 89 dismissed, the rest
# successful; one created a second; durations 10..509 ms), and the server is started again on
# that file. Each query is timed with curl, best of 5 after one warm-up, with the number of
# matching jobs (numberMatched, which every page counts in full).
set -euo pipefail
BIN=${1:-build/bin}
ROWS=${2:-100000}
BIN=$(cd "$BIN" && pwd)
tmp=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill "$pid" 2>/dev/null; wait 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
start() {
  "$BIN/hsusimd" --listen 127.0.0.1:0 --db "$tmp/jobs.db" --log-level warn --workers 1 \
    >"$tmp/out" 2>"$tmp/err" &
  pid=$!
  for _ in $(seq 1 100); do
    port=$(sed -n 's/.*:\([0-9]*\)$/\1/p' "$tmp/out" | head -1)
    [ -n "$port" ] && break
    sleep 0.05
  done
  [ -n "$port" ] || { cat "$tmp/err"; exit 1; }
}
start
kill "$pid"; wait "$pid" || true; pid=""
sqlite3 "$tmp/jobs.db" "WITH RECURSIVE n(i) AS (SELECT 1 UNION ALL SELECT i + 1 FROM n WHERE i < $ROWS)
  INSERT INTO jobs (id, process, inputs, tags, status, created, started, finished, updated, progress)
  SELECT printf('%08d-0000-4000-8000-000000000000', i),
         CASE i % 4 WHEN 0 THEN 'hsu-sine' WHEN 1 THEN 'ride' WHEN 2 THEN 'ride-modes' ELSE 'hsu-sweep' END,
         '{}', '[]',
         CASE WHEN i % 97 = 0 THEN 'failed' WHEN i % 89 = 0 THEN 'dismissed' ELSE 'successful' END,
         1765900000000 + i * 1000, 1765900000000 + i * 1000 + 10,
         1765900000000 + i * 1000 + 10 + (i % 500), 1765900000000 + i * 1000 + 600, 100 FROM n;"
start
echo "GET /jobs over $ROWS stored jobs (load average $(cut -d' ' -f1 /proc/loadavg))"
echo "| query | numberMatched | best of 5, s |"
echo "|---|---|---|"
for q in "limit=50" "limit=50&before=$((ROWS / 2))" "status=failed&limit=50" \
         "processID=ride&limit=50" \
         "datetime=2025-12-17T00:00:00Z/2025-12-17T06:00:00Z&limit=50" \
         "minDuration=0.4&maxDuration=0.45&limit=50" \
         "status=failed&processID=hsu-sine&datetime=2025-12-16T00:00:00Z/..&minDuration=0.2&limit=50"; do
  url="http://127.0.0.1:$port/jobs?$q"
  curl -s -o /dev/null "$url"
  best=$(for _ in 1 2 3 4 5; do curl -s -o "$tmp/r.json" -w '%{time_total}\n' "$url"; done | sort -n | head -1)
  m=$(sed -n 's/.*"numberMatched":\([0-9]*\).*/\1/p' "$tmp/r.json")
  echo "| \`$q\` | $m | $best |"
done
