"""Per-performer calibration of a take's source curves: a neutral subtracted in source space and
a gain so the performer's range fills the control's range.

A *unipolar* curve (an ARKit shape, an action unit: 0 at rest, 1 at full) gets
``(x - neutral) * gain`` with ``gain = 1 / max(high - neutral, MIN_SPAN)``, ``high`` the
performer's 99.5th percentile: a curve the performer drives to 0.6 reaches 1, one barely used
(under ``MIN_SPAN`` above neutral) is not blown up from noise. A *bipolar* curve (an angle) only
has its neutral subtracted. Nothing is clamped here: clamping happens at the control's limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from dnarig.errors import ClipError
from dnarig.anim.take import Take

__all__ = ["Calibration", "calibrate", "NEUTRAL_PERCENTILE", "HIGH_PERCENTILE", "MIN_SPAN"]

NEUTRAL_PERCENTILE = 5.0
HIGH_PERCENTILE = 99.5
MIN_SPAN = 0.5


@dataclass(frozen=True)
class Calibration:
    """``neutral (C,)`` and ``gain (C,)`` float32 for curves ``names``."""

    names: tuple
    neutral: np.ndarray
    gain: np.ndarray

    def apply(self, values: np.ndarray) -> np.ndarray:
        """``(F, C)`` source values -> calibrated ``(F, C)`` float32."""
        return ((values - self.neutral) * self.gain).astype(np.float32)


def calibrate(take: Take, neutral: Union[str, int, None] = "auto", bipolar=()) -> Calibration:
    """The calibration of ``take``: ``neutral="auto"`` (unipolar curves: their 5th percentile
    over valid frames; bipolar: the median), a frame index (that frame's values) or ``None``
    / ``"none"`` (neutral 0, gain 1). ``bipolar``: names of the bipolar curves."""
    names = take.names
    C = len(names)
    is_bipolar = np.array([n in set(bipolar) for n in names], bool)
    if neutral is None or neutral == "none":
        return Calibration(names, np.zeros(C, np.float32), np.ones(C, np.float32))
    low, median, high = np.percentile(take.values[take.valid], [NEUTRAL_PERCENTILE, 50.0, HIGH_PERCENTILE], axis=0)
    if isinstance(neutral, str):
        if neutral != "auto":
            raise ClipError(f"neutral must be 'auto', 'none' or a frame number, got {neutral!r}", path=take.path)
        base = np.where(is_bipolar, median, low).astype(np.float64)
    else:
        frame = int(neutral)
        if not 0 <= frame < take.frame_count:
            raise ClipError(f"neutral frame {frame} is outside the take's {take.frame_count} frames", path=take.path)
        if not take.valid[frame]:
            raise ClipError(f"neutral frame {frame} is a dropout (no face tracked)", path=take.path, row=frame)
        base = take.values[frame].astype(np.float64)
    gain = np.where(is_bipolar, 1.0, 1.0 / np.maximum(high - base, MIN_SPAN))
    return Calibration(names, base.astype(np.float32), gain.astype(np.float32))
