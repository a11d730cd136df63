#!/usr/bin/env bash
# Run the test suite on a fresh machine: set up a virtual environment, install dnarig with its
# test extras, and run pytest. The golden corpus is expected at ../shared/conformance
# (override with DNARIG_CONFORMANCE). Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
exec .venv/bin/python -m pytest -q "$@"
