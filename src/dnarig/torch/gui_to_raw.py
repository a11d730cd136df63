"""Conditional tables (``riglogic-eval.md`` 5) in torch: the GUI -> raw mapping, and the
animated maps (:mod:`.outputs`) over the control vector.

Every row ``(in, out, from, to, slope, cut)`` whose input lies in ``[from, to]`` and is the
first such row of its run adds ``slope * x + cut`` to its output; outputs are clamped to
``[0, 1]``. All rows are evaluated at once: a cumulative count of matches per run picks the
first match.

Gradients: ``slope`` inside the matching interval, 0 for an output clamped at 0 or 1 from
outside (an output exactly at 0 or 1 passes the gradient), and at a breakpoint shared by two
intervals of a run the first interval's slope (its row matches first). A row whose input is
NaN matches nothing.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import torch
from torch import nn

from .base import index_buffer

__all__ = ["ConditionalTable", "GUIToRaw"]


class ConditionalTable(nn.Module):
    """A compiled numpy table (:class:`dnarig.rig.stages.conditional.CompiledTable`) limited to
    its first ``rows`` rows; ``forward(x (N, n_in)) -> (N, n_outputs)``."""

    def __init__(self, table, rows: Optional[int] = None) -> None:
        super().__init__()
        n = len(table) if rows is None else min(int(rows), len(table))
        self.n_outputs = int(table.n_outputs)
        self.register_buffer("inputs", index_buffer(table.inputs[:n]))
        self.register_buffer("outputs", index_buffer(table.outputs[:n]))
        for name in ("lo", "hi", "slope", "cut"):
            self.register_buffer(name, torch.from_numpy(np.array(getattr(table, name)[:n])))
        run_start = np.arange(n) - _position_in_run(table.skip[:n])
        self.register_buffer("run_start", index_buffer(run_start))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = x.new_zeros(x.shape[:-1] + (self.n_outputs,))
        if not self.inputs.numel():
            return out
        v = x[..., self.inputs]
        match = (self.lo <= v) & (v <= self.hi)
        count = torch.cumsum(match.to(torch.int32), -1)
        before = count[..., self.run_start] - match[..., self.run_start].to(torch.int32)
        first = match & (count - before == 1)
        value = torch.where(first, self.slope * v + self.cut, torch.zeros_like(v))
        return torch.clamp(out.index_add(-1, self.outputs, value), 0.0, 1.0)


def _position_in_run(skip: np.ndarray) -> np.ndarray:
    """Each row's position inside its run, from the rows-that-follow counts ``skip``."""
    skip = np.asarray(skip, np.int64)
    n = len(skip)
    starts = np.zeros(n, bool)
    if n:
        starts[0] = True
        starts[1:] = skip[:-1] == 0  # the previous row ended its run
    start_index = np.maximum.accumulate(np.where(starts, np.arange(n), 0))
    return np.arange(n) - start_index


class GUIToRaw(ConditionalTable):
    """The GUI -> raw mapping (5.3) of a :class:`dnarig.Rig`: ``(N, G) -> (N, R)``."""

    def __init__(self, rig) -> None:
        super().__init__(rig.gui_to_raw_table)
