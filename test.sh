#!/usr/bin/env bash
# Run the test suite on a fresh machine: set up a virtual environment, install dnarig with its
# test extras, the Khronos glTF validator (npm, into tools/) and Debian's Chromium for the
# browser tests, check the package layering (import-linter), then run pytest. The tests read
# their data from tests/data/ (override the golden corpus with DNARIG_CONFORMANCE). Extra
# arguments go to pytest, which runs a worker per core (pytest-xdist).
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
.venv/bin/lint-imports --no-cache
# Blender add-on tests (tests/blender/): bpy from PyPI needs Python 3.13, in a second venv that
# holds only bpy and pytest (the add-on brings dnarig and its wheels itself).
PY313=$(command -v python3.13 || true)
[ -x /root/.pyenv/versions/3.13.0/bin/python3.13 ] && PY313=/root/.pyenv/versions/3.13.0/bin/python3.13
if [ -z "$PY313" ]; then
    echo "test.sh: the Blender tests need Python 3.13 (bpy from PyPI is built for it only): install it as python3.13" >&2
    exit 1
fi
[ -x .venv-blender/bin/python ] || "$PY313" -m venv .venv-blender
.venv-blender/bin/python -m pip install --quiet --disable-pip-version-check 'bpy==5.3.*' 'pytest>=7'
# one pytest worker per core (DNARIG_TEST_WORKERS overrides; 0 runs in this process), a test
# file per worker so that module fixtures (clusters, browsers, Blender) are made once
exec .venv/bin/python -m pytest -q -n "${DNARIG_TEST_WORKERS:-auto}" --dist loadfile "$@"
