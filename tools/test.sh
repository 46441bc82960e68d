#!/bin/sh
# Set up (first time) and run the test suite.  Usage: sh tools/test.sh [pytest args]
set -eu
EXTRAS=test
. "$(dirname "$0")/env.sh"
cd "$ROOT"
# the suite runs the size-generic kernel modules (why: tests/conftest.py); prebuild those
ROTPLATE_SPECIALIZE=${ROTPLATE_SPECIALIZE:-0}
export ROTPLATE_SPECIALIZE
"$VENV/bin/python" -m runtime.prebuild        # compile the kernels once, on every core
# one pytest worker per usable core; a test module stays on one worker (its fixtures are built once)
exec "$VENV/bin/python" -m pytest -q -n "${ROTPLATE_TEST_WORKERS:-auto}" --dist loadscope "$@"
