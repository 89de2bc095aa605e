#!/bin/bash
# run_fuzz.sh - runs every libFuzzer harness for a bounded time (make fuzz).
#
# Usage: run_fuzz.sh FUZZ_BUILD_DIR SOURCE_DIR [SECONDS_EACH [PARALLEL]]
#
# For each BUILD/fuzz/fuzz_* harness: first the regression inputs of
# tests/fuzz/regress/<harness>/ (every crash found so far, kept as a test) run once each, then
# the harness fuzzes for SECONDS_EACH (default 30) from its seed corpus
# tests/fuzz/corpus/<harness>/ (read only; new inputs go to BUILD/fuzz/new/<harness>/), with
# the dictionary tests/fuzz/<harness>.dict where there is one. PARALLEL harnesses (default 2,
# one per core of the machine this runs on) fuzz at the same time; each is single-threaded, so
# each still gets SECONDS_EACH of one core.
# Fails on any crash, leak, timeout, out-of-memory or sanitizer report; the offending input is
# left in BUILD/fuzz/artifacts/ and named in the output.
set -u
BUILD=$1
SRC=$2
SECS=${3:-30}
PAR=${4:-2}
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:symbolize=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
/usr/bin/python3 "$SRC/tests/fuzz/make_corpus.py" "$SRC" >/dev/null || exit 1
mkdir -p "$BUILD/fuzz/artifacts" "$BUILD/fuzz/logs"
# fuzz_one HARNESS: its regression inputs, then SECS of fuzzing; prints one verdict line (and
# the lines of a failure) and returns 1 on any failure.
fuzz_one() {
  local h=$1 name log reg work rc runs cov
  name=$(basename "$h")
  log="$BUILD/fuzz/logs/$name.log"
  reg="$SRC/tests/fuzz/regress/$name"
  if [ -d "$reg" ] && [ -n "$(ls -A "$reg")" ]; then
    if ! "$h" -timeout=30 "$reg"/* >"$log.regress" 2>&1; then
      echo "FAIL $name: a regression input crashes again (log: $log.regress)"
      grep -m5 -E "ERROR|SUMMARY|property broken" "$log.regress"
      return 1
    fi
    echo "ok   $name: $(ls "$reg" | wc -l) regression inputs"
  fi
  work="$BUILD/fuzz/new/$name"
  mkdir -p "$work"
  rm -f "$BUILD/fuzz/artifacts/$name"-*
  local dict=()
  [ -f "$SRC/tests/fuzz/$name.dict" ] && dict=(-dict="$SRC/tests/fuzz/$name.dict")
  "$h" -max_total_time="$SECS" -timeout=10 -rss_limit_mb=3072 -max_len=65536 "${dict[@]}" \
    -print_final_stats=1 -artifact_prefix="$BUILD/fuzz/artifacts/$name-" \
    "$work" "$SRC/tests/fuzz/corpus/$name" >"$log" 2>&1
  rc=$?
  runs=$(grep -m1 -oE "stat::number_of_executed_units: *[0-9]+" "$log" | grep -oE "[0-9]+$")
  cov=$(grep -oE "cov: [0-9]+" "$log" | tail -1)
  if [ $rc -ne 0 ] || ls "$BUILD/fuzz/artifacts/$name"-* >/dev/null 2>&1; then
    echo "FAIL $name (exit $rc; log: $log)"
    grep -m8 -E "ERROR|SUMMARY|property broken|Test unit written" "$log"
    return 1
  fi
  echo "ok   $name: ${runs:-?} inputs in ${SECS} s, ${cov:-cov ?}, no crash, leak or sanitizer report"
}
# PAR at a time; each harness's verdict goes to its own file, printed in harness order.
hs=()
for h in "$BUILD"/fuzz/fuzz_*; do [ -x "$h" ] && hs+=("$h"); done
pids=()
for i in "${!hs[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$PAR" ]; do wait -n; done
  fuzz_one "${hs[$i]}" >"$BUILD/fuzz/logs/verdict.$i" 2>&1 &
  pids[$i]=$!
done
fail=0
for i in "${!hs[@]}"; do
  wait "${pids[$i]}" || fail=1
  cat "$BUILD/fuzz/logs/verdict.$i"
done
exit $fail
