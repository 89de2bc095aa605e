#!/usr/bin/env bash
# same_results.sh - do two `hsusim` binaries give byte-identical results? Runs every job
# document under examples/*.json (those with a "process" member) and every tests/cases/*/job.json
# with both binaries as JSON (`hsusim run`; the cases also as CSV, `hsusim run --csv`, which
# formats the same run), and compares stdout, stderr and the exit status byte for byte. It
# also compares `presets`, `fields`, `paper`, `resolve-set` and every process's schema and
# description.
#
# Use it for refactoring: build main before the change, keep its binary, build the change and
#   bash bench/same_results.sh OLD/hsusim NEW/hsusim
# Exit status 0 when everything is identical, 1 (with the differing names listed) otherwise.
# The examples include 20 s hydro-gas ride runs and a ride-limit study: a pass takes minutes.
# usage: bash bench/same_results.sh OLD_BIN NEW_BIN [WORK_DIR]
set -u
OLD=${1:?usage: same_results.sh OLD_BIN NEW_BIN [WORK_DIR]}
NEW=${2:?usage: same_results.sh OLD_BIN NEW_BIN [WORK_DIR]}
SRC=$(cd "$(dirname "$0")/.." && pwd)
WORK=${3:-$(mktemp -d)}
mkdir -p "$WORK/old" "$WORK/new"
[ -x "$OLD" ] && [ -x "$NEW" ] || { echo "same_results: $OLD or $NEW is not executable"; exit 2; }

n=0
diffs=0
# compare NAME ARGS...: run both binaries with ARGS, compare stdout, stderr and status
compare() {
  local name=$1
  shift
  # both at once: the two cores each take one
  ("$OLD" "$@" >"$WORK/old/$name.out" 2>"$WORK/old/$name.err"; echo $? >"$WORK/old/$name.rc") &
  "$NEW" "$@" >"$WORK/new/$name.out" 2>"$WORK/new/$name.err"
  echo $? >"$WORK/new/$name.rc"
  wait
  n=$((n + 1))
  local f
  for f in out err rc; do
    if ! cmp -s "$WORK/old/$name.$f" "$WORK/new/$name.$f"; then
      echo "DIFFERS: $name ($f): $*"
      diffs=$((diffs + 1))
      return
    fi
  done
}

for ex in "$SRC"/examples/*.json; do
  grep -q '"process"' "$ex" || continue
  b=example-$(basename "$ex" .json)
  compare "$b" run "$ex"
done
for dir in "$SRC"/tests/cases/*/; do
  [ -f "$dir/job.json" ] || continue
  b=case-$(basename "$dir")
  compare "$b" run "$dir/job.json"
  compare "$b.csv" run --csv "$dir/job.json"
done
compare presets presets
compare fields fields
compare paper paper
compare resolve-set resolve-set "$SRC/examples/parameter-set-unit.json"
for p in $("$NEW" processes 2>/dev/null | /usr/bin/python3 -c '
import json, sys
d = json.load(sys.stdin)
for p in (d.get("processes", d) if isinstance(d, dict) else d):
    print(p["id"] if isinstance(p, dict) else p)' 2>/dev/null); do
  compare "schema-$p" schema "$p"
  compare "describe-$p" describe "$p"
done

echo "same_results: $n comparisons, $diffs differ (outputs in $WORK)"
[ "$diffs" -eq 0 ]
