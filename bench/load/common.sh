# common.sh - helpers of bench/load/*.sh, sourced with the script's BUILD_DIR SOURCE_DIR
# (`. "$(dirname "$0")/common.sh" "$@"`): BUILD, SRC (absolute), BIN=BUILD/bin,
# HERE=SRC/bench/load; start and stop hsusimd on loopback, RSS.
BUILD=$(cd "$1" && pwd)
SRC=$(cd "$2" && pwd)
BIN=$BUILD/bin
HERE=$SRC/bench/load
# start_server DIR ARGS...: starts BIN/hsusimd on 127.0.0.1:0 with DIR/jobs.db; sets PID, PORT.
start_server() {
  local dir=$1
  shift
  rm -rf "$dir"
  mkdir -p "$dir"
  "$BIN/hsusimd" --listen 127.0.0.1:0 --db "$dir/jobs.db" --log-level warn "$@" \
    >"$dir/stdout" 2>"$dir/stderr" &
  PID=$!
  for _ in $(seq 100); do
    PORT=$(sed -n 's/.*:\([0-9][0-9]*\)$/\1/p' "$dir/stdout" | head -1)
    [ -n "$PORT" ] && return 0
    sleep 0.05
  done
  echo "hsusimd did not start: $(cat "$dir/stderr")"
  exit 1
}
stop_server() {
  kill -TERM "$PID" && wait "$PID"
}
rss_kib() {
  awk '/^VmRSS/ {print $2}' "/proc/$1/status"
}
