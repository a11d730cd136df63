"""Removing joints, joint animation, blend shapes, meshes and animated maps, with every index
that refers to them renumbered."""

from __future__ import annotations

import numpy as np

from dnarig.dna.derived import ml_joint_attribute_count
from dnarig.dna.model import DNA, JointGroup, LODMapping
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
        inputs = np.asarray(ml.joint_input_indices)
        m = min(len(inputs), len(keep))  # inputs pair with outputs; extra inputs stay
        ml.joint_output_indices = np.asarray(ml.joint_output_indices)[keep].copy()
        ml.joint_input_indices = np.concatenate([inputs[:m][keep[:m]], inputs[m:]]).astype(inputs.dtype)


def remove_joint_animation(dna: DNA, name: str) -> DNA:
    """Make joint ``name`` still: drop its joint-group rows, twist/swing and ML outputs
    (in place; returns ``dna``)."""
    _drop_joint_outputs(dna, find(dna.definition.joint_names, name, "joint"))
    return dna


def _reparented_neutral(dna: DNA, j: int, children: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Neutral local translations and rotations ``(k, 3)`` of ``children`` once their parent
    ``j`` is gone, so that their world rest transforms stay where they were. Of the Euler
    angles that give the new rest rotation, the ones nearest the child's old angles are kept
    (the deltas RigLogic adds to them then turn the child as before)."""
    sk = Skeleton.from_dna(dna)
    desc = dna.descriptor
    local = sk.local_matrices()
    composed = local[j] @ local[children]  # (k, 4, 4) column-vector matrices
    t = composed[:, :3, 3]
    unit = np.pi / 180 if desc.rotation_unit == 0 else 1.0
    old = np.asarray(dna.definition.neutral_joint_rotations, np.float64)[children] * unit
    if np.array_equal(local[j][:3, :3], np.eye(3)):
        return t.astype(np.float32), np.asarray(dna.definition.neutral_joint_rotations, np.float32)[children]
    row = np.swapaxes(composed[:, :3, :3], -1, -2)  # the DNA's row-vector convention
    e = matrix_to_euler(row, desc.rotation_sequence, desc.rotation_sign).astype(np.float64)
    sign = np.asarray(desc.rotation_sign, np.float64)
    other = np.stack([e[:, 0] + sign[0] * np.pi, sign[1] * np.pi - e[:, 1], e[:, 2] + sign[2] * np.pi], axis=1)
    best = []
    for cands, target, want in zip(np.stack([e, other], axis=1), old, composed[:, :3, :3]):
        cands = cands + 2 * np.pi * np.round((target - cands) / (2 * np.pi))  # nearest turn of each angle
        same = np.abs(_euler_columns(cands, desc.rotation_sequence, sign) - want).max(axis=(1, 2)) < 1e-5
        cands = cands[same] if same.any() else cands[:1]  # (a + pi, pi - b, c + pi) is the same rotation
        best.append(cands[np.argmin(np.linalg.norm(cands - target, axis=1))])
    return t.astype(np.float32), (np.asarray(best) / unit).astype(np.float32)


#: the DNA's rotation sequences in the order of their enum values (dna-format.md)
_SEQUENCES = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")


def _euler_columns(e: np.ndarray, sequence: int, signs) -> np.ndarray:
    """Column-vector rotations ``(..., 3, 3)`` float64 of Euler angles ``(..., 3)`` in radians
    (the transpose of :func:`dnarig.dna.rotations.euler_to_matrix`, in float64)."""
    row = np.broadcast_to(np.eye(3), e.shape[:-1] + (3, 3))
    for ch in _SEQUENCES[sequence]:  # row-vector R = R_first . R_second . R_third
        k = "xyz".index(ch)
        s, c = np.sin(e[..., k]) * float(signs[k]), np.cos(e[..., k])
        m = np.zeros(e.shape[:-1] + (3, 3))
        a, b = [(1, 2), (2, 0), (0, 1)][k]
        m[..., k, k] = 1
        m[..., a, a] = m[..., b, b] = c
        m[..., a, b], m[..., b, a] = s, -s
        row = row @ m
    return np.swapaxes(row, -1, -2)


def _angular_rates(e: np.ndarray, sequence: int, signs, h: float = 1e-6) -> np.ndarray:
    """``(3, 3)``: the angular velocity (parent frame) per unit rate of each Euler angle at
    ``e`` (radians): column k is ``vee(dR/de_k R^T)``, by central differences in float64."""
    steps = np.eye(3) * h
    d = (_euler_columns(e + steps, sequence, signs) - _euler_columns(e - steps, sequence, signs)) / (2 * h)
    w = d @ _euler_columns(e, sequence, signs).T  # (3, 3, 3): skew matrices
    return np.stack([w[:, 2, 1], w[:, 0, 2], w[:, 1, 0]], axis=0)  # (component, angle)


def _transform_rows(g: JointGroup, joint: int, first: int, a: np.ndarray) -> None:
    """Replace ``joint``'s rows ``first .. first + 2`` of group ``g`` by ``a @ rows`` (a missing
    row counts as zero): rows that become non-zero are inserted beside the joint's first row
    with its LOD membership, rows that become zero go."""
    out = np.asarray(g.output_indices, np.int64)
    mine = out // ATTRS == joint
    sel = mine & (out % ATTRS >= first) & (out % ATTRS < first + 3)
    if not sel.any():
        return
    m = g.matrix
    block = np.zeros((3, m.shape[1]))
    block[out[sel] % ATTRS - first] = m[sel]
    new = (a @ block).astype(np.float32)
    live = np.nonzero((new != 0).any(axis=1))[0]
    anchor = int(np.argmax(mine))
    order = np.concatenate([np.arange(anchor), np.full(len(live), -1), np.arange(anchor, len(out))])
    order = order[(order < 0) | ~sel[np.maximum(order, 0)]]
    inside = np.asarray(g.lods, np.int64)[None, :] > np.where(order < 0, anchor, order)[:, None]
    values = np.where((order < 0)[:, None], 0, m[np.maximum(order, 0)])
    outputs = np.where(order < 0, 0, out[np.maximum(order, 0)])
    at = np.nonzero(order < 0)[0]
    values[at], outputs[at] = new[live], joint * ATTRS + first + live
    g.values = np.ascontiguousarray(values, np.float32).reshape(-1)
    g.output_indices = outputs.astype(np.uint16)
    g.lods = inside.sum(axis=0).astype(np.uint16)
    if not live.size and not (outputs // ATTRS == joint).any():
        g.joint_indices = np.asarray(g.joint_indices)[np.asarray(g.joint_indices) != joint].copy()


def _reexpress_child_rows(dna: DNA, j: int, children: np.ndarray, new_rotations: np.ndarray) -> None:
    """The joint-group rows of ``children``, re-expressed in the frame of ``j``'s parent: the
    translation deltas turned by ``j``'s rest rotation (exact), the Euler rotation deltas
    mapped so that they turn the child about the same axes at rest (exact to first order in
    the delta).

    The rotation rows are exact only when ``j``'s rest rotation ``R_j`` turns about the
    outermost axis of the rotation sequence (the last one applied, e.g. z for xyz), the
    identity included: then ``R_j R(e) = R(e')`` with only that angle shifted, and the map is
    the identity. For any other ``R_j`` the child's new angles ``e'(e) = euler(R_j R(e))`` are
    not a linear function of ``e``, so no joint-group rows (linear in the controls) can hold
    them: the child's orientation is off by a second-order term in its rotation delta, and its
    descendants by that angle times their distance (on small, whose joints reach 1.65 m: 3.7 cm
    with 35 degrees about y at rest and 33 degrees of animation; up to 23.5 cm on medium)."""
    if dna.behavior is None or not len(children):
        return
    desc = dna.descriptor
    sk = Skeleton.from_dna(dna)
    rot_j = sk.local_matrices()[j][:3, :3]
    if np.array_equal(rot_j, np.eye(3)):  # the parent's frame is j's: every row stays as it is
        return
    unit = np.pi / 180 if desc.rotation_unit == 0 else 1.0
    old = np.asarray(dna.definition.neutral_joint_rotations, np.float64)[children] * unit
    for c, before, after in zip(children, old, np.asarray(new_rotations, np.float64) * unit):
        rates_before = _angular_rates(before, desc.rotation_sequence, desc.rotation_sign)
        rates_after = _angular_rates(after, desc.rotation_sequence, desc.rotation_sign)
        turn = np.linalg.solve(rates_after, rot_j @ rates_before)
        for g in dna.behavior.joint_groups:
            _transform_rows(g, int(c), 0, rot_j)
            _transform_rows(g, int(c), 3, turn)


def remove_joint(dna: DNA, name: str) -> DNA:
    """Remove joint ``name`` (in place; returns ``dna``): its children are re-parented to its
    parent with their rest pose kept in world space and their joint-group rows re-expressed in
    the parent's frame (translations exactly; Euler rotation deltas exactly when the joint's
    rest rotation turns only about the sequence's outermost axis, else to first order: see
    :func:`_reexpress_child_rows`); its joint-group rows, LOD entries,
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
    _reexpress_child_rows(dna, j, children, r[children])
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
