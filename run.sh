#!/usr/bin/env bash
# The main job on a fresh machine: set up a virtual environment, install dnarig (with the
# renderer for the picture), and run the bundled demo head through a short expression
# sequence: writes ./dnarig-demo/ (rig, animated .glb, PNG contact sheet, control clip).
# Extra arguments go to `dnarig demo` (e.g. -o DIR, --lod N).
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -e '.[demo]'
exec .venv/bin/dnarig demo "$@"
