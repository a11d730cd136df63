"""Skeleton forward kinematics and mesh deformation (dnarig.skeleton, dnarig.deform) on the
conformance rigs that carry geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dnarig
from dnarig.deform import DeformableMesh, deform, fan_triangles, pad_skin_weights, vertex_normals
from dnarig.rotations import euler_to_matrix
from dnarig.skeleton import Skeleton, hierarchy_levels
from reference_view import corpus_dir

RIGS = ["tiny", "small", "medium"]
_SEQ = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")


@pytest.fixture(scope="module", params=RIGS)
def rig(request):
    path = corpus_dir() / f"{request.param}.dna"
    if not path.exists():
        pytest.skip(f"conformance rig {path} not present")
    dna = dnarig.read(str(path))
    return dna, Skeleton.from_dna(dna)


def _channels(dna) -> int:
    return len(dna.definition.blend_shape_channel_names)


def _radians(dna, angles):
    a = np.asarray(angles, np.float64)
    return np.deg2rad(a) if dna.descriptor.rotation_unit == 0 else a


def _naive_row_rotation(dna, euler) -> np.ndarray:
    """Row-vector rotation built straight from the spec (dna-format.md 12): elementary matrices
    ``Rx = [[1,0,0],[0,c,s],[0,-s,c]]`` (s = sign * sin), multiplied in sequence order."""
    e = _radians(dna, euler)
    signs = dna.descriptor.rotation_sign
    mats = []
    for axis in range(3):
        c, s = math.cos(e[axis]), signs[axis] * math.sin(e[axis])
        m = np.eye(3)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        m[i, i] = m[j, j] = c
        m[i, j], m[j, i] = s, -s
        mats.append(m)
    out = np.eye(3)
    for ch in _SEQ[dna.descriptor.rotation_sequence]:
        out = out @ mats["xyz".index(ch)]
    return out


def _naive_world_rows(dna) -> list:
    """Neutral world matrices in the DNA's row-vector convention, one joint at a time by
    recursion up the hierarchy: ``W_row[j] = L_row[j] . W_row[parent]``."""
    d = dna.definition
    parents = d.joint_hierarchy
    cache: dict = {}

    def world(j: int) -> np.ndarray:
        if j not in cache:
            local = np.eye(4)
            local[:3, :3] = _naive_row_rotation(dna, d.neutral_joint_rotations[j])
            local[3, :3] = d.neutral_joint_translations[j]
            p = int(parents[j])
            cache[j] = local if p == j else local @ world(p)
        return cache[j]

    return [world(j) for j in range(len(parents))]


def _rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    """Column-vector rotation by ``angle`` (right hand) about the unit vector ``axis``."""
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


# ------------------------------------------------------------------------------- skeleton

def test_topological_order(rig):
    dna, sk = rig
    assert sorted(sk.order.tolist()) == list(range(len(dna.definition.joint_names)))
    seen = set()
    for j in sk.order:
        assert sk.parents[j] < 0 or int(sk.parents[j]) in seen
        seen.add(int(j))


def test_hierarchy_cycle_rejected():
    with pytest.raises(ValueError):
        hierarchy_levels(np.array([-1, 2, 1]))
    with pytest.raises(ValueError):
        hierarchy_levels(np.array([-1, 5]))


def test_column_convention_matches_dna_row_convention(rig):
    """The local matrix acting on a column vector equals the DNA's row-vector formula
    ``(v * s) . R_row + t`` and its rotation block is the transpose of ``euler_to_matrix``."""
    dna, sk = rig
    rng = np.random.default_rng(0)
    j = len(sk.parents) - 1
    deltas = np.zeros((len(sk.parents), 9))
    deltas[j] = rng.normal(size=9) * [1, 1, 1, 10, 10, 10, 0.1, 0.1, 0.1]
    local = sk.local_matrices(deltas)[j]
    euler = sk.neutral_rotations[j] + deltas[j, 3:6]
    r_row = euler_to_matrix(_radians(dna, euler).astype(np.float32), dna.descriptor.rotation_sequence,
                            dna.descriptor.rotation_sign).astype(np.float64)
    np.testing.assert_allclose(local[:3, :3] @ np.diag(1 / (1 + deltas[j, 6:9])), r_row.T, atol=1e-12)
    np.testing.assert_allclose(r_row, _naive_row_rotation(dna, euler), atol=1e-6)
    v = rng.normal(size=3)
    expected = (v * (1 + deltas[j, 6:9])) @ r_row + sk.neutral_translations[j] + deltas[j, :3]
    np.testing.assert_allclose((local @ np.append(v, 1))[:3], expected, atol=1e-9)
    np.testing.assert_array_equal(local[3], [0, 0, 0, 1])


def test_neutral_world_matches_naive_recursion(rig):
    dna, sk = rig
    world = sk.neutral_world_matrices()
    rows = _naive_world_rows(dna)
    for j, w_row in enumerate(rows):
        np.testing.assert_allclose(world[j], w_row.T, atol=2e-4)
        origin = np.array([0, 0, 0, 1.0]) @ w_row           # the joint's world position
        np.testing.assert_allclose(world[j, :3, 3], origin[:3], atol=2e-4)
    inv_bind = sk.inverse_bind_matrices()
    eye = np.broadcast_to(np.eye(4), world.shape)
    np.testing.assert_allclose(inv_bind @ world, eye, atol=1e-9)
    np.testing.assert_allclose(sk.skin_matrices(), eye, atol=1e-9)


# ------------------------------------------------------------------------------- deformation

def test_zero_controls_give_neutral_mesh(rig):
    dna, sk = rig
    skin = sk.skin_matrices(np.zeros((len(sk.parents), 9), np.float32))
    weights = np.zeros(_channels(dna), np.float32)
    for i, mesh in enumerate(dna.geometry.meshes):
        dm = DeformableMesh.from_dna(dna, i)
        pos, normals = dm.deform(weights, skin)
        assert pos.dtype == np.float32 and pos.shape == mesh.positions.shape
        scale = max(1.0, float(np.abs(mesh.positions).max()))
        np.testing.assert_allclose(pos, mesh.positions, rtol=0, atol=4 * np.finfo(np.float32).eps * scale)
        np.testing.assert_allclose(normals, vertex_normals(mesh.positions, dm.triangles), atol=1e-5)


def test_single_blend_shape_channel(rig):
    dna, sk = rig
    checked = 0
    for i, mesh in enumerate(dna.geometry.meshes):
        dm = DeformableMesh.from_dna(dna, i)
        for target in mesh.blend_shape_targets:
            w = np.zeros(_channels(dna), np.float32)
            w[target.blend_shape_channel_index] = 1
            pos, _ = dm.deform(w, None)
            expected = np.array(mesh.positions, np.float32)
            for other in mesh.blend_shape_targets:       # every target of this channel
                if other.blend_shape_channel_index == target.blend_shape_channel_index:
                    expected[other.vertex_indices] += other.deltas
            np.testing.assert_array_equal(pos, expected)
            np.testing.assert_array_equal(pos[target.vertex_indices],
                                          np.asarray(mesh.positions)[target.vertex_indices] + target.deltas)
            # with the (numerically identity) neutral skinning on top
            pos_skinned, _ = dm.deform(w, sk.skin_matrices())
            np.testing.assert_allclose(pos_skinned, expected, atol=1e-4)
            checked += 1
    assert checked > 0


def test_single_joint_rotation(rig):
    """Rotating a joint's last-applied Euler axis by theta moves the vertices fully weighted to
    it by theta (times the axis sign) about the joint's world position, around that axis as
    seen in the parent's world frame; vertices off the joint's subtree stay put."""
    dna, sk = rig
    desc = dna.descriptor
    axis_index = "xyz".index(_SEQ[desc.rotation_sequence][-1])
    theta = 30.0 if desc.rotation_unit == 0 else math.radians(30.0)
    rows = _naive_world_rows(dna)
    subtree_of = lambda j: {k for k in range(len(sk.parents))  # noqa: E731
                            if j in _ancestors(sk.parents, k)}
    checked = 0
    for i, mesh in enumerate(dna.geometry.meshes):
        dm = DeformableMesh.from_dna(dna, i)
        full = np.flatnonzero(dm.skin_weights.max(axis=1) == 1)
        if not full.size:
            continue
        j = int(dm.skin_joints[full[0], np.argmax(dm.skin_weights[full[0]])])
        mine = full[dm.skin_joints[full, np.argmax(dm.skin_weights[full], axis=1)] == j]
        deltas = np.zeros((len(sk.parents), 9), np.float32)
        deltas[j, 3 + axis_index] = theta
        pos, _ = dm.deform(None, sk.skin_matrices(deltas))

        parent = int(dna.definition.joint_hierarchy[j])
        parent_rot = np.eye(3) if parent == j else rows[parent][:3, :3].T   # column-vector form
        axis = parent_rot @ np.eye(3)[axis_index]
        angle = desc.rotation_sign[axis_index] * math.radians(30.0)
        centre = rows[j][3, :3]
        rot = _rodrigues(axis, angle)
        p0 = np.asarray(mesh.positions, np.float64)[mine]
        expected = (p0 - centre) @ rot.T + centre
        np.testing.assert_allclose(pos[mine], expected, atol=2e-4)
        assert not np.allclose(pos[mine], p0, atol=1e-3) or np.allclose(p0, centre, atol=1e-3)

        sub = subtree_of(j)
        untouched = ~np.isin(dm.skin_joints, list(sub)).any(axis=1)
        np.testing.assert_allclose(pos[untouched], mesh.positions[untouched], atol=1e-4)
        checked += 1
    assert checked > 0


def _ancestors(parents: np.ndarray, k: int) -> set:
    out = {k}
    while parents[k] >= 0:
        k = int(parents[k])
        out.add(k)
    return out


def test_batch_equals_single_calls(rig):
    dna, sk = rig
    rng = np.random.default_rng(7)
    n, joints, channels = 5, len(sk.parents), _channels(dna)
    deltas = (rng.normal(size=(n, joints, 9)) * [1, 1, 1, 15, 15, 15, 0.05, 0.05, 0.05]).astype(np.float32)
    weights = rng.uniform(0, 1, size=(n, channels)).astype(np.float32)
    skin = sk.skin_matrices(deltas)
    assert skin.shape == (n, joints, 4, 4)
    for f in range(n):
        np.testing.assert_allclose(skin[f], sk.skin_matrices(deltas[f]), rtol=0, atol=1e-10)
    for i in range(len(dna.geometry.meshes)):
        dm = DeformableMesh.from_dna(dna, i)
        pos, nrm = dm.deform(weights, skin)
        assert pos.shape == (n,) + dm.positions.shape
        for f in range(n):
            p1, n1 = dm.deform(weights[f], skin[f])
            np.testing.assert_allclose(pos[f], p1, rtol=1e-6, atol=1e-5)
            np.testing.assert_allclose(nrm[f], n1, rtol=1e-5, atol=1e-5)
        # two batch axes
        pos2, _ = dm.deform(weights.reshape(1, n, -1), skin.reshape(1, n, joints, 4, 4))
        np.testing.assert_allclose(pos2[0], pos, rtol=1e-6, atol=1e-5)


# ------------------------------------------------------------------------------- helpers

def test_fan_triangles_and_padding():
    offsets = np.array([0, 3, 7, 12])
    corners = np.arange(12) + 100
    tris = fan_triangles(offsets, corners)
    assert tris.tolist() == [[100, 101, 102], [103, 104, 105], [103, 105, 106],
                             [107, 108, 109], [107, 109, 110], [107, 110, 111]]
    joints, weights = pad_skin_weights(np.array([0, 2, 3, 3]), np.array([0.25, 0.75, 1.0], np.float32),
                                       np.array([4, 6, 2]), 3)
    assert joints.tolist() == [[4, 6], [2, 2], [0, 0]]
    assert weights.tolist() == [[0.25, 0.75], [1.0, 0.0], [0.0, 0.0]]


def test_normals_area_weighted_and_unskinned_vertex():
    # a unit square (ccw about +z) and a tall triangle standing in the xz plane, sharing vertex 0
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 3], [9, 9, 9]], np.float32)
    tris = np.array([[0, 1, 2], [0, 2, 3], [0, 4, 1]])
    n = vertex_normals(pos, tris)
    np.testing.assert_allclose(n[2], [0, 0, 1], atol=1e-7)
    # vertex 0: square contributes 2 * area 1 * (0,0,1), the triangle 2 * 1.5 * (0,1,0)
    np.testing.assert_allclose(n[0], np.array([0, 3, 2]) / math.sqrt(13), atol=1e-6)
    np.testing.assert_array_equal(n[5], [0, 0, 0])
    # a vertex without influences keeps its position under skinning
    mesh = DeformableMesh(pos, tris, np.zeros((0, 3), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64),
                          np.zeros((6, 1), np.int64), np.array([[1]] * 5 + [[0]], np.float32))
    shift = np.eye(4)[None].copy()
    shift[0, :3, 3] = [1, 2, 3]
    out, _ = deform(mesh, None, shift)
    np.testing.assert_allclose(out[:5], pos[:5] + [1, 2, 3], atol=1e-6)
    np.testing.assert_array_equal(out[5], pos[5])


def test_normals_rotate_with_mesh(rig):
    dna, _ = rig
    dm = DeformableMesh.from_dna(dna, 0)
    rot = _rodrigues(np.array([1.0, 2.0, -0.5]), 0.7)
    n0 = vertex_normals(dm.positions, dm.triangles)
    n1 = vertex_normals(dm.positions.astype(np.float64) @ rot.T, dm.triangles)
    np.testing.assert_allclose(n1, n0 @ rot.T, atol=1e-5)
