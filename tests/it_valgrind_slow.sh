#!/usr/bin/env bash
# it_valgrind_slow.sh - no leaks and no memory errors under valgrind's memcheck, for the CLI
# on one job of every process, an invalid input (exit 2) and a failed run (exit 1, stroke
# exceeded), and for hsusimd through a submit / poll / results / dismiss / SIGTERM cycle.
# A leak (definite or indirect) or any memcheck error makes valgrind exit 99 and fails the test.
# Label slow: it runs in the release pass of `make test` (RelWithDebInfo, so reports have
# lines), not in the ASan pass (ASan and valgrind do not mix).
# usage: bash it_valgrind_slow.sh BIN_DIR SOURCE_DIR WORK_DIR
. "$(dirname "$0")/itlib.sh" "$@" # BIN SRC WORK, fail, ok, bad
passed=0
VG=(valgrind --quiet --leak-check=full --show-leak-kinds=definite,indirect
    --errors-for-leak-kinds=definite,indirect --error-exitcode=99 --track-origins=no)
command -v valgrind >/dev/null || { echo "FAIL: valgrind is not installed"; exit 1; }

# verdict OK_TEXT FAIL_TEXT LOG LINES: the check holds if the last command succeeded; if not,
# the last LINES lines of the valgrind LOG follow its FAIL line
verdict() {
  local held=$?
  if [ "$held" -eq 0 ]; then
    echo "ok   $1"
    passed=$((passed + 1))
  else
    echo "FAIL $2"
    tail -"$4" "$3"
    fail=$((fail + 1))
  fi
}

# job NAME EXPECTED_EXIT JSON
job() {
  local name=$1 want=$2 doc=$3
  printf '%s' "$doc" >"$WORK/$name.json"
  "${VG[@]}" "$BIN/hsusim" run "$WORK/$name.json" >"$WORK/$name.out" 2>"$WORK/$name.vg"
  local rc=$?
  [ "$rc" -eq "$want" ]
  verdict "$name (exit $rc, memcheck clean)" "$name: exit $rc, expected $want" "$WORK/$name.vg" 40
}

SINE='{"type": "sine", "amplitude": 0.04, "frequency": 2, "cycles": 2, "settle_cycles": 1}'
job hsu-sine 0 '{"process": "hsu-sine", "inputs": {"excitation": '"$SINE"', "samples_per_cycle": 50, "series": true}}'
job hsu-sweep 0 '{"process": "hsu-sweep", "inputs": {"amplitudes": [0.04, 0.3], "frequencies": [2], "cycles": 2, "samples_per_cycle": 50}}'
job hsu-fit 0 '{"process": "hsu-fit", "inputs": {"data": {"z": [-0.02, -0.01, 0, 0.01, 0.02, 0.03], "force": [1, 2, 3, 5, 8, 13]}, "degree": 2}}'
job ride 0 '{"process": "ride", "inputs": {"road": {"type": "bump", "height": 0.05, "length": 1, "speed": 5}, "duration": 1, "series": true}}'
job ride-compare 0 '{"process": "ride-compare", "inputs": {"vehicles": [{"name": "tb", "preset": "bmp1"}, {"name": "soft", "preset": "bmp1", "suspension": {"stiffness": 5e4}}], "road": {"type": "sine_time", "amplitude": 0.01, "frequency": 2, "speed": 10}, "duration": 1}}'
job ride-frequency-response 0 '{"process": "ride-frequency-response", "inputs": {"frequencies": [2, 5], "in_phase": true, "settle_time": 1, "cycles": 4, "analysis_cycles": 2, "samples_per_cycle": 50}}'
job ride-modes 0 '{"process": "ride-modes", "inputs": {"vehicle": {"preset": "bmp1-station-unit"}}}'
job invalid-input 2 '{"process": "hsu-sine", "inputs": {"unit": {"preset": "paper-test-unit", "orfice_area": 1e-6}, "excitation": '"$SINE"'}}'
job stroke-exceeded 1 '{"process": "hsu-sine", "inputs": {"excitation": {"type": "sine", "amplitude": 0.3, "frequency": 1, "cycles": 2}, "samples_per_cycle": 50}}'

