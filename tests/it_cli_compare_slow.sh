#!/usr/bin/env bash
# it_cli_compare_slow.sh - `hsusim compare` end to end (about 20 s: the hydro-gas vehicle's
# frequency response dominates): the two road tables list every metric with finite values for
# the three vehicles (conventional, hydro-gas, linearised torsion bars with the units' rates
# and equal-power dampers), the frequency-response table has the 9 default frequencies, and the printed
# conventional sine-road figures are those of the equivalent `hsusim run` ride job (the canned
# study goes through the same process as a job file); the ride-limit section has both curves
# with the 6 default points each, the conventional limit speeds equal those of the equivalent
# `hsusim run` ride-limit job (150 m course, speeds 2..20 by 2, tolerance 0.25: about 1 s), and
# each curve's verdict line puts every point in exactly the list its two limit speeds imply.
# Time: compare's hydro-gas ride-limit is ~90 % of it (docs/parts/ride-limit.md).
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
cat >"$WORK/limit.json" <<'EOF'
{"process": "ride-limit", "inputs": {"vehicle": {"preset": "bmp1-torsion-bar"}, "course_length": 150, "speeds": [2, 4, 6, 8, 10, 12, 14, 16, 18, 20], "speed_tolerance": 0.25}}
EOF
"$BIN" run "$WORK/limit.json" >"$WORK/limit.out" || { echo "FAIL: ride-limit job"; exit 1; }
$PY - "$WORK/compare.txt" "$WORK/sine.out" "$WORK/limit.out" <<'EOF'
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
# ride-limit: both curves, 6 points each, conventional = the ride-limit job, verdicts consistent
limit = json.load(open(sys.argv[3]))
lim = text[text.find("Ride-limiting speed"):] if "Ride-limiting speed" in text else ""
if not lim:
    fail.append("no ride-limit section")
cell = re.compile(r"^(-|[0-9]+\.[0-9]{2}\+?)$")
def speed(c):  # the table cell as a number: '-' none (0), '+' max_speed
    return 0.0 if c == "-" else float(c.rstrip("+"))
def near(x, y):
    return abs(x - y) <= 1e-3 * abs(y)
for curve, xname in (("roughness", "rms"), ("obstacles", "height")):
    block = [b for b in lim.split("\n\n") if ("  %s: " % curve) in b]
    if len(block) != 1:
        fail.append("ride-limit %s: no table" % curve)
        continue
    lines = block[0].splitlines()
    head = [i for i, l in enumerate(lines) if l.split()[:3] == [xname, "conventional", "hydro-gas"]]
    rows = [l.split() for l in lines[head[0] + 1:] if l.strip() and not l.strip().startswith(curve)] if head else []
    if len(rows) != 6 or not all(len(r) == 3 and cell.match(r[1]) and cell.match(r[2]) for r in rows):
        fail.append("ride-limit %s: rows %s, expected 6 of x, conventional, hydro-gas" % (curve, rows))
        continue
    for r, p in zip(rows, limit[curve]):
        want = "-" if p["limit_speed"] is None else "%.2f%s" % (p["limit_speed"], "+" if p["limited_by"] == "max_speed" else "")
        if not near(float(r[0]), p[xname]) or r[1] != want:
            fail.append("ride-limit %s at %s: compare prints %s, the ride-limit job gives %s" % (curve, r[0], r[1], want))
    verdict = [l for l in lines if l.strip().startswith(curve + ": ")][0]
    m = re.match(r"^ *%s: hydro-gas rides faster at (.*); conventional at (.*); equal \(within 0\.25 m/s\) at (.*)$" % curve, verdict)
    if not m:
        fail.append("ride-limit %s: verdict line %r" % (curve, verdict))
        continue
    def xs(g):
        return [] if g == "no point" else [float(v) for v in g.replace(xname + " ", "").replace(" m", "").split(", ")]
    lists = [xs(g) for g in m.groups()]
    for r in rows:
        a, b, x = speed(r[1]), speed(r[2]), float(r[0])
        k = 2 if abs(a - b) < 0.25 else (0 if b > a else 1)
        if sum(any(near(v, x) for v in lists[q]) for q in range(3)) != 1 or not any(near(v, x) for v in lists[k]):
            fail.append("ride-limit %s at %s (%s vs %s): not in the verdict's %s list alone" % (curve, r[0], r[1], r[2], ("hydro-gas", "conventional", "equal")[k]))
for f in fail:
    print("FAIL:", f)
sys.exit(1 if fail else 0)
EOF
rc=$?
[ $rc -eq 0 ] && echo "it_cli_compare_slow: all checks passed"
exit $rc
