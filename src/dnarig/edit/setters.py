"""Setters for the neutral pose and the geometry: neutral joints, vertex positions, skin
weights, blend shape deltas; pruning of small deltas."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from dnarig.dna.model import DNA, BlendShapeTarget, Mesh
from dnarig.errors import EditError
from dnarig.edit.indices import find, skin_from_triplets


def mesh_of(dna: DNA, mesh: Any) -> tuple[int, Mesh]:
    """The index and geometry of ``mesh`` (a name or an index)."""
    m = find(dna.definition.mesh_names, mesh, "mesh")
    if dna.geometry is None or m >= len(dna.geometry.meshes):
        raise EditError(f"mesh {dna.definition.mesh_names[m]!r} has no geometry loaded")
    return m, dna.geometry.meshes[m]


def checked_array(value: Any, shape: tuple, what: str) -> np.ndarray:
    """``value`` as a finite float64 array of ``shape`` (``-1`` = any length)."""
    a = np.asarray(value, np.float64)
    if a.ndim != len(shape) or any(s not in (-1, n) for s, n in zip(shape, a.shape)):
        want = " x ".join("N" if s == -1 else str(s) for s in shape)
        raise EditError(f"{what} must have shape ({want}), got {a.shape}")
    if not np.isfinite(a).all():
        raise EditError(f"{what} must be finite (found NaN or infinity)")
    return a


def set_neutral_joint(dna: DNA, name: str, translation: Optional[Sequence[float]] = None,
                      rotation: Optional[Sequence[float]] = None) -> DNA:
    """Set joint ``name``'s neutral ``translation`` (relative to its parent) and/or
    ``rotation`` (Euler, the rig's unit) ``[x, y, z]`` (in place; returns ``dna``)."""
    if translation is None and rotation is None:
        raise EditError("set_neutral_joint needs 'translation' and/or 'rotation'")
    d = dna.definition
    j = find(d.joint_names, name, "joint")
    for value, attr in ((translation, "neutral_joint_translations"), (rotation, "neutral_joint_rotations")):
        if value is not None:
            v = checked_array(value, (3,), attr.split("_")[-1])
            arr = np.asarray(getattr(d, attr), np.float32).copy()
            arr[j] = v.astype(np.float32)
            setattr(d, attr, arr)
    return dna


def set_vertex_positions(dna: DNA, mesh: Any, positions: Any) -> DNA:
    """Replace the vertex positions of ``mesh`` (name or index) by ``positions`` ``(V, 3)``,
    ``V`` the mesh's vertex count (in place; returns ``dna``)."""
    m, g = mesh_of(dna, mesh)
    p = checked_array(positions, (len(g.positions), 3), f"positions of mesh {dna.definition.mesh_names[m]!r}")
    g.positions = p.astype(np.float32)
    return dna


def set_skin_weights(dna: DNA, mesh: Any, weights: Any) -> DNA:
    """Replace the skin weights of ``mesh`` by ``weights``: ``(V, J)`` per vertex and joint,
    a dense array or a ``scipy.sparse`` matrix, non-negative with a positive sum per vertex.
    Each vertex's weights are normalised to sum 1 (in place; returns ``dna``)."""
    m, g = mesh_of(dna, mesh)
    V, J = len(g.positions), len(dna.definition.joint_names)
    what = f"skin weights of mesh {dna.definition.mesh_names[m]!r}"
    if hasattr(weights, "tocoo"):  # a scipy.sparse matrix (scipy is only needed for these)
        coo = weights.tocoo()
        if coo.shape != (V, J):
            raise EditError(f"{what} must have shape ({V} x {J}), got {coo.shape}")
        row, col, w = np.asarray(coo.row, np.int64), np.asarray(coo.col, np.int64), np.asarray(coo.data, np.float64)
    else:
        dense = checked_array(weights, (V, J), what)
        row, col = np.nonzero(dense)
        w = dense[row, col]
    if not np.isfinite(w).all() or (w < 0).any():
        raise EditError(f"{what} must be finite and non-negative")
    nz = w > 0
    vid, jid, w = row[nz], col[nz], w[nz]
    empty = np.setdiff1d(np.arange(V), vid)
    if len(empty):
        raise EditError(f"{what}: {len(empty)} vertices have no weight (first: vertex {int(empty[0])})")
    g.skin_weights = skin_from_triplets(V, vid, jid, w)
    g.maximum_influence_per_vertex = int(np.bincount(vid, minlength=V).max(initial=0))
    return dna


def set_blend_shape_deltas(dna: DNA, mesh: Any, blend_shape: Any, deltas: Any) -> DNA:
    """Set the deltas of blend shape ``blend_shape`` on ``mesh`` to ``deltas`` ``(V, 3)``
    (one row per vertex; zero rows are not stored). A target is added (with its mesh/channel
    mapping entry) when the mesh had none for that channel (in place; returns ``dna``)."""
    m, g = mesh_of(dna, mesh)
    d = dna.definition
    c = find(d.blend_shape_channel_names, blend_shape, "blend shape")
    a = checked_array(deltas, (len(g.positions), 3), f"deltas of {d.blend_shape_channel_names[c]!r} "
                                               f"on mesh {d.mesh_names[m]!r}").astype(np.float32)
    rows = np.nonzero((a != 0).any(axis=1))[0]
    target = BlendShapeTarget(a[rows].copy(), rows.astype(np.uint32), c)
    at = [i for i, t in enumerate(g.blend_shape_targets) if int(t.blend_shape_channel_index) == c]
    if at:
        g.blend_shape_targets[at[0]] = target
    else:
        g.blend_shape_targets.append(target)
        pairs = set(zip(np.asarray(d.mesh_blend_shape_mesh_indices).tolist(),
                        np.asarray(d.mesh_blend_shape_channel_indices).tolist()))
        if (m, c) not in pairs:
            d.mesh_blend_shape_mesh_indices = np.append(d.mesh_blend_shape_mesh_indices, m).astype(np.uint16)
            d.mesh_blend_shape_channel_indices = np.append(d.mesh_blend_shape_channel_indices, c).astype(np.uint16)
    return dna


def prune_blend_shape_deltas(dna: DNA, threshold: float) -> DNA:
    """Drop every blend shape delta whose length is below ``threshold`` (rig units); the
    others stay as they are (in place; returns ``dna``)."""
    if not isinstance(threshold, (int, float, np.floating, np.integer)) or not np.isfinite(threshold) \
            or threshold < 0:
        raise EditError(f"threshold must be a non-negative number, got {threshold!r}")
    for g in dna.geometry.meshes if dna.geometry is not None else []:
        for t in g.blend_shape_targets:
            deltas = np.asarray(t.deltas).reshape(-1, 3)
            keep = np.linalg.norm(deltas.astype(np.float64), axis=1) >= threshold
            if not keep.all():
                t.deltas = deltas[keep].copy()
                t.vertex_indices = np.asarray(t.vertex_indices)[keep].copy()
    return dna
