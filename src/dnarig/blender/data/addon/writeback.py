"""Write the edited neutral mesh and joints back to a DNA through :mod:`dnarig.edit`.

The neutral mesh of each imported mesh object is its reference shape key (or its vertices
without shape keys), in the object's own space (DNA units: the objects carry the change of
basis); the neutral joints come from the bones' rest matrices (Edit Mode). Meshes whose
vertices moved become ``set_vertex_positions`` (or ``calibrate``, which also carries the joints
that skin the mesh along), joints whose rest moved beyond float32 noise ``set_neutral_joint``;
everything else in the source DNA, its behaviour included, is written as it was read.
"""

from __future__ import annotations

import numpy as np

import dnarig
from dnarig.blender.binding import BlenderRig, neutral_joints
from dnarig.blender.names import NameMap

from .build import SOURCE

#: changes below these are float32 noise of Blender's bone storage (DNA units, rotation unit)
TRANSLATION_NOISE, ROTATION_NOISE = 1e-4, 1e-3


def _mesh_positions(ob) -> np.ndarray:
    me = ob.data
    source = me.shape_keys.reference_key.data if me.shape_keys else me.vertices
    co = np.empty(len(source) * 3, np.float32)
    source.foreach_get("co", co)
    return co.reshape(-1, 3)


def commands(rig_ob, dna, rig, calibrate: bool = False) -> list:
    """The ``dnarig.edit`` commands that carry the edits of ``rig_ob`` (and its meshes) into ``dna``."""
    d = dna.definition
    out = []
    for ob in rig_ob.children:
        if ob.type != "MESH" or "dnarig_mesh" not in ob:
            continue
        index = int(ob["dnarig_mesh"])
        positions = _mesh_positions(ob)
        neutral = np.asarray(dna.geometry.meshes[index].positions, np.float32).reshape(-1, 3)
        if positions.shape == neutral.shape and not np.array_equal(positions, neutral):
            out.append({"op": "calibrate" if calibrate else "set_vertex_positions", "mesh": d.mesh_names[index],
                        "positions": positions})
    names = NameMap(d.joint_names, "joint", warn=False)
    bones = rig_ob.data.bones
    source = BlenderRig(rig, 0).rest  # a joint the armature left out (a LOD's subset) keeps its rest
    rest = np.array([np.array(bones[b].matrix_local, np.float64) if b in bones else r
                     for b, r in zip(names.blender, source)])
    if np.abs(rest - source).max() > TRANSLATION_NOISE:
        t, r = neutral_joints(rig.skeleton, rest)
        t0 = np.asarray(d.neutral_joint_translations, np.float32)
        r0 = np.asarray(d.neutral_joint_rotations, np.float32)
        sk = rig.skeleton
        turned = np.abs(sk.rotation_matrices(r) - sk.rotation_matrices(r0)).max(axis=(1, 2)) > ROTATION_NOISE * np.pi / 180
        moved = np.abs(t - t0).max(axis=1) > TRANSLATION_NOISE
        for j in np.flatnonzero(moved | turned):
            cmd = {"op": "set_neutral_joint", "name": d.joint_names[j]}
            if moved[j]:
                cmd["translation"] = t[j].tolist()
            if turned[j]:
                cmd["rotation"] = r[j].tolist()
            out.append(cmd)
    return out


def write_back(rig_ob, path: str, calibrate: bool = False) -> int:
    """Write the source DNA of ``rig_ob`` with its edits to ``path``; returns the command count."""
    from dnarig.edit import apply_commands
    dna = dnarig.read(rig_ob[SOURCE])
    rig = dnarig.Rig(dna)
    cmds = commands(rig_ob, dna, rig, calibrate)
    dnarig.write(apply_commands(dna, cmds) if cmds else dna, path)
    return len(cmds)
