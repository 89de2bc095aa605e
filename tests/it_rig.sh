#!/bin/bash
# it_rig.sh - rig validation and calibration end to end through the `hsusim` CLI.
# Usage: bash it_rig.sh BIN_DIR SOURCE_DIR WORK_DIR
#
# The "rig record" is the series of an hsu-sine run (a second method: the model driven by the
# closed-form sine), so that:
#   - hsu-validate of the samples-driven model against it must agree to the spline's
#     interpolation error (nrmse < 1e-3), with the energy error below 0.5 % of the energy;
#   - the same record written in the paper rig's convention (z and force positive in rebound,
#     mm, kN, ms) must give the same metrics (to the solver's accuracy);
#   - hsu-calibrate from a start 30 % off must recover orifice_area and
#     gas_precharge_pressure within 1 % (noise-free data), and its fitted unit must run in
#     hsu-sine and resolve as a stored hsu_unit;
#   - bad data exits 2 with the offending field named.
set -u
BIN=$1
SRC=$2
WORK=$3
PY=/usr/bin/python3
mkdir -p "$WORK"
cd "$WORK" || exit 1
fail=0
check() { # message, condition exit status
  if [ "$2" -ne 0 ]; then
    echo "FAIL: $1"
    fail=1
  else
    echo "ok: $1"
  fi
}

UNIT='{"preset": "paper-test-unit", "entrained_air": 0.005}'
cat > sine.json <<EOF
{"process": "hsu-sine", "inputs": {"unit": $UNIT,
 "excitation": {"type": "sine", "amplitude": 0.05, "frequency": 1.5, "cycles": 3,
                "settle_cycles": 1}, "samples_per_cycle": 150, "series": true}}
EOF
"$BIN/hsusim" run sine.json > sine.out
check "hsu-sine run for the record" $?

$PY - "$UNIT" <<'EOF'
import json, sys
unit = json.loads(sys.argv[1])
s = json.load(open("sine.out"))["series"]
si = {"t": s["t"], "z": s["z"], "force": s["force"], "frequency": 1.5}
rig = {"t": [1e3 * x for x in s["t"]], "z": [-1e3 * x for x in s["z"]],
       "force": [-1e-3 * x for x in s["force"]], "frequency": 1.5}
json.dump({"process": "hsu-validate", "inputs": {"unit": unit, "data": si}},
          open("validate_si.json", "w"))
json.dump({"process": "hsu-validate", "inputs": {"unit": unit, "data": rig,
           "data_units": {"length": "mm", "force": "kN", "time": "ms"},
           "velocity_sign": "rebound", "series": False}}, open("validate_rig.json", "w"))
start = dict(unit, orifice_area=2.009e-6 * 1.3, gas_precharge_pressure=2.0e6 * 0.7)
json.dump({"process": "hsu-calibrate", "inputs": {"unit": start, "records": [rig],
           "data_units": {"length": "mm", "force": "kN", "time": "ms"},
           "velocity_sign": "rebound",
           "free": {"orifice_area": [5e-7, 1e-5], "gas_precharge_pressure": [5e5, 8e6]}}},
          open("calibrate.json", "w"))
bad_z = dict(si, z=[0.01] * len(si["z"]))
json.dump({"process": "hsu-validate", "inputs": {"data": bad_z}}, open("bad_z.json", "w"))
t = list(si["t"]); t[40], t[41] = t[41], t[40]
json.dump({"process": "hsu-validate", "inputs": {"data": dict(si, t=t)}},
          open("bad_t.json", "w"))
one = {k: v[:160] for k, v in si.items() if k != "frequency"}
json.dump({"process": "hsu-calibrate", "inputs": {"data": one,
           "free": {"orifice_area": [5e-7, 1e-5]}}}, open("bad_one.json", "w"))
EOF
check "job files" $?

"$BIN/hsusim" run validate_si.json > validate_si.out
check "hsu-validate (SI)" $?
"$BIN/hsusim" run validate_rig.json > validate_rig.out
check "hsu-validate (paper rig convention, mm, kN, ms)" $?
"$BIN/hsusim" run --csv validate_si.json > validate_si.csv
check "hsu-validate CSV" $?
head -1 validate_si.csv | grep -q '^record,t,z,velocity,force_measured,force_model$'
check "CSV header" $?

$PY - <<'EOF'
import json, sys
a = json.load(open("validate_si.out"))["metrics"]
b = json.load(open("validate_rig.out"))["metrics"]
ok = True
def req(c, msg):
    global ok
    print(("ok: " if c else "FAIL: ") + msg)
    ok &= c
req(a["nrmse"] < 1e-3, "spline-driven model vs sine run: nrmse %.3g < 1e-3" % a["nrmse"])
req(a["r2"] > 0.9999, "r2 %.8f > 0.9999" % a["r2"])
req(abs(a["dissipated_energy_relative_error"]) < 5e-3,
    "energy relative error %.3g < 0.5 %%" % a["dissipated_energy_relative_error"])
req(a["cycles"] == 2, "2 analysed cycles (3 with settle_cycles 1)")
req(abs(a["rms_error"] - b["rms_error"]) < 2.0,
    "rig convention rms %.6g N vs SI %.6g N" % (b["rms_error"], a["rms_error"]))
req(abs(a["dissipated_energy_measured"] - b["dissipated_energy_measured"])
    < 1e-9 * abs(a["dissipated_energy_measured"]),
    "measured energy %.9g J in both conventions" % a["dissipated_energy_measured"])
