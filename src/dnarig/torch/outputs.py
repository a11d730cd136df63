"""Blend-shape channels and animated maps (``riglogic-eval.md`` 10, 11) in torch.

Blend shapes copy control values (no clamp: the gradient is 1 for a driven channel, 0 for the
others); animated maps are a conditional table over the control vector (:mod:`.gui_to_raw`,
with its clamps' zero gradients).
"""

from __future__ import annotations

import torch
from torch import nn

from .base import index_buffer, last_wins
from .gui_to_raw import ConditionalTable

__all__ = ["BlendShapes", "AnimatedMaps"]


class BlendShapes(nn.Module):
    """``bs[out[i]] = v[in[i]]`` for the LOD's rows (the last of duplicate outputs wins)."""

    def __init__(self, rig, lod: int) -> None:
        super().__init__()
        stage = rig.blend_shapes
        self.channels = rig.layout.blend_shapes if stage is not None else 0
        rows = int(stage.rows[lod]) if stage is not None else 0
        outs = stage.outputs[:rows] if stage is not None else []
        keep = last_wins(outs)
        self.register_buffer("inputs", index_buffer(stage.inputs[:rows][keep] if stage is not None else []))
        self.register_buffer("outputs", index_buffer(outs[keep] if stage is not None else []))

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        out = v.new_zeros(v.shape[:-1] + (self.channels,))
        return out.index_copy(-1, self.outputs, v[..., self.inputs]) if self.outputs.numel() else out


class AnimatedMaps(nn.Module):
    """The animated-map table over the control vector, its first ``rows[lod]`` rows."""

    def __init__(self, rig, lod: int) -> None:
        super().__init__()
        stage = rig.animated_maps
        self.maps = rig.layout.animated_maps if stage is not None else 0
        self.table = ConditionalTable(stage.table, stage.rows[lod]) if stage is not None else None

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        if self.table is None:
            return v.new_zeros(v.shape[:-1] + (0,))
        return self.table(v)
