#!/usr/bin/env bash
# compare_builds.sh - is a new build slower than an old one? The core's benchmarks of two
# build/bin folders run alternately in one run (old, new, new, old, ... so that a change of the
# machine's load hits both alike), and per benchmark row the median of the ratios new/old of
# the CPU times the rows print, with the spread of those ratios (min..max). Each round's ratio
# compares two runs made one after the other, so the load they share cancels; the absolute
# times do not mean much on a loaded machine and are printed as medians only for orientation.
#
# Benchmarks (both folders must have them; a row is matched by its name, or, where the
# benchmark renamed it, by the same work: equal solver step, RHS and Jacobian counts):
#   bench_core_hsu 1    the paper's 35-run matrix and a single unit run
#   bench_core_ride 1   20 s rides (torsion bar, hsu vehicle, thermal), the frequency response
#   bench_core_calib 1  calibrating 4 parameters on 3 records
# Not run: bench_core_hsu_methods (it compares integration methods, not the core's path),
# bench_core_calib_coverage (a statistical study of minutes), bench_api_study (the api layer).
#
# Instructions (valgrind --tool=callgrind, independent of the load; with INSTR=1, the default;
# INSTR=jobs: the two jobs only, minutes less on a loaded machine):
# the whole of `bench_core_hsu 1` (its rows' "same work" column says whether both did the same), and
# `hsusim run` of two job documents (the paper unit at 60 mm, 1 Hz, examples/hsu-sine-paper.json;
# a 20 s ride of the full hsu vehicle on the sine road of bench_core_ride), one run each.
#
# usage: bash bench/compare_builds.sh OLD_BIN_DIR NEW_BIN_DIR [ROUNDS]   (ROUNDS default 5)
#   environment: BENCHES="bench_core_hsu bench_core_ride" to run fewer; INSTR=0: no callgrind,
#   INSTR=jobs: callgrind of the jobs only
# Prints one table (markdown) on stdout; each run's output is kept in WORK (mktemp -d, printed).
set -u
# one block, parsed whole before it runs: a file changed during a run leaves the run as it was
{
OLD=${1:?usage: compare_builds.sh OLD_BIN_DIR NEW_BIN_DIR [ROUNDS]}
NEW=${2:?usage: compare_builds.sh OLD_BIN_DIR NEW_BIN_DIR [ROUNDS]}
ROUNDS=${3:-5}
BENCHES=${BENCHES:-bench_core_hsu bench_core_ride bench_core_calib}
INSTR=${INSTR:-1}
SRC=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d)
echo "compare_builds: outputs in $WORK, $ROUNDS rounds, load average $(cut -d' ' -f1-3 /proc/loadavg)" >&2

for b in $BENCHES; do
  for d in "$OLD" "$NEW"; do
    [ -x "$d/$b" ] || { echo "compare_builds: $d/$b missing" >&2; exit 2; }
  done
done

# run SIDE BENCH ROUND: one run of BENCH of the old or the new folder, its output kept
run() {
  local dir=$OLD
  [ "$1" = new ] && dir=$NEW
  "$dir/$2" 1 >"$WORK/$2.$1.$3" 2>&1 || echo "compare_builds: $1 $2 failed (round $3)" >&2
}

for r in $(seq 1 "$ROUNDS"); do
  for b in $BENCHES; do
    # the order alternates between rounds: neither side always runs first
    if [ $((r % 2)) = 1 ]; then run old "$b" "$r"; run new "$b" "$r"
    else run new "$b" "$r"; run old "$b" "$r"; fi
  done
  echo "compare_builds: round $r of $ROUNDS done" >&2
done

# instructions of one program run: callgrind's "Collected" total
instr() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$@" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
if [ "$INSTR" != 0 ]; then
  ride="$WORK/ride-hsu-sine.json"
  cat >"$ride" <<'EOF'
{"process": "ride", "inputs": {"vehicle": {"preset": "bmp1", "suspension": {"type": "hsu",
 "unit": {"preset": "bmp1-station-unit"}}}, "road": {"type": "sine", "amplitude": 0.02,
 "wavelength": 5, "speed": 10}, "duration": 20, "output_rate": 1000, "analysis_start": 2}}
