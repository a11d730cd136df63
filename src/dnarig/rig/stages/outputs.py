"""Blend shape channels and animated maps (``riglogic-eval.md`` 10, 11): the two outputs that
are plain tables over the control vector, each LOD using a prefix of the rows."""

from __future__ import annotations

import numpy as np

from dnarig.rig import kernels
from dnarig.dna.model import Behavior
from dnarig.rig.stages.base import Frame, Layout
from dnarig.rig.stages.conditional import CompiledTable


def _per_lod(lods: np.ndarray, lod_count: int, rows: int) -> np.ndarray:
    lods = np.asarray(lods, np.intp)
    return np.minimum(np.pad(lods, (0, max(lod_count - len(lods), 0)))[:lod_count], rows)


def check_inputs(inputs: np.ndarray, layout: Layout, what: str) -> None:
    """Refuse a table reading past the control vector, e.g. a rig whose blend shapes are
    driven by ML or RBF outputs read without those layers."""
    if len(inputs) and int(inputs.max()) >= layout.controls:
        raise ValueError(f"{what} read control {int(inputs.max())}, but the loaded layers give only "
                         f"{layout.controls} controls (raw + psd + ml + rbf); read the ml and rbf layers too")


class BlendShapes:
    """``bs[out[i]] = v[in[i]]`` for the LOD's rows (no clamping); other channels 0."""

    def __init__(self, behavior: Behavior, layout: Layout) -> None:
        self.inputs = np.asarray(behavior.blend_shape_input_indices, np.intp)
        self.outputs = np.asarray(behavior.blend_shape_output_indices, np.intp)
        self.rows = _per_lod(behavior.blend_shape_lods, layout.lod_count, min(len(self.inputs), len(self.outputs)))
        used = self.rows.max(initial=0)
        check_inputs(self.inputs[:used], layout, "blend shape channels")
        if used and int(self.outputs[:used].max()) >= layout.blend_shapes:
            raise ValueError(f"blend shape output {int(self.outputs[:used].max())} is not a channel "
                             f"(the definition has {layout.blend_shapes})")

    def registered_inputs(self, lod: int) -> np.ndarray:
        return self.inputs[:self.rows[lod]]

    def run(self, frame: Frame, lod: int) -> None:
        kernels.copy_columns(frame.controls, self.inputs, frame.blend_shapes, self.outputs, self.rows[lod])


class AnimatedMaps:
    """The animated-map conditional table over the control vector, clamped to [0, 1]."""

    def __init__(self, behavior: Behavior, layout: Layout) -> None:
        self.table = CompiledTable(behavior.animated_maps, layout.animated_maps)
        self.rows = _per_lod(behavior.animated_map_lods, layout.lod_count, len(self.table))
        check_inputs(self.table.inputs[:self.rows.max(initial=0)], layout, "animated maps")

    def registered_inputs(self, lod: int) -> np.ndarray:
        return self.table.inputs[:self.rows[lod]]

    def run(self, frame: Frame, lod: int) -> None:
        frame.animated_maps[:] = self.table.forward(frame.controls, self.rows[lod])
