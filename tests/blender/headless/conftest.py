"""Inside Blender (bpy from PyPI): install the extension zip into a fresh Blender user folder and
enable it, once per run. ``DNARIG_BLENDER_ZIP`` is the zip, ``DNARIG_BLENDER_DATA`` a folder
with ``demo_head.dna`` and ``metahuman_head.dna`` (written by the driver in the main suite)."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import pytest

# Blender reads its user folder when bpy is imported: point it at a fresh one first
os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="dnarig-blender-user-")

import bpy  # noqa: E402


def _need(var: str) -> Path:
    value = os.environ.get(var)
    if not value:
        raise pytest.UsageError(f"{var} is not set (run these tests through tests/blender/test_headless.py)")
    return Path(value)


@pytest.fixture(scope="session")
def extension() -> str:
    """The enabled add-on's module name."""
    result = bpy.ops.extensions.package_install_files(filepath=str(_need("DNARIG_BLENDER_ZIP")), repo="user_default",
                                                      enable_on_install=True)
    assert result == {"FINISHED"}
    module = "bl_ext.user_default.dnarig_blender"
    assert module in bpy.context.preferences.addons
    return module


@pytest.fixture(scope="session")
def data() -> Path:
    return _need("DNARIG_BLENDER_DATA")


@pytest.fixture()
def empty_scene():
    """The scene with every object, mesh, armature and action of earlier tests removed."""
    data = bpy.data
    data.batch_remove([*data.objects, *data.meshes, *data.armatures, *data.actions])
    scene = bpy.context.scene
    scene.frame_set(1)
    yield scene


def pytest_report_header(config):
    return f"bpy {bpy.app.version_string}, Python {sys.version.split()[0]}"
