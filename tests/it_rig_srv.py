#!/usr/bin/python3
"""it_rig_srv.py - rig records through the HTTP door (hsusimd).

Usage: /usr/bin/python3 it_rig_srv.py BIN_DIR SOURCE_DIR WORK_DIR

1. a rig CSV in the paper rig's convention -> `hsusim rig-import` -> POST /parameter-sets
   (kind rig_data): the stored values are SI and compression-positive;
2. hsu-calibrate with records [{"parameter_set": id}] (synchronous): the result equals the CLI's
   result for the same inline record (same bytes: both doors run the same resolved inputs);
3. the fitted unit stored as kind hsu_unit and used by hsu-sine through {"parameter_set"};
4. an asynchronous calibration dismissed while running ends `dismissed` (cancellation reaches
   the optimiser);
5. a rig_data set with bad data is refused with 400 naming /values/...
6. the same CSV posted as text/csv to POST /parameter-sets (options in the query) is stored
   with the values `hsusim rig-import` prints, equal member for member; a bad option and a bad
   cell are refused with 400 naming /query/length and the CSV line.
"""
import json
import os
import re
import subprocess
import sys
import time
import urllib.error
import urllib.request

BIN, SRC, WORK = sys.argv[1], sys.argv[2], sys.argv[3]
os.makedirs(WORK, exist_ok=True)
os.chdir(WORK)
failures = 0


def check(cond, msg):
    global failures
    print(("ok: " if cond else "FAIL: ") + msg)
    if not cond:
        failures += 1


def http(method, url, body=None, headers=None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method)
    req.add_header("Content-Type", "application/json")
    for k, v in (headers or {}).items():
        req.add_header(k, v)
    try:
        with urllib.request.urlopen(req, timeout=300) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


hsusimd = os.path.join(BIN, "hsusimd")
if not os.path.exists(hsusimd):
    print("FAIL: %s missing (the server is part of the build)" % hsusimd)
    sys.exit(1)

# the record: an hsu-sine run's series written as the paper's rig writes it
unit = {"preset": "paper-test-unit", "entrained_air": 0.005}
sine = {"process": "hsu-sine", "inputs": {"unit": unit, "excitation": {
    "type": "sine", "amplitude": 0.05, "frequency": 1.5, "cycles": 3},
    "samples_per_cycle": 120, "series": True}}
json.dump(sine, open("sine.json", "w"))
s = json.loads(subprocess.run([os.path.join(BIN, "hsusim"), "run", "sine.json"],
                              capture_output=True, check=True).stdout)["series"]
with open("rig.csv", "w") as f:
    f.write("Time [ms];Displacement (mm);Force (kN)\n")
    for t, z, F in zip(s["t"], s["z"], s["force"]):
        f.write("%.12g;%.12g;%.12g\n" % (1e3 * t, -1e3 * z, -1e-3 * F))
imp = subprocess.run([os.path.join(BIN, "hsusim"), "rig-import", "rig.csv", "--length", "mm",
                      "--force", "kN", "--time", "ms", "--velocity-sign", "rebound",
                      "--frequency", "1.5", "--name", "srv record"], capture_output=True)
check(imp.returncode == 0, "rig-import")
rig_set = json.loads(imp.stdout)

log = open("hsusimd.log", "w")
srv = subprocess.Popen([hsusimd, "--listen", "127.0.0.1:0", "--db", os.path.join(WORK, "db.sqlite"),
                        # a synchronous calibration on a loaded machine can pass the default
                        # 30 s wait and answer 201 (seen at load 15): allow 600 s
                        "--workers", "1", "--sync-wait", "600"], stdout=log,
                       stderr=subprocess.STDOUT)
port = None
for _ in range(100):
    time.sleep(0.1)
    m = re.search(r'"msg":"listening".*?"port":(\d+)', open("hsusimd.log").read())
    if m:
        port = int(m.group(1))
        break
