#!/bin/sh
# Set up (first time) and run the test suite.  Usage: sh tools/test.sh [pytest args]
set -eu
EXTRAS=test
. "$(dirname "$0")/env.sh"
cd "$ROOT"
# the suite runs the size-generic kernel modules (why: tests/conftest.py); prebuild those
ROTPLATE_SPECIALIZE=${ROTPLATE_SPECIALIZE:-0}
export ROTPLATE_SPECIALIZE
"$VENV/bin/python" -m runtime.cli.prebuild        # compile the kernels once, on every core
# one pytest worker per usable core; tests are dealt out one by one, except modules whose
# expensive fixtures are built once (marked xdist_group), which stay on one worker
exec "$VENV/bin/python" -m pytest -q -n "${ROTPLATE_TEST_WORKERS:-auto}" --dist loadgroup "$@"
