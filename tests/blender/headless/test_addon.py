"""The extension inside Blender: install, import, live evaluation against rig.deform, names."""

from __future__ import annotations

import json
from pathlib import Path

import bpy
import numpy as np
import pytest


def _import(path: Path, lod: int = 0, **kw):
    assert bpy.ops.import_scene.metahuman_dna(filepath=str(path), lod=lod, **kw) == {"FINISHED"}
    rigs = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    assert len(rigs) == 1
    return rigs[0]


def _world(ob) -> np.ndarray:
    """The evaluated (depsgraph) vertex positions of mesh object ``ob`` in world space, float64."""
    dg = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(dg)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    w = np.array(ev.matrix_world, np.float64)
    return co.reshape(-1, 3) @ w[:3, :3].T + w[:3, 3]


def _expected(dna, rig, gui: dict, lod: int):
    """World-space vertices per mesh index from ``rig.deform`` for board values ``gui``."""
    from dnarig.blender.binding import blender_world
    from dnarig.mesh.deform import DeformableMesh
    from dnarig.mesh.meshes import lod_meshes
    out = rig.evaluate(gui=gui, raw=rig.rest_raw, lod=lod)
    world = blender_world(dna)
    result = {}
    for index in lod_meshes(dna, lod):
        positions, _ = rig.deform(out, DeformableMesh.from_dna(dna, index), normals=False)
        result[index] = positions.astype(np.float64) @ world[:3, :3].T + world[:3, 3]
    return result


def _set_board(rig_ob, gui: dict) -> None:
    for name, value in gui.items():
        rig_ob[name] = value
    rig_ob.update_tag()  # Blender does not tag an object for a custom property set from Python


def _max_error(scene_meshes, expected) -> tuple[float, float]:
    """(max vertex error, bounding-box diagonal) over all meshes."""
    every = np.concatenate(list(expected.values()))
    diagonal = float(np.linalg.norm(every.max(0) - every.min(0)))
    err = max(float(np.abs(_world(ob) - expected[ob["dnarig_mesh"]]).max()) for ob in scene_meshes)
    return err, diagonal


def test_extension_brings_dnarig_and_numba(extension):
    import dnarig
    import numba
    ext_site = Path(bpy.utils.user_resource("EXTENSIONS")) / ".local"
    assert Path(dnarig.__file__).is_relative_to(ext_site), dnarig.__file__
    assert Path(numba.__file__).is_relative_to(ext_site), numba.__file__
    assert hasattr(bpy.ops.import_scene, "metahuman_dna")


def test_demo_head_import_counts_and_board(extension, data, empty_scene):
    import dnarig
    from dnarig.mesh.meshes import lod_meshes
    dna = dnarig.read(data / "demo_head.dna")
    rig_ob = _import(data / "demo_head.dna")
    d = dna.definition
    assert sorted(rig_ob.data.bones.keys()) == sorted(d.joint_names)
    meshes = sorted((o for o in empty_scene.objects if o.type == "MESH"), key=lambda o: o["dnarig_mesh"])
    assert [o["dnarig_mesh"] for o in meshes] == list(lod_meshes(dna, 0))
    for ob in meshes:
        m = dna.geometry.meshes[ob["dnarig_mesh"]]
        assert ob.name == d.mesh_names[ob["dnarig_mesh"]]
        assert len(ob.data.vertices) == len(m.positions)
        assert len(ob.data.polygons) == len(m.faces.offsets) - 1
        assert ob.data.uv_layers.keys() == ["UVMap"]
        targets = m.blend_shape_targets or []
        keys = ob.data.shape_keys.key_blocks.keys()[1:] if targets else []
        assert keys == [d.blend_shape_channel_names[t.blend_shape_channel_index] for t in targets]
        used = np.unique(np.asarray(m.skin_weights.joint_indices.values))
        assert sorted(ob.vertex_groups.keys()) == sorted(d.joint_names[j] for j in used)
    # the board: one property per GUI control at 0, limits from the DNA's GUI->raw ranges
    table = dna.behavior.gui_to_raw
    inputs = np.asarray(table.input_indices)
    lo = np.minimum(table.from_values, table.to_values)
    hi = np.maximum(table.from_values, table.to_values)
    for g, name in enumerate(d.gui_control_names):
        assert rig_ob[name] == 0.0
        ui = rig_ob.id_properties_ui(name).as_dict()
        rows = inputs == g
        assert ui["min"] == pytest.approx(float(lo[rows].min()) if rows.any() else 0.0)
        assert ui["max"] == pytest.approx(float(hi[rows].max()) if rows.any() else 0.0)
    regions = json.loads(rig_ob["dnarig_regions"])
    assert sorted(n for names in regions.values() for n in names) == sorted(d.gui_control_names)


