"""Conditional tables (``riglogic-eval.md`` 5): the GUI -> raw mapping and the animated maps.

A row ``(in, out, from, to, slope, cut)`` adds ``slope * x + cut`` to ``out`` when
``from <= x <= to``. Consecutive rows with the same ``(in, out)`` form a *run* of which only
the first matching row counts; outputs are clamped to ``[0, 1]``.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from dnarig.rig.kernels import conditional_table
from dnarig.dna.model import ConditionalTable

F32 = np.float32


class CompiledTable:
    """A conditional table ready to evaluate over a batch of frames."""

    def __init__(self, table: ConditionalTable, n_outputs: int) -> None:
        self.inputs = np.asarray(table.input_indices, np.int64)
        self.outputs = np.asarray(table.output_indices, np.int64)
        lo = np.asarray(table.from_values, F32)
        hi = np.asarray(table.to_values, F32)
        self.lo, self.hi = np.minimum(lo, hi), np.maximum(lo, hi)  # a reversed range is swapped
        self.slope = np.asarray(table.slope_values, F32)
        self.cut = np.asarray(table.cut_values, F32)
        self.n_outputs = n_outputs
        n = len(self.inputs)
        # start of the run each row belongs to (a run: consecutive rows with equal (in, out))
        new_run = np.ones(n, bool)
        if n > 1:
            new_run[1:] = (self.inputs[1:] != self.inputs[:-1]) | (self.outputs[1:] != self.outputs[:-1])
        # rows that follow each row in its run (skipped once the row matched)
        run_id = np.cumsum(new_run) - 1 if n else np.zeros(0, np.intp)
        run_end = np.bincount(run_id, minlength=run_id.max() + 1 if n else 0).cumsum() if n else np.zeros(0, np.intp)
        self.skip = (run_end[run_id] - 1 - np.arange(n)).astype(np.int64) if n else np.zeros(0, np.int64)

    def __len__(self) -> int:
        return len(self.inputs)

    def forward(self, x: np.ndarray, rows: Optional[int] = None) -> np.ndarray:
        """Outputs ``(N, n_outputs)`` for inputs ``x`` of shape ``(N, n_in)`` using the first
        ``rows`` rows (all by default)."""
        n = len(self) if rows is None else min(int(rows), len(self))
        out = np.empty((x.shape[0], self.n_outputs), F32)
        conditional_table(np.ascontiguousarray(x, F32), out, n, self.inputs, self.outputs, self.lo, self.hi,
                          self.slope, self.cut, self.skip)
        return out

    def reverse(self, values: np.ndarray, n_inputs: int) -> np.ndarray:
        """The raw -> GUI mapping (5.4): for each input, the value that the best-matching
        group of rows (same ``(from, to)``) solves for; ``(N, n_inputs)``."""
        out = np.zeros((values.shape[0], n_inputs), F32)
        for i in range(min(n_inputs, int(self.inputs.max()) + 1 if len(self) else 0)):
            rows = np.nonzero(self.inputs == i)[0]
            if not len(rows):
                continue
            keys = list(dict.fromkeys(zip(self.lo[rows].tolist(), self.hi[rows].tolist())))
            groups = [rows[(self.lo[rows] == a) & (self.hi[rows] == b)] for a, b in keys]
            y = values[:, self.outputs[rows]]
            with np.errstate(divide="ignore", invalid="ignore"):
                x = (y - self.cut[rows]) / self.slope[rows]
            solves = (y != 0) & (self.lo[rows] <= x) & (x <= self.hi[rows])
            in_range = (self.lo[rows] <= x) & (x <= self.hi[rows])
            pos = {r: k for k, r in enumerate(rows)}
            counts = np.stack([solves[:, [pos[r] for r in g]].sum(axis=1) for g in groups], axis=1)
            best = np.argmax(counts, axis=1)  # first group on ties (group 0 if none solves)
            for gi, g in enumerate(groups):
                frames = np.nonzero(best == gi)[0]
                if not len(frames):
                    continue
                cols = [pos[r] for r in g]
                ok = in_range[np.ix_(frames, cols)]
                has = ok.any(axis=1)
                pick = np.argmax(ok, axis=1)
                vals = x[np.ix_(frames, cols)][np.arange(len(frames)), pick]
                out[frames[has], i] = vals[has]
        return out
