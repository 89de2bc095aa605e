#!/usr/bin/env bash
# it_cli.sh - the `hsusim` CLI end to end: every job under tests/cases/*/job.json is run and
# its output checked against the case's expect.json (exit status, result fields, problem
# documents naming the offending field); a resolved job reruns to the same bytes; --csv shapes;
# presets, schemas (valid 2020-12, agreeing with the validator, OGC process descriptions).
# The example jobs and `hsusim paper` are in it_cli_examples_slow.sh.
# usage: bash it_cli.sh BIN_DIR SOURCE_DIR WORK_DIR
set -u
BIN=$1/hsusim
SRC=$2
WORK=$3
PY=/usr/bin/python3
CASES=$SRC/tests/cases
mkdir -p "$WORK"
fail=0
note() { echo "FAIL: $*"; fail=1; }

[ -x "$BIN" ] || { echo "no $BIN"; exit 1; }

# ---- every case
n=0
for dir in "$CASES"/*/; do
  name=$(basename "$dir")
  [ -f "$dir/job.json" ] || continue
  "$BIN" run "$dir/job.json" >"$WORK/$name.out" 2>"$WORK/$name.err"
  rc=$?
  if ! $PY "$CASES/check.py" "$dir" "$WORK/$name.out" "$rc"; then
    note "case $name (stderr: $(head -c 300 "$WORK/$name.err"))"
  fi
  # a failure always says so on stderr in one line; success is silent
  if [ "$rc" -ne 0 ] && [ "$(wc -l <"$WORK/$name.err")" -ne 1 ]; then
    note "case $name: expected one line on stderr"
  fi
  if [ "$rc" -eq 0 ] && [ -s "$WORK/$name.err" ]; then
    note "case $name: stderr not empty on success"
  fi
  n=$((n + 1))
done
echo "it_cli: $n cases run"

# ---- stdin and the resolved job give the same bytes
job=$CASES/hsu-sweep-small/job.json
"$BIN" run - <"$job" >"$WORK/stdin.out" || note "run - failed"
cmp -s "$WORK/stdin.out" "$WORK/hsu-sweep-small.out" || note "run - differs from run FILE"
for c in hsu-sweep-small ride-compare-profile ride-fr-in-phase hsu-sine-entrained-air; do
  proc=$($PY -c 'import json,sys; print(json.load(open(sys.argv[1]))["process"])' "$CASES/$c/job.json")
  "$BIN" resolve "$CASES/$c/job.json" >"$WORK/$c.resolved" || note "resolve $c"
  $PY -c 'import json,sys; print(json.dumps({"process": sys.argv[1], "inputs": json.load(open(sys.argv[2]))}))' \
    "$proc" "$WORK/$c.resolved" >"$WORK/$c.rejob"
  "$BIN" run "$WORK/$c.rejob" >"$WORK/$c.reout" || note "rerun of resolved $c"
  cmp -s "$WORK/$c.reout" "$WORK/$c.out" || note "$c: the resolved job gives different bytes"
done

# ---- CSV
"$BIN" run --csv "$CASES/hsu-sine-entrained-air/job.json" >"$WORK/sine.csv" || note "csv run"
[ "$(head -1 "$WORK/sine.csv")" = "t,z,velocity,force,p1,p2,pg,x" ] || note "series CSV header"
[ "$(wc -l <"$WORK/sine.csv")" -eq 152 ] || note "series CSV: $(wc -l <"$WORK/sine.csv") lines, expected 152"
"$BIN" run --csv "$CASES/hsu-sweep-one-fails/job.json" >"$WORK/sweep.csv" || note "sweep csv"
[ "$(wc -l <"$WORK/sweep.csv")" -eq 3 ] || note "sweep CSV lines"
grep -q ',stroke_exceeded$' "$WORK/sweep.csv" || note "sweep CSV error column"
$PY - "$WORK/sweep.csv" <<'EOF' || note "sweep CSV is not rectangular"
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
sys.exit(0 if len({len(r) for r in rows}) == 1 and len(rows[0]) == 18 else 1)
EOF
# the warnings column (MODEL 6.1): the benign row empty, the cavitating one flagged
"$BIN" run --csv "$CASES/hsu-sweep-warnings/job.json" >"$WORK/sweepw.csv" || note "sweep warnings csv"
$PY - "$WORK/sweepw.csv" <<'EOF' || note "sweep CSV warnings column"
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
w = rows[0].index("warnings")
sys.exit(0 if [r[w] for r in rows[1:]] == ["", "cavitation"] else 1)
EOF
"$BIN" run --csv "$CASES/bad-unknown-field/job.json" >"$WORK/bad.csv" 2>/dev/null
[ $? -eq 2 ] || note "--csv of an invalid job exits 2"

# ---- presets, schemas, descriptions
"$BIN" presets >"$WORK/presets.json" || note "presets"
$PY - "$WORK/presets.json" <<'EOF' || note "presets listing"
import json, sys
p = json.load(open(sys.argv[1]))
assert set(p["hsu_unit"]) == {"paper-test-unit", "paper-test-unit-valved", "bmp1-station-unit"}, p["hsu_unit"].keys()
assert p["hsu_unit"]["paper-test-unit-valved"]["valves"]["rebound"]["cracking_pressure"] == 3e6
assert "valves" not in p["hsu_unit"]["paper-test-unit"]
assert set(p["vehicle"]) == {"bmp1", "bmp1-torsion-bar", "bmp1-station-unit"}
assert p["hsu_unit"]["paper-test-unit"]["orifice_area"] == 2.009e-6
assert p["vehicle"]["bmp1-station-unit"]["suspension"]["type"] == "hsu"
assert "road" in p
EOF
$PY "$CASES/schema_check.py" "$BIN" "$CASES" "$SRC/tests/ogc/schemas" || note "schema checks"
"$BIN" schema no-such-process >/dev/null 2>&1 && note "schema of an unknown process succeeded"

# ---- help, version, usage
"$BIN" --help | grep -q 'run \[--csv\]' || note "--help"
"$BIN" --version | grep -qE '^hsusim [0-9]+\.[0-9]+' || note "--version"
"$BIN" bogus >/dev/null 2>&1
[ $? -eq 2 ] || note "unknown command exits 2"
"$BIN" run "$WORK/does-not-exist.json" >/dev/null 2>&1
[ $? -eq 2 ] || note "missing job file exits 2"

[ $fail -eq 0 ] && echo "it_cli: all checks passed"
exit $fail
