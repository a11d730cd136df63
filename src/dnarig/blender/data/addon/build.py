"""Build the Blender objects of a DNA: armature, meshes with UVs, normals, vertex groups and
shape keys, the face board of custom properties, and the drivers that carry the rig's outputs
from the armature to the shape keys and animated maps (so the live update never copies a Key)."""

from __future__ import annotations

import json

import bpy
import numpy as np
from mathutils import Matrix

from dnarig.blender.binding import BlenderRig, blender_world, bone_lengths
from dnarig.blender.names import NameMap
from dnarig.dna.regions import control_region
from dnarig.exchange.gltf import kept_joints
from dnarig.mesh.meshes import lod_meshes

#: custom properties of the armature object that are not board controls
BLEND_SHAPES = "dnarig_blend_shapes"
ANIMATED_MAPS = "dnarig_animated_maps"
SOURCE, LOD, NAME_MAP, REGIONS = "dnarig_source", "dnarig_lod", "dnarig_name_map", "dnarig_regions"


def _corner_order(offsets: np.ndarray, clockwise: bool) -> np.ndarray:
    """Corner indices in Blender's counter-clockwise order (each polygon reversed for ``cw``)."""
    n = len(offsets) - 1
    counts = np.diff(offsets)
    corners = np.arange(offsets[-1])
    if not clockwise:
        return corners
    face = np.repeat(np.arange(n), counts)
    k = corners - offsets[:-1][face]
    return offsets[:-1][face] + counts[face] - 1 - k


def _mesh(dna, index: int, name: str):
    m = dna.geometry.meshes[index]
    pos = np.asarray(m.positions, np.float32).reshape(-1, 3)
    offsets = np.asarray(m.faces.offsets, np.int64)
    layouts = np.asarray(m.faces.values, np.int64)[_corner_order(offsets, dna.descriptor.face_winding_order == 1)]
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(pos))
    me.vertices.foreach_set("co", pos.ravel())
    me.loops.add(len(layouts))
    me.loops.foreach_set("vertex_index", np.asarray(m.layout_positions, np.int32)[layouts])
    me.polygons.add(len(offsets) - 1)
    me.polygons.foreach_set("loop_start", offsets[:-1].astype(np.int32))
    uv = np.asarray(m.texture_coordinates, np.float32).reshape(-1, 2)
    me.uv_layers.new(name="UVMap").data.foreach_set(
        "uv", uv[np.asarray(m.layout_texture_coordinates, np.int64)[layouts]].ravel())
    me.update()
    me.validate(clean_customdata=False)
    me.polygons.foreach_set("use_smooth", np.ones(len(me.polygons), bool))
    return me, m, pos, layouts


def _custom_normals(me, m, layouts) -> None:
    nrm = np.asarray(m.normals, np.float32).reshape(-1, 3)[np.asarray(m.layout_normals, np.int64)[layouts]]
    me.normals_split_custom_set(nrm)


def _vertex_groups(ob, m, bone_names: list, target: np.ndarray) -> None:
    """One vertex group per bone that skins the mesh; DNA joint ``j`` skins as bone
    ``target[j]`` (itself, or its nearest imported ancestor), repeats summed."""
    sw = m.skin_weights
    offsets = np.asarray(sw.weights.offsets, np.int64)
    vertex = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    weights = np.asarray(sw.weights.values, np.float64)[:len(vertex)]
    joints = target[np.asarray(sw.joint_indices.values, np.int64)[:len(vertex)]]
    keys, inverse = np.unique(joints * len(offsets) + vertex, return_inverse=True)
    weights = np.bincount(inverse, weights=weights, minlength=len(keys)).astype(np.float32)
    joints, vertex = keys // len(offsets), keys % len(offsets)
    cuts = np.flatnonzero(np.diff(joints)) + 1
    for js, vs, ws in zip(np.split(joints, cuts), np.split(vertex, cuts), np.split(weights, cuts)):
        if not len(js):
            continue
        group = ob.vertex_groups.new(name=bone_names[js[0]])
        add = group.add
        for v, w in zip(vs.tolist(), ws.tolist()):
            add((v,), w, "REPLACE")


def _shape_keys(ob, m, pos, channels: NameMap, rig_ob) -> None:
    targets = m.blend_shape_targets or []
    if not targets:
        return
    ob.shape_key_add(name="Basis", from_mix=False)
    key = ob.data.shape_keys
    key.use_relative = True
    for t in targets:
        c = int(t.blend_shape_channel_index)
        kb = ob.shape_key_add(name=channels.blender[c], from_mix=False)
        kb.slider_min, kb.slider_max = -10.0, 10.0
        co = pos.copy()
        co[np.asarray(t.vertex_indices, np.int64)] += np.asarray(t.deltas, np.float32).reshape(-1, 3)
        kb.data.foreach_set("co", co.ravel())
    for i, t in enumerate(targets, start=1):
        fc = key.driver_add(f"key_blocks[{i}].value")
        _sum_driver(fc.driver, rig_ob, f'["{BLEND_SHAPES}"][{int(t.blend_shape_channel_index)}]')


