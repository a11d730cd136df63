"""Skeleton forward kinematics and mesh deformation (dnarig.rig.skeleton, dnarig.mesh.deform) on the
conformance rigs that carry geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dnarig
from dnarig.mesh.deform import (DeformableMesh, apply_blend_shapes, deform, fan_triangles, linear_blend_skinning,
                           pad_skin_weights, pose, vertex_normals)
from dnarig.dna.rotations import euler_to_matrix, euler_to_quaternion
from dnarig.rig.skeleton import Skeleton, hierarchy_levels, quaternion_matrices
from support.reference_view import corpus_dir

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


def test_batch_shapes_broadcast_and_match_single_calls_exactly(rig):
    """Shared blend weights with per-frame skin matrices (and the reverse) broadcast; every
    frame of a batch is bit-identical to the frame run alone; zero-weight channels and frames
    with all-zero weights are handled like the single call."""
    dna, sk = rig
    rng = np.random.default_rng(3)
    n, joints, channels = 4, len(sk.parents), _channels(dna)
    deltas = (rng.normal(size=(n, joints, 9)) * [1, 1, 1, 15, 15, 15, 0.05, 0.05, 0.05]).astype(np.float32)
    weights = rng.uniform(0, 1, size=(n, channels)).astype(np.float32)
    weights[rng.uniform(size=weights.shape) < 0.5] = 0
    weights[1] = 0
    skin = sk.skin_matrices(deltas)
    for i in range(len(dna.geometry.meshes)):
        dm = DeformableMesh.from_dna(dna, i)
        pos, nrm = dm.deform(weights, skin)
        shared_w, _ = dm.deform(weights[2], skin)
        shared_s, _ = dm.deform(weights, skin[3])
        for f in range(n):
            p1, n1 = dm.deform(weights[f], skin[f])
            np.testing.assert_array_equal(pos[f], p1)
            np.testing.assert_array_equal(nrm[f], n1)
            np.testing.assert_array_equal(shared_w[f], dm.deform(weights[2], skin[f])[0])
            np.testing.assert_array_equal(shared_s[f], dm.deform(weights[f], skin[3])[0])
        blended = apply_blend_shapes(dm.positions, dm.delta_values, dm.delta_vertices, dm.delta_channels, weights)
        np.testing.assert_array_equal(linear_blend_skinning(blended, dm.skin_joints, dm.skin_weights, skin), pos)
        np.testing.assert_array_equal(vertex_normals(pos, dm.triangles), nrm)
        p3, n3 = dm.deform(weights, skin[:, :, :3, :], normals=False)
        np.testing.assert_array_equal(p3, pos)
        assert n3 is None


def test_blend_shapes_and_skinning_match_dense_float64_reference(rig):
    """All channels at once against a dense float64 computation from the DNA's targets
    (``p + sum_t w[c_t] * deltas_t``) and LBS written out per influence."""
    dna, sk = rig
    rng = np.random.default_rng(11)
    weights = rng.uniform(-1, 1, size=_channels(dna))
    deltas = (rng.normal(size=(len(sk.parents), 9)) * [1, 1, 1, 15, 15, 15, 0.05, 0.05, 0.05])
    skin = sk.skin_matrices(deltas)
    for i, mesh in enumerate(dna.geometry.meshes):
        dm = DeformableMesh.from_dna(dna, i)
        expected = np.array(mesh.positions, np.float64)
        for t in mesh.blend_shape_targets:
            np.add.at(expected, np.asarray(t.vertex_indices), weights[t.blend_shape_channel_index]
                      * np.asarray(t.deltas, np.float64))
        pos, _ = dm.deform(weights, None)
        np.testing.assert_allclose(pos, expected, rtol=1e-6, atol=1e-4)
        sw = mesh.skin_weights
        skinned = expected.copy()
        for v in range(len(expected)):
            lo, hi = sw.weights.offsets[v], sw.weights.offsets[v + 1]
            if hi > lo:
                skinned[v] = sum(w * (skin[j] @ np.append(expected[v], 1))[:3]
                                 for w, j in zip(sw.weights.values[lo:hi], sw.joint_indices.values[lo:hi]))
        pos, _ = dm.deform(weights, skin)
        np.testing.assert_allclose(pos, skinned, rtol=1e-5, atol=2e-3)


def test_invalid_inputs_rejected():
    pos = np.zeros((3, 3), np.float32)
    tris = np.array([[0, 1, 2]])
    mesh = DeformableMesh(pos, tris, np.ones((1, 3), np.float32), np.array([2]), np.array([4]),
                          np.array([[0], [1], [5]]), np.ones((3, 1), np.float32))
    with pytest.raises(ValueError):
        deform(mesh, np.zeros(4, np.float32))               # channel 4 needs 5 weights
    with pytest.raises(ValueError):
        deform(mesh, None, np.broadcast_to(np.eye(4), (5, 4, 4)))   # joint 5 needs 6 matrices
    with pytest.raises(ValueError):
        vertex_normals(pos, np.array([[0, 1, 3]]))
    with pytest.raises(ValueError):
        apply_blend_shapes(pos, np.ones((1, 3)), np.array([3]), np.array([0]), np.ones(1))


# ------------------------------------------------------------------------------- quaternion mode

def test_quaternion_matrices_match_euler_matrices(rig):
    dna, sk = rig
    desc = dna.descriptor
    e = np.random.default_rng(5).uniform(-180, 180, size=(50, 3))
    q = euler_to_quaternion(_radians(dna, e).astype(np.float32), desc.rotation_sequence, desc.rotation_sign)
    np.testing.assert_allclose(quaternion_matrices(q), sk.rotation_matrices(e), atol=1e-6)
    np.testing.assert_allclose(quaternion_matrices(3 * q.astype(np.float64)), quaternion_matrices(q), atol=1e-12)
    np.testing.assert_allclose(quaternion_matrices([0, 0, 0, 1.0]), np.eye(3), atol=0)


def test_quaternion_delta_composes_on_the_joint_side(rig):
    """Quaternion deltas compose as ``R_neutral @ R(dq)``: identical to the Euler composition
    when the delta turns only the first axis of the sequence (closed form), with translations
    and scales as in Euler mode, and for a general delta equal to the product of the naive
    matrices."""
    dna, sk = rig
    desc = dna.descriptor
    first = "xyz".index(_SEQ[desc.rotation_sequence][0])
    rng = np.random.default_rng(2)
    j = len(sk.parents)
    euler = np.zeros((j, 9))
    euler[:, :3] = rng.normal(size=(j, 3))
    euler[:, 6:] = rng.normal(size=(j, 3)) * 0.05
    euler[:, 3 + first] = rng.uniform(-60, 60, size=j) * (1 if desc.rotation_unit == 0 else math.pi / 180)
    quat = np.concatenate([euler[:, :3], euler_to_quaternion(_radians(dna, euler[:, 3:6]).astype(np.float32),
                                                             desc.rotation_sequence, desc.rotation_sign),
                           euler[:, 6:]], axis=1)
    np.testing.assert_allclose(sk.local_matrices(quat), sk.local_matrices(euler), atol=2e-5)
    np.testing.assert_allclose(sk.skin_matrices(quat), sk.skin_matrices(euler), atol=1e-3)
    general = rng.uniform(-40, 40, size=3) * (1 if desc.rotation_unit == 0 else math.pi / 180)
    q = euler_to_quaternion(_radians(dna, general).astype(np.float32), desc.rotation_sequence, desc.rotation_sign)
    delta = np.zeros((j, 10))
    delta[:, 6] = 1
    delta[-1, 3:7] = q
    expected = (_naive_row_rotation(dna, general) @ _naive_row_rotation(dna, sk.neutral_rotations[-1])).T
    np.testing.assert_allclose(sk.local_matrices(delta)[-1, :3, :3], expected, atol=2e-6)


def _golden(name: str, dna, sk):
    """Raw controls (as the reference's ``calculate`` saw them in its GUI frames) and its
    blend-shape and joint outputs (both modes) at LOD 0."""
    z = np.load(corpus_dir() / f"{name}.eval.npz")
    j = len(sk.parents)
    return (z["gui/lod0/raw"], z["gui/lod0/blend_shapes"], z["gui/lod0/joints_euler"].reshape(-1, j, 9),
            z["gui/lod0/joints_quaternion"].reshape(-1, j, 10))


def _naive_skin(dna, sk, translation, euler_delta, scale):
    """Skin matrices with local rotations ``R_neutral_col @ R_delta_col`` built from the naive
    spec matrices of the Euler deltas, chained joint by joint up the hierarchy."""
    d = dna.definition
    parents = d.joint_hierarchy
    world: dict = {}

    def get(j: int) -> np.ndarray:
        if j not in world:
            local = np.eye(4)
            rot = (_naive_row_rotation(dna, euler_delta[j]) @ _naive_row_rotation(dna, d.neutral_joint_rotations[j])).T
            local[:3, :3] = rot * (1 + scale[j])
            local[:3, 3] = np.asarray(d.neutral_joint_translations[j], np.float64) + translation[j]
            world[j] = local if parents[j] == j else get(int(parents[j])) @ local
        return world[j]

    return np.stack([get(j) for j in range(len(parents))]) @ sk.inverse_bind_matrices()


@pytest.mark.parametrize("name", RIGS)
def test_pose_quaternion_mode_against_reference_outputs(name: str):
    """``pose`` with a quaternion-mode Rig equals skinning by matrices built independently from
    the reference's *Euler*-mode outputs on the same controls (RigLogic's quaternion delta is
    the Euler delta converted, 7.4/7.5), with the documented joint-side composition; Euler
    mode through ``pose`` equals ``deform`` with the Euler skin matrices; the Rig's outputs
    are the golden ones."""
    path = corpus_dir() / f"{name}.dna"
    if not path.exists():
        pytest.skip(f"conformance rig {path} not present")
    dna = dnarig.read(str(path))
    sk = Skeleton.from_dna(dna)
    raw, bs, je, jq = _golden(name, dna, sk)
    frames = raw[:6]
    out_q = dnarig.Rig(dna, rotation="quaternion").evaluate(raw=frames)
    out_e = dnarig.Rig(dna, rotation="euler").evaluate(raw=frames)
    np.testing.assert_allclose(out_q.joints, jq[:6], atol=1e-4, rtol=1e-5)
    np.testing.assert_allclose(out_e.joints, je[:6], atol=1e-4, rtol=1e-5)
    meshes = [DeformableMesh.from_dna(dna, i) for i in range(len(dna.geometry.meshes))]
    for f in range(len(frames)):
        skin = _naive_skin(dna, sk, je[f, :, :3], je[f, :, 3:6], je[f, :, 6:])
        for dm in meshes:
            expected, _ = dm.deform(bs[f], skin)
            got, normals = pose(dm, sk, out_q)
            scale = max(1.0, float(np.abs(dm.positions).max()))
            np.testing.assert_allclose(got[f], expected, atol=2e-5 * scale)
            np.testing.assert_array_equal(normals[f], vertex_normals(got[f], dm.triangles))
    for dm in meshes:
        np.testing.assert_array_equal(pose(dm, sk, out_e)[0], dm.deform(out_e.blend_shapes,
                                                                        sk.skin_matrices(out_e.joints))[0])
        # any batch shape: (2, 3) frames give the (6,) results
        shaped = dnarig.Rig(dna, rotation="quaternion").evaluate(raw=frames.reshape(2, 3, -1))
        np.testing.assert_array_equal(pose(dm, sk, shaped)[0].reshape(6, -1, 3), pose(dm, sk, out_q)[0])
