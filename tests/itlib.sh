# itlib.sh - the start the it_*.sh scripts share, sourced with the script's arguments
# (`. "$(dirname "$0")/itlib.sh" "$@"`): BIN, SRC and WORK from BIN_DIR SOURCE_DIR WORK_DIR,
# WORK created, fail=0 (the number of failed checks; the script exits nonzero if it is), and
#   ok MESSAGE    prints "ok   MESSAGE"
#   bad MESSAGE   prints "FAIL MESSAGE" and counts a failure
set -u
BIN=$1
SRC=$2
WORK=$3
mkdir -p "$WORK"
fail=0
ok() { echo "ok   $1"; }
bad() { echo "FAIL $1"; fail=$((fail + 1)); }
