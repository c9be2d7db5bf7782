#!/usr/bin/env bash
# Creates .venv and installs nursery with its test tools. torch must come first and be
# spelled exactly torch==2.13.0: that is the CPU wheel on this machine's disk; any other
# spelling (or botorch installed first) pulls a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# This machine's pip configuration names local package folders that may be absent; pip
# warns about each one. Those lines are dropped, everything else pip says is kept.
quiet_pip() { .venv/bin/pip "$@" 2> >(grep -v "^WARNING: Location '" >&2); }
if ! .venv/bin/python -c "import torch" >/dev/null 2>&1; then
  quiet_pip install --quiet torch==2.13.0
fi
quiet_pip install --quiet -e ".[dev]"
