"""PSD corrective controls (``riglogic-eval.md`` 6): clamped products of controls.

``v[R + k] = min(1, weight_k * prod(clamp01(v[c]) for c in cols_k))``, computed only for the
PSDs some consumer reads at the current LOD; the others keep their previous value.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from dnarig.dna.model import Behavior
from dnarig.rig.kernels import psd_products
from dnarig.rig.stages.compile_kernels import psd_table
from dnarig.rig.stages.base import F32, Frame, Layout


class PSDs:
    def __init__(self, behavior: Behavior, layout: Layout, registered: Iterable[Iterable[np.ndarray]]) -> None:
        """``registered[l]``: the control indices read at LOD ``l`` by joints, blend shapes,
        animated maps and ML joints (6.2)."""
        r, p = layout.raw, layout.psd
        rows = np.asarray(behavior.psd_rows, np.int64) - r
        cols = np.asarray(behavior.psd_columns, np.int64)
        vals = np.asarray(behavior.psd_values, F32)
        if not len(rows) == len(cols) == len(vals):
            raise IndexError(f"PSD matrix: {len(rows)} rows, {len(cols)} columns and {len(vals)} values")
        self.columns, self.arity, self.weights = psd_table(rows, cols, vals, p)
        self.offset = r
        self.computed = []
        read = np.zeros(r + p, bool)
        for regs in registered:
            idx = np.concatenate([np.asarray(x, np.intp) for x in regs] or [np.zeros(0, np.intp)])
            read[:] = False
            read[idx[(idx >= r) & (idx < r + p)]] = True
            self.computed.append(np.flatnonzero(read[r:]).astype(np.int64))
        #: per LOD, the computed PSDs grouped by arity (stable): the order the kernel runs them
        self.evaluation_order = [k[np.argsort(self.arity[k], kind="stable")] for k in self.computed]

    def computed_at(self, lod: int) -> np.ndarray:
        """PSD indices (0-based within the PSD block) evaluated at ``lod``."""
        return self.computed[lod]

    def run(self, frame: Frame, lod: int) -> None:
        if len(self.computed[lod]):
            psd_products(frame.controls, self.evaluation_order[lod], self.offset, self.columns, self.arity, self.weights)
