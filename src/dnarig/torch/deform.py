"""Mesh deformation in torch: blend shapes, linear blend skinning and normals (as
:mod:`dnarig.mesh.deform`), batched over frames.

Every stage is a product by a constant sparse matrix (:class:`.base.SparseMatrix`: CSR, its
transpose kept for the backward): blend-shape deltas ``(V, C)`` per coordinate, skin weights
``(V, J)`` blending the joints' 3x4 skin matrices per vertex (``sum_i w_i M_i``, then applied
once: the numpy kernel sums ``w_i (M_i p)`` influence by influence, a rounding apart), and the
triangle corners' gathers and scatters for the normals. Vertices without influences keep their
blended position.

Gradients: linear in the blend weights and skin matrices; normals are smooth except for a
vertex whose normal sum is zero (its normal is 0, with a zero gradient).
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import torch
from torch import nn

from .base import SparseMatrix, safe_divide, safe_sqrt

__all__ = ["TorchMesh"]


class TorchMesh(nn.Module):
    """One mesh ready to deform: ``TorchMesh(DeformableMesh.from_dna(dna, i), channels)``
    where ``channels`` is the rig's blend-shape channel count."""

    def __init__(self, mesh, channels: Optional[int] = None, joints: Optional[int] = None) -> None:
        super().__init__()
        pos = np.asarray(mesh.positions, np.float32)
        v = len(pos)
        self.vertex_count = v
        chans = np.asarray(mesh.delta_channels, np.int64)
        c = int(channels) if channels is not None else (int(chans.max()) + 1 if len(chans) else 0)
        self.channels = c
        dv = np.asarray(mesh.delta_vertices, np.int64)
        delta = np.asarray(mesh.delta_values, np.float32).reshape(len(dv), 3)
        self.blend = SparseMatrix(np.repeat(dv, 3) * 3 + np.tile(np.arange(3), len(dv)), np.repeat(chans, 3),
                                  delta.reshape(-1), (3 * v, c))
        sj, sw = np.asarray(mesh.skin_joints, np.int64), np.asarray(mesh.skin_weights, np.float32)
        j = int(joints) if joints is not None else (int(sj.max()) + 1 if sj.size else 0)
        used = sw != 0
        self.skin = SparseMatrix(np.nonzero(used)[0], sj[used], sw[used], (v, j))
        self.register_buffer("skinned", torch.from_numpy(used.any(axis=1)))
        self.register_buffer("positions", torch.from_numpy(pos.copy()))
        tri = np.asarray(mesh.triangles, np.int64)
        t = len(tri)
        self.triangle_count = t
        self.corners = nn.ModuleList(SparseMatrix(np.arange(t), tri[:, k], np.ones(t), (t, v)) for k in range(3))
        self.fans = SparseMatrix(tri.T.reshape(-1), np.tile(np.arange(t), 3), np.ones(3 * t), (v, t))

    def blend_shapes(self, weights: torch.Tensor) -> torch.Tensor:
        """Neutral positions plus the weighted deltas: ``(N, C) -> (N, V, 3)``."""
        delta = self.blend(weights[..., :, None])  # (..., 3V, 1)
        return self.positions + delta.reshape(weights.shape[:-1] + (self.vertex_count, 3))

    def skinning(self, positions: torch.Tensor, skin_matrices: torch.Tensor) -> torch.Tensor:
        """LBS of ``positions (N, V, 3)`` by ``skin_matrices (N, J, 4, 4)``: each vertex's
        weighted sum of its joints' matrices applied to it."""
        m = self.skin(skin_matrices[..., :3, :].reshape(skin_matrices.shape[:-2] + (12,)))  # (N, V, 12)
        m = m.reshape(m.shape[:-1] + (3, 4))
        moved = (m[..., :3] @ positions[..., None])[..., 0] + m[..., 3]
        return torch.where(self.skinned[:, None], moved, positions)

    def normals(self, positions: torch.Tensor) -> torch.Tensor:
        """Area-weighted vertex normals ``(N, V, 3)`` over the fan triangles (0 where none)."""
        p0, p1, p2 = (corner(positions) for corner in self.corners)
        u, w = p1 - p0, p2 - p0
        ux, uy, uz = u.unbind(-1)
        vx, vy, vz = w.unbind(-1)
        n = torch.stack([uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx], -1)
        out = self.fans(n)
        x, y, z = out.unbind(-1)
        length = safe_sqrt(x * x + y * y + z * z)
        return out * safe_divide(torch.ones_like(length), length)[..., None]  # 1/length once, as numpy

    def forward(self, blend_weights: Optional[torch.Tensor] = None, skin_matrices: Optional[torch.Tensor] = None,
                normals: bool = True):
        """``(positions, normals)`` ``(N, V, 3)`` (normals ``None`` when ``normals=False``)."""
        if blend_weights is not None:
            pos = self.blend_shapes(blend_weights)
        elif skin_matrices is not None:
            pos = self.positions.expand(skin_matrices.shape[:-3] + self.positions.shape)
        else:
            pos = self.positions
        if skin_matrices is not None:
            pos = self.skinning(pos.expand(skin_matrices.shape[:-3] + pos.shape[-2:]), skin_matrices)
        return pos, (self.normals(pos) if normals else None)
