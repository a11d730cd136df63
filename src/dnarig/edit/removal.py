"""Removing joints, joint animation, blend shapes, meshes and animated maps, with every index
that refers to them renumbered."""

from __future__ import annotations

import numpy as np

from dnarig.dna.derived import ml_joint_attribute_count
from dnarig.dna.model import DNA, LODMapping
from dnarig.dna.rotations import matrix_to_euler
from dnarig.rig.skeleton import Skeleton
from dnarig.errors import EditError
from dnarig.edit.indices import (ATTRS, drop_from_mapping, find, keep_group_rows, keep_table_rows, prefix_lods, remap,
                      renumber_after, skin_from_triplets, skin_to_dense_rows)


# ----------------------------------------------------------------------------- joints

def _drop_joint_outputs(dna: DNA, j: int) -> None:
    """Drop every behaviour output that drives joint ``j``: joint-group rows, twist/swing
    outputs and ML joint outputs."""
    if dna.behavior is not None:
        for g in dna.behavior.joint_groups:
            keep = np.asarray(g.output_indices, np.int64) // ATTRS != j
            if not keep.all() or j in np.asarray(g.joint_indices):
                keep_group_rows(g, keep)
    ts = dna.twist_swing
    if ts is not None:
        for name in ("twists", "swings"):
            for s in getattr(ts, name):  # an emptied set-up stays: a twist merged with a swing of
                keep = np.asarray(s.output_joint_indices, np.int64) != j  # the same inputs inverts
                s.output_joint_indices = np.asarray(s.output_joint_indices)[keep].copy()
                s.blend_weights = np.asarray(s.blend_weights)[keep[:len(s.blend_weights)]].copy()
    ml = dna.ml
    attrs = ml_joint_attribute_count(ml)
    if attrs is not None and len(ml.joint_output_indices):
        keep = np.asarray(ml.joint_output_indices, np.int64) // attrs != j
        ml.joint_output_indices = np.asarray(ml.joint_output_indices)[keep].copy()
        ml.joint_input_indices = np.asarray(ml.joint_input_indices)[keep].copy()


def remove_joint_animation(dna: DNA, name: str) -> DNA:
    """Make joint ``name`` still: drop its joint-group rows, twist/swing and ML outputs
    (in place; returns ``dna``)."""
    _drop_joint_outputs(dna, find(dna.definition.joint_names, name, "joint"))
    return dna


