"""Clips on the board, the bake to bones and shape keys, glTF from Blender, and the write-back."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

from test_addon import _expected, _import, _max_error


def _activate(ob) -> None:
    bpy.context.view_layer.objects.active = ob


def _world_by_name(scene, names: list) -> dict:
    """DNA mesh index -> evaluated world vertices of the scene's mesh named after it (a glTF
    import may add ".001": an earlier mesh had the name)."""
    from test_addon import _world
    return {names.index(o.name.split(".")[0]): _world(o) for o in scene.objects
            if o.type == "MESH" and o.name.split(".")[0] in names}


def _near(got: dict, want: dict, diagonal: float) -> None:
    """Every vertex of each mesh in ``got`` sits on a vertex of the same mesh in ``want`` (glTF
    splits vertices at UV seams), within 1e-5 of the diagonal."""
    from scipy.spatial import cKDTree
    assert sorted(got) == sorted(want)
    for k, points in got.items():
        distance, _ = cKDTree(want[k]).query(points)
        assert distance.max() <= 1e-5 * diagonal, (k, distance.max(), diagonal)


def test_key_clip_bake_and_gltf_round_trip(extension, data, empty_scene, tmp_path):
    import dnarig
    from dnarig.anim.clip import Clip
    from dnarig.exchange.clip_files import write_clip
    from mathutils import Quaternion
    dna = dnarig.read(data / "demo_head.dna")
    rig = dnarig.Rig(dna)
    rig_ob = _import(data / "demo_head.dna")
    _activate(rig_ob)
    names = ("CTRL_C_jaw.ty", "CTRL_L_mouth_cornerPull.ty", "CTRL_R_brow_raiseIn.ty")
    values = np.array([[0, 0, 0], [0.3, 0.5, 0.2], [0.6, 1.0, 0.4], [0.9, 0.5, 0.8], [0.4, 0.0, 1.0]], np.float32)
    clip_path = write_clip(Clip(30.0, names, values), tmp_path / "take.csv")
    empty_scene.render.fps, empty_scene.render.fps_base = 24, 1.0
    assert bpy.ops.dnarig.key_clip(filepath=str(clip_path), frame_start=1.0, offset=0.0) == {"FINISHED"}
    # clip frame k (k / 30 s) lands on scene frame 1 + k * 24 / 30; the board interpolates linearly between
    for frame in (1.0, 2.0, 3.0, 4.2):
        empty_scene.frame_set(int(frame), subframe=frame % 1)
        k = (frame - 1) * 30 / 24
        for c, n in enumerate(names):
            assert abs(rig_ob[n] - np.interp(k, np.arange(5), values[:, c])) < 1e-6
    # the animator turns the head (a bone the face rig does not drive) from frame 3 to 5
    head = rig_ob.pose.bones["head"]
    for frame, angle in ((1, 0.0), (3, 0.0), (5, 0.5)):
        head.rotation_quaternion = Quaternion((1.0, 0.0, 0.0), angle)
        head.keyframe_insert("rotation_quaternion", frame=frame)
    assert bpy.ops.dnarig.bake(frame_start=1, frame_end=5) == {"FINISHED"}
    assert rig_ob["dnarig_baked"]
    meshes = [o for o in empty_scene.objects if o.type == "MESH"]
    assert all(o.data.shape_keys is None or o.data.shape_keys.animation_data.drivers.__len__() == 0 for o in meshes)
    board = {f: {n: float(np.interp((f - 1) * 30 / 24, np.arange(5), values[:, c])) for c, n in enumerate(names)}
             for f in (3, 4)}
    empty_scene.frame_set(3)  # head at rest: the baked keys alone pose it as rig.deform does
    err, diagonal = _max_error(meshes, _expected(dna, rig, board[3], 0))
    assert err <= 1e-5 * diagonal, (err, diagonal)
    mesh_names = dna.definition.mesh_names
    empty_scene.frame_set(4)  # the head's turn is kept in the bake
    turned = _world_by_name(empty_scene, mesh_names)
    untouched = _expected(dna, rig, board[4], 0)
    assert max(float(np.abs(turned[k] - untouched[k]).max()) for k in turned) > 1e-2 * diagonal
    # glTF out of Blender (its default Actions mode) and back in: skin, morph targets and the
    # baked animation, bones and shape keys, survive
    glb = tmp_path / "baked.glb"
    empty_scene.frame_start, empty_scene.frame_end = 1, 5
    assert bpy.ops.export_scene.gltf(filepath=str(glb), export_format="GLB", export_animations=True,
                                     export_morph=True, export_skins=True, export_all_influences=True,
                                     export_force_sampling=True) == {"FINISHED"}
    data_ = bpy.data
    data_.batch_remove([*data_.objects, *data_.meshes, *data_.armatures, *data_.actions])
    assert bpy.ops.import_scene.gltf(filepath=str(glb)) == {"FINISHED"}
    keyed = [o for o in empty_scene.objects if o.type == "MESH" and o.data.shape_keys is not None]
    assert keyed and all(len(o.data.shape_keys.key_blocks) > 1 for o in keyed)
    assert all(o.data.shape_keys.animation_data and o.data.shape_keys.animation_data.action for o in keyed)
    arm = next(o for o in empty_scene.objects if o.type == "ARMATURE")
    assert len(arm.data.bones) == len(dna.definition.joint_names)
    assert [o for o in empty_scene.objects if o.type == "MESH" and o.data.shape_keys is None
            and o.name.split(".")[0] in mesh_names]  # the skinned-only meshes (eyes) are checked too
    empty_scene.frame_set(3)
    _near(_world_by_name(empty_scene, mesh_names), _expected(dna, rig, board[3], 0), diagonal)
    empty_scene.frame_set(4)
    _near(_world_by_name(empty_scene, mesh_names), turned, diagonal)


def test_write_back_moved_vertices_and_joint(extension, data, empty_scene, tmp_path):
    import dnarig
    dna = dnarig.read(data / "demo_head.dna")
    rig_ob = _import(data / "demo_head.dna")
    _activate(rig_ob)
    head = min((o for o in empty_scene.objects if o.type == "MESH"), key=lambda o: o["dnarig_mesh"])
    index = head["dnarig_mesh"]
    target = head.data.shape_keys.reference_key.data if head.data.shape_keys else head.data.vertices
    co = np.empty(len(target) * 3, np.float32)
    target.foreach_get("co", co)
    co = co.reshape(-1, 3)
    co[:25] += np.float32([0.5, -0.25, 0.125])
    target.foreach_set("co", co.ravel())
    joint = dna.definition.joint_names[2]
    bpy.ops.object.mode_set(mode="EDIT")
    rig_ob.data.edit_bones[joint].translate(Vector((0.0, 1.0, 0.0)))  # armature space = DNA units
    bpy.ops.object.mode_set(mode="OBJECT")
    out = tmp_path / "edited.dna"
    assert bpy.ops.export_scene.metahuman_dna(filepath=str(out)) == {"FINISHED"}
    edited = dnarig.read(out)
    got = np.asarray(edited.geometry.meshes[index].positions, np.float32).reshape(-1, 3)
    np.testing.assert_array_equal(got, co)
    for k, m in enumerate(dna.geometry.meshes):  # the other meshes as they were
        if k != index:
            np.testing.assert_array_equal(edited.geometry.meshes[k].positions, m.positions)
    t0 = np.asarray(dna.definition.neutral_joint_translations)
    t1 = np.asarray(edited.definition.neutral_joint_translations)
    from dnarig.rig.skeleton import Skeleton
    sk = Skeleton.from_dna(dna)
    parent = sk.parents[2]
    world = sk.neutral_world_matrices()
    np.testing.assert_allclose(t1[2] - t0[2], np.linalg.inv(world[parent][:3, :3]) @ [0.0, 1.0, 0.0], atol=1e-4)
    children = np.flatnonzero(sk.parents == 2)
    others = np.setdiff1d(np.arange(len(t0)), np.concatenate([[2], children]))
    np.testing.assert_array_equal(t1[others], t0[others])
    # the behaviour is the source's: same outputs for the same controls
    gui = {"CTRL_C_jaw.ty": 0.7, "CTRL_L_mouth_cornerPull.ty": 0.4}
    a = dnarig.Rig(dna).evaluate(gui=gui, raw=dnarig.Rig(dna).rest_raw)
    b = dnarig.Rig(edited).evaluate(gui=gui, raw=dnarig.Rig(edited).rest_raw)
    np.testing.assert_array_equal(a.joints, b.joints)
    np.testing.assert_array_equal(a.blend_shapes, b.blend_shapes)
