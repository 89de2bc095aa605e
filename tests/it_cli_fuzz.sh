#!/usr/bin/env bash
# it_cli_fuzz.sh - 200 seeded mutations of the case jobs through `hsusim resolve`: never a
# crash, a sanitizer report or a non-JSON answer; invalid ones exit 2 with a problem document.
# usage: bash it_cli_fuzz.sh BIN_DIR SOURCE_DIR WORK_DIR
set -u
exec /usr/bin/python3 "$2/tests/cases/mutate.py" "$1/hsusim" "$2/tests/cases" 7 200 resolve