def _check_live(dna, rig, rig_ob, scene, lod: int = 0) -> None:
    """Board values set from Python, then keyed and played: Blender's meshes equal rig.deform
    (at ``lod``)."""
    meshes = [o for o in scene.objects if o.type == "MESH"]
    lo, hi = rig.gui_ranges()
    rng = np.random.default_rng(7)
    picks = rng.choice(len(rig.gui_names), 12, replace=False)
    gui = {rig.gui_names[i]: float(lo[i] + (hi[i] - lo[i]) * rng.random()) for i in picks}
    _set_board(rig_ob, gui)
    bpy.context.view_layer.update()
    expected = _expected(dna, rig, gui, lod)
    err, diagonal = _max_error(meshes, expected)
    rest = _expected(dna, rig, {}, lod)
    moved = max(float(np.abs(expected[k] - rest[k]).max()) for k in rest)
    assert moved > 1e-3 * diagonal  # the controls really move the face
    assert err <= 1e-5 * diagonal, (err, diagonal)
    # the frame path: keys on the board, evaluated by scene.frame_set alone
    for control, value in gui.items():
        rig_ob.keyframe_insert(f'["{control}"]', frame=1)
        rig_ob[control] = value * 0.5
        rig_ob.keyframe_insert(f'["{control}"]', frame=3)
    scene.frame_set(3)
    err, diagonal = _max_error(meshes, _expected(dna, rig, {c: v * 0.5 for c, v in gui.items()}, lod))
    assert err <= 1e-5 * diagonal, (err, diagonal)


def test_demo_head_live_evaluation_matches_rig_deform(extension, data, empty_scene):
    import dnarig
    dna = dnarig.read(data / "demo_head.dna")
    _check_live(dna, dnarig.Rig(dna), _import(data / "demo_head.dna"), empty_scene)


def test_a_lod_imports_its_bones_and_evaluates_there(extension, data, empty_scene):
    import dnarig
    dna = dnarig.read(data / "demo_head.dna")
    d = dna.definition
    lod = 2
    rig_ob = _import(data / "demo_head.dna", lod=lod)
    bones = set(rig_ob.data.bones.keys())
    used = {d.joint_names[j] for j in d.lod_joint_mapping.for_lod(lod)}
    assert used <= bones < set(d.joint_names)  # the joints the LOD uses, not all
    parents = list(d.joint_hierarchy)  # a root is its own parent
    for b in bones:  # with their ancestors, parented as in the DNA
        j = d.joint_names.index(b)
        parent = rig_ob.data.bones[b].parent
        assert (parent.name if parent else None) == (d.joint_names[parents[j]] if parents[j] != j else None)
    meshes = [o for o in empty_scene.objects if o.type == "MESH"]
    assert all(set(o.vertex_groups.keys()) <= bones for o in meshes)
    _check_live(dna, dnarig.Rig(dna), rig_ob, empty_scene, lod)


def test_metahuman_head_names_and_live_evaluation(extension, data, empty_scene):
    import dnarig
    dna = dnarig.read(data / "metahuman_head.dna")
    d = dna.definition
    rig_ob = _import(data / "metahuman_head.dna", all_joints=True)
    assert len(rig_ob.data.bones) == len(d.joint_names) == 870
    head = next(o for o in empty_scene.objects if o.type == "MESH" and o["dnarig_mesh"] == 0)
    keys = head.data.shape_keys.key_blocks.keys()[1:]
    assert len(keys) == len(set(keys)) == 782
    assert max(len(k.encode()) for k in keys) <= 63
    long_names = [n for n in d.blend_shape_channel_names if len(n) > 63]
    assert 90 <= len(long_names) <= 100
    name_map = json.loads(rig_ob["dnarig_name_map"])
    assert sorted(name_map.values()) == sorted(long_names)
    targets = dna.geometry.meshes[0].blend_shape_targets
    assert [name_map.get(k, k) for k in keys] == [d.blend_shape_channel_names[t.blend_shape_channel_index]
                                                 for t in targets]
    assert len(rig_ob.keys()) >= len(d.gui_control_names) == 174
    _check_live(dna, dnarig.Rig(dna), rig_ob, empty_scene)
