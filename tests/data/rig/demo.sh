#!/bin/bash
# demo.sh - the figures of docs/parts/rig.md: a "rig record" made by the model of a unit with
# entrained air (alpha = 0.005, the paper's other parameters), 60 mm at 1 Hz, 3 cycles at 150
# samples per cycle, 1 % Gaussian force noise, written as the paper's rig writes it (mm, kN,
# ms, positive = rebound); then
#   1. hsu-validate of the paper's model (alpha = 0) against it,
#   2. hsu-calibrate of entrained_air and orifice_area (start: the paper's unit, alpha 0.001),
#   3. hsu-validate of the fitted unit.
# Usage: bash tests/data/rig/demo.sh BUILD_BIN_DIR [WORK_DIR]
set -eu
BIN=$(cd "$1" && pwd)  # absolute: the script changes into its work directory
WORK=${2:-/tmp/hsusim_rig_demo}
PY=/usr/bin/python3
mkdir -p "$WORK"
cd "$WORK"
cat > sine.json <<'EOF2'
{"process": "hsu-sine", "inputs": {"unit": {"preset": "paper-test-unit", "entrained_air": 0.005},
 "excitation": {"type": "sine", "amplitude": 0.06, "frequency": 1.0, "cycles": 3},
 "samples_per_cycle": 150, "series": true}}
EOF2
"$BIN/hsusim" run sine.json > sine.out
$PY - <<'EOF2'
import json, random
random.seed(7)
s = json.load(open("sine.out"))["series"]
rng = max(s["force"]) - min(s["force"])
with open("rig.csv", "w") as f:
    f.write("# synthetic MTS export: positive = rebound\nTime [ms];Displacement (mm);Force (kN)\n")
    for t, z, F in zip(s["t"], s["z"], s["force"]):
        F += random.gauss(0, 0.01 * rng)
        f.write("%.6f;%.6f;%.6f\n" % (1e3 * t, -1e3 * z, -1e-3 * F))
EOF2
"$BIN/hsusim" rig-import rig.csv --length mm --force kN --time ms --velocity-sign rebound \
  --frequency 1 --name "demo 60 mm 1 Hz" > rig_set.json
$PY - <<'EOF2'
import json
v = json.load(open("rig_set.json"))["values"]
json.dump({"process": "hsu-validate", "inputs": {"unit": {"preset": "paper-test-unit"},
           "data": v, "series": False}}, open("validate_paper.json", "w"))
json.dump({"process": "hsu-calibrate", "inputs": {
    "unit": {"preset": "paper-test-unit", "entrained_air": 0.001},
    "records": [v], "free": {"entrained_air": [1e-4, 0.05], "orifice_area": [5e-7, 1e-5]}}},
    open("calibrate.json", "w"))
EOF2
"$BIN/hsusim" run validate_paper.json > validate_paper.out
/usr/bin/time -f "calibration wall time %e s" "$BIN/hsusim" run calibrate.json > calibrate.out
$PY - <<'EOF2'
import json
c = json.load(open("calibrate.out"))
v = json.load(open("rig_set.json"))["values"]
json.dump({"process": "hsu-validate", "inputs": {"unit": c["unit"], "data": v, "series": False}},
          open("validate_fitted.json", "w"))
EOF2
"$BIN/hsusim" run validate_fitted.json > validate_fitted.out
$PY - <<'EOF2'
import json
def row(name, m):
    print("| %s | %.0f | %.4f | %.4f | %+.0f | %+.0f | %+.1f (%+.1f %%) |" % (
        name, m["rms_error"], m["nrmse"], m["r2"], m["compression_force_max_error"],
        m["rebound_force_min_error"], m["dissipated_energy_error"],
        100 * m["dissipated_energy_relative_error"]))
print("| unit | rms error N | nrmse | R^2 | peak compression error N | peak rebound error N | energy error J/cycle |")
print("|---|---|---|---|---|---|---|")
row("paper-test-unit (alpha 0)", json.load(open("validate_paper.out"))["metrics"])
row("fitted", json.load(open("validate_fitted.out"))["metrics"])
c = json.load(open("calibrate.out"))
print()
print("| parameter | start | fitted | standard error | true |")
print("|---|---|---|---|---|")
true = {"entrained_air": 0.005, "orifice_area": 2.009e-6}
for n in c["parameter_order"]:
    print("| %s | %.4g | %.5g | %.2g | %.4g |" % (n, c["start"][n], c["parameters"][n],
                                                  c["standard_errors"][n], true[n]))
print()
print("correlation %s; %d iterations, %d evaluations, %d model runs; sigma %.1f N; %s" % (
    json.dumps([[round(x, 3) for x in r] for r in c["correlation"]]), c["iterations"],
    c["evaluations"], c["model_runs"], c["sigma"], c["termination"]))
EOF2