def _reparented_neutral(dna: DNA, j: int, children: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Neutral local translations and rotations ``(k, 3)`` of ``children`` once their parent
    ``j`` is gone, so that their world rest transforms stay where they were."""
    sk = Skeleton.from_dna(dna)
    d, desc = dna.definition, dna.descriptor
    local = sk.local_matrices()
    composed = local[j] @ local[children]  # (k, 4, 4) column-vector matrices
    t = composed[:, :3, 3]
    row = np.swapaxes(composed[:, :3, :3], -1, -2)  # the DNA's row-vector convention
    e = matrix_to_euler(row, desc.rotation_sequence, desc.rotation_sign).astype(np.float64)
    if desc.rotation_unit == 0:  # degrees
        e = np.degrees(e)
    return t.astype(np.float32), e.astype(np.float32)


def remove_joint(dna: DNA, name: str) -> DNA:
    """Remove joint ``name`` (in place; returns ``dna``): its children are re-parented to its
    parent with their rest pose kept in world space; its joint-group rows, LOD entries,
    twist/swing and ML outputs and skin weights go (each vertex's remaining weights are
    re-normalised; a vertex left with none is bound to the parent); every joint index is
    renumbered."""
    d = dna.definition
    j = find(d.joint_names, name, "joint")
    parents = np.asarray(d.joint_hierarchy, np.int64)
    if parents[j] == j:
        raise EditError(f"joint {name!r} is a root joint and cannot be removed")
    parent = int(parents[j])
    children = np.nonzero((parents == j) & (np.arange(len(parents)) != j))[0]
    t = np.asarray(d.neutral_joint_translations, np.float32).copy()
    r = np.asarray(d.neutral_joint_rotations, np.float32).copy()
    if len(children):
        t[children], r[children] = _reparented_neutral(dna, j, children)
    _drop_joint_outputs(dna, j)
    new = renumber_after(len(parents), j)

    parents[children] = parent
    d.joint_hierarchy = remap(np.delete(parents, j), new)
    d.neutral_joint_translations = np.delete(t, j, axis=0)
    d.neutral_joint_rotations = np.delete(r, j, axis=0)
    d.joint_names = [n for i, n in enumerate(d.joint_names) if i != j]
    drop_from_mapping(d.lod_joint_mapping, new)

    if dna.behavior is not None:
        b = dna.behavior
        for g in b.joint_groups:
            out = np.asarray(g.output_indices, np.int64)
            g.output_indices = (remap(out // ATTRS, new, np.int64) * ATTRS + out % ATTRS).astype(np.uint16)
            g.joint_indices = remap(g.joint_indices, new)
        b.joint_row_count = (len(d.joint_names) * ATTRS) & 0xFFFF
    if dna.geometry is not None:
        for mesh in dna.geometry.meshes:
            sw = mesh.skin_weights
            if len(sw) == 0:
                continue
            vid, jid, w = skin_to_dense_rows(sw.weights, sw.joint_indices)
            keep = jid != j
            orphans = np.setdiff1d(np.arange(len(sw)), vid[keep])
            vid = np.concatenate([vid[keep], orphans])
            jid = np.concatenate([jid[keep], np.full(len(orphans), parent)])
            w = np.concatenate([w[keep], np.ones(len(orphans), np.float32)])
            mesh.skin_weights = skin_from_triplets(len(sw), vid, new[jid], w)
    if dna.joint_behavior_metadata is not None:
        reps = np.asarray(dna.joint_behavior_metadata.representations)
        if j < len(reps):
            dna.joint_behavior_metadata.representations = np.delete(reps, j, axis=0)
    if dna.twist_swing is not None:
        for s in dna.twist_swing.twists + dna.twist_swing.swings:
            s.output_joint_indices = remap(s.output_joint_indices, new)
    attrs = ml_joint_attribute_count(dna.ml)
    if attrs is not None and len(dna.ml.joint_output_indices):
        out = np.asarray(dna.ml.joint_output_indices, np.int64)
        dna.ml.joint_output_indices = (remap(out // attrs, new, np.int64) * attrs + out % attrs).astype(np.uint16)
    return dna


# ----------------------------------------------------------------------------- blend shapes

def _drop_channel_rows(dna: DNA, keep_channel: np.ndarray) -> None:
    """Drop the behaviour rows, mesh mapping entries and targets of the channels
    ``keep_channel`` (old numbering, bool) leaves out, and renumber the rest."""
    d, b = dna.definition, dna.behavior
    new = np.cumsum(keep_channel, dtype=np.int64) - 1
    new[~keep_channel] = -1
    d.blend_shape_channel_names = [n for n, k in zip(d.blend_shape_channel_names, keep_channel) if k]
    drop_from_mapping(d.lod_blend_shape_mapping, new)
    to = np.asarray(d.mesh_blend_shape_channel_indices, np.int64)
    ok = new[to] >= 0
    d.mesh_blend_shape_mesh_indices = np.asarray(d.mesh_blend_shape_mesh_indices)[ok].copy()
    d.mesh_blend_shape_channel_indices = remap(to[ok], new)
    if b is not None:
        out = np.asarray(b.blend_shape_output_indices, np.int64)
        keep = new[out] >= 0
        b.blend_shape_lods = prefix_lods(b.blend_shape_lods, keep)
        b.blend_shape_input_indices = np.asarray(b.blend_shape_input_indices)[keep].copy()
        b.blend_shape_output_indices = remap(out[keep], new)
    if dna.geometry is not None:
        for mesh in dna.geometry.meshes:
            targets = [t for t in mesh.blend_shape_targets if new[int(t.blend_shape_channel_index)] >= 0]
            for t in targets:
                t.blend_shape_channel_index = int(new[int(t.blend_shape_channel_index)])
            mesh.blend_shape_targets = targets


def remove_blend_shape(dna: DNA, name: str) -> DNA:
    """Remove blend shape channel ``name``: its name, LOD entries, behaviour rows, mesh
    mapping entries and targets; later channels are renumbered (in place; returns ``dna``)."""
    d = dna.definition
    c = find(d.blend_shape_channel_names, name, "blend shape")
    keep = np.ones(len(d.blend_shape_channel_names), bool)
    keep[c] = False
    _drop_channel_rows(dna, keep)
    return dna


def clear_blend_shapes(dna: DNA) -> DNA:
    """Remove every blend shape channel, row and target (in place; returns ``dna``)."""
    d = dna.definition
    _drop_channel_rows(dna, np.zeros(len(d.blend_shape_channel_names), bool))
    d.lod_blend_shape_mapping = LODMapping(np.zeros(dna.lod_count, np.uint16), [np.zeros(0, np.uint16)])
    return dna


# ----------------------------------------------------------------------------- meshes, maps

def remove_mesh(dna: DNA, name: str) -> DNA:
    """Remove mesh ``name``: its geometry, name, LOD entries, blend shape mapping entries and
    ML mesh regions; later meshes are renumbered (in place; returns ``dna``)."""
    d = dna.definition
    m = find(d.mesh_names, name, "mesh")
    new = renumber_after(len(d.mesh_names), m)
    d.mesh_names = [n for i, n in enumerate(d.mesh_names) if i != m]
    drop_from_mapping(d.lod_mesh_mapping, new)
    frm = np.asarray(d.mesh_blend_shape_mesh_indices, np.int64)
    ok = frm != m
    d.mesh_blend_shape_channel_indices = np.asarray(d.mesh_blend_shape_channel_indices)[ok].copy()
    d.mesh_blend_shape_mesh_indices = remap(frm[ok], new)
    if dna.geometry is not None and m < len(dna.geometry.meshes):
        del dna.geometry.meshes[m]
    ml = dna.ml
    if ml is not None:
        for attr in ("mesh_region_names", "mesh_region_network_indices"):
            regions = list(getattr(ml, attr))
            if m < len(regions):
                del regions[m]
            setattr(ml, attr, regions)
    return dna


def remove_animated_map(dna: DNA, name: str) -> DNA:
    """Remove animated map ``name``: its name, LOD entries and behaviour rows; later maps are
    renumbered (in place; returns ``dna``)."""
    d = dna.definition
    a = find(d.animated_map_names, name, "animated map")
    new = renumber_after(len(d.animated_map_names), a)
    d.animated_map_names = [n for i, n in enumerate(d.animated_map_names) if i != a]
    drop_from_mapping(d.lod_animated_map_mapping, new)
    b = dna.behavior
    if b is not None:
        out = np.asarray(b.animated_maps.output_indices, np.int64)
        keep = out != a
        b.animated_map_lods = prefix_lods(b.animated_map_lods, keep)
        keep_table_rows(b.animated_maps, keep)
        b.animated_maps.output_indices = remap(out[keep], new)
    return dna
