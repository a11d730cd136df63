"""Every edit op on conformance rigs of several versions, checked by invariants: the result
validates, what the op does not touch evaluates bit for bit as before and keeps its layer
bytes, removed elements are gone from every index, and the file round-trips."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import dnarig
from dnarig.edit import EditError, apply_commands
from dnarig.mesh.deform import DeformableMesh
from dnarig.rig.rig import Rig
from dnarig.rig.skeleton import Skeleton
from support.edits import (VERSIONED, evaluable, evaluate, new_problems, raw_frames, rig_file, round_trip,
                           same_evaluation, smooth_frames, untouched)


def edited(dna, *commands):
    out = apply_commands(dna, list(commands))
    assert new_problems(dna, out) == []
    round_trip(out)
    return out


def _outputs_without(dna, out, x, kind, index):
    """Outputs of ``dna`` with element ``index`` of ``kind`` dropped, and those of ``out``."""
    e, f = evaluate(dna, x), evaluate(out, x)
    keep = np.ones(getattr(e, kind).shape[1], bool)
    keep[index] = False
    return getattr(e, kind)[:, keep], getattr(f, kind)


@pytest.mark.parametrize("name", ["tiny.v21", "small.v25", "ml_ext"])
@pytest.mark.parametrize("kind, attr", [("joint", "joint_names"), ("blend_shape", "blend_shape_channel_names"),
                                        ("mesh", "mesh_names"), ("animated_map", "animated_map_names"),
                                        ("gui_control", "gui_control_names"), ("raw_control", "raw_control_names")])
def test_rename(name, kind, attr):
    dna = rig_file(name)
    old = getattr(dna.definition, attr)[1]
    out = edited(dna, {"op": "rename", "kind": kind, "from": old, "to": "renamed_" + old})
    names = getattr(out.definition, attr)
    assert names[1] == "renamed_" + old and names[:1] + names[2:] == getattr(dna.definition, attr)[:1] + \
        getattr(dna.definition, attr)[2:]
    assert untouched(dna, out, {"defn"}) == []
    if not old.endswith((".w", ".qw")):  # a quaternion w control's name sets its rest value
        same_evaluation(dna, out, raw_frames(dna))


def _non_root_parent(dna):
    parents = np.asarray(dna.definition.joint_hierarchy)
    cands = [int(p) for p in np.unique(parents) if parents[p] != p]
    return cands[0]


@pytest.mark.parametrize("name", VERSIONED + ["medium"])
def test_remove_joint(name):
    dna = rig_file(name)
    d = dna.definition
    j = _non_root_parent(dna)
    parents = np.asarray(d.joint_hierarchy, np.int64)
    children = np.nonzero((parents == j) & (np.arange(len(parents)) != j))[0]
    out = edited(dna, {"op": "remove_joint", "name": d.joint_names[j]})
    o = out.definition
    n = len(d.joint_names) - 1
    kept = np.delete(np.arange(n + 1), j)
    # gone from every index
    assert o.joint_names == [x for i, x in enumerate(d.joint_names) if i != j]
    assert len(o.joint_hierarchy) == len(o.neutral_joint_translations) == len(o.neutral_joint_rotations) == n
    assert all((np.asarray(x) < n).all() for x in o.lod_joint_mapping.indices)
    assert [len(x) for x in o.lod_joint_mapping.indices] == [len(x) - (j in x) for x in d.lod_joint_mapping.indices]
    for g in out.behavior.joint_groups:
        assert (np.asarray(g.output_indices) // 9 < n).all() and (np.asarray(g.joint_indices) < n).all()
    assert out.behavior.joint_row_count == 9 * n
    for mesh in out.geometry.meshes:
        sw = mesh.skin_weights
        assert (np.asarray(sw.joint_indices.values) < n).all()
        np.testing.assert_allclose(np.add.reduceat(sw.weights.values, sw.weights.offsets[:-1]), 1, atol=1e-6)
    if out.joint_behavior_metadata is not None:
        assert len(out.joint_behavior_metadata.representations) == n
    for s in (out.twist_swing.twists + out.twist_swing.swings) if out.twist_swing else []:
        assert (np.asarray(s.output_joint_indices) < n).all()
    # children re-parented to the joint's parent, keeping their world rest transform
    new_children = [int(c) - (c > j) for c in children]
    assert (o.joint_hierarchy[new_children] == parents[j] - (parents[j] > j)).all()
    w0 = Skeleton.from_dna(dna).neutral_world_matrices()[kept]
    w1 = Skeleton.from_dna(out).neutral_world_matrices()
    np.testing.assert_allclose(w1, w0, atol=2e-3)
    # every joint but the children evaluates bit for bit as before; the children's translation
    # deltas are turned into the new parent's frame, so their lengths stay
    if evaluable(dna):
        x = raw_frames(dna)
        others = ~np.isin(kept, children)
        for lod in (0, dna.lod_count - 1):
            e, f = evaluate(dna, x, lod), evaluate(out, x, lod)
            assert np.array_equal(e.joints[:, kept][:, others], f.joints[:, others], equal_nan=True)
            np.testing.assert_allclose(np.linalg.norm(f.joints[:, new_children, :3], axis=-1),
                                       np.linalg.norm(e.joints[:, children, :3], axis=-1), rtol=1e-6, atol=1e-6)
            assert np.array_equal(e.blend_shapes, f.blend_shapes) and np.array_equal(e.animated_maps, f.animated_maps)
    assert untouched(dna, out, {"defn", "bhvr", "geom", "jbmd", "twsw", "mlbe"}) == []


def _world_positions(dna, x):
    sk = Skeleton.from_dna(dna)
    return sk.world_matrices(sk.local_matrices(evaluate(dna, x).joints))[..., :3, 3]


@pytest.mark.parametrize("name, joint, rest, exact", [
    ("small.v25", "FACIAL_C_neck2", None, True),  # rest rotation the identity: every kept joint stays
    # turned about z at rest, the outermost axis of small's xyz sequence: every kept joint stays
    ("small.v25", "FACIAL_C_neck2", [0, 0, 35], True),
    ("small.v25", "FACIAL_C_neck2", [0, 35, 0], False),  # about y: its children's rotation rows are approximate
    ("small.v25", "FACIAL_C_tongue4", None, False),  # turned 100.6 degrees at rest: its child stays
    ("medium", None, None, False)])
def test_removed_joint_leaves_the_posed_skeleton_where_it_was(name, joint, rest, exact):
    """Posed before and after the removal of a still joint, the kept joints land at the same
    world positions: the children exactly (translation rows turned into the parent's frame),
    their descendants too when the removed joint's rest rotation turns only about the outermost
    axis of the rotation sequence (then the children's Euler rotation rows map exactly)."""
    dna = rig_file(name)
    if rest is not None:
        dna = edited(dna, {"op": "set_neutral_joint", "name": joint, "rotation": rest})
    d = dna.definition
    parents = np.asarray(d.joint_hierarchy, np.int64)
    rest_rotations = Skeleton.from_dna(dna).local_matrices()[:, :3, :3]
    if joint is None:  # the turned joint whose children move most
        animated = np.unique(np.concatenate([np.asarray(g.output_indices) // 9 for g in dna.behavior.joint_groups]))
        cands = [j for j in range(len(parents)) if parents[j] != j and not np.allclose(rest_rotations[j], np.eye(3))
                 and np.isin(np.nonzero(parents == j)[0], animated).any()]
        joint = d.joint_names[cands[0]]
    j = d.joint_names.index(joint)
    still = edited(dna, {"op": "remove_joint_animation", "name": joint})
    out = edited(still, {"op": "remove_joint", "name": joint})
    kept = np.delete(np.arange(len(parents)), j)
    children = np.nonzero((parents == j) & (np.arange(len(parents)) != j))[0]
    x = smooth_frames(dna, 16)
    before, after = _world_positions(still, x)[:, kept], _world_positions(out, x)
    err = np.linalg.norm(before - after, axis=-1)
    scale = np.abs(before).max()
    moved = np.abs(evaluate(still, x).joints[:, children, :3]).max()
    assert moved > 0.1  # the children's translation rows do move them
    assert err[:, np.isin(kept, children)].max() <= 4e-8 * scale  # float32 rounding
    assert (err.max() <= 4e-8 * scale) == exact


def test_removing_a_root_joint_is_refused():
    dna = rig_file("tiny")
    with pytest.raises(EditError, match="is a root joint"):
        apply_commands(dna, [{"op": "remove_joint", "name": dna.definition.joint_names[0]}])


@pytest.mark.parametrize("name", VERSIONED)
def test_remove_joint_animation(name):
    dna = rig_file(name)
    rows = [np.asarray(g.output_indices) // 9 for g in dna.behavior.joint_groups]
    j = int(np.concatenate(rows)[0])
    out = edited(dna, {"op": "remove_joint_animation", "name": dna.definition.joint_names[j]})
    assert all(j not in np.asarray(g.output_indices) // 9 for g in out.behavior.joint_groups)
    assert out.definition.joint_names == dna.definition.joint_names
    assert untouched(dna, out, {"bhvr", "twsw", "mlbe"}) == []
    if evaluable(dna):
        x = raw_frames(dna)
        e, f = evaluate(dna, x), evaluate(out, x)
        assert (f.joints[:, j] == 0).all() and np.abs(e.joints[:, j]).max() > 0
        keep = np.arange(e.joints.shape[1]) != j
        assert np.array_equal(e.joints[:, keep], f.joints[:, keep], equal_nan=True)


@pytest.mark.parametrize("name", VERSIONED)
def test_remove_blend_shape(name):
    dna = rig_file(name)
    d = dna.definition
    c = 1
    out = edited(dna, {"op": "remove_blend_shape", "name": d.blend_shape_channel_names[c]})
    o, n = out.definition, len(d.blend_shape_channel_names) - 1
    assert d.blend_shape_channel_names[c] not in o.blend_shape_channel_names and len(o.blend_shape_channel_names) == n
    assert (np.asarray(o.mesh_blend_shape_channel_indices) < n).all()
    assert (np.asarray(out.behavior.blend_shape_output_indices) < n).all()
    assert all(t.blend_shape_channel_index < n for m in out.geometry.meshes for t in m.blend_shape_targets)
    assert sum(len(m.blend_shape_targets) for m in out.geometry.meshes) == \
        sum(len(m.blend_shape_targets) for m in dna.geometry.meshes) - \
        int((np.asarray(d.mesh_blend_shape_channel_indices) == c).sum())
    assert untouched(dna, out, {"defn", "bhvr", "geom"}) == []
    if evaluable(dna):
        x = raw_frames(dna)
        a, b = _outputs_without(dna, out, x, "blend_shapes", c)
        assert np.array_equal(a, b)
        assert np.array_equal(evaluate(dna, x).joints, evaluate(out, x).joints, equal_nan=True)


@pytest.mark.parametrize("name", VERSIONED)
def test_remove_animated_map(name):
    dna = rig_file(name)
    d = dna.definition
    out = edited(dna, {"op": "remove_animated_map", "name": d.animated_map_names[0]})
    n = len(d.animated_map_names) - 1
    assert out.definition.animated_map_names == d.animated_map_names[1:]
    assert (np.asarray(out.behavior.animated_maps.output_indices) < n).all()
    assert all((np.asarray(x) < n).all() for x in out.definition.lod_animated_map_mapping.indices)
    assert untouched(dna, out, {"defn", "bhvr"}) == []
    if evaluable(dna):
        x = raw_frames(dna)
        a, b = _outputs_without(dna, out, x, "animated_maps", 0)
        assert np.array_equal(a, b)


@pytest.mark.parametrize("name", VERSIONED)
def test_remove_mesh(name):
    dna = rig_file(name)
    d = dna.definition
    m = 0
    out = edited(dna, {"op": "remove_mesh", "name": d.mesh_names[m]})
    n = len(d.mesh_names) - 1
    assert out.definition.mesh_names == d.mesh_names[1:] and len(out.geometry.meshes) == n
    assert all((np.asarray(x) < n).all() for x in out.definition.lod_mesh_mapping.indices)
    assert (np.asarray(out.definition.mesh_blend_shape_mesh_indices) < n).all()
    for a, b in zip(out.geometry.meshes, dna.geometry.meshes[1:]):
        assert np.array_equal(a.positions, b.positions)
    if out.ml is not None:  # the ML regions are listed per mesh (possibly for the first meshes only)
        had = len(dna.ml.mesh_region_names)
        assert out.ml.mesh_region_names == dna.ml.mesh_region_names[:m] + dna.ml.mesh_region_names[m + 1:]
        assert len(out.ml.mesh_region_network_indices) == had - (m < had)
    assert untouched(dna, out, {"defn", "geom", "mlbh"}) == []
    same_evaluation(dna, out, raw_frames(dna))


@pytest.mark.parametrize("name", VERSIONED)
def test_clear_blend_shapes(name):
    dna = rig_file(name)
    out = edited(dna, {"op": "clear_blend_shapes"})
    assert out.definition.blend_shape_channel_names == []
    assert not any(m.blend_shape_targets for m in out.geometry.meshes)
    assert len(out.behavior.blend_shape_output_indices) == 0
    assert untouched(dna, out, {"defn", "bhvr", "geom"}) == []
    if evaluable(dna):
        x = raw_frames(dna)
        e, f = evaluate(dna, x), evaluate(out, x)
        assert f.blend_shapes.shape == (len(x), 0)
        assert np.array_equal(e.joints, f.joints, equal_nan=True)
        assert np.array_equal(e.animated_maps, f.animated_maps)


def _posed(dna, x, m):
    rig = Rig(dna)
    return rig.deform(rig.evaluate(raw=x), DeformableMesh.from_dna(dna, m), normals=False)[0]


@pytest.mark.parametrize("name", ["tiny.v24", "small.v25", "ml_ext.v26", "medium"])
def test_scaled_rig_deforms_to_the_scaled_mesh(name):
    dna = rig_file(name)
    origin, f = np.array([0.1, 2.0, -0.5]), 2.5
    out = edited(dna, {"op": "scale", "factor": f, "origin": origin.tolist()})
    assert untouched(dna, out, {"defn", "bhvr", "geom"}) == []
    x = smooth_frames(dna)
    for m in range(len(dna.geometry.meshes)):
        before, after = _posed(dna, x, m), _posed(out, x, m)
        scale = np.abs(before).max()
        np.testing.assert_allclose(after, origin + f * (before - origin), atol=2e-5 * f * scale)


@pytest.mark.parametrize("name", ["tiny.v21", "small.v25", "ml_ext.v26"])
def test_translated_rig_deforms_to_the_moved_mesh(name):
    dna = rig_file(name)
    offset = np.array([1.0, -2.0, 0.5])
    out = edited(dna, {"op": "translate", "offset": offset.tolist()})
    assert untouched(dna, out, {"defn", "geom"}) == []
    r = np.nonzero(np.asarray(dna.definition.joint_hierarchy) == np.arange(len(dna.definition.joint_names)))[0]
    others = np.setdiff1d(np.arange(len(dna.definition.joint_names)), r)
    assert np.array_equal(out.definition.neutral_joint_translations[others],
                          dna.definition.neutral_joint_translations[others])
    if evaluable(dna):
        x = smooth_frames(dna)
        same_evaluation(dna, out, x)
        for m in range(len(dna.geometry.meshes)):
            before, after = _posed(dna, x, m), _posed(out, x, m)
            np.testing.assert_allclose(after, before + offset, atol=2e-5 * np.abs(before).max())


@pytest.mark.parametrize("name", ["tiny.v24", "small.v25", "ml_ext"])
def test_rotated_rig_rotates_the_neutral_mesh_and_skeleton(name):
    dna = rig_file(name)
    degrees, origin = [10.0, -30.0, 45.0], np.array([0.0, 1.0, 0.0])
    R = Rotation.from_euler("xyz", degrees, degrees=True).as_matrix()
    out = edited(dna, {"op": "rotate", "degrees": degrees, "origin": origin.tolist()})
    w0 = Skeleton.from_dna(dna).neutral_world_matrices()
    w1 = Skeleton.from_dna(out).neutral_world_matrices()
    np.testing.assert_allclose(w1[:, :3, 3], (w0[:, :3, 3] - origin) @ R.T + origin, atol=1e-3)
    np.testing.assert_allclose(w1[:, :3, :3], R @ w0[:, :3, :3], atol=1e-5)
    x = Rig(dna).rest_raw[None]  # the neutral pose: skinning is the identity
    for m in range(len(dna.geometry.meshes)):
        before, after = _posed(dna, x, m), _posed(out, x, m)
        np.testing.assert_allclose(after, (before - origin) @ R.T + origin, atol=1e-4 * np.abs(before).max())
        for a, b in zip(dna.geometry.meshes[m].blend_shape_targets, out.geometry.meshes[m].blend_shape_targets):
            np.testing.assert_allclose(b.deltas, a.deltas @ R.T, atol=1e-5)


@pytest.mark.parametrize("name", VERSIONED)
def test_set_skin_weights(name, tmp_path):
    import scipy.sparse as sp
    dna = rig_file(name)
    v, j = len(dna.geometry.meshes[0].positions), len(dna.definition.joint_names)
    dense = np.zeros((v, j))
    dense[np.arange(v), np.arange(v) % j] = 3.0
    dense[np.arange(v), (np.arange(v) + 1) % j] = 1.0
    np.save(tmp_path / "w.npy", dense)
    sp.save_npz(tmp_path / "w.npz", sp.csr_matrix(dense))
    a = apply_commands(dna, [{"op": "set_skin_weights", "mesh": 0, "file": "w.npy"}], base_dir=tmp_path)
    b = apply_commands(dna, [{"op": "set_skin_weights", "mesh": 0, "file": "w.npz"}], base_dir=tmp_path)
    assert dnarig.to_bytes(a) == dnarig.to_bytes(b)
    sw = a.geometry.meshes[0].skin_weights
    assert sw.weights[0].tolist() == [0.75, 0.25] and sw.joint_indices[0].tolist() == [0, 1]
    assert a.geometry.meshes[0].maximum_influence_per_vertex == 2
    assert new_problems(dna, a) == [] and untouched(dna, a, {"geom"}) == []
    round_trip(a)
    bad = dense.copy()
    bad[3] = 0
    with pytest.raises(EditError, match="1 vertices have no weight"):
        apply_commands(dna, [{"op": "set_skin_weights", "mesh": 0, "weights": bad}])
    bad[3, 0] = -1
    with pytest.raises(EditError, match="non-negative"):
        apply_commands(dna, [{"op": "set_skin_weights", "mesh": 0, "weights": bad}])


@pytest.mark.parametrize("name", ["tiny.v21", "small.v25", "ml_ext.v26"])
def test_set_blend_shape_deltas(name):
    dna = rig_file(name)
    d = dna.definition
    m = 0
    mesh = dna.geometry.meshes[m]
    channel = int(mesh.blend_shape_targets[0].blend_shape_channel_index) if mesh.blend_shape_targets else 0
    deltas = np.zeros((len(mesh.positions), 3))
    deltas[::2] = [0.5, -0.25, 1.0]
    out = edited(dna, {"op": "set_blend_shape_deltas", "mesh": m, "blend_shape": d.blend_shape_channel_names[channel],
                       "deltas": deltas})
    t = [t for t in out.geometry.meshes[m].blend_shape_targets if t.blend_shape_channel_index == channel]
    assert len(t) == 1
    assert t[0].vertex_indices.tolist() == list(range(0, len(mesh.positions), 2))
    assert np.array_equal(t[0].deltas, deltas[::2].astype(np.float32))
    assert untouched(dna, out, {"geom", "defn"}) == []
    weights = np.zeros(len(d.blend_shape_channel_names), np.float32)
    weights[channel] = 1
    posed = DeformableMesh.from_dna(out, m).deform(blend_shape_weights=weights)[0]
    np.testing.assert_allclose(posed, np.asarray(mesh.positions) + deltas, atol=1e-6)


@pytest.mark.parametrize("name", VERSIONED)
def test_prune_blend_shape_deltas(name):
    dna = rig_file(name)
    lengths = np.concatenate([np.linalg.norm(np.asarray(t.deltas, np.float64), axis=1)
                              for m in dna.geometry.meshes for t in m.blend_shape_targets])
    threshold = float(np.median(lengths))
    out = edited(dna, {"op": "prune_blend_shape_deltas", "threshold": threshold})
    for a, b in zip(dna.geometry.meshes, out.geometry.meshes):
        for s, t in zip(a.blend_shape_targets, b.blend_shape_targets):
            keep = np.linalg.norm(np.asarray(s.deltas, np.float64), axis=1) >= threshold
            assert np.array_equal(t.deltas, s.deltas[keep]) and np.array_equal(t.vertex_indices, s.vertex_indices[keep])
    kept = sum(len(t.deltas) for m in out.geometry.meshes for t in m.blend_shape_targets)
    assert kept == int((lengths >= threshold).sum()) < len(lengths)
    assert untouched(dna, out, {"geom"}) == []


@pytest.mark.parametrize("name", ["tiny.v24", "small.v25", "ml_ext.v26", "ml_ext.v28", "medium"])
def test_set_lods_keeps_each_lod_evaluating_as_it_did(name):
    dna = rig_file(name)
    keep = [0, dna.lod_count - 1] if dna.lod_count > 2 else [1]
    out = edited(dna, {"op": "set_lods", "keep": keep})
    assert out.lod_count == len(keep)
    d, o = dna.definition, out.definition
    x = raw_frames(dna)
    for new, old in enumerate(keep):
        assert [o.joint_names[i] for i in o.lod_joint_mapping.for_lod(new)] == \
            [d.joint_names[i] for i in d.lod_joint_mapping.for_lod(old)]
        assert [o.mesh_names[i] for i in o.lod_mesh_mapping.for_lod(new)] == \
            [d.mesh_names[i] for i in d.lod_mesh_mapping.for_lod(old)]
        e, f = evaluate(dna, x, old), evaluate(out, x, new)
        for kind, names_old, names_new in (("joints", d.joint_names, o.joint_names),
                                           ("blend_shapes", d.blend_shape_channel_names, o.blend_shape_channel_names),
                                           ("animated_maps", d.animated_map_names, o.animated_map_names)):
            at_new = [names_new.index(n) for n in names_old if n in names_new]
            at_old = [i for i, n in enumerate(names_old) if n in names_new]
            a, b = getattr(e, kind)[:, at_old], getattr(f, kind)[:, at_new]
            if kind == "joints":  # columns may be summed in another order: float32 rounding
                np.testing.assert_allclose(b, a, atol=1e-5 * max(1.0, np.nanmax(np.abs(a))), rtol=0)
            else:
                assert np.array_equal(a, b)
        for kind in ("raw", "psd", "ml", "rbf"):
            assert np.array_equal(getattr(e, kind), getattr(f, kind), equal_nan=True)
