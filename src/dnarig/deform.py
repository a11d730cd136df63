"""Mesh deformation from rig outputs: blend shapes, linear blend skinning, normals.

Arrays in, arrays out, in the spirit of smplx's ``lbs.py``; every step is vectorised over
vertices and over any leading batch axes (frames), with no per-vertex Python loop:

1. **Blend shapes.** The DNA's sparse targets are flattened at build time into three parallel
   arrays (``delta_values (K, 3)``, ``delta_vertices (K,)``, ``delta_channels (K,)``); the
   offset of vertex ``v`` is ``sum_k [delta_vertices[k] == v] * w[delta_channels[k]] *
   delta_values[k]``, accumulated with one ``bincount``. ``w`` is indexed by the rig's
   blend-shape channel index (:attr:`dnarig.Outputs.blend_shapes`).
2. **Linear blend skinning.** Skin weights are padded to ``(V, I)`` arrays (``I`` = the most
   influences any vertex has); a vertex moves to ``sum_i w_i * (S[j_i] @ [p, 1])`` with the
   skin matrices ``S = world(pose) @ inverse_bind`` of :mod:`dnarig.skeleton` (column-vector
   convention). Vertices with no influences keep their blended position.
3. **Normals.** Polygons are triangulated as fans ``(c0, ck, ck+1)``; each triangle's
   unnormalised cross product (twice its area, so the sum is area weighted) is added to its
   three corner vertices, then the sums are normalised. Normals are per *position* index
   (``(V, 3)``); index them with ``layout_positions`` for per-corner normals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ["DeformableMesh", "fan_triangles", "pad_skin_weights", "apply_blend_shapes",
           "linear_blend_skinning", "vertex_normals", "deform"]


def fan_triangles(face_offsets: np.ndarray, face_corners: np.ndarray) -> np.ndarray:
    """Fan triangulation of polygons given flat corner indices and ``offsets`` (``F + 1``
    entries): polygon ``f`` with corners ``c0..c(n-1)`` gives ``(c0, ck, ck+1)`` for
    ``k = 1..n-2``. Returns ``(T, 3)`` int64; polygons with fewer than 3 corners give none."""
    offsets = np.asarray(face_offsets, np.int64)
    corners = np.asarray(face_corners, np.int64)
    counts = np.maximum(np.diff(offsets) - 2, 0)
    total = int(counts.sum())
    face = np.repeat(np.arange(len(counts)), counts)
    first_tri = np.cumsum(counts) - counts
    k = np.arange(total) - first_tri[face] + 1
    base = offsets[:-1][face]
    return np.stack([corners[base], corners[base + k], corners[base + k + 1]], axis=-1)


def pad_skin_weights(weight_offsets: np.ndarray, weights: np.ndarray, joints: np.ndarray,
                     vertex_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Ragged per-vertex ``(weights, joints)`` -> padded ``joints (V, I)`` int64 and
    ``weights (V, I)`` float32. Padding has weight 0 and repeats the vertex's first joint
    (joint 0 for a vertex without influences), so a bad matrix elsewhere cannot leak in."""
    offsets = np.asarray(weight_offsets, np.int64)
    counts = np.diff(offsets)
    v_in = len(counts)
    width = max(int(counts.max()) if v_in else 0, 1)
    rows = np.repeat(np.arange(v_in), counts)
    cols = np.arange(len(rows)) - offsets[:-1][rows]
    w = np.zeros((vertex_count, width), np.float32)
    j = np.zeros((vertex_count, width), np.int64)
    keep = rows < vertex_count
    w[rows[keep], cols[keep]] = np.asarray(weights, np.float32)[keep]
    j[rows[keep], cols[keep]] = np.asarray(joints, np.int64)[keep]
    j = np.where(w != 0, j, j[:, :1])
    return j, w


def apply_blend_shapes(positions: np.ndarray, delta_values: np.ndarray, delta_vertices: np.ndarray,
                       delta_channels: np.ndarray, channel_weights: Optional[np.ndarray]) -> np.ndarray:
    """``positions (V, 3)`` plus the weighted sparse deltas; ``channel_weights (..., C)``
    gives ``(..., V, 3)`` float32 (``None``: the positions unchanged)."""
    pos = np.asarray(positions, np.float32)
    if channel_weights is None or len(delta_vertices) == 0:
        if channel_weights is None:
            return pos.copy()
        batch = np.shape(channel_weights)[:-1]
        return np.broadcast_to(pos, batch + pos.shape).copy()
    cw = np.asarray(channel_weights, np.float32)
    batch = cw.shape[:-1]
    flat = cw.reshape(-1, cw.shape[-1])
    b, v = flat.shape[0], pos.shape[0]
    contrib = flat[:, delta_channels, None] * np.asarray(delta_values, np.float32)   # (B, K, 3)
    bins = (np.arange(b)[:, None, None] * v + np.asarray(delta_vertices, np.int64)[None, :, None]) * 3 \
        + np.arange(3)[None, None, :]
    offsets = np.bincount(bins.ravel(), weights=contrib.ravel(), minlength=b * v * 3)
    offsets = offsets.astype(np.float32).reshape(batch + (v, 3))
    return pos + offsets


