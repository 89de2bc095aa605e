#!/bin/bash
# soak.sh - make soak: 10 minutes of load with the server's resident memory sampled every 10 s.
#
# Usage: soak.sh BUILD_DIR SOURCE_DIR [SECONDS [OUT_DIR]]   (OUT_DIR default BUILD_DIR/soak)
#
# hsusimd --workers 2 on loopback; for SECONDS (default 600): the submit-and-poll client
# (~20 jobs/s submitted, polled, results fetched, every 10th dismissed) and wrk -t1 -c4 reading
# job status of seeded jobs. VmRSS and the sizes of the database file and of its WAL are
# sampled every 10 s into BUILD/soak/rss.csv and summarised at the end. Fails if the resident
# memory grows once warm: the last third's maximum above the first third's maximum (after a
# 60 s warm-up) by more than 10 % + 4 MiB (allocator noise), if the WAL ever passes 48 MiB
# (3 x STORE_WAL_BOUND of server/store.c), or if a client fails.
set -eu
. "$(dirname "$0")/common.sh" "$@" # BUILD SRC BIN HERE, start_server, stop_server, rss_kib
SECS=${3:-600}
OUT=${4:-$BUILD/soak}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
start_server "$OUT/server" --workers 2
/usr/bin/python3 "$HERE/client.py" seed "$PORT" 100 "$OUT/ids.txt"
/usr/bin/python3 "$HERE/client.py" soak "$PORT" "$SECS" >"$OUT/client.txt" &
CLIENT=$!
cat >"$OUT/read.lua" <<'LUA'
local ids = {}
function init(args)
  for line in io.lines(os.getenv("HSUSIM_IDS")) do table.insert(ids, line) end
end
function request() return wrk.format("GET", "/jobs/" .. ids[math.random(#ids)]) end
LUA
HSUSIM_IDS=$OUT/ids.txt wrk -t1 -c4 -d"${SECS}s" --timeout 10s -s "$OUT/read.lua" \
  "http://127.0.0.1:$PORT" >"$OUT/wrk.txt" 2>&1 &
WRK=$!
file_kib() {
  if [ -f "$1" ]; then echo $(($(stat -c %s "$1") / 1024)); else echo 0; fi
}
echo "t_s,rss_kib,db_kib,wal_kib" >"$OUT/rss.csv"
t=0
while [ "$t" -le "$SECS" ]; do
  echo "$t,$(rss_kib "$PID"),$(file_kib "$OUT/server/jobs.db"),$(file_kib "$OUT/server/jobs.db-wal")" \
    >>"$OUT/rss.csv"
  sleep 10
  t=$((t + 10))
done
rc=0
wait "$CLIENT" || rc=1
wait "$WRK" || true
stop_server || rc=1
cat "$OUT/client.txt"
grep -E "Requests/sec|requests in" "$OUT/wrk.txt"
/usr/bin/python3 - "$OUT/rss.csv" "$SECS" <<'PY' || rc=1
import sys
rows = [tuple(map(int, l.split(","))) for l in open(sys.argv[1]).read().split()[1:]]
secs = int(sys.argv[2])
warm = [r[1] for r in rows if r[0] >= 60] or [r[1] for r in rows]
third = max(1, len(warm) // 3)
first, last = max(warm[:third]), max(warm[-third:])
limit = first * 1.10 + 4096
print("SOAK rss_kib start=%d warm_first_third_max=%d last_third_max=%d limit=%d samples=%d"
      % (rows[0][1], first, last, limit, len(rows)))
wal_max = max(r[3] for r in rows)
print("SOAK db_kib start=%d end=%d; wal_kib max=%d end=%d (limit %d)"
      % (rows[0][2], rows[-1][2], wal_max, rows[-1][3], 48 * 1024))
for t, rss, db, wal in rows[::max(1, len(rows) // 10)]:
    print("  t=%4d s  rss %7.1f MiB  db %7.1f MiB  wal %6.1f MiB" % (t, rss / 1024, db / 1024, wal / 1024))
sys.exit(0 if last <= limit and wal_max <= 48 * 1024 else 1)
PY
echo "soak: $([ $rc -eq 0 ] && echo ok || echo FAILED)"
exit $rc
