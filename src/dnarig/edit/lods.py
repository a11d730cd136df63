"""``set_lods``: keep some LODs, renumbered from 0, each evaluating as it did."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from dnarig.dna.lods import filter_lods
from dnarig.dna.model import DNA, LODMapping
from dnarig.rig.stages.joint_groups import split_group
from dnarig.errors import EditError


def _kept(mapping: LODMapping, keep: Sequence[int], n: int) -> np.ndarray:
    """``old -> new`` index map ``(n,)`` of the elements the kept LODs use (-1 for the rest)."""
    used = np.zeros(n, bool)
    for lod in keep:
        idx = np.asarray(mapping.for_lod(lod), np.int64)
        used[idx[idx < n]] = True
    new = np.cumsum(used, dtype=np.int64) - 1
    new[~used] = -1
    return new


_MLP = 3


def freeze_column_order(dna: DNA, lod_count: int) -> None:
    """Store each joint group's columns in the order RigLogic evaluates them at the current
    LODs. That order (a LOD-prefix order) survives dropping LODs, so the quaternion joints,
    whose per-column rotations are multiplied in column order, evaluate as they did. (Linear
    rows sum in an order fixed by their control indices: any column order evaluates alike.)"""
    d = dna.definition
    quaternion = dna.joint_behavior_metadata.rotation_representation(len(d.joint_names)) == 1
    for g in dna.behavior.joint_groups:
        if len(g.input_indices) < 2:
            continue
        quat = split_group(g, quaternion, lod_count, (0.0, 0.0, 0.0))[1]
        position = {int(c): k for k, c in enumerate(np.asarray(g.input_indices))}
        order = [position[int(c)] for c in quat.inputs]
        placed = set(order)
        order += [k for k in range(len(g.input_indices)) if k not in placed]
        if order != list(range(len(order))):
            g.values = np.ascontiguousarray(g.matrix[:, order]).reshape(-1)
            g.input_indices = np.asarray(g.input_indices)[order].copy()


def _keep_mlp_rows(dna: DNA, keep: Sequence[int], lod_count: int) -> None:
    """MLP operations with per-LOD row counts (``[net, rows of layer k at LOD l at
    1 + k * lod_count + l]``) keep the kept LODs' counts."""
    for td in dna.ml.type_data if dna.ml is not None else []:
        for ops in td.operations:
            for op in ops:
                p = np.asarray(op.parameters)
                if int(op.operation_type) == _MLP and len(p) > 1 and (len(p) - 1) % lod_count == 0:
                    rows = p[1:].reshape(-1, lod_count)[:, keep]
                    op.parameters = np.concatenate([p[:1], rows.reshape(-1)]).astype(p.dtype)


def set_lods(dna: DNA, keep: Sequence[int]) -> DNA:
    """Keep the LODs ``keep`` (ascending, distinct): they become LODs 0, 1, ... with the
    names, rows, meshes and targets they used (in place; returns ``dna``).

    Unlike the reader's LOD filter (which keeps the reference's numbering quirks), blend
    shape and animated map outputs and target channels are renumbered with their names."""
    keep = [int(k) for k in keep] if isinstance(keep, (list, tuple)) else None
    n = dna.lod_count
    if not keep or keep != sorted(set(keep)) or keep[0] < 0 or keep[-1] >= n:
        raise EditError(f"keep must be a non-empty ascending list of distinct LODs in 0..{n - 1}, got {keep!r}")
    if keep == list(range(n)):
        return dna
    d, b = dna.definition, dna.behavior
    channels = _kept(d.lod_blend_shape_mapping, keep, len(d.blend_shape_channel_names))
    maps = _kept(d.lod_animated_map_mapping, keep, len(d.animated_map_names))
    _keep_mlp_rows(dna, keep, n)
    if b is not None and dna.joint_behavior_metadata is not None:
        freeze_column_order(dna, n)
    filter_lods(dna, keep)
    if b is not None:
        for attr, new in (("blend_shape_output_indices", channels), (None, maps)):
            holder = b if attr else b.animated_maps
            name = attr or "output_indices"
            out = new[np.asarray(getattr(holder, name), np.int64)]
            if (out < 0).any():
                raise EditError(f"a behaviour row of a kept LOD drives an element no kept LOD uses ({name})")
            setattr(holder, name, out.astype(np.uint16))
    if dna.geometry is not None:
        for mesh in dna.geometry.meshes:
            for t in mesh.blend_shape_targets:
                t.blend_shape_channel_index = int(channels[int(t.blend_shape_channel_index)])
    return dna
