#!/usr/bin/env bash
# it_browser_slow.sh: the dashboard (web/) in a real browser against a live hsusimd (issue 5).
#
# Starts hsusimd on an ephemeral loopback port with a temporary database, bearer tokens on and
# CORS allowed for a second origin (a plain static server on another loopback port that serves
# the same pages), then runs tests/browser/dashboard.test.mjs: Playwright (npm playwright-core,
# test-only, installed here with `npm ci` from the committed lock file) driving Debian's
# /usr/bin/chromium headless. Screenshots of every page go to tests/artifacts/ (git-ignored).
# Usage: bash it_browser_slow.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
BIN=$(cd "$1" && pwd); SRC=$(cd "$2" && pwd); WORK=$3
mkdir -p "$WORK"; WORK=$(cd "$WORK" && pwd)
die() { echo "FAIL - $*"; echo "0 passed, 1 failed"; exit 1; }

[ -x "$BIN/hsusimd" ] || die "hsusimd not built in $BIN"
[ -x /usr/bin/chromium ] || die "/usr/bin/chromium missing (deploy/install-deps.sh test installs chromium)"
command -v node >/dev/null || die "node missing (deploy/install-deps.sh test installs nodejs)"
command -v npm >/dev/null || die "npm missing (Node.js 20 with npm is needed for playwright-core)"

# playwright-core and axe-core from the lock file, only when
# one is missing or of another version than the lock's.
BR=$SRC/tests/browser
vers() { node -e 'const l = require(process.argv[1]); const d = process.argv[2];
  const out = []; for (const p of ["playwright-core", "axe-core"]) {
    if (d === "lock") out.push(l.packages["node_modules/" + p].version);
    else { try { out.push(require(d + "/node_modules/" + p + "/package.json").version) } catch (e) { out.push("none") } } }
  console.log(out.join(" "))' "$BR/package-lock.json" "$1"; }
want=$(vers lock)
have=$(vers "$BR")
if [ "$want" != "$have" ]; then
  (cd "$BR" && npm ci --no-audit --no-fund --loglevel=error) || die "npm ci in tests/browser"
fi

PY=/usr/bin/python3
free_port() { $PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
PORT=$(free_port); XPORT=$(free_port)
while [ "$XPORT" = "$PORT" ]; do XPORT=$(free_port); done
TOKEN=$(head -c 24 /dev/urandom | od -An -tx1 | tr -d ' \n')
(umask 077 && printf '%s\n' "$TOKEN" >"$WORK/token")
rm -f "$WORK"/hsusim.db*

# The second origin: the same pages and Chart.js from another port, API at ?api=.
rm -rf "$WORK/xorigin"; mkdir -p "$WORK/xorigin/javascript/chart.js"
cp -r "$SRC/web/." "$WORK/xorigin/"
cp /usr/share/javascript/chart.js/chart.min.js "$WORK/xorigin/javascript/chart.js/"

pids=()
cleanup() {
  local p
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT

"$BIN/hsusimd" --listen "127.0.0.1:$PORT" --db "$WORK/hsusim.db" --static-dir "$SRC/web" \
  --token-file "$WORK/token" --cors-origin "http://127.0.0.1:$XPORT" --workers 2 \
  >"$WORK/hsusimd.log" 2>&1 &
pids+=($!)
$PY -m http.server "$XPORT" --bind 127.0.0.1 --directory "$WORK/xorigin" >"$WORK/xorigin.log" 2>&1 &
pids+=($!)
for _ in $(seq 1 100); do
  curl -fsS -o /dev/null "http://127.0.0.1:$PORT/readyz" 2>/dev/null \
    && curl -fsS -o /dev/null "http://127.0.0.1:$XPORT/index.html" 2>/dev/null && break
  sleep 0.1
done
curl -fsS -o /dev/null "http://127.0.0.1:$PORT/readyz" || { tail -20 "$WORK/hsusimd.log"; die "hsusimd not ready"; }

mkdir -p "$SRC/tests/artifacts"
t0=$(date +%s)
rc=0
HSUSIM_URL="http://127.0.0.1:$PORT" HSUSIM_TOKEN="$TOKEN" HSUSIM_XORIGIN="http://127.0.0.1:$XPORT" \
  HSUSIM_BIN="$BIN" HSUSIM_SRC="$SRC" \
  ARTIFACTS="$SRC/tests/artifacts" timeout 600 node "$BR/dashboard.test.mjs" || rc=$?
echo "browser test took $(( $(date +%s) - t0 )) s; screenshots in $SRC/tests/artifacts/"
if [ $rc -ne 0 ]; then echo "--- hsusimd log (last 20 lines)"; tail -20 "$WORK/hsusimd.log"; fi
exit $rc