def linear_blend_skinning(positions: np.ndarray, skin_joints: np.ndarray, skin_weights: np.ndarray,
                          skin_matrices: np.ndarray) -> np.ndarray:
    """LBS of ``positions (..., V, 3)`` by column-vector ``skin_matrices (..., J, 4, 4)``
    (batch axes broadcast) with padded ``skin_joints``/``skin_weights (V, I)``. float32 out."""
    pos = np.asarray(positions, np.float64)
    mats = np.asarray(skin_matrices, np.float64)[..., :3, :]                   # (..., J, 3, 4)
    out = None
    for i in range(skin_weights.shape[1]):                                     # over influences
        m = mats[..., skin_joints[:, i], :, :]                                 # (..., V, 3, 4)
        moved = np.einsum("...ij,...j->...i", m[..., :3], pos) + m[..., 3]
        term = skin_weights[:, i, None].astype(np.float64) * moved
        out = term if out is None else out + term
    unskinned = ~np.any(skin_weights != 0, axis=1)
    if unskinned.any():
        out = np.where(unskinned[:, None], pos, out)
    return out.astype(np.float32)


def vertex_normals(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals ``(..., V, 3)`` float32 of ``positions (..., V, 3)`` over
    ``triangles (T, 3)``; vertices on no (non-degenerate) triangle get a zero normal."""
    pos = np.asarray(positions, np.float64)
    batch, v = pos.shape[:-2], pos.shape[-2]
    flat = pos.reshape(-1, v, 3)
    b = flat.shape[0]
    p0, p1, p2 = (flat[:, triangles[:, c]] for c in range(3))
    face_n = np.cross(p1 - p0, p2 - p0)                                        # (B, T, 3)
    corner_bins = (np.arange(b)[:, None, None] * v + triangles[None, :, :]) * 3   # (B, T, 3 corners)
    bins = corner_bins[..., None] + np.arange(3)                               # (B, T, 3, 3 comps)
    vals = np.broadcast_to(face_n[:, :, None, :], bins.shape)
    acc = np.bincount(bins.ravel(), weights=vals.ravel(), minlength=b * v * 3).reshape(b, v, 3)
    norm = np.linalg.norm(acc, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.where(norm > 0, acc / norm, 0.0)
    return n.astype(np.float32).reshape(batch + (v, 3))


@dataclass(frozen=True)
class DeformableMesh:
    """The precomputed arrays one mesh needs for :func:`deform`.

    ``positions (V, 3)`` float32 neutral positions; ``triangles (T, 3)`` position indices,
    fan-triangulated and ordered so the cross product follows the stored normals (cw files are
    flipped); ``delta_values/delta_vertices/delta_channels`` the flattened blend-shape targets;
    ``skin_joints/skin_weights (V, I)`` the padded skin weights."""

    positions: np.ndarray
    triangles: np.ndarray
    delta_values: np.ndarray
    delta_vertices: np.ndarray
    delta_channels: np.ndarray
    skin_joints: np.ndarray
    skin_weights: np.ndarray

    @classmethod
    def from_dna(cls, dna, mesh_index: int) -> "DeformableMesh":
        """Arrays for ``dna.geometry.meshes[mesh_index]``."""
        mesh = dna.geometry.meshes[mesh_index]
        pos = np.asarray(mesh.positions, np.float32).reshape(-1, 3)
        corners = np.asarray(mesh.layout_positions, np.int64)[np.asarray(mesh.faces.values, np.int64)]
        tris = fan_triangles(mesh.faces.offsets, corners)
        if getattr(dna.descriptor, "face_winding_order", 0) == 1:
            tris = tris[:, [0, 2, 1]]
        targets = mesh.blend_shape_targets or []
        if targets:
            values = np.concatenate([np.asarray(t.deltas, np.float32).reshape(-1, 3) for t in targets])
            verts = np.concatenate([np.asarray(t.vertex_indices, np.int64) for t in targets])
            chans = np.concatenate([np.full(len(t.vertex_indices), int(t.blend_shape_channel_index), np.int64)
                                    for t in targets])
        else:
            values, verts, chans = np.zeros((0, 3), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64)
        sw = mesh.skin_weights
        joints, weights = pad_skin_weights(sw.weights.offsets, sw.weights.values, sw.joint_indices.values,
                                           len(pos))
        return cls(pos, tris, values, verts, chans, joints, weights)

    def deform(self, blend_shape_weights: Optional[np.ndarray] = None,
               skin_matrices: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
        """Shorthand for :func:`deform` on this mesh."""
        return deform(self, blend_shape_weights, skin_matrices)


def deform(mesh: DeformableMesh, blend_shape_weights: Optional[np.ndarray] = None,
           skin_matrices: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """Blend shapes, then skinning, then normals: ``(positions, normals)``, each
    ``(..., V, 3)`` float32. ``blend_shape_weights (..., C)`` are the rig's channel values
    (``None``: no blend shapes); ``skin_matrices (..., J, 4, 4)`` come from
    :meth:`dnarig.skeleton.Skeleton.skin_matrices` (``None``: no skinning)."""
    pos = apply_blend_shapes(mesh.positions, mesh.delta_values, mesh.delta_vertices, mesh.delta_channels,
                             blend_shape_weights)
    if skin_matrices is not None:
        pos = linear_blend_skinning(pos, mesh.skin_joints, mesh.skin_weights, skin_matrices)
    return pos, vertex_normals(pos, mesh.triangles)
