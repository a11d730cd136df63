"""PSD corrective controls (``riglogic-eval.md`` 6): clamped products of controls.

``v[R + k] = min(1, weight_k * prod(clamp01(v[c]) for c in cols_k))``, computed only for the
PSDs some consumer reads at the current LOD; the others keep their previous value.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from dnarig.dna.model import Behavior
from dnarig.rig.kernels import psd_products
from dnarig.rig.stages.base import F32, Frame, Layout


class PSDs:
    def __init__(self, behavior: Behavior, layout: Layout, registered: Iterable[Iterable[np.ndarray]]) -> None:
        """``registered[l]``: the control indices read at LOD ``l`` by joints, blend shapes,
        animated maps and ML joints (6.2)."""
        r, p = layout.raw, layout.psd
        rows = np.asarray(behavior.psd_rows, np.intp) - r
        cols = np.asarray(behavior.psd_columns, np.intp)
        vals = np.asarray(behavior.psd_values, F32)
        weights = np.zeros(p, F32)
        arity = np.zeros(p, np.intp)
        inside = (rows >= 0) & (rows < p)
        members: list[list[int]] = [[] for _ in range(p)]
        for k, c, w in zip(rows[inside], cols[inside], vals[inside]):
            weights[k] = (weights[k] if members[k] else F32(1)) * w  # entry order, from 1.0
            members[k].append(c)
            arity[k] += 1
        width = int(arity.max()) if p else 0
        self.columns = np.zeros((p, width), np.int64)
        for k, m in enumerate(members):
            self.columns[k, :len(m)] = m
        self.arity = arity.astype(np.int64)
        self.weights = weights
        self.offset = r
        self.computed = []
        for regs in registered:
            idx = np.unique(np.concatenate([np.asarray(x, np.intp) for x in regs] or [np.zeros(0, np.intp)]))
            self.computed.append((idx[(idx >= r) & (idx < r + p)] - r).astype(np.int64))

    def computed_at(self, lod: int) -> np.ndarray:
        """PSD indices (0-based within the PSD block) evaluated at ``lod``."""
        return self.computed[lod]

    def run(self, frame: Frame, lod: int) -> None:
        if len(self.computed[lod]):
            psd_products(frame.controls, self.computed[lod], self.offset, self.columns, self.arity, self.weights)
