#!/usr/bin/env bash
# it_cli_study.sh - `hsusim run` on jobs made of cases: a study and a sweep give byte for byte
# the same document on 1, 2 and 4 threads (--jobs), as CSV too; a progress bar appears on a
# terminal (script(1) provides one) and never when stderr is redirected; a bad --jobs is a
# usage error (exit 2).
# usage: bash it_cli_study.sh BIN_DIR SOURCE_DIR WORK_DIR
set -u
BIN=$1/hsusim
SRC=$2
WORK=$3
mkdir -p "$WORK"
fail=0
note() { echo "FAIL: $*"; fail=1; }
[ -x "$BIN" ] || { echo "no $BIN"; exit 1; }

STUDY=$SRC/tests/cases/study-modes/job.json
SWEEP=$SRC/tests/cases/hsu-sweep-small/job.json
for job in "$STUDY" "$SWEEP"; do
  name=$(basename "$(dirname "$job")")
  "$BIN" run --jobs 1 "$job" >"$WORK/$name.1" 2>"$WORK/$name.err" || note "$name --jobs 1 failed"
  [ -s "$WORK/$name.err" ] && note "$name: stderr not empty without a terminal"
  for j in 2 4; do
    "$BIN" run --jobs $j "$job" >"$WORK/$name.$j" 2>/dev/null || note "$name --jobs $j failed"
    cmp -s "$WORK/$name.1" "$WORK/$name.$j" || note "$name: --jobs $j differs from --jobs 1"
  done
  "$BIN" run --csv --jobs 1 "$job" >"$WORK/$name.c1" 2>/dev/null
  "$BIN" run --csv --jobs 3 "$job" >"$WORK/$name.c3" 2>/dev/null
  cmp -s "$WORK/$name.c1" "$WORK/$name.c3" || note "$name: CSV on 3 threads differs"
done
# a study's CSV: header + one row per case
[ "$(wc -l <"$WORK/study-modes.c1")" -eq 7 ] || note "study CSV: expected 7 lines"
head -1 "$WORK/study-modes.c1" | grep -q '^index,/vehicle/body_mass,/vehicle/suspension/stiffness,/modes/0/frequency,/modes/1/frequency,error$' ||
  note "study CSV header"

# the progress bar: on a terminal only
if command -v script >/dev/null; then
  script -qec "$BIN run --jobs 2 $STUDY >$WORK/tty.out" /dev/null >"$WORK/tty.err" 2>&1
  grep -q '6/6 cases' "$WORK/tty.err" || note "no progress bar on a terminal"
  cmp -s "$WORK/tty.out" "$WORK/study-modes.1" || note "result on a terminal differs"
else
  note "script(1) (bsdutils) missing: the terminal check cannot run"
fi

"$BIN" run --jobs 0 "$STUDY" >/dev/null 2>&1
[ $? -eq 2 ] || note "--jobs 0 is a usage error"
"$BIN" run --jobs "$STUDY" >/dev/null 2>&1
[ $? -eq 2 ] || note "--jobs without a count is a usage error"

[ $fail -eq 0 ] && echo "it_cli_study: all checks passed"
exit $fail