sys.exit(0 if ok else 1)
EOF
check "validation metrics" $?

"$BIN/hsusim" run calibrate.json > calibrate.out
check "hsu-calibrate" $?
$PY - <<'EOF'
import json, sys
r = json.load(open("calibrate.out"))
ok = True
def req(c, msg):
    global ok
    print(("ok: " if c else "FAIL: ") + msg)
    ok &= c
p = r["parameters"]
req(abs(p["orifice_area"] / 2.009e-6 - 1) < 0.01, "orifice_area %.6g (true 2.009e-6)" % p["orifice_area"])
req(abs(p["gas_precharge_pressure"] / 2.0e6 - 1) < 0.01,
    "gas_precharge_pressure %.6g (true 2e6)" % p["gas_precharge_pressure"])
req(r["after"]["rms_error"] < 0.1 * r["before"]["rms_error"],
    "rms %.4g N -> %.4g N" % (r["before"]["rms_error"], r["after"]["rms_error"]))
req(r["converged"], "converged: " + r["termination"])
req(len(r["correlation"]) == 2 and r["parameter_order"] == ["orifice_area", "gas_precharge_pressure"],
    "correlation matrix in parameter_order")
req(r["unit"]["orifice_area"] == p["orifice_area"], "fitted unit carries the fit")
json.dump({"process": "hsu-sine", "inputs": {"unit": r["unit"], "excitation":
           {"type": "sine", "amplitude": 0.04, "frequency": 1.0}}}, open("reuse.json", "w"))
print("iterations %d, evaluations %d, model runs %d" % (r["iterations"], r["evaluations"], r["model_runs"]))
sys.exit(0 if ok else 1)
EOF
check "calibration result" $?
"$BIN/hsusim" run reuse.json > reuse.out
check "fitted unit runs in hsu-sine" $?

"$BIN/hsusim" run bad_z.json > bad_z.out
[ $? -eq 2 ] && grep -q '"/inputs/data/z"' bad_z.out && grep -q 'constant' bad_z.out
check "constant z: exit 2 naming /inputs/data/z" $?
"$BIN/hsusim" run bad_t.json > bad_t.out
[ $? -eq 2 ] && grep -q '"/inputs/data/t/41"' bad_t.out
check "unsorted time: exit 2 naming /inputs/data/t/41" $?
"$BIN/hsusim" run bad_one.json > bad_one.out
[ $? -eq 2 ] && grep -q 'whole cycle' bad_one.out
check "one cycle: exit 2" $?

# the CSV door: the record as the paper's rig exports it, through rig-import
$PY - <<'EOF2'
import json
s = json.load(open("sine.out"))["series"]
with open("rig.csv", "w") as f:
    f.write("# MTS 850 export, positive = rebound\nTime [ms];Displacement (mm);Force (kN)\n")
    for t, z, F in zip(s["t"], s["z"], s["force"]):
        f.write("%.12g;%.12g;%.12g\n" % (1e3 * t, -1e3 * z, -1e-3 * F))
with open("rig_nan.csv", "w") as f:
    f.write("t,z,force\n")
    for i, (t, z, F) in enumerate(zip(s["t"], s["z"], s["force"])):
        f.write("%.12g,%.12g,%s\n" % (t, z, "NaN" if i == 77 else "%.12g" % F))
EOF2
"$BIN/hsusim" rig-import rig.csv --length mm --force kN --time ms --velocity-sign rebound \
  --frequency 1.5 --name "sine 50 mm 1.5 Hz" > rig_set.json
check "rig-import of the paper-convention CSV" $?
$PY - "$UNIT" <<'EOF2'
import json, sys
d = json.load(open("rig_set.json"))
assert d["kind"] == "rig_data" and d["name"] == "sine 50 mm 1.5 Hz"
v = d["values"]
json.dump({"process": "hsu-validate", "inputs": {"unit": json.loads(sys.argv[1]), "data": v,
           "series": False}}, open("validate_csv.json", "w"))
EOF2
check "rig_data document" $?
"$BIN/hsusim" run validate_csv.json > validate_csv.out
check "hsu-validate of the imported record" $?
$PY - <<'EOF2'
import json, sys
a = json.load(open("validate_si.out"))["metrics"]
b = json.load(open("validate_csv.out"))["metrics"]
# 12 significant digits in the CSV: the record differs from the SI one by 1e-12 relative, far
# below the solver's accuracy (forces agree to about 1 N)
c = abs(a["rms_error"] - b["rms_error"]) < 2.0 and \
    abs(b["dissipated_energy_measured"] / a["dissipated_energy_measured"] - 1) < 1e-9
print(("ok: " if c else "FAIL: ") + "CSV record: rms %.6g N (SI %.6g N), energy %.9g J" %
      (b["rms_error"], a["rms_error"], b["dissipated_energy_measured"]))
sys.exit(0 if c else 1)
EOF2
check "CSV record validates like the SI record" $?
"$BIN/hsusim" rig-import rig_nan.csv > rig_nan.out 2> rig_nan.err
[ $? -eq 2 ] && grep -q '"/values/force/77"' rig_nan.out && grep -q 'line 79' rig_nan.out
check "NaN row: exit 2 naming /values/force/77 and CSV line 79" $?

[ $fail -eq 0 ] && echo "it_rig: all checks passed"
exit $fail
