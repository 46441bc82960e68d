#!/bin/sh
# Set up (first time) and run the main job: the paper's large-deflection case,
# a 60 N m torque pulse on the hub, high-order coupling model (docs/physics.md section 4).
# Usage: sh tools/run.sh [SCENE] [--out DIR] [--set section.key=value ...]
set -eu
EXTRAS=""
. "$(dirname "$0")/env.sh"
cd "$ROOT"
if [ $# -eq 0 ]; then set -- scenes/torque60_hoc.toml; fi
exec "$VENV/bin/rotplate" run "$@"
