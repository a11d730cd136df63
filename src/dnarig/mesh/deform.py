"""Mesh deformation from rig outputs: blend shapes, linear blend skinning, normals.

Arrays in, arrays out, batched over any leading axes (frames); the loops are numba kernels
(:mod:`dnarig.mesh.deform_kernels`) in float32, one pass per frame, so N frames in one call give
exactly the N single-frame results:

1. **Blend shapes.** The DNA's sparse targets are flattened into three parallel arrays
   (``delta_values (K, 3)``, ``delta_vertices (K,)``, ``delta_channels (K,)``) and grouped by
   channel (CSR); a frame adds ``w[c] * delta`` for the deltas of every channel ``c`` whose
   weight is non-zero, so the cost follows the active channels. ``w`` is indexed by the rig's
   blend-shape channel index (:attr:`dnarig.Outputs.blend_shapes`).
2. **Linear blend skinning.** Skin weights are padded to ``(V, I)`` arrays (``I`` = the most
   influences any vertex has; padding has weight 0 and is skipped); a vertex moves to
   ``sum_i w_i * (S[j_i] @ [p, 1])`` with the skin matrices ``S = world(pose) @ inverse_bind``
   of :mod:`dnarig.rig.skeleton` (column-vector convention), used as ``(J, 3, 4)`` float32.
   Vertices with no influences keep their blended position.
3. **Normals.** Polygons are triangulated as fans ``(c0, ck, ck+1)``; each triangle's
   unnormalised cross product (twice its area, so the sum is area weighted) is added to its
   three corner vertices, then the sums are normalised. Normals are per *position* index
   (``(V, 3)``); index them with ``layout_positions`` for per-corner normals.

:func:`pose` runs all of it from a :class:`dnarig.Outputs` of either rotation mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Optional

import numpy as np

from dnarig.mesh.deform_kernels import deform_frames, normals_frames

__all__ = ["DeformableMesh", "fan_triangles", "pad_skin_weights", "channel_csr", "skin_arrays",
           "apply_blend_shapes",
           "linear_blend_skinning", "vertex_normals", "deform", "pose"]

_F32, _I64 = np.float32, np.int64


def fan_triangles(face_offsets: np.ndarray, face_corners: np.ndarray) -> np.ndarray:
    """Fan triangulation of polygons given flat corner indices and ``offsets`` (``F + 1``
    entries): polygon ``f`` with corners ``c0..c(n-1)`` gives ``(c0, ck, ck+1)`` for
    ``k = 1..n-2``. Returns ``(T, 3)`` int64; polygons with fewer than 3 corners give none."""
    offsets = np.asarray(face_offsets, _I64)
    corners = np.asarray(face_corners, _I64)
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
    offsets = np.asarray(weight_offsets, _I64)
    counts = np.diff(offsets)
    v_in = len(counts)
    width = max(int(counts.max()) if v_in else 0, 1)
    rows = np.repeat(np.arange(v_in), counts)
    cols = np.arange(len(rows)) - offsets[:-1][rows]
    w = np.zeros((vertex_count, width), _F32)
    j = np.zeros((vertex_count, width), _I64)
    keep = rows < vertex_count
    w[rows[keep], cols[keep]] = np.asarray(weights, _F32)[keep]
    j[rows[keep], cols[keep]] = np.asarray(joints, _I64)[keep]
    j = np.where(w != 0, j, j[:, :1])
    return j, w


def channel_csr(delta_values: np.ndarray, delta_vertices: np.ndarray, delta_channels: np.ndarray,
                vertex_count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group flattened blend-shape deltas by channel: ``(offsets (C + 1,), vertices (K,),
    values (K, 3))`` with channel ``c``'s deltas at ``offsets[c]:offsets[c + 1]`` (``C`` = the
    highest channel + 1), in their original order within a channel. Raises ValueError for a
    vertex outside ``[0, vertex_count)`` or a negative channel."""
    values = np.ascontiguousarray(np.asarray(delta_values, _F32).reshape(-1, 3))
    vertices = np.ascontiguousarray(delta_vertices, _I64)
    channels = np.asarray(delta_channels, _I64)
    if not (len(values) == len(vertices) == len(channels)):
        raise ValueError("delta_values, delta_vertices and delta_channels must have the same length")
    if len(vertices) and (vertices.min() < 0 or vertices.max() >= vertex_count or channels.min() < 0):
        raise ValueError("blend-shape delta vertex or channel index out of range")
    if np.any(np.diff(channels) < 0):
        order = np.argsort(channels, kind="stable")
        channels, vertices, values = channels[order], vertices[order], values[order]
    count = int(channels[-1]) + 1 if len(channels) else 0
    offsets = np.searchsorted(channels, np.arange(count + 1)).astype(_I64)
    return offsets, vertices, values


