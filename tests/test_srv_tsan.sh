#!/bin/bash
# test_srv_tsan.sh - the server's concurrency tests under ThreadSanitizer (make tsan).
#
# Usage: test_srv_tsan.sh TSAN_BUILD_DIR SOURCE_DIR
#
# Runs, against hsusimd and hsusim built with -DHSUSIM_TSAN=ON: it_srv_api.py (8 clients
# submitting and polling at once, sync waiters resumed by workers, dismissal of a running
# sweep, paging while jobs finish, SIGTERM drain) and the concurrent parts of it_fault.py (the
# kill -9 crash loop with a client submitting during the kills, the write-lock holder, worker
# timeouts), and it_srv_callback.py (the callback sender thread beside workers and HTTP
# threads, restarts with deliveries pending), and it_srv_study.py (a study's cases on 2
# workers sharing its inputs, the CLI's --jobs threads, kill -9 resume, dismissal). Every TSan report of every server process goes to a log file (log_path); the
# run fails if any report exists, or if a test fails. Suppressions: tests/tsan.supp (library
# false positives only, each with its reason).
set -u
BUILD=$(cd "$1" && pwd)
SRC=$(cd "$2" && pwd)
WORK="$BUILD/tsan-work"
rm -rf "$WORK"
mkdir -p "$WORK/reports"
export TSAN_OPTIONS="log_path=$WORK/reports/tsan halt_on_error=0 second_deadlock_stack=1 suppressions=$SRC/tests/tsan.supp"
cd "$SRC/tests"
t0=$(date +%s)
# run_one NAME [ARGS...]: tests/NAME.py under TSan, its output in $WORK/NAME.log; 1 on failure.
run_one() {
  local name=$1
  shift
  /usr/bin/python3 "$name.py" "$BUILD/bin" "$SRC" "$WORK/${name#it_}" "$@" >"$WORK/$name.log" 2>&1 && return 0
  echo "FAIL $name.py under TSan (log: $WORK/$name.log)"
  grep FAIL "$WORK/$name.log" | head
  return 1
}
# Two lanes, one per core: it_srv_study (about 100 s under TSan, measured) beside the other
# three in turn (about 110 s together); each test starts its own server on its own port and
# database, so they share nothing but the CPU.
run_one it_srv_study &
lane=$!
fail=0
run_one it_srv_api || fail=1
run_one it_srv_callback || fail=1
run_one it_fault worker lock crash || fail=1
wait $lane || fail=1
reports=$(ls "$WORK"/reports/ 2>/dev/null | wc -l)
if [ "$reports" -gt 0 ]; then
  echo "FAIL ThreadSanitizer: $reports report file(s) in $WORK/reports:"
  grep -h -A12 "WARNING: ThreadSanitizer" "$WORK"/reports/* | head -60
  fail=1
fi
[ $fail -eq 0 ] && echo "ok   TSan: it_srv_api.py, it_srv_callback.py, it_srv_study.py and it_fault.py (crash loop, lock, worker timeouts) clean, $(( $(date +%s) - t0 )) s"
exit $fail
