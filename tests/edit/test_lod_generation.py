"""generate_lods: decimated meshes, barycentric transfer, joint subsets by influence."""

from __future__ import annotations

import numpy as np
import pytest

import dnarig
from dnarig.edit import apply_commands
from dnarig.edit.lod_generation import _triangles, barycentric_transfer, closest_on_triangles
from dnarig.rigs.demo_head import demo_head
from support.edits import evaluable, evaluate, new_problems, raw_frames, rig_file, round_trip


def test_closest_point_matches_a_brute_force_search():
    rng = np.random.default_rng(3)
    tri = rng.normal(size=(200, 3, 3))
    p = rng.normal(size=(200, 3)) * 2
    bary = closest_on_triangles(p, tri[:, 0], tri[:, 1], tri[:, 2])
    assert np.allclose(bary.sum(axis=1), 1) and (bary >= -1e-12).all()
    ours = np.linalg.norm(np.einsum("nc,ncd->nd", bary, tri) - p, axis=1)
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    inside = (u + v) <= 1
    grid = np.stack([1 - u[inside] - v[inside], u[inside], v[inside]], axis=1)  # (G, 3)
    samples = np.einsum("gc,ncd->ngd", grid, tri)
    brute = np.linalg.norm(samples - p[:, None], axis=2).min(axis=1)
    assert (ours <= brute + 1e-12).all()
    edge = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    assert (brute - ours <= edge / 200 + 1e-9).all()  # the grid's own resolution


def test_transfer_is_exact_for_linear_fields():
    dna = demo_head()
    mesh = dna.geometry.meshes[0]
    p = np.asarray(mesh.positions, np.float64)
    tris = _triangles(mesh)
    points = p[tris[::7]].mean(axis=1) + 1e-3  # near the surface
    B = barycentric_transfer(points, p, tris)
    A, c = np.array([[0.5, -1, 2], [0, 1, 0], [3, 0, -1]]), np.array([1.0, 2.0, 3.0])
    at = B @ (p @ A.T + c)
    closest = B @ p
    np.testing.assert_allclose(at, closest @ A.T + c, atol=1e-9)
    assert np.linalg.norm(closest - points, axis=1).max() < 0.01
    np.testing.assert_allclose(B.sum(axis=1), 1)


def test_generate_lods_on_the_demo_head():
    dna = demo_head()
    out = apply_commands(dna, [{"op": "generate_lods", "count": 3, "ratios": [0.5, 0.2]}])
    assert out.lod_count == 3 and new_problems(dna, out) == []
    d, o = dna.definition, out.definition
    assert [o.mesh_names[m] for m in o.lod_mesh_mapping.for_lod(0)] == [d.mesh_names[m] for m in d.lod_mesh_mapping.for_lod(0)]
    assert [o.mesh_names[m] for m in o.lod_mesh_mapping.for_lod(1)] == ["head_lod1_mesh", "eyeLeft_lod1_mesh",
                                                                      "eyeRight_lod1_mesh"]
    t0 = [len(_triangles(out.geometry.meshes[m])) for m in o.lod_mesh_mapping.for_lod(0)]
    for lod, ratio in ((1, 0.5), (2, 0.2)):
        meshes = o.lod_mesh_mapping.for_lod(lod)
        tk = [len(_triangles(out.geometry.meshes[m])) for m in meshes]
        assert all(abs(a - ratio * b) <= 0.02 * b + 2 for a, b in zip(tk, t0)), (tk, t0)
        joints = set(o.lod_joint_mapping.for_lod(lod).tolist())
        assert joints <= set(o.lod_joint_mapping.for_lod(lod - 1).tolist())
        for m in meshes:
            mesh = out.geometry.meshes[m]
            sw = mesh.skin_weights
            assert set(np.unique(sw.joint_indices.values).tolist()) <= joints
            np.testing.assert_allclose(np.add.reduceat(sw.weights.values, sw.weights.offsets[:-1]), 1, atol=1e-6)
            assert np.abs(np.linalg.norm(mesh.normals, axis=1) - 1).max() < 1e-5
            assert len(mesh.texture_coordinates) == len(mesh.positions)
    # the head's blend shapes move to LOD 1 (deltas interpolated: the largest stays about as large)
    head0, head1 = out.geometry.meshes[o.lod_mesh_mapping.for_lod(0)[0]], out.geometry.meshes[o.lod_mesh_mapping.for_lod(1)[0]]
    assert len(head1.blend_shape_targets) == len(head0.blend_shape_targets)
    big0 = max(np.abs(t.deltas).max() for t in head0.blend_shape_targets)
    big1 = max(np.abs(t.deltas).max() for t in head1.blend_shape_targets)
    assert 0.5 * big0 < big1 <= big0 + 1e-6
    x = raw_frames(dna, 8)
    e, f = evaluate(dna, x), evaluate(out, x)
    assert np.array_equal(e.joints, f.joints) and np.array_equal(e.blend_shapes, f.blend_shapes)
    round_trip(out)


@pytest.mark.parametrize("name", ["tiny.v21", "small.v25", "ml_ext.v26", "ml_ext", "medium"])
def test_generate_lods_on_conformance_rigs(name):
    dna = rig_file(name)
    out = apply_commands(dna, [{"op": "generate_lods", "count": 4, "ratios": [1.0, 0.6, 0.3, 0.1]}])
    assert out.lod_count == 4 and new_problems(dna, out) == []
    j0 = len(dna.definition.lod_joint_mapping.for_lod(0))
    sizes = [len(out.definition.lod_joint_mapping.for_lod(k)) for k in range(4)]
    assert sizes[0] == j0 and sizes[1] >= np.ceil(0.6 * j0) and sizes == sorted(sizes, reverse=True)
    if evaluable(dna):
        x = raw_frames(dna)
        e, f = evaluate(dna, x), evaluate(out, x)
        assert np.array_equal(e.blend_shapes, f.blend_shapes) and np.array_equal(e.animated_maps, f.animated_maps)
        ok = np.isfinite(e.joints)
        assert (np.abs(e.joints - f.joints)[ok] <= 1e-5 * np.maximum(1, np.abs(e.joints[ok]))).all()
        for lod in range(1, 4):
            g = evaluate(out, x, lod)
            assert g.blend_shapes.shape == e.blend_shapes.shape
    round_trip(out)


def test_bad_ratios():
    dna = rig_file("tiny")
    with pytest.raises(dnarig.DNAError, match="ratios must give LODs 1..2"):
        apply_commands(dna, [{"op": "generate_lods", "count": 3, "ratios": [0.2, 0.5]}])
    with pytest.raises(dnarig.DNAError, match="count must be a positive integer"):
        apply_commands(dna, [{"op": "generate_lods", "count": 0}])
