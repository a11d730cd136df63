"""What the extension zip bundles: dnarig's runtime requirements for the add-on, pinned, without
what Blender has (numpy) or what the add-on never imports (dnarig.bake's Dask and Zarr)."""

from __future__ import annotations

import importlib.metadata
import re

from dnarig.blender.extension import _requirements


def test_requirements_pin_what_the_addon_imports_and_leave_out_the_rest():
    pins = dict(re.fullmatch(r"([A-Za-z0-9_.-]+)==(\S+)", r).groups() for r in _requirements())
    names = {n.lower().replace("_", "-") for n in pins}
    assert {"numba", "pygltflib", "tqdm", "zstandard", "scipy", "fast-simplification"} <= names
    assert not names & {"numpy", "dask", "zarr", "fsspec"}
    assert all(importlib.metadata.version(n) == v for n, v in pins.items())
