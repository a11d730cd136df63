"""Baking a clip into joint, blend-shape and animated-map curves."""

from __future__ import annotations

import numpy as np
import pytest

from dnarig.anim.bake import bake_clip
from dnarig.anim.clip import Clip
from dnarig.errors import ClipError
from dnarig.rig.rig import Rig
from dnarig.rigs.demo_head import demo_head


@pytest.fixture(scope="module")
def rig() -> Rig:
    return Rig(demo_head())


def ramp_clip(rig: Rig, frames: int = 40) -> Clip:
    names = rig.gui_names[:12]
    t = np.linspace(0, 1, frames, dtype=np.float32)[:, None]
    return Clip(30.0, names, np.sin(3 * t + np.arange(len(names))) ** 2, "gui")


def test_bake_is_the_rig_evaluated_per_frame(rig: Rig) -> None:
    clip = ramp_clip(rig)
    baked = bake_clip(rig, clip, lod=0)
    direct = rig.evaluate(gui=clip.to_controls(rig), raw=rig.rest_raw, lod=0)
    assert baked["joints"].shape == (40, len(rig.joint_names), 9) and baked["joints"].dtype == np.float32
    assert np.array_equal(baked["joints"], direct.joints)
    assert np.array_equal(baked["blend_shapes"], direct.blend_shapes)
    assert np.array_equal(baked["animated_maps"], direct.animated_maps)
    assert list(baked["blend_shape_names"]) == rig.blend_shape_names and float(baked["fps"]) == 30.0
    assert np.abs(baked["blend_shapes"]).max() > 0.1          # the clip moves the face


def test_bake_in_pieces_equals_one_bake(rig: Rig) -> None:
    clip = ramp_clip(rig)
    whole = bake_clip(rig, clip, lod=1, outputs=["joints", "blend_shapes"])
    parts = [bake_clip(rig, clip, lod=1, outputs=["joints", "blend_shapes"], start=a, stop=a + 10)
             for a in range(0, 40, 10)]
    for key in ("joints", "blend_shapes"):
        assert np.array_equal(np.concatenate([p[key] for p in parts]), whole[key])
    assert "animated_maps" not in whole
    with pytest.raises(ClipError, match="unknown bake output"):
        bake_clip(rig, clip, outputs=["meshes"])
