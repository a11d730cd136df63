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
        self.register_buffer("columns", index_buffer(columns))
        self.register_buffer("used", torch.from_numpy(np.arange(self.width)[None, :] < arity[:, None]))
        self.register_buffer("weights", torch.from_numpy(np.array(psds.weights[computed] if psds is not None
                                                                  else np.zeros(0, np.float32))))
        self.register_buffer("targets", index_buffer(computed + (psds.offset if psds is not None else 0)))

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        if not self.targets.numel():
            return v
        x = torch.clamp(v[..., self.columns], 0.0, 1.0)  # (N, P, W)
        y = self.weights.expand(x.shape[:-1])
        for k in range(self.width):  # the reference's order: weight, then each column
            y = y * torch.where(self.used[:, k], x[..., k], torch.ones_like(x[..., k]))
        return assign(v, self.targets, torch.clamp(y, max=1.0))
