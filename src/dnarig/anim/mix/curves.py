"""Weight curves, crossfade ramps and envelopes: pure functions of time.

Every function here is elementwise arithmetic (``+ - * /``, comparisons, ``np.interp``), so a
batch of times gives bit for bit what the same times give one at a time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SHAPES", "Curve", "smoothstep", "ramp"]

#: crossfade and interpolation shapes
SHAPES = ("linear", "smoothstep")


def smoothstep(x: np.ndarray) -> np.ndarray:
    """``3x² − 2x³`` of ``x`` clipped to [0, 1]: 0 → 0, 1 → 1, zero slope at both ends (C1)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def ramp(x: np.ndarray, shape: str) -> np.ndarray:
    """A 0 → 1 ramp of ``x`` clipped to [0, 1], ``"linear"`` or ``"smoothstep"``."""
    return smoothstep(x) if shape == "smoothstep" else np.clip(x, 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class Curve:
    """A curve through keys ``times (K,)`` (strictly increasing) and ``values (K,)`` float64,
    ``"linear"`` or ``"smoothstep"`` between keys, holding its first and last values outside."""

    times: np.ndarray
    values: np.ndarray
    shape: str = "linear"

    @classmethod
    def constant(cls, value: float) -> "Curve":
        return cls(np.zeros(1), np.array([float(value)]))

    @property
    def is_constant(self) -> bool:
        return len(self.values) == 1 or bool(np.all(self.values == self.values[0]))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """The curve at times ``t (N,)`` float64 → ``(N,)`` float64."""
        if len(self.times) == 1:
            return np.full(np.shape(t), self.values[0])
        if self.shape == "linear":
            return np.interp(t, self.times, self.values)
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        t0, t1 = self.times[i], self.times[i + 1]
        v0, v1 = self.values[i], self.values[i + 1]
        return v0 + (v1 - v0) * smoothstep((t - t0) / (t1 - t0))
