#!/usr/bin/env bash
# Run the test suite on a fresh machine: set up a virtual environment, install dnarig with its
# test extras, the Khronos glTF validator (npm, into tools/) and Debian's Chromium for the
# browser tests, check the package layering (import-linter), then run pytest. The tests read
# their data from tests/data/ (override the golden corpus with DNARIG_CONFORMANCE). Extra
# arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
[ -d tools/node_modules/gltf-validator ] || npm ci --prefix tools --no-audit --no-fund --silent
if [ ! -x /usr/bin/chromium ]; then
    if [ "$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi
    $SUDO apt-get install -y -qq chromium >/dev/null \
        || { $SUDO apt-get update -qq && $SUDO apt-get install -y -qq chromium >/dev/null; }
fi
# dnarig.torch (tests/torch): the CPU-only torch wheel that the [torch] extra pins (no CUDA packages)
.venv/bin/python -m pip install --quiet --disable-pip-version-check -e '.[torch]'
.venv/bin/lint-imports --no-cache
exec .venv/bin/python -m pytest -q "$@"
