"""Build the Blender extension zip (Blender 4.2+ extension format) that ``dnarig blender-addon``
writes.

The zip holds the add-on's Blender-side code (``dnarig/blender/data/addon/``: it imports
``bpy``, so it is package data, never imported outside Blender), a ``blender_manifest.toml``
and, under ``wheels/``, a wheel of this dnarig and wheels of its runtime dependencies (numba,
llvmlite, pygltflib, tqdm, zstandard, and scipy and fast-simplification for ``dnarig.edit``, with theirs) for each Python version Blender uses: 3.11 (Blender
4.2 to 4.5) and 3.13 (Blender 5). numpy is left out: Blender ships it. Blender installs the
wheels that match its Python and platform when the zip is installed, with no network
(``bpy.ops.extensions.package_install_files`` or Edit > Preferences > Get Extensions >
Install from Disk).

Dependency wheels are taken from ``wheel_dir`` when given (an offline build), else fetched
with ``pip download`` (pip's cache and index) for this machine's platform.
"""

from __future__ import annotations

import base64
import csv
import hashlib
import importlib.metadata
import importlib.resources
import io
import os
import re
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path
from typing import Optional, Sequence, Union

import dnarig
from dnarig.dna.io import atomic_write

__all__ = ["build_extension", "dnarig_wheel", "dependency_wheels", "manifest", "EXTENSION_ID",
           "BLENDER_PYTHONS"]

EXTENSION_ID = "dnarig_blender"
#: the Python versions of the Blender releases the extension supports (4.2 to 4.5: 3.11; 5.x: 3.13)
BLENDER_PYTHONS = ("3.11", "3.13")
#: distributions Blender already has, never bundled
_BUILT_IN = {"numpy"}
#: dnarig's requirements the add-on never imports (those of :mod:`dnarig.bake`, Dask and Zarr), left out
_NOT_IN_BLENDER = {"dask", "zarr", "fsspec"}
#: sysconfig platform -> Blender's platform name
_BLENDER_PLATFORMS = {"linux-x86_64": "linux-x64", "linux-aarch64": "linux-arm64", "win-amd64": "windows-x64",
                      "win-arm64": "windows-arm64"}

PathLike = Union[str, os.PathLike]


def _blender_platform() -> str:
    plat = sysconfig.get_platform()
    if plat.startswith("macosx-"):
        return "macos-arm64" if plat.endswith("arm64") else "macos-x64"
    if plat not in _BLENDER_PLATFORMS:
        raise ValueError(f"no Blender platform for this machine's {plat!r}")
    return _BLENDER_PLATFORMS[plat]


def _record_hash(data: bytes) -> str:
    return "sha256=" + base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()


def dnarig_wheel(directory: PathLike) -> Path:
    """Write a pure-Python wheel of the installed dnarig package (its modules and package data,
    no caches) into ``directory``; returns its path."""
    dist = importlib.metadata.distribution("dnarig")
    version = dist.version
    info = f"dnarig-{version}.dist-info"
    root = importlib.resources.files(dnarig)
    files: list[tuple[str, bytes]] = []

    def walk(node, prefix: str) -> None:
        for child in sorted(node.iterdir(), key=lambda c: c.name):
            if child.is_dir():
                if child.name != "__pycache__":
                    walk(child, f"{prefix}{child.name}/")
            elif not child.name.endswith((".pyc", ".nbi", ".nbc")):
                files.append((f"{prefix}{child.name}", child.read_bytes()))

    walk(root, "dnarig/")
    metadata = dist.read_text("METADATA") or f"Metadata-Version: 2.1\nName: dnarig\nVersion: {version}\n"
    files.append((f"{info}/METADATA", metadata.encode()))
    files.append((f"{info}/WHEEL", b"Wheel-Version: 1.0\nGenerator: dnarig\nRoot-Is-Purelib: true\n"
                  b"Tag: py3-none-any\n"))
    record = io.StringIO()
    writer = csv.writer(record, lineterminator="\n")
    for name, data in files:
        writer.writerow([name, _record_hash(data), len(data)])
    writer.writerow([f"{info}/RECORD", "", ""])
    files.append((f"{info}/RECORD", record.getvalue().encode()))
    path = Path(directory) / f"dnarig-{version}-py3-none-any.whl"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in files:
            zf.writestr(zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0)), data, zipfile.ZIP_DEFLATED)
    return path