def _frames(a: np.ndarray, batch: tuple, tail: tuple) -> np.ndarray:
    """``a (..., *tail)`` as a C-contiguous ``(B, *tail)`` float32 array for the kernels:
    ``B = 1`` when ``a`` has no batch elements of its own to spread (it is shared by every
    frame), else ``prod(batch)`` (broadcast against ``batch`` when needed)."""
    a = np.asarray(a, _F32)
    own = a.shape[:a.ndim - len(tail)]
    if int(np.prod(own, dtype=_I64)) == 1:
        return np.ascontiguousarray(a.reshape((1,) + tail))
    return np.ascontiguousarray(np.broadcast_to(a, batch + tail).reshape((-1,) + tail))


def _skin_tail(skin_matrices: np.ndarray) -> np.ndarray:
    """``(..., J, 4, 4)`` or ``(..., J, 3, 4)`` skin matrices -> their top three rows, float32."""
    m = np.asarray(skin_matrices)
    if m.ndim < 3 or m.shape[-2:] not in ((4, 4), (3, 4)):
        raise ValueError(f"skin matrices must have shape (..., J, 4, 4) or (..., J, 3, 4), got {m.shape}")
    return m[..., :3, :].astype(_F32, copy=False)


def skin_arrays(skin_joints: np.ndarray, skin_weights: np.ndarray,
                vertex_count: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Padded skin weights as the kernels take them: ``(joints (V, I) int64, weights (V, I)
    float32, top)`` with ``top`` the highest joint index that carries weight (-1: none), which
    the skin matrices must cover. Raises ValueError for mismatched shapes or a negative joint."""
    joints = np.ascontiguousarray(skin_joints, _I64)
    weights = np.ascontiguousarray(skin_weights, _F32)
    if joints.ndim != 2 or joints.shape != weights.shape or joints.shape[0] != vertex_count:
        raise ValueError(f"skin joints/weights must both be ({vertex_count}, I), got {joints.shape}, {weights.shape}")
    used = joints[weights != 0]
    if used.size and used.min() < 0:
        raise ValueError("negative skin joint index")
    return joints, weights, int(used.max()) if used.size else -1


_NO_CHANNELS = np.zeros((0, 0), _F32)
_NO_MATRICES = np.zeros((0, 0, 3, 4), _F32)
_NO_SKIN = (np.zeros((0, 1), _I64), np.zeros((0, 1), _F32), -1)
_NO_TRIANGLES = np.zeros((0, 3), _I64)
_NO_BLEND = (np.zeros(1, _I64), np.zeros(0, _I64), np.zeros((0, 3), _F32))


def _run(base: np.ndarray, blend: tuple, channel_weights: Optional[np.ndarray], skin: tuple,
         skin_matrices: Optional[np.ndarray], triangles: Optional[np.ndarray],
         base_batch: tuple = ()) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """Validate and broadcast the inputs of :func:`deform_frames`, run it, and shape the
    results ``(..., V, 3)``. ``base`` is ``base_batch + (V, 3)``; ``blend`` is a
    :func:`channel_csr` triple, ``skin`` a :func:`skin_arrays` triple."""
    v = base.shape[-2]
    shapes = [base_batch]
    if channel_weights is not None:
        cw = np.asarray(channel_weights, _F32)
        if cw.ndim < 1 or cw.shape[-1] < len(blend[0]) - 1:
            raise ValueError(f"blend-shape weights need at least {len(blend[0]) - 1} channels, got shape {cw.shape}")
        shapes.append(cw.shape[:-1])
    if skin_matrices is not None:
        mats = _skin_tail(skin_matrices)
        if skin[2] >= mats.shape[-3]:
            raise ValueError(f"skin joint {skin[2]} out of range for {mats.shape[-3]} skin matrices")
        shapes.append(mats.shape[:-3])
    batch = np.broadcast_shapes(*shapes)
    n = int(np.prod(batch, dtype=_I64))
    cw_in = _NO_CHANNELS if channel_weights is None else _frames(cw, batch, cw.shape[-1:])
    mats_in = _NO_MATRICES if skin_matrices is None else _frames(mats, batch, mats.shape[-3:])
    positions = np.empty((n, v, 3), _F32)
    normals = np.empty((n if triangles is not None else 0, v, 3), _F32)
    deform_frames(_frames(base, batch, (v, 3)), *blend, cw_in, skin[0], skin[1], mats_in,
                  _NO_TRIANGLES if triangles is None else triangles, positions, normals)
    out_shape = batch + (v, 3)
    return positions.reshape(out_shape), None if triangles is None else normals.reshape(out_shape)


def apply_blend_shapes(positions: np.ndarray, delta_values: np.ndarray, delta_vertices: np.ndarray,
                       delta_channels: np.ndarray, channel_weights: Optional[np.ndarray]) -> np.ndarray:
    """``positions (V, 3)`` plus the weighted sparse deltas; ``channel_weights (..., C)``
    gives ``(..., V, 3)`` float32 (``None``: the positions unchanged)."""
    pos = np.asarray(positions, _F32)
    blend = channel_csr(delta_values, delta_vertices, delta_channels, len(pos))
    return _run(pos, blend, channel_weights, _NO_SKIN, None, None)[0]


def linear_blend_skinning(positions: np.ndarray, skin_joints: np.ndarray, skin_weights: np.ndarray,
                          skin_matrices: np.ndarray) -> np.ndarray:
    """LBS of ``positions (..., V, 3)`` by column-vector ``skin_matrices (..., J, 4, 4)`` (or
    ``(..., J, 3, 4)``; batch axes broadcast) with padded ``skin_joints``/``skin_weights
    (V, I)``. float32 out."""
    pos = np.asarray(positions, _F32)
    skin = skin_arrays(skin_joints, skin_weights, pos.shape[-2])
    return _run(pos, _NO_BLEND, None, skin, skin_matrices, None, pos.shape[:-2])[0]


def _checked_triangles(triangles: np.ndarray, vertex_count: int) -> np.ndarray:
    tris = np.ascontiguousarray(triangles, _I64)
    if tris.ndim != 2 or tris.shape[1] != 3:
        raise ValueError(f"triangles must have shape (T, 3), got {tris.shape}")
    if tris.size and (tris.min() < 0 or tris.max() >= vertex_count):
        raise ValueError("triangle vertex index out of range")
    return tris


def vertex_normals(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals ``(..., V, 3)`` float32 of ``positions (..., V, 3)`` over
    ``triangles (T, 3)``; vertices on no (non-degenerate) triangle get a zero normal."""
    pos = np.asarray(positions, _F32)
    tris = _checked_triangles(triangles, pos.shape[-2])
    flat = np.ascontiguousarray(pos.reshape((-1,) + pos.shape[-2:]))
    out = np.empty_like(flat)
    normals_frames(flat, tris, out)
    return out.reshape(pos.shape)


@dataclass(frozen=True)
class DeformableMesh:
    """The precomputed arrays one mesh needs for :func:`deform`.

    ``positions (V, 3)`` float32 neutral positions; ``triangles (T, 3)`` position indices,
    fan-triangulated and ordered so the cross product follows the stored normals (cw files are
    flipped); ``delta_values/delta_vertices/delta_channels`` the flattened blend-shape targets
    (from :meth:`from_dna`: grouped by channel, ascending); ``skin_joints/skin_weights (V, I)``
    the padded skin weights."""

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
        pos = np.asarray(mesh.positions, _F32).reshape(-1, 3)
        corners = np.asarray(mesh.layout_positions, _I64)[np.asarray(mesh.faces.values, _I64)]
        tris = fan_triangles(mesh.faces.offsets, corners)
        if getattr(dna.descriptor, "face_winding_order", 0) == 1:
            tris = tris[:, [0, 2, 1]]
        targets = mesh.blend_shape_targets or []
        values = [np.asarray(t.deltas, _F32).reshape(-1, 3) for t in targets]
        verts = [np.asarray(t.vertex_indices, _I64) for t in targets]
        chans = [np.full(len(t.vertex_indices), int(t.blend_shape_channel_index), _I64) for t in targets]
        offsets, verts, values = channel_csr(np.concatenate(values or [np.zeros((0, 3), _F32)]),
                                             np.concatenate(verts or [np.zeros(0, _I64)]),
                                             np.concatenate(chans or [np.zeros(0, _I64)]), len(pos))
        chans = np.repeat(np.arange(len(offsets) - 1, dtype=_I64), np.diff(offsets))
        sw = mesh.skin_weights
        joints, weights = pad_skin_weights(sw.weights.offsets, sw.weights.values, sw.joint_indices.values,
                                           len(pos))
        return cls(pos, np.ascontiguousarray(tris), values, verts, chans, joints, weights)

    @cached_property
    def _blend(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return channel_csr(self.delta_values, self.delta_vertices, self.delta_channels, len(self.positions))

    @cached_property
    def _skin(self) -> tuple[np.ndarray, np.ndarray, int]:
        return skin_arrays(self.skin_joints, self.skin_weights, len(self.positions))

    @cached_property
    def _triangles(self) -> np.ndarray:
        return _checked_triangles(self.triangles, len(self.positions))

    def deform(self, blend_shape_weights: Optional[np.ndarray] = None, skin_matrices: Optional[np.ndarray] = None,
               normals: bool = True) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """Shorthand for :func:`deform` on this mesh."""
        return deform(self, blend_shape_weights, skin_matrices, normals)


def deform(mesh: DeformableMesh, blend_shape_weights: Optional[np.ndarray] = None,
           skin_matrices: Optional[np.ndarray] = None,
           normals: bool = True) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """Blend shapes, then skinning, then normals: ``(positions, normals)``, each
    ``(..., V, 3)`` float32 (normals ``None`` when ``normals=False``). ``blend_shape_weights
    (..., C)`` are the rig's channel values (``None``: no blend shapes); ``skin_matrices (...,
    J, 4, 4)`` (or ``(..., J, 3, 4)``) come from :meth:`dnarig.rig.skeleton.Skeleton.skin_matrices`
    (``None``: no skinning). The two batch shapes broadcast."""
    return _run(np.asarray(mesh.positions, _F32), mesh._blend, blend_shape_weights, mesh._skin, skin_matrices,
                mesh._triangles if normals else None)


def pose(mesh: DeformableMesh, skeleton, outputs, normals: bool = True) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """Posed ``(positions, normals)`` ``(..., V, 3)`` of ``mesh`` for rig ``outputs``
    (:class:`dnarig.Outputs` of either rotation mode, any batch shape): the blend shapes by
    the mesh's channel indices and the skin matrices of ``skeleton``
    (:class:`dnarig.rig.skeleton.Skeleton`) for ``outputs.joints``; a rig evaluated without
    joints leaves the mesh unskinned."""
    return deform(mesh, outputs.blend_shapes, skeleton.outputs_skin_matrices(outputs), normals)
