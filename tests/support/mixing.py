"""Helpers of the mixing tests."""

from __future__ import annotations

import numpy as np

from dnarig.anim.clip import Clip


def ramp_clip(names, frames=30, fps=30.0, lo=0.1, hi=0.9) -> Clip:
    """A GUI clip whose control ``j`` goes linearly from ``lo`` to ``hi`` (offset by ``0.01 j``)."""
    k = np.arange(frames, dtype=np.float64)[:, None] / max(frames - 1, 1)
    values = lo + (hi - lo) * k + 0.01 * np.arange(len(names))[None]
    return Clip(fps, tuple(names), np.clip(values, 0, 1).astype(np.float32))
