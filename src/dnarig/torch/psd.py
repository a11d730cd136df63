"""PSD corrective controls (``riglogic-eval.md`` 6) in torch.

``v[R + k] = min(1, weight_k * prod(clamp01(v[c]) for c in cols_k))`` for the PSDs computed
at the LOD (all columns are read before any PSD is written); the others keep their value.

Gradients: zero through a column clamped at 0 or 1 from outside, and zero for a PSD whose
product exceeds 1 (its upper clamp). There is no lower clamp: negative weights pass.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .base import assign, index_buffer

__all__ = ["PSD"]


class PSD(nn.Module):
    """The PSD stage of a :class:`dnarig.Rig` at one LOD: ``forward(v (N, C)) -> v``."""

    def __init__(self, rig, lod: int) -> None:
        super().__init__()
        psds = rig.psds
        computed = psds.computed_at(lod) if psds is not None else np.zeros(0, np.int64)
        width = psds.columns.shape[1] if psds is not None else 0
        self.width = int(width)
        columns = psds.columns[computed] if psds is not None else np.zeros((0, 0), np.int64)
        arity = psds.arity[computed] if psds is not None else np.zeros(0, np.int64)
        # unused column slots read an appended constant 1 (the control vector's width)
        used = np.arange(self.width)[None, :] < arity[:, None]
        self.register_buffer("columns", index_buffer(np.where(used, columns, rig.layout.controls)))
        self.register_buffer("weights", torch.from_numpy(np.array(psds.weights[computed] if psds is not None
                                                                  else np.zeros(0, np.float32))))
        self.register_buffer("targets", index_buffer(computed + (psds.offset if psds is not None else 0)))

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        if not self.targets.numel():
            return v
        ones = torch.ones((), dtype=v.dtype, device=v.device).expand(v.shape[:-1] + (1,))
        x = torch.cat([torch.clamp(v, 0.0, 1.0), ones], -1)[..., self.columns]  # (N, P, W)
        y = self.weights * x[..., 0]
        for k in range(1, self.width):  # the reference's order: weight, then each column
            y = y * x[..., k]
        return assign(v, self.targets, torch.clamp(y, max=1.0))
