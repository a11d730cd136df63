"""The bone binding: Blender's pose formula, fed the channels :class:`BlenderRig` computes,
gives the skin matrices ``rig.deform`` uses (checked in numpy, as Blender composes a pose)."""

from __future__ import annotations

import numpy as np
import pytest

import dnarig
from dnarig.blender.binding import BlenderRig, blender_world, bone_lengths, neutral_joints
from dnarig.rigs.demo_head import demo_head


def _trs(loc, quat_wxyz, scale) -> np.ndarray:
    """``T @ R @ S`` as Blender builds a pose bone's basis matrix."""
    w, x, y, z = np.moveaxis(quat_wxyz, -1, 0)
    r = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                  2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                  2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1).reshape(quat_wxyz.shape[:-1] + (3, 3))
    m = np.zeros(loc.shape[:-1] + (4, 4))
    m[..., :3, :3] = r * scale[..., None, :]
    m[..., :3, 3] = loc
    m[..., 3, 3] = 1
    return m


def _blender_skin(binding, order, loc, quat, scale) -> np.ndarray:
    """``(J, 4, 4)`` Blender's skin matrices ``P_j @ B_j^-1`` of an armature with a bone for each
    joint in ``order`` (parented as in the DNA; NaN for the joints left out), posed with the
    channels ``(len(order), ...)``."""
    rig = binding.rig
    n = rig.skeleton.joint_count
    basis = np.full((n, 4, 4), np.nan)
    basis[order] = _trs(loc, quat, scale)
    rest, parents = binding.rest, rig.skeleton.parents
    pose = np.full((n, 4, 4), np.nan)
    for level in rig.skeleton.levels:
        for j in level:
            p = parents[j]
            rel = rest[j] if p < 0 else np.linalg.inv(rest[p]) @ rest[j]
            pose[j] = (rel if p < 0 else pose[p] @ rel) @ basis[j]
    return pose @ np.linalg.inv(rest)


@pytest.fixture(scope="module")
def head():
    dna = demo_head()
    return dna, dnarig.Rig(dna)


def test_blender_pose_reproduces_the_skin_matrices(head):
    dna, rig = head
    n = rig.skeleton.joint_count
    order = np.random.default_rng(0).permutation(n)  # Blender lists bones in its own order
    binding = BlenderRig(rig, 0, order)
    lo, hi = rig.gui_ranges()
    gui = (lo + (hi - lo) * np.random.default_rng(1).random(len(lo))).astype(np.float32)
    out = binding.evaluate(gui)
    loc, quat, scale = binding.pose(out.joints)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=-1), 1, atol=1e-12)
    skin = _blender_skin(binding, order, loc, quat, scale)
    np.testing.assert_allclose(skin, rig.skeleton.skin_matrices(out.joints), atol=1e-9)
    assert np.abs(out.joints).max() > 0.1  # the pose is not the rest pose
    # bones the rig does not drive at this LOD stay exactly at rest
    still = ~binding.driven
    np.testing.assert_allclose(loc[still], 0, atol=1e-12)
    np.testing.assert_allclose(scale[still], 1, atol=1e-12)


def test_rest_bones_point_along_the_joint_x_axis(head):
    dna, rig = head
    binding = BlenderRig(rig, 0)
    world = rig.skeleton.neutral_world_matrices()
    np.testing.assert_allclose(binding.rest[:, :3, 1], world[:, :3, 0], atol=1e-12)  # bone +Y = joint +X
    np.testing.assert_allclose(binding.rest[:, :3, 3], world[:, :3, 3], atol=1e-12)
    assert (bone_lengths(rig.skeleton) >= 0.5).all()


def test_blender_world_is_metres_z_up(head):
    dna, _ = head
    m = blender_world(dna)  # the demo head: y up, cm
    np.testing.assert_allclose(m[:3, :3] @ [0, 1, 0], [0, 0, 0.01], atol=1e-15)
    assert np.isclose(np.linalg.det(m[:3, :3]), 1e-6)


def test_rest_matrices_give_the_neutral_joints_back(head):
    dna, rig = head
    binding = BlenderRig(rig, 0)
    t, r = neutral_joints(rig.skeleton, binding.rest)
    d = dna.definition
    np.testing.assert_allclose(t, d.neutral_joint_translations, atol=1e-4)
    # compare rotations as matrices (Euler angles are not unique)
    sk = rig.skeleton
    np.testing.assert_allclose(sk.rotation_matrices(r), sk.rotation_matrices(np.asarray(d.neutral_joint_rotations)),
                               atol=1e-5)
    moved = binding.rest.copy()
    moved[3, :3, 3] += [1.0, 2.0, 3.0]  # move one joint's head in armature space
    t2, _ = neutral_joints(sk, moved)
    parent = sk.parents[3]
    world = sk.neutral_world_matrices()
    np.testing.assert_allclose(t2[3] - t[3], np.linalg.inv(world[parent][:3, :3]) @ [1.0, 2.0, 3.0], atol=1e-4)
    children = np.flatnonzero(sk.parents == 3)
    assert len(children) and not np.allclose(t2[children], t[children], atol=1e-3)  # they keep their world place


def test_a_lods_bone_subset_skins_as_the_rig(head):
    """The armature of a LOD has only the joints the glTF export keeps; a joint left out skins
    with its nearest kept ancestor, and the skin matrices are still the rig's at that LOD."""
    from dnarig.exchange.gltf import kept_joints
    from dnarig.mesh.meshes import lod_meshes
    dna, rig = head
    lod = 2
    kept, target = kept_joints(dna, rig.skeleton, lod, lod_meshes(dna, lod))
    assert len(kept) < rig.skeleton.joint_count and (target[kept] == kept).all()
    binding = BlenderRig(rig, lod, kept)
    lo, hi = rig.gui_ranges()
    out = binding.evaluate((lo + (hi - lo) * np.random.default_rng(2).random(len(lo))).astype(np.float32))
    full = binding.pose(out.joints)
    some = np.array([0, len(kept) - 1])
    for a, b in zip(full, binding.pose(out.joints, some)):  # a subset of the bones: those rows
        np.testing.assert_array_equal(a[some], b)
    skin = _blender_skin(binding, kept, *full)
    np.testing.assert_allclose(skin[target], rig.skeleton.skin_matrices(out.joints), atol=1e-9)
    assert np.abs(out.joints).max() > 0.1
