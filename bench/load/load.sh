#!/bin/bash
# load.sh - make load: bounded load on loopback against a release hsusimd (not in make test).
#
# Usage: load.sh BUILD_DIR SOURCE_DIR [SECONDS]
#
# 1. Mixed load (SECONDS, default 60): wrk -t2 -c32 with bench/load/mixed.lua over 200 seeded
#    jobs (reads of job status and lists, async submissions, dismissals), --workers 2.
#    Reports requests/s, p50/p90/p99 latency, replies by status, socket errors, server RSS.
# 2. Overload: --workers 1 --queue-capacity 100, the submit-and-poll client sends 3 x 100
#    jobs at once from 8 threads: every reply is 201 or 503 with Retry-After, no hang, every
#    accepted job ends successful. Reports the counts, latencies and RSS.
# Figures go to stdout and to BUILD/load/results.txt (docs/parts/reliability.md quotes them).
set -eu
. "$(dirname "$0")/common.sh" "$@" # BUILD SRC BIN HERE, start_server, stop_server, rss_kib
SECS=${3:-60}
OUT=$BUILD/load
mkdir -p "$OUT"
RES=$OUT/results.txt
: >"$RES"
say() { echo "$*" | tee -a "$RES"; }
say "# make load, $(date -u +%Y-%m-%dT%H:%M:%SZ), $(nproc) cores, $(git -C "$SRC" rev-parse --short HEAD)"

start_server "$OUT/mixed" --workers 2 --queue-capacity 10000
/usr/bin/python3 "$HERE/client.py" seed "$PORT" 200 "$OUT/ids.txt" | tee -a "$RES"
say "rss_kib_before_mixed=$(rss_kib "$PID")"
HSUSIM_IDS=$OUT/ids.txt wrk -t2 -c32 -d"${SECS}s" --timeout 10s -s "$HERE/mixed.lua" \
  "http://127.0.0.1:$PORT" >"$OUT/wrk-mixed.txt" 2>&1
grep -E "Requests/sec|STATUS|SENT|LATENCY|ERRORS|requests in" "$OUT/wrk-mixed.txt" | sed 's/^ */mixed: /' | tee -a "$RES"
say "rss_kib_after_mixed=$(rss_kib "$PID")"
kill -0 "$PID" && say "mixed: server alive"
stop_server
say "mixed: exit status $?"

start_server "$OUT/overload" --workers 1 --queue-capacity 100
rc=0
/usr/bin/python3 "$HERE/client.py" overload "$PORT" 100 | tee -a "$RES" || rc=1
say "rss_kib_after_overload=$(rss_kib "$PID")"
kill -0 "$PID" && say "overload: server alive"
stop_server
say "overload: exit status $?, client $([ $rc -eq 0 ] && echo ok || echo FAILED)"
exit $rc
