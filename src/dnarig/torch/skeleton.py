"""Skeleton and forward kinematics in torch (as :class:`dnarig.rig.skeleton.Skeleton`, column
vectors: ``world[j] = world[parent[j]] @ local[j]``), level by level over the hierarchy.

Local poses compose the neutral values with the rig's deltas: ``t = neutral_t + dt``,
``s = 1 + ds``, Euler ``neutral_euler + d_euler`` or quaternion ``R_neutral @ R(dq)``.
Gradients are smooth (``sin``/``cos`` and products; a zero quaternion has none).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from .base import index_buffer
from .rotations import euler_to_matrix, quaternion_matrices

__all__ = ["TorchSkeleton"]


class TorchSkeleton(nn.Module):
    """Forward kinematics of a :class:`dnarig.rig.skeleton.Skeleton` (``rig.skeleton``)."""

    def __init__(self, skeleton) -> None:
        super().__init__()
        self.sequence, self.signs = skeleton.rotation_sequence, skeleton.rotation_signs
        self.degrees = skeleton.rotation_in_degrees
        self.joint_count = skeleton.joint_count
        self.register_buffer("neutral_translations", torch.from_numpy(np.array(skeleton.neutral_translations)))
        self.register_buffer("neutral_rotations", torch.from_numpy(np.array(skeleton.neutral_rotations)))
        # float64 data kept out of the buffers (``.to(dtype)`` would round them), per device
        self._float64 = {"neutral_matrices": np.array(skeleton._neutral_rotation_matrices, np.float64),
                         "inverse_bind": skeleton.inverse_bind_matrices()}
        self._cache: dict = {}
        self.levels = len(skeleton.levels)
        for k, idx in enumerate(skeleton.levels):
            self.register_buffer(f"level{k}", index_buffer(idx))
            self.register_buffer(f"parent{k}", index_buffer(skeleton.parents[idx]))

    def float64(self, name: str, device: torch.device) -> torch.Tensor:
        """The float64 array ``name`` (neutral rotation matrices, inverse bind matrices) on ``device``."""
        key = (name, device)
        if key not in self._cache:
            self._cache[key] = torch.from_numpy(self._float64[name]).to(device)
        return self._cache[key]

    def rotation_matrices(self, euler: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
        """Euler angles in the DNA unit ``(..., 3)`` -> column-vector rotations ``(..., 3, 3)``,
        the trigonometry in ``dtype`` (the numpy skeleton's float32 angles)."""
        e = euler * (math.pi / 180.0) if self.degrees else euler
        return euler_to_matrix(e.to(dtype), self.sequence, self.signs).transpose(-1, -2).to(euler.dtype)

    def local_matrices(self, deltas: torch.Tensor) -> torch.Tensor:
        """``(..., J, 4, 4)`` float64 from joint deltas ``(..., J, 9)`` (Euler) or ``(..., J, 10)``."""
        d = deltas.to(torch.float64)
        t = self.neutral_translations.to(torch.float64) + d[..., 0:3]
        if d.shape[-1] == 9:
            rot = self.rotation_matrices(self.neutral_rotations.to(torch.float64) + d[..., 3:6], deltas.dtype)
        else:
            rot = self.float64("neutral_matrices", d.device) @ quaternion_matrices(d[..., 3:7])
        s = 1.0 + d[..., -3:]
        top = torch.cat([rot * s[..., None, :], t[..., None]], -1)
        bottom = torch.zeros(top.shape[:-2] + (1, 4), dtype=top.dtype, device=top.device)
        bottom[..., 0, 3] = 1
        return torch.cat([top, bottom], -2)

    def world_matrices(self, local: torch.Tensor) -> torch.Tensor:
        """Forward kinematics over ``local (..., J, 4, 4)``."""
        world = local
        for k in range(1, self.levels):
            idx, parents = getattr(self, f"level{k}"), getattr(self, f"parent{k}")
            world = world.index_copy(-3, idx, world[..., parents, :, :] @ local[..., idx, :, :])
        return world

    def skin_matrices(self, deltas: torch.Tensor) -> torch.Tensor:
        """``world(pose) @ inverse_bind`` ``(..., J, 4, 4)``: bind-pose points to posed ones.

        The local matrices and the chain of products are float64 whatever the input dtype (as
        in the numpy skeleton): in float32 the rounding would grow with the hierarchy's depth."""
        world = self.world_matrices(self.local_matrices(deltas))
        return (world @ self.float64("inverse_bind", world.device)).to(deltas.dtype)
