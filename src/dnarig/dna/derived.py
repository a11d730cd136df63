"""Derived reader queries: data the reference reader computes from a loaded DNA instead of
storing it (``dna-format.md`` 8.2, 8.3).

Every function is pure: it reads the (possibly LOD-filtered) :class:`~dnarig.dna.model.DNA` and
returns fresh numpy arrays. Layers that are not loaded contribute nothing, exactly as the
reference's getters then return empty views.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from dnarig.dna.model import DNA, LODMapping, MachineLearnedBehavior, MLOperation, MLTypeData

__all__ = [
    "lod_indices", "joint_variable_attribute_indices", "mesh_blend_shape_mapping_indices",
    "rbf_pose_joint_output_indices", "rbf_pose_joint_output_values",
    "rbf_pose_blend_shape_channel_output_indices", "rbf_pose_animated_map_output_indices",
    "ml_joint_attribute_count", "ml_type_data",
]

_EMPTY_U16 = np.zeros(0, np.uint16)

#: MLParameterKey.JointRotationType and RotationRepresentation.Quaternion (enums 6.19, 6.10)
_KEY_JOINT_ROTATION_TYPE = 1
_ROTATION_QUATERNION = 1


def lod_indices(mapping: Optional[LODMapping], lod_count: int) -> list[np.ndarray]:
    """``mapping.for_lod(l)`` for every ``l < lod_count`` (empty lists for a missing mapping)."""
    if mapping is None:
        return [_EMPTY_U16] * lod_count
    return [mapping.for_lod(lod) for lod in range(lod_count)]


def _first_positions(haystack: np.ndarray, needles: np.ndarray) -> np.ndarray:
    """Index of the first occurrence of each needle in ``haystack``; ``len(haystack)`` where
    a needle does not occur (like ``std::find`` returning ``end``)."""
    haystack = np.asarray(haystack)
    needles = np.asarray(needles)
    n = len(haystack)
    if n == 0 or needles.size == 0:
        return np.full(needles.shape, n, np.int64)
    values, first = np.unique(haystack, return_index=True)
    at = np.searchsorted(values, needles)
    at_c = np.minimum(at, len(values) - 1)
    found = values[at_c] == needles
    return np.where(found, first[at_c], n).astype(np.int64)


# ------------------------------------------------------------------------------------ joints

def ml_joint_attribute_count(ml: Optional[MachineLearnedBehavior]) -> Optional[int]:
    """Attributes per joint in the ML joints' output indexing: 10 when the
    ``JointRotationType`` key says quaternion, 9 when it says anything else, ``None`` when the
    key is absent."""
    if ml is None:
        return None
    keys = np.asarray(ml.joint_parameter_keys)
    values = np.asarray(ml.joint_parameter_values)
    n = min(len(keys), len(values))
    hits = np.nonzero(keys[:n] == _KEY_JOINT_ROTATION_TYPE)[0]
    if len(hits) == 0:
        return None
    return 10 if int(values[hits[0]]) == _ROTATION_QUATERNION else 9


def _ml_joint_attributes(dna: DNA, lod_joints: np.ndarray) -> np.ndarray:
    """ML-joint outputs of joints in ``lod_joints``, in the 9-attributes-per-joint layout."""
    ml = dna.ml
    if ml is None or len(ml.joint_output_indices) == 0:
        return _EMPTY_U16
    attrs = ml_joint_attribute_count(ml) or 9
    out = np.asarray(ml.joint_output_indices, np.int64)
    joint, rel = out // attrs, out % attrs
    keep = np.isin(joint, np.asarray(lod_joints, np.int64))
    if attrs == 10:
        keep &= rel != 6  # qw has no Euler counterpart
    rel = np.where(rel < 6, rel, rel + 9 - attrs)
    return ((joint * 9 + rel)[keep] & 0xFFFF).astype(np.uint16)


def joint_variable_attribute_indices(dna: DNA) -> list[np.ndarray]:
    """Per LOD, the sorted distinct joint attributes (``joint * 9 + attribute``) the rig
    animates: the first ``lods[l]`` output rows of every joint group, the rotation attributes
    of every twist/swing output joint (at every LOD), and the ML joints' outputs of joints in
    the LOD (``dna-format.md`` 8.3)."""
    lod_count = dna.lod_count
    common = []
    if dna.twist_swing is not None:
        for setup in list(dna.twist_swing.twists) + list(dna.twist_swing.swings):
            j = np.asarray(setup.output_joint_indices, np.int64)
            common.append((j[:, None] * 9 + np.array([3, 4, 5])).reshape(-1) & 0xFFFF)
    groups = dna.behavior.joint_groups if dna.behavior is not None else []
    joint_lists = lod_indices(dna.definition.lod_joint_mapping if dna.definition else None, lod_count)
    # every group's output rows at once: row ``i`` of its group is used at LOD ``l`` when i < lods[l]
    outputs = np.concatenate([np.asarray(g.output_indices, np.int64) for g in groups] or [np.zeros(0, np.int64)])
    sizes = np.array([len(g.output_indices) for g in groups], np.int64)
    group_of = np.repeat(np.arange(len(groups)), sizes)
    position = np.arange(len(outputs)) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    rows_per_lod = np.zeros((len(groups), lod_count), np.int64)
    for k, g in enumerate(groups):
        given = np.asarray(g.lods, np.int64)[:lod_count]
        rows_per_lod[k, :len(given)] = given
    result = []
    for lod in range(lod_count):
        parts = list(common)
        parts.append(outputs[position < rows_per_lod[group_of, lod]])
        parts.append(_ml_joint_attributes(dna, joint_lists[lod]).astype(np.int64))
        merged = np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)
        result.append(merged.astype(np.uint16))
    return result


# ------------------------------------------------------------------------------------ meshes

def mesh_blend_shape_mapping_indices(dna: DNA) -> list[np.ndarray]:
    """Per LOD, the positions ``i`` of ``meshBlendShapeChannelMapping`` whose mesh and whose
    channel are both used by that LOD (``dna-format.md`` 8.3)."""
    lod_count = dna.lod_count
    d = dna.definition
    if d is None:
        return [_EMPTY_U16] * lod_count
    meshes = np.asarray(d.mesh_blend_shape_mesh_indices)
    channels = np.asarray(d.mesh_blend_shape_channel_indices)
    n = min(len(meshes), len(channels))
    meshes, channels = meshes[:n], channels[:n]
    mesh_lists = lod_indices(d.lod_mesh_mapping, lod_count)
    channel_lists = lod_indices(d.lod_blend_shape_mapping, lod_count)
    out = []
    for lod in range(lod_count):
        keep = np.isin(meshes, mesh_lists[lod]) & np.isin(channels, channel_lists[lod])
        out.append(np.nonzero(keep)[0].astype(np.uint16))
    return out


# ------------------------------------------------------------------------------------ RBF

def _pose_outputs(dna: DNA) -> list[np.ndarray]:
    rbf = dna.rbf
    if rbf is None:
        return []
    return [np.asarray(pc.output_control_indices) for pc in rbf.pose_controls[:len(rbf.poses)]] + \
        [_EMPTY_U16] * max(0, len(rbf.poses) - len(rbf.pose_controls))


def rbf_pose_joint_output_indices(dna: DNA) -> list[np.ndarray]:
    """Per RBF pose, the joint attributes driven by the pose's output controls: for every
    joint group, for every column that reads one of those controls (column order), the
    output indices of the rows with a non-zero value there (row order). Duplicates are kept."""
    poses = _pose_outputs(dna)
    groups = dna.behavior.joint_groups if dna.behavior is not None else []
    result = []
    for controls in poses:
        parts = []
        for g in groups:
            cols = np.isin(g.input_indices, controls)
            if not cols.any():
                continue
            sub = g.matrix[:, cols]
            _, rows = np.nonzero(np.abs(sub.T) > 0)  # column-major walk: columns, then rows
            parts.append(np.asarray(g.output_indices)[rows])
        result.append(np.concatenate(parts).astype(np.uint16) if parts else _EMPTY_U16)
    return result


def rbf_pose_joint_output_values(dna: DNA, indices: Optional[list] = None) -> list[np.ndarray]:
    """Per RBF pose, one value per entry of :func:`rbf_pose_joint_output_indices`, found the
    reference's way: the group is the first one whose ``jointIndices`` hold the attribute's
    joint, the row the first row with that output index, and the column the first column
    reading a pose output control; with several output controls the last one that the group
    reads wins. Output weights are *not* applied; entries with no such cell are 0."""
    if indices is None:
        indices = rbf_pose_joint_output_indices(dna)
    poses = _pose_outputs(dna)
    groups = dna.behavior.joint_groups if dna.behavior is not None else []
    # first group holding each joint (len(groups) = none)
    max_joint = max([int(np.max(g.joint_indices)) for g in groups if len(g.joint_indices)] + [-1])
    first_group = np.full(max_joint + 2, len(groups), np.int64)
    for gi in range(len(groups) - 1, -1, -1):
        first_group[np.asarray(groups[gi].joint_indices, np.int64)] = gi
    result = []
    for controls, idx in zip(poses, indices):
        idx = np.asarray(idx, np.int64)
        values = np.zeros(len(idx), np.float32)
        if len(idx) and len(controls):
            joint = np.minimum(idx // 9, max_joint + 1)
            owner = first_group[joint]
            for gi in np.unique(owner):
                if gi >= len(groups):
                    continue
                g = groups[gi]
                sel = np.nonzero(owner == gi)[0]
                rows = _first_positions(g.output_indices, idx[sel])
                found = rows < len(g.output_indices)
                sel, rows = sel[found], rows[found]
                cols = _first_positions(g.input_indices, np.asarray(controls))
                m = g.matrix
                for col in cols:
                    if col < len(g.input_indices):
                        values[sel] = m[rows, col]
        result.append(values)
    return result


def rbf_pose_blend_shape_channel_output_indices(dna: DNA) -> list[np.ndarray]:
    """Per RBF pose, for each of its output controls in order, the output channels of the
    blend shape rows reading that control (row order)."""
    b = dna.behavior
    result = []
    for controls in _pose_outputs(dna):
        if b is None:
            result.append(_EMPTY_U16)
            continue
        inputs, outputs = np.asarray(b.blend_shape_input_indices), np.asarray(b.blend_shape_output_indices)
        parts = [outputs[inputs == c] for c in controls]
        result.append(np.concatenate(parts).astype(np.uint16) if parts else _EMPTY_U16)
    return result


def rbf_pose_animated_map_output_indices(dna: DNA) -> list[np.ndarray]:
    """Per RBF pose, for each of its output controls in order, the output maps of the
    animated map rows reading that control.

    Reference quirks: only the first ``animatedMapCount`` rows (the number of map *names*)
    are searched, and the reference keeps the result in a list sized by the RBF *solver*
    count, so it can only be queried for poses below that count (the golden files show
    ``null`` for the others). Here every pose gets its list."""
    b = dna.behavior
    map_count = len(dna.definition.animated_map_names) if dna.definition is not None else 0
    result = []
    for controls in _pose_outputs(dna):
        if b is None:
            result.append(_EMPTY_U16)
            continue
        inputs = np.asarray(b.animated_maps.input_indices)[:map_count]
        outputs = np.asarray(b.animated_maps.output_indices)[:map_count]
        parts = [outputs[inputs == c] for c in controls]
        result.append(np.concatenate(parts).astype(np.uint16) if parts else _EMPTY_U16)
    return result


# ------------------------------------------------------------------------------------ ML

def ml_type_data(ml: Optional[MachineLearnedBehavior]) -> list[MLTypeData]:
    """The ML operation graph as the reader presents it: ``mlbe``'s type data when there is
    any, otherwise the legacy networks as one type with three operation sets (Gather of the
    net's inputs, MLP ``[net]``, Scatter to the net's outputs; op ``n`` of each set is net
    ``n``, all three sets using ``lodNeuralNetworkMapping``), or no type without networks
    (``dna-format.md`` 8.2)."""
    if ml is None:
        return []
    if ml.type_data:
        return list(ml.type_data)
    nets = ml.neural_networks
    if not nets:
        return []
    none = np.zeros(0, np.uint16)

    def op(kind: int, params, dep_set: Optional[int], dep_op: int) -> MLOperation:
        deps = (none, none) if dep_set is None else (np.array([dep_set], np.uint16), np.array([dep_op], np.uint16))
        return MLOperation(np.asarray(params, np.uint32), deps[0], deps[1], kind)

    gather = [op(1, net.input_indices, None, 0) for net in nets]
    mlp = [op(3, [n], 0, n) for n in range(len(nets))]
    scatter = [op(2, net.output_indices, 1, n) for n, net in enumerate(nets)]
    mapping = ml.lod_neural_network_mapping
    return [MLTypeData([mapping, mapping, mapping], [gather, mlp, scatter])]
