#!/usr/bin/env bash
# it_cli_examples_slow.sh - every example job under examples/ runs and prints one JSON document
# with finite numbers, and `hsusim paper` prints the 35-run matrix with no failed run (slow:
# the examples include 20 s hydro-gas ride runs).
# usage: bash it_cli_examples_slow.sh BIN_DIR SOURCE_DIR WORK_DIR
set -u
BIN=$1/hsusim
SRC=$2
WORK=$3
PY=/usr/bin/python3
mkdir -p "$WORK"
fail=0
note() { echo "FAIL: $*"; fail=1; }

# ---- the example jobs under examples/ run (parameter-set bodies resolve as sets elsewhere)
for ex in "$SRC"/examples/*.json; do
  grep -q '"process"' "$ex" || continue
  echo "example $(basename "$ex")"
  "$BIN" run "$ex" >"$WORK/example.out" 2>"$WORK/example.err" || note "example $(basename "$ex"): $(head -c 300 "$WORK/example.err")"
  $PY -c 'import json,math,sys; json.load(open(sys.argv[1]), parse_constant=lambda c: sys.exit(1))' "$WORK/example.out" || note "example $(basename "$ex"): output is not JSON"
done

# ---- the parameter-set example resolves as the server would store it
"$BIN" resolve-set "$SRC/examples/parameter-set-unit.json" >"$WORK/set.json" || note "resolve-set example"
$PY - "$WORK/set.json" <<'PYEOF' || note "resolved parameter set"
import json, sys
d = json.load(open(sys.argv[1]))
assert d["kind"] == "hsu_unit" and d["values"]["entrained_air"] == 0.005
assert d["values"]["orifice_area"] == 2.009e-6 and "preset" not in d["values"]
PYEOF
echo '{"kind": "road", "values": {"type": "sine", "amplitude": -1, "wavelength": 5, "speed": 5}}' |
  "$BIN" resolve-set - >"$WORK/badset.json" 2>/dev/null
[ $? -eq 2 ] && grep -q '"/values/amplitude"' "$WORK/badset.json" || note "bad parameter set: exit 2 naming /values/amplitude"

# ---- paper
"$BIN" paper >"$WORK/paper.txt" || note "paper failed"
rows=$(grep -cE '^ +(40|60|80|100|120) +[0-9.]+ ' "$WORK/paper.txt")
[ "$rows" -eq 35 ] || note "paper: $rows rows, expected 35"
grep -q '^0 of 35 runs failed' "$WORK/paper.txt" || note "paper: some runs failed"
[ $fail -eq 0 ] && echo "it_cli_examples_slow: all checks passed"
exit $fail
