"""The joint stage's compiled kernels (reset, linear groups with their quaternion conversion,
quaternion joint groups, twist/swing) on column views of one state array, as the compiled
pipeline passes them: the same bits as on separate arrays, and nothing written outside."""

from __future__ import annotations

import numpy as np
import pytest

from dnarig.rig import kernels
from dnarig.rig.stages.base import Frame
from support.golden import compiled

F32 = np.float32


@pytest.mark.parametrize("rotation", ["euler", "quaternion"])
@pytest.mark.parametrize("rig_name", ["medium", "ml_ext"])
def test_joint_stage_on_column_views(rig_name: str, rotation: str) -> None:
    rig = compiled(rig_name, rotation)
    lay = rig.layout
    c, ja = lay.controls, lay.joints * lay.attributes
    rng = np.random.default_rng(4)
    controls = rng.uniform(-1, 1, (6, c)).astype(F32)
    for s in rig.twist_swing.setups:
        controls[1:, s.inputs] = rng.standard_normal((5, 4)).astype(F32)
    state = np.full((6, 3 + c + ja + 5), np.nan, F32)  # garbage columns before, between and after
    state[:, 3:3 + c] = controls
    state[:, 3 + c:3 + c + ja] = rng.standard_normal((6, ja)).astype(F32)  # not at rest: reset first
    view = Frame(controls=state[:, 3:3 + c], joints=state[:, 3 + c:3 + c + ja], blend_shapes=state[:, :0],
                 animated_maps=state[:, :0])
    for lod in range(lay.lod_count):
        alone = rig.new_frame(len(controls))
        alone.controls[:] = controls
        rig.calculate_joints(alone, lod)
        rig.calculate_joints(view, lod)
        np.testing.assert_array_equal(view.joints.view(np.uint32), alone.joints.view(np.uint32))
        np.testing.assert_array_equal(view.controls, controls)
        assert np.isnan(state[:, :3]).all() and np.isnan(state[:, 3 + c + ja:]).all()
        if rotation == "quaternion":  # the reset: joints no stage rotates keep the identity
            written = np.concatenate([rig.linear_groups.convert_at_lod[lod], rig.quaternion_groups.slots[lod] // 10,
                                      rig.twist_swing.output_joints()])
            rest = np.setdiff1d(np.arange(lay.joints), written)
            assert len(rest) and len(written)
            q = view.joints.reshape(len(controls), -1, 10)[:, rest, 3:7]
            np.testing.assert_array_equal(q, np.broadcast_to(np.array([0, 0, 0, 1], F32), q.shape))


def test_quaternion_groups_follow_ieee_on_huge_controls() -> None:
    """A column whose quaternion is the identity for a joint, driven by a huge control, lerps to
    ``w = 1e30 + (1 - 1e30) = 0``: the zero-length normalisation gives NaN (IEEE, as the
    reference's float32 arithmetic), where the kernel once raised ZeroDivisionError."""
    rig = compiled("medium", "quaternion")
    frame = rig.new_frame(2)
    frame.controls[0] = F32(1e30)
    frame.controls[1] = F32(0.5)
    rig.quaternion_groups.run(frame, 0)
    q = frame.joints.reshape(2, -1, 10)[:, rig.quaternion_groups.slots[0] // 10, 3:7]
    assert np.isnan(q[0]).any() and np.isfinite(q[1]).all()


@pytest.mark.parametrize("rotation", ["euler", "quaternion"])
def test_quaternion_groups_batches_equal_single_frames(rotation: str) -> None:
    """Below :data:`kernels.QG_SIMD_FRAMES` frames the kernel runs frame by frame, from it on
    frames innermost: both give each frame the bits of a one-frame call (NaN, 0, 1, huge; NaN
    where it is NaN, with a sign that may differ)."""
    rig = compiled("medium", rotation)
    rng = np.random.default_rng(8)
    for n in (kernels.QG_SIMD_FRAMES - 1, kernels.QG_SIMD_FRAMES + 5):
        controls = rng.uniform(-1.5, 1.5, (n, rig.layout.controls)).astype(F32)
        controls[1] = rng.choice(np.array([0, 1, np.nan, 1e30, -1], F32), rig.layout.controls)
        for lod in (0, rig.layout.lod_count - 1):
            frame = rig.new_frame(n)
            frame.controls[:] = controls
            rig.quaternion_groups.run(frame, lod)
            for f in range(n):
                one = rig.new_frame(1)
                one.controls[:] = frame.controls[f]
                rig.quaternion_groups.run(one, lod)
                a, b = one.joints[0], frame.joints[f]
                np.testing.assert_array_equal(np.isnan(a), np.isnan(b))  # a NaN's sign may differ (SIMD operand order)
                real = ~np.isnan(a)
                np.testing.assert_array_equal(a[real].view(np.uint32), b[real].view(np.uint32))