# ---- the server: start, submit, poll, results (gzip as stored, and inflated in steps), inputs
# (stored as gzip), dismiss, retention (--retention 6: the jobs are removed by a sweep),
# SIGTERM (drain), all under memcheck
DB="$WORK/vg.db"
rm -f "$DB" "$DB-wal" "$DB-shm"
"${VG[@]}" "$BIN/hsusimd" --listen 127.0.0.1:0 --db "$DB" --workers 1 --log-level warn --retention 6 \
  >"$WORK/srv.out" 2>"$WORK/srv.vg" &
pid=$!
port=""
for _ in $(seq 1 600); do
  port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\).*/\1/p' "$WORK/srv.out" | head -1)
  [ -n "$port" ] && break
  sleep 0.1
done
if [ -z "$port" ]; then
  echo "FAIL hsusimd did not report its port"; kill -9 $pid 2>/dev/null; fail=$((fail + 1))
else
  U=http://127.0.0.1:$port
  id=$(curl -s -X POST "$U/processes/hsu-sine/execution" -H 'Content-Type: application/json' \
    -H 'Prefer: respond-async' -d '{"inputs": {"excitation": '"$SINE"'}}' |
    sed -n 's/.*"jobID":"\([^"]*\)".*/\1/p')
  st=""
  for _ in $(seq 1 600); do
    st=$(curl -s "$U/jobs/$id" | sed -n 's/.*"status":"\([a-z]*\)".*/\1/p')
    [ "$st" = successful ] && break
    sleep 0.2
  done
  code=$(curl -s -o "$WORK/srv.result" -w '%{http_code}' --compressed "$U/jobs/$id/results")
  plain=$(curl -s -o "$WORK/srv.plain" -w '%{http_code}' "$U/jobs/$id/results")
  same=no
  cmp -s "$WORK/srv.result" "$WORK/srv.plain" && same=yes
  inputs=$(curl -s -o /dev/null -w '%{http_code}' "$U/jobs/$id/inputs")
  csv=$(curl -s -o /dev/null -w '%{http_code}' "$U/jobs/$id/results?format=csv")
  bad=$(curl -s -o /dev/null -w '%{http_code}' -X POST "$U/processes/hsu-sine/execution" \
    -H 'Content-Type: application/json' -d '{"inputs": {"excitation": {"type": "sine"}}}')
  long=$(curl -s -X POST "$U/processes/hsu-sweep/execution" -H 'Content-Type: application/json' \
    -H 'Prefer: respond-async' -d '{"inputs": {"cycles": 10}}' | sed -n 's/.*"jobID":"\([^"]*\)".*/\1/p')
  sleep 1
  dis=$(curl -s -o /dev/null -w '%{http_code}' -X DELETE "$U/jobs/$long")
  curl -s "$U/metrics" >/dev/null
  gone=""
  for _ in $(seq 1 150); do
    gone=$(curl -s -o /dev/null -w '%{http_code}' "$U/jobs/$id")
    [ "$gone" = 404 ] && break
    sleep 0.2
  done
  kill -TERM $pid
  wait $pid
  rc=$?
  [ "$st" = successful ] && [ "$code" = 200 ] && [ "$plain" = 200 ] && [ "$same" = yes ] &&
   [ "$inputs" = 200 ] && [ "$csv" = 200 ] && [ "$bad" = 400 ] && [ "$dis" = 200 ] &&
   [ "$gone" = 404 ] && [ "$rc" -eq 0 ]
  verdict "hsusimd: submit, poll, results (gzip, inflated, CSV), inputs, 400, dismiss, retention, SIGTERM exit 0, memcheck clean" \
    "hsusimd: status $st, results $code, inflated $plain (same: $same), inputs $inputs, csv $csv, invalid $bad, dismiss $dis, removed $gone, exit $rc" \
    "$WORK/srv.vg" 60
fi
echo "$passed passed, $fail failed"
[ "$fail" -eq 0 ]
