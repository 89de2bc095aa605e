#!/usr/bin/env bash
# it_cli_compare_slow.sh - `hsusim compare` end to end (about 20 s: the hydro-gas vehicle's
# frequency response dominates): the two road tables list every metric with finite values for
# the three vehicles (conventional, hydro-gas, linearised torsion bars with the units' rates
# and equal-power dampers), the frequency-response table has the 9 default frequencies, and the printed
# conventional sine-road figures are those of the equivalent `hsusim run` ride job (the canned
# study goes through the same process as a job file).
# usage: bash it_cli_compare_slow.sh BIN_DIR SOURCE_DIR WORK_DIR
set -u
BIN=$1/hsusim
WORK=$3
PY=/usr/bin/python3
mkdir -p "$WORK"
"$BIN" compare >"$WORK/compare.txt" 2>"$WORK/compare.err" || { echo "FAIL: compare exit $?"; cat "$WORK/compare.err"; exit 1; }
cat >"$WORK/sine.json" <<'EOF'
{"process": "ride", "inputs": {"vehicle": {"preset": "bmp1-torsion-bar"}, "road": {"type": "sine", "amplitude": 0.05, "wavelength": 10, "speed": 10}, "duration": 20, "analysis_start": 10}}
EOF
"$BIN" run "$WORK/sine.json" >"$WORK/sine.out" || { echo "FAIL: ride job"; exit 1; }
$PY - "$WORK/compare.txt" "$WORK/sine.out" <<'EOF'
import json, math, re, sys
text = open(sys.argv[1]).read()
ride = json.load(open(sys.argv[2]))["summary"]
fail = []
sections = text.split("\n\n")
tables = [s for s in sections if s.startswith("Sine road") or s.startswith("ISO 8608")]
if len(tables) != 2:
    fail.append("expected the sine and ISO 8608 tables, got %d" % len(tables))
for t in tables:
    rows = [l.split() for l in t.splitlines()[2:] if l.strip()]
    if len(rows) != 13:
        fail.append("%s: %d metric rows, expected 13" % (t.splitlines()[0][:20], len(rows)))
    for r in rows:
        # conventional, hydro-gas, (ratio), linearised (issue 13: the third vehicle)
        vals = [float(r[2]), float(r[3]), float(r[5])]
        if not all(math.isfinite(v) for v in vals):
            fail.append("non-finite metric %s" % r[0])
        if r[0] == "seat_acceleration_wk_rms" and not vals[0] > 0:
            fail.append("Wk RMS must be positive")
sine = {r.split()[0]: r.split() for r in tables[0].splitlines()[2:] if r.strip()}
for name, scale in (("body_displacement_rms", 1e3), ("seat_acceleration_wk_rms", 1), ("seat_vdv", 1)):
    printed = float(sine[name][2])
    value = ride[name] * scale
    if abs(printed - value) > 1e-4 * abs(value):
        fail.append("%s: compare prints %g, the ride job gives %g" % (name, printed, value))
fr = [l for l in text.splitlines() if re.match(r"^ +[0-9]+\.[0-9]+ +[0-9.e+-]+ +[0-9.e+-]+ ", l)]
if len(fr) != 9:
    fail.append("frequency response: %d rows, expected 9" % len(fr))
for f in fail:
    print("FAIL:", f)
sys.exit(1 if fail else 0)
EOF
rc=$?
[ $rc -eq 0 ] && echo "it_cli_compare_slow: all checks passed"
exit $rc
