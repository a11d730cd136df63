#!/usr/bin/env bash
# The main job on a fresh machine: set up a virtual environment, install dnarig, and
# summarise the bundled example rig (or any DNA file given as an argument).
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -e .
exec .venv/bin/dnarig info "$@"
