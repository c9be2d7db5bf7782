#!/usr/bin/env bash
# Sets up (scripts/setup.sh) and runs the checks CI runs: ruff, the import layering
# contract, and the default test suite (everything but the tests marked slow).
# Pass -m slow (or any pytest arguments) to run something else.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export RAY_USAGE_STATS_ENABLED=0 MUJOCO_GL=${MUJOCO_GL:-egl}
.venv/bin/ruff check .
.venv/bin/lint-imports
if [ "$#" -eq 0 ]; then set -- -m "not slow"; fi
.venv/bin/python -m pytest "$@"