EOF
  for side in old new; do
    dir=$OLD
    [ $side = new ] && dir=$NEW
    case "$INSTR $BENCHES " in "1 "*" bench_core_hsu "*)
      echo "bench_core_hsu	$(instr "$dir/bench_core_hsu" 1)" >>"$WORK/instr.$side" ;;
    esac
    echo "job hsu-sine-paper	$(instr "$dir/hsusim" run "$SRC/examples/hsu-sine-paper.json")" >>"$WORK/instr.$side"
    echo "job ride, hsu vehicle, sine, 20 s	$(instr "$dir/hsusim" run "$ride")" >>"$WORK/instr.$side"
    # the jobs' results, to say whether both did the same work
    "$dir/hsusim" run "$SRC/examples/hsu-sine-paper.json" >"$WORK/job1.$side" 2>&1
    "$dir/hsusim" run "$ride" >"$WORK/job2.$side" 2>&1
  done
fi

python3 - "$WORK" "$ROUNDS" "$BENCHES" "$INSTR" <<'PY'
import os, re, statistics, sys

work, rounds, benches, instr = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(), sys.argv[4]
CPU = re.compile(r"\bcpu\s+(?:time\s+)?([0-9.]+)\s*(ms|s)\b", re.I)
WORKNUM = re.compile(r"\b(steps|rhs|jac|RHS evaluations|Jacobians|iterations|residual evaluations|sensitivity runs)\s+([0-9]+)")


def rows(path, bench):
    """{row name: (CPU seconds, work signature)} of one benchmark output."""
    out = {}
    lines = open(path, errors="replace").read().splitlines()
    for i, line in enumerate(lines):
        m = CPU.search(line)
        if not m:
            continue
        name = re.split(r":\s*best of|\s+cpu\b|\bCPU\b", line, maxsplit=1, flags=re.I)[0].strip()
        name = name or bench.replace("bench_core_", "")
        text = line + (" " + lines[i + 1] if i + 1 < len(lines) and not CPU.search(lines[i + 1]) else "")
        sig = tuple(WORKNUM.findall(text[m.end():]))
        out[name] = (float(m.group(1)) * (1e-3 if m.group(2) == "ms" else 1), sig)
    return out


table = []
for b in benches:
    old = [rows(os.path.join(work, "%s.old.%d" % (b, r)), b) for r in range(1, rounds + 1)]
    new = [rows(os.path.join(work, "%s.new.%d" % (b, r)), b) for r in range(1, rounds + 1)]
    for name, (_, sig) in old[0].items():
        nname = name if name in new[0] else None
        if nname is None:  # renamed: the row of the new benchmark doing the same work
            same = [n for n, (_, s) in new[0].items() if s and s == sig]
            nname = same[0] if len(same) == 1 else None
        if nname is None:
            table.append((b, name, None, None, None, None, "not in new"))
            continue
        ratios = [n[nname][0] / o[name][0] for o, n in zip(old, new)
                  if name in o and nname in n and o[name][0] > 0]
        same_work = "-" if not sig else "yes" if sig == new[0][nname][1] else "no"
        label = name if nname == name else "%s = new %s" % (name, nname)
        table.append((b, label, statistics.median([o[name][0] for o in old]),
                      statistics.median([n[nname][0] for n in new]), ratios, same_work, ""))

print("| benchmark | row | old CPU (median) | new CPU (median) | new/old: median (min..max of %d rounds) | same work |" % rounds)
print("|---|---|---|---|---|---|")
for b, name, o, n, ratios, same, note in table:
    if ratios is None:
        print("| %s | %s | | | %s | |" % (b, name, note))
        continue
    print("| %s | %s | %.4g s | %.4g s | **%.3f** (%.3f..%.3f) | %s |" % (
        b, name, o, n, statistics.median(ratios), min(ratios), max(ratios), same))
if instr != "0":
    def load(side):
        return dict(l.rstrip("\n").split("\t") for l in open(os.path.join(work, "instr." + side)))
    io, inew = load("old"), load("new")
    same = [open(os.path.join(work, "job%d.old" % k), "rb").read() ==
            open(os.path.join(work, "job%d.new" % k), "rb").read() for k in (1, 2)]
    print()
    print("| instructions (callgrind) | old | new | new/old | same result bytes |")
    print("|---|---|---|---|---|")
    for k in io:
        o, n = int(io[k] or 0), int(inew.get(k) or 0)
        sb = {"job hsu-sine-paper": same[0]}.get(k, same[1] if k.startswith("job ride") else "")
        sb = "" if sb == "" else ("yes" if sb else "no")
        print("| %s | %s | %s | **%.4f** | %s |" % (k, format(o, ","), format(n, ","),
                                                  n / o if o else float("nan"), sb))
PY
exit
}