try:
    check(port is not None, "hsusimd listening")
    base = "http://127.0.0.1:%d" % port
    st, body = http("POST", base + "/parameter-sets", rig_set)
    check(st == 201, "POST /parameter-sets rig_data -> %d" % st)
    stored = json.loads(body)
    sid = stored["id"]
    v = stored["values"]
    check(abs(v["z"][30] - s["z"][30]) < 1e-12 and abs(v["force"][30] - s["force"][30]) < 1e-6 * 2e4
          and v["velocity_sign"] == "compression" and v["data_units"]["length"] == "m",
          "stored set in SI and project signs")

    start = dict(unit, orifice_area=2.009e-6 * 1.3)
    free = {"orifice_area": [5e-7, 1e-5]}
    st, body = http("POST", base + "/processes/hsu-calibrate/execution",
                    {"inputs": {"unit": start, "records": [{"parameter_set": sid}], "free": free}})
    check(st == 200, "synchronous hsu-calibrate on the stored set -> %d" % st)
    res = json.loads(body)
    check(abs(res["parameters"]["orifice_area"] / 2.009e-6 - 1) < 0.01,
          "orifice_area %.6g recovered (true 2.009e-6)" % res["parameters"]["orifice_area"])
    # the CLI on the same record inline gives the same bytes
    json.dump({"process": "hsu-calibrate", "inputs": {"unit": start, "records": [v], "free": free}},
              open("cal.json", "w"))
    cli = subprocess.run([os.path.join(BIN, "hsusim"), "run", "cal.json"], capture_output=True)
    check(cli.returncode == 0 and cli.stdout.strip() == body.strip(),
          "CLI result for the inline record is the server's, byte for byte")

    st, body = http("POST", base + "/parameter-sets",
                    {"kind": "hsu_unit", "name": "fitted", "values": res["unit"]})
    check(st == 201, "fitted unit stored as hsu_unit -> %d" % st)
    uid = json.loads(body)["id"]
    st, body = http("POST", base + "/processes/hsu-sine/execution",
                    {"inputs": {"unit": {"parameter_set": uid},
                                "excitation": {"type": "sine", "amplitude": 0.04, "frequency": 1}}})
    check(st == 200 and "summary" in json.loads(body), "hsu-sine with the stored fitted unit")

    # asynchronous calibration, dismissed while running
    st, body = http("POST", base + "/processes/hsu-calibrate/execution",
                    {"inputs": {"unit": dict(unit, orifice_area=4e-6, gas_precharge_pressure=1.2e6),
                                "records": [{"parameter_set": sid}] * 3,
                                "free": {"orifice_area": [5e-7, 1e-5],
                                         "gas_precharge_pressure": [5e5, 8e6]},
                                "max_iterations": 200}},
                    {"Prefer": "respond-async"})
    check(st == 201, "async hsu-calibrate accepted -> %d" % st)
    job = json.loads(body)["jobID"]
    for _ in range(200):
        st, body = http("GET", base + "/jobs/" + job)
        if json.loads(body)["status"] == "running":
            break
        time.sleep(0.05)
    time.sleep(0.3)
    st, body = http("DELETE", base + "/jobs/" + job)
    check(st == 200, "DELETE the running calibration -> %d" % st)
    final = None
    for _ in range(200):
        st, body = http("GET", base + "/jobs/" + job)
        final = json.loads(body)
        if final["status"] in ("dismissed", "successful", "failed"):
            break
        time.sleep(0.1)
    check(final and final["status"] == "dismissed", "calibration ends dismissed (%s)" %
          (final and final["status"]))

    bad = json.loads(json.dumps(rig_set))
    bad["values"]["t"][10] = bad["values"]["t"][9]
    st, body = http("POST", base + "/parameter-sets", bad)
    errs = json.loads(body).get("errors", [])
    check(st == 400 and any(e["pointer"] == "/values/t/10" for e in errs),
          "bad rig_data refused with /values/t/10 -> %d %s" % (st, [e["pointer"] for e in errs]))

    # 6. the CSV itself, text/csv, read by the server with the code of rig-import
    def post_csv(query, text):
        req = urllib.request.Request(base + "/parameter-sets?" + query, data=text.encode(),
                                     method="POST")
        req.add_header("Content-Type", "text/csv; charset=utf-8")
        try:
            with urllib.request.urlopen(req, timeout=60) as r:
                return r.status, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.read()
    csv_text = open("rig.csv").read()
    st, body = post_csv("length=mm&force=kN&time=ms&velocity_sign=rebound&frequency=1.5"
                        "&name=srv%20record", csv_text)
    check(st == 201, "POST /parameter-sets text/csv -> %d" % st)
    up = json.loads(body) if st == 201 else {}
    check(up.get("kind") == "rig_data" and up.get("name") == "srv record" and
          up.get("values") == rig_set["values"],
          "the uploaded CSV's stored values = hsusim rig-import's, member for member")
    st, body = http("GET", base + "/parameter-sets/" + up.get("id", "none"))
    check(st == 200 and json.loads(body).get("values") == rig_set["values"],
          "GET of the uploaded set gives the same values")
    st, body = post_csv("length=cm", csv_text)
    errs = json.loads(body).get("errors", [])
    check(st == 400 and [e["pointer"] for e in errs] == ["/query/length"],
          "a bad unit option is refused naming /query/length -> %d %s" % (st, errs))
    lines = csv_text.split("\n")
    lines[5] = lines[5].split(";")[0] + ";x;1"
    st, body = post_csv("length=mm&force=kN&time=ms", "\n".join(lines))
    errs = json.loads(body).get("errors", [])
    check(st == 400 and any("line 6" in e["message"] for e in errs),
          "a bad cell is refused naming CSV line 6 -> %d %s" % (st, errs[:1]))
finally:
    srv.terminate()
    try:
        srv.wait(timeout=60)
    except subprocess.TimeoutExpired:
        srv.kill()
    log.close()

print("it_rig_srv: %s" % ("all checks passed" if not failures else "%d failed" % failures))
sys.exit(1 if failures else 0)
