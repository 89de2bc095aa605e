#!/usr/bin/env bash
# it_soak_slow.sh - `make soak` reports the server's resident memory and the sizes of its
# database and WAL over the run (issue 10): bench/load/soak.sh, shortened to 40 s, must exit 0
# (no client failure, no RSS growth past its limit, the WAL never over 48 MiB) and print the
# summary lines (rss_kib; db_kib and wal_kib) and one sample line per row with all three, the
# CSV holding a row every 10 s with the four columns. The 600 s run is `make soak` (not in
# `make test`). Label slow: sizes under the sanitizers mean nothing.
# usage: bash it_soak_slow.sh BIN_DIR SOURCE_DIR WORK_DIR
. "$(dirname "$0")/itlib.sh" "$@" # BIN SRC WORK, fail, ok, bad
command -v wrk >/dev/null || { echo "FAIL: wrk is not installed (deploy/install-deps.sh)"; exit 1; }
bash "$SRC/bench/load/soak.sh" "$(dirname "$BIN")" "$SRC" 40 "$WORK/soak" >"$WORK/soak.txt" 2>&1
rc=$?
cat "$WORK/soak.txt"
[ "$rc" -eq 0 ] && ok "soak.sh 40 s: exit 0" || bad "soak.sh 40 s: exit $rc"
grep -Eq '^SOAK rss_kib start=[0-9]+ .*last_third_max=[0-9]+' "$WORK/soak.txt" &&
  ok "RSS reported" || bad "no RSS summary line"
grep -Eq '^SOAK db_kib start=[0-9]+ end=[1-9][0-9]*; wal_kib max=[0-9]+ end=[0-9]+' "$WORK/soak.txt" &&
  ok "database and WAL sizes reported" || bad "no database/WAL summary line"
n=$(grep -Ec '^  t= *[0-9]+ s  rss +[0-9.]+ MiB  db +[0-9.]+ MiB  wal +[0-9.]+ MiB$' "$WORK/soak.txt")
[ "$n" -ge 4 ] && ok "$n sample lines with RSS, database and WAL" || bad "$n sample lines (want >= 4)"
rows=$(awk -F, 'NR > 1 && NF == 4 && $2 > 0' "$WORK/soak/rss.csv" | wc -l)
[ "$rows" -ge 4 ] && ok "rss.csv: $rows rows of t_s,rss_kib,db_kib,wal_kib" || bad "rss.csv: $rows rows"
[ "$(head -1 "$WORK/soak/rss.csv")" = "t_s,rss_kib,db_kib,wal_kib" ] && ok "rss.csv header" ||
  bad "rss.csv header: $(head -1 "$WORK/soak/rss.csv")"
echo "$fail failures"
[ "$fail" -eq 0 ]
