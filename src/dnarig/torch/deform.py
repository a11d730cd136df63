"""Mesh deformation in torch: blend shapes, linear blend skinning and normals (as
:mod:`dnarig.mesh.deform`), batched over frames.

Blend-shape deltas are a sparse ``(3V, C)`` matrix, so the blend costs one sparse product
(``torch.sparse.mm``, differentiable in the dense argument); skinning runs influence by
influence over the padded ``(V, I)`` skin weights, in the numpy kernel's order. Vertices
without influences keep their blended position.

Gradients: linear in the blend weights and skin matrices; normals are smooth except for a
vertex whose normal sum is zero (its normal is 0, with a zero gradient).
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import torch
from torch import nn

from .base import index_buffer, safe_divide, safe_sqrt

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
        rows = (np.asarray(mesh.delta_vertices, np.int64)[:, None] * 3 + np.arange(3)).reshape(-1)
        cols = np.repeat(chans, 3)
        blend = torch.sparse_coo_tensor(torch.from_numpy(np.stack([rows, cols])),
                                        torch.from_numpy(np.asarray(mesh.delta_values, np.float32).reshape(-1)),
                                        (3 * v, c), check_invariants=True).coalesce()
        self.register_buffer("blend", blend)
        sj, sw = np.asarray(mesh.skin_joints, np.int64), np.asarray(mesh.skin_weights, np.float32)
        self.register_buffer("skin_joints", index_buffer(sj))
        self.register_buffer("skin_weights", torch.from_numpy(sw.copy()))
        self.register_buffer("skinned", torch.from_numpy((sw != 0).any(axis=1)))
        self.register_buffer("positions", torch.from_numpy(pos.copy()))
        self.register_buffer("triangles", index_buffer(mesh.triangles))

    def blend_shapes(self, weights: torch.Tensor) -> torch.Tensor:
        """Neutral positions plus the weighted deltas: ``(N, C) -> (N, V, 3)``."""
        delta = torch.sparse.mm(self.blend, weights.reshape(-1, weights.shape[-1]).T)  # (3V, N)
        return self.positions + delta.T.reshape(weights.shape[:-1] + (self.vertex_count, 3))

    def skinning(self, positions: torch.Tensor, skin_matrices: torch.Tensor) -> torch.Tensor:
        """LBS of ``positions (N, V, 3)`` by ``skin_matrices (N, J, 4, 4)``, influence by
        influence as the numpy kernel sums them (``w * (M[0] . p + M[3])``)."""
        x, y, z = positions.unbind(-1)
        acc = torch.zeros_like(positions)
        for i in range(self.skin_joints.shape[1]):
            m = skin_matrices[..., self.skin_joints[:, i], :3, :]  # (N, V, 3, 4)
            moved = m[..., 0] * x[..., None] + m[..., 1] * y[..., None] + m[..., 2] * z[..., None] + m[..., 3]
            acc = acc + self.skin_weights[:, i, None] * moved
        return torch.where(self.skinned[:, None], acc, positions)

    def normals(self, positions: torch.Tensor) -> torch.Tensor:
        """Area-weighted vertex normals ``(N, V, 3)`` over the fan triangles (0 where none)."""
        p0, p1, p2 = (positions[..., self.triangles[:, k], :] for k in range(3))
        u, w = p1 - p0, p2 - p0
        ux, uy, uz = u.unbind(-1)
        vx, vy, vz = w.unbind(-1)
        n = torch.stack([uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx], -1)
        out = torch.zeros_like(positions)
        for k in range(3):
            out = out.index_add(-2, self.triangles[:, k], n)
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