def _sum_driver(driver, target, path: str) -> None:
    driver.type = "SUM"
    var = driver.variables.new()
    var.type = "SINGLE_PROP"
    var.targets[0].id = target
    var.targets[0].data_path = path


def _armature(name: str, skeleton, bone_names: list, rest: np.ndarray, world: np.ndarray, collection,
              kept: np.ndarray):
    """The armature object ``name`` with a bone for each joint in ``kept`` (ascending, closed
    under parents), in its rest pose ``rest`` (armature space)."""
    arm = bpy.data.armatures.new(name)
    ob = bpy.data.objects.new(name, arm)
    collection.objects.link(ob)
    ob.matrix_world = Matrix(world.tolist())
    view_layer = bpy.context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = ob
    bpy.ops.object.mode_set(mode="EDIT")
    lengths = bone_lengths(skeleton)
    bones = {}
    for j in kept.tolist():
        bone = bones[j] = arm.edit_bones.new(bone_names[j])
        bone.head, bone.tail = (0.0, 0.0, 0.0), (0.0, float(lengths[j]), 0.0)
        bone.matrix = Matrix(rest[j].tolist())
        if skeleton.parents[j] >= 0:
            bone.parent = bones[int(skeleton.parents[j])]
    bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = previous if previous is not None else ob
    return ob


def _board(ob, rig) -> None:
    lo, hi = rig.gui_ranges()
    regions: dict = {}
    for name, a, b in zip(rig.gui_names, lo.tolist(), hi.tolist()):
        ob[name] = 0.0
        ob.id_properties_ui(name).update(min=a, max=b, soft_min=a, soft_max=b, default=0.0)
        regions.setdefault(control_region(name), []).append(name)
    ob[REGIONS] = json.dumps(regions)


def import_dna(dna, rig, source: str, lod: int = 0, custom_normals: bool = True, collection=None,
               all_joints: bool = False):
    """Build the objects of ``dna`` (``rig``: its :class:`dnarig.Rig`) at ``lod`` in ``collection``
    (default: the scene's); returns the armature object. The armature has the joints the LOD
    needs, as the glTF export keeps them (:func:`dnarig.exchange.gltf.kept_joints`), or every
    DNA joint (``all_joints``)."""
    collection = collection or bpy.context.scene.collection
    d = dna.definition
    joints = NameMap(d.joint_names, "joint")
    channels = NameMap(d.blend_shape_channel_names, "blend shape")
    binding = BlenderRig(rig, lod)
    meshes = lod_meshes(dna, lod)
    count = rig.skeleton.joint_count
    kept, target = ((np.arange(count),) * 2 if all_joints or not count
                    else kept_joints(dna, rig.skeleton, lod, meshes))
    name = (dna.descriptor.name if dna.descriptor is not None else "") or "DNA"
    rig_ob = _armature(name, rig.skeleton, joints.blender, binding.rest, blender_world(dna), collection, kept)
    rig_ob[SOURCE], rig_ob[LOD] = source, int(lod)
    rig_ob[NAME_MAP] = json.dumps({**joints.shortened, **channels.shortened})
    _board(rig_ob, rig)
    rig_ob[BLEND_SHAPES] = np.zeros(max(len(d.blend_shape_channel_names), 1), np.float32)
    rig_ob[ANIMATED_MAPS] = np.zeros(max(len(d.animated_map_names), 1), np.float32)
    maps = NameMap(d.animated_map_names, "animated map", warn=False)
    for index in meshes:
        me, m, pos, layouts = _mesh(dna, index, d.mesh_names[index])
        if custom_normals:
            _custom_normals(me, m, layouts)
        ob = bpy.data.objects.new(d.mesh_names[index], me)
        collection.objects.link(ob)
        ob.parent = rig_ob
        ob["dnarig_mesh"] = int(index)
        ob.modifiers.new("Armature", "ARMATURE").object = rig_ob
        _vertex_groups(ob, m, joints.blender, target)
        _shape_keys(ob, m, pos, channels, rig_ob)
        if m.blend_shape_targets:  # the animated maps, for a material's Attribute node
            for k, map_name in enumerate(maps.blender):
                ob[map_name] = 0.0
                _sum_driver(ob.driver_add(f'["{map_name}"]').driver, rig_ob, f'["{ANIMATED_MAPS}"][{k}]')
    return rig_ob
