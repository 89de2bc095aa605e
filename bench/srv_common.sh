# srv_common.sh - what bench_srv.sh and bench_study.sh share (sourced, after BIN is set): a
# temporary folder tmp removed at exit (with the server, if one still runs), and
#   start ARGS...   starts BIN/hsusimd on 127.0.0.1:0 with tmp/bench.db, --log-level warn (a log
#                   line per request would measure the terminal) and ARGS; sets pid and port
#   stop            SIGTERM and wait
#   url PATH        http://127.0.0.1:PORT/PATH
tmp=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill "$pid" 2>/dev/null; wait 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT

start() {
  "$BIN/hsusimd" --listen 127.0.0.1:0 --db "$tmp/bench.db" --log-level warn "$@" \
    >"$tmp/out" 2>>"$tmp/err" &
  pid=$!
  for _ in $(seq 100); do
    port=$(sed -n 's/.*:\([0-9]*\)$/\1/p' "$tmp/out")
    [ -n "$port" ] && return 0
    sleep 0.05
  done
  echo "hsusimd did not start" >&2; cat "$tmp/err" >&2; exit 1
}
stop() { kill -TERM "$pid"; wait "$pid" || true; pid=""; }
url() { echo "http://127.0.0.1:$port$1"; }