#: dnarig extras the add-on needs inside Blender (the write-back runs dnarig.edit)
_EXTRAS = ("edit",)


def _requirements() -> list[str]:
    """dnarig's runtime requirements and those of :data:`_EXTRAS`, pinned to the installed
    versions (numpy and :data:`_NOT_IN_BLENDER` left out)."""
    out = []
    for req in importlib.metadata.requires("dnarig") or []:
        extra = re.search(r"extra\s*==\s*['\"]([^'\"]+)", req)
        if extra is not None and extra.group(1) not in _EXTRAS:
            continue
        name = re.split(r"[\s<>=!~;\[]", req, maxsplit=1)[0]
        if name.lower() in _BUILT_IN | _NOT_IN_BLENDER:
            continue
        out.append(f"{name}=={importlib.metadata.version(name)}")
    return out


def dependency_wheels(directory: PathLike, pythons: Sequence[str] = BLENDER_PYTHONS,
                      wheel_dir: Optional[PathLike] = None) -> list[Path]:
    """Wheels of dnarig's dependencies (and theirs) for each of ``pythons`` on this platform, in
    ``directory``: copied from ``wheel_dir``, or downloaded with pip. numpy is left out."""
    directory = Path(directory)
    if wheel_dir is None:
        from packaging.tags import platform_tags
        platforms = [arg for tag in platform_tags() for arg in ("--platform", tag)]
        for version in pythons:
            cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check",
                   "--only-binary=:all:", "--python-version", version, *platforms, "-d", str(directory),
                   *_requirements()]
            done = subprocess.run(cmd, capture_output=True, text=True)
            if done.returncode != 0:
                raise RuntimeError(f"pip download for Python {version} failed: {done.stderr.strip()[-800:]}")
        wheels = sorted(directory.glob("*.whl"))
    else:
        wheels = []
        for src in sorted(Path(wheel_dir).glob("*.whl")):
            dst = directory / src.name
            dst.write_bytes(src.read_bytes())
            wheels.append(dst)
    keep = []
    for w in wheels:
        if re.split(r"-", w.name, maxsplit=1)[0].lower().replace("_", "-") in _BUILT_IN:
            w.unlink()
        else:
            keep.append(w)
    return keep


def manifest(wheels: Sequence[str], platforms: Sequence[str]) -> str:
    """The ``blender_manifest.toml`` text for the extension with these wheel file names."""
    listed = ",\n".join(f'    "./wheels/{w}"' for w in wheels)
    plats = ", ".join(f'"{p}"' for p in platforms)
    return f'''schema_version = "1.0.0"
id = "{EXTENSION_ID}"
version = "{dnarig.__version__}"
name = "dnarig: MetaHuman DNA"
tagline = "MetaHuman DNA as a live rig with its face board"
maintainer = "dnarig developers"
type = "add-on"
tags = ["Animation", "Import-Export", "Rigging"]
blender_version_min = "4.2.0"
license = ["SPDX:MIT"]
platforms = [{plats}]
wheels = [
{listed}
]

[permissions]
files = "Read and write DNA, clip and glTF files"
'''


def build_extension(output: PathLike, pythons: Sequence[str] = BLENDER_PYTHONS,
                    wheel_dir: Optional[PathLike] = None) -> Path:
    """Write the extension zip to ``output`` (atomically) and return its path."""
    addon = importlib.resources.files("dnarig.blender").joinpath("data", "addon")
    with tempfile.TemporaryDirectory(prefix="dnarig-ext-") as tmp:
        deps = Path(tmp) / "deps"
        deps.mkdir()
        wheels = [dnarig_wheel(tmp)] + dependency_wheels(deps, pythons, wheel_dir)
        names = sorted(w.name for w in wheels)
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("blender_manifest.toml", manifest(names, [_blender_platform()]))
            for item in sorted(addon.iterdir(), key=lambda c: c.name):
                if item.name.endswith(".py"):
                    zf.writestr(item.name, item.read_bytes())
            for w in sorted(wheels, key=lambda p: p.name):
                zf.write(w, f"wheels/{w.name}", compress_type=zipfile.ZIP_STORED)  # wheels are zips already
        path = Path(output)
        atomic_write(path, buffer.getvalue())
    return path
