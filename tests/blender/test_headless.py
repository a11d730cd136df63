"""Drive the in-Blender tests (``headless/``) from the main suite: build the extension zip for
the Blender venv's Python, check it with Blender's own extension validator, write the two test
heads, run pytest inside the Blender venv (``.venv-blender``, made by ``./test.sh``; override
with ``DNARIG_BLENDER_PYTHON``) and require every one of its tests to pass."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import dnarig
from dnarig.blender.extension import build_extension
from dnarig.rigs.demo_head import demo_head
from dnarig.rigs.synth import synthesize

ROOT = Path(__file__).resolve().parents[2]
HEADLESS = Path(__file__).with_name("headless")
#: the in-Blender tests that must run (and pass): a run that collects fewer has lost some
EXPECTED_TESTS = 10


def _blender_python() -> Path:
    path = Path(os.environ.get("DNARIG_BLENDER_PYTHON", ROOT / ".venv-blender" / "bin" / "python"))
    if not path.exists():
        pytest.fail(f"{path}: no Python with bpy; ./test.sh makes .venv-blender with Python 3.13 and bpy "
                    f"(or set DNARIG_BLENDER_PYTHON)")
    return path


def _python_version(python: Path) -> str:
    out = subprocess.run([str(python), "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                         capture_output=True, text=True, check=True)
    return out.stdout.strip()


@pytest.fixture(scope="module")
def blender_run(tmp_path_factory):
    python = _blender_python()
    tmp = tmp_path_factory.mktemp("blender")
    wheel_dir = os.environ.get("DNARIG_BLENDER_WHEELS")  # a folder of dependency wheels: offline builds
    zip_path = build_extension(tmp / "dnarig_blender.zip", pythons=[_python_version(python)], wheel_dir=wheel_dir)
    scripts = subprocess.run([str(python), "-c", "import bpy; print(bpy.utils.system_resource('SCRIPTS'))"],
                             capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]
    validator = Path(scripts) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    checked = subprocess.run([str(python), str(validator), "validate", str(zip_path)], capture_output=True, text=True)
    data = tmp / "data"
    data.mkdir()
    dnarig.write(demo_head(), data / "demo_head.dna")
    dnarig.write(synthesize("metahuman-head", seed=0, geometry=True), data / "metahuman_head.dna")
    junit = tmp / "junit.xml"
    env = {**os.environ, "DNARIG_BLENDER_ZIP": str(zip_path), "DNARIG_BLENDER_DATA": str(data)}
    env.pop("PYTHONPATH", None)
    done = subprocess.run([str(python), "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--confcutdir={HEADLESS}",
                           f"--junitxml={junit}", str(HEADLESS)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=1800)
    return checked, done, junit


def test_blender_validates_the_extension_zip(blender_run):
    checked, _, _ = blender_run
    assert checked.returncode == 0, checked.stdout + checked.stderr


def test_every_headless_blender_test_passes(blender_run):
    _, done, junit = blender_run
    assert done.returncode == 0, done.stdout[-6000:] + done.stderr[-3000:]
    suite = ET.parse(junit).getroot()
    suite = suite if suite.tag == "testsuite" else suite.find("testsuite")
    counts = {k: int(suite.get(k)) for k in ("tests", "failures", "errors", "skipped")}
    assert counts == {"tests": EXPECTED_TESTS, "failures": 0, "errors": 0, "skipped": 0}, counts
    sys.stdout.write(done.stdout[-2000:])
