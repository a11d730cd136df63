"""Loudness of speech over time, as the gain that scales the jaw's opening."""

from __future__ import annotations

import numpy as np

__all__ = ["jaw_gain"]


def jaw_gain(samples: np.ndarray, rate: int, times: np.ndarray, window: float = 0.04,
             floor_db: float = -30.0, low: float = 0.35, high: float = 1.15) -> np.ndarray:
    """Jaw gain at ``times (F,)`` seconds from ``samples (N,)`` float (any scale) at ``rate`` Hz,
    ``(F,)`` float64: the RMS level over ``window`` seconds around each time, in dB below the
    utterance's loud speech (its 95th percentile), mapped linearly from ``floor_db`` -> ``low``
    to 0 dB -> 1 and clipped to ``[low, high]``. Silent audio gives ``low`` everywhere."""
    x = np.asarray(samples, np.float64)
    times = np.asarray(times, np.float64)
    if len(x) == 0:
        return np.full(len(times), low)
    csum = np.concatenate([[0.0], np.cumsum(x * x)])
    half = max(int(window * rate / 2), 1)
    centre = np.clip(np.round(times * rate).astype(np.int64), 0, len(x))
    a, b = np.clip(centre - half, 0, len(x)), np.clip(centre + half, 0, len(x))
    rms = np.sqrt(np.maximum(csum[b] - csum[a], 0.0) / np.maximum(b - a, 1))
    loud = np.percentile(rms, 95) if len(rms) else 0.0
    if loud <= 1e-9:
        return np.full(len(times), low)
    db = 20.0 * np.log10(np.maximum(rms, 1e-12) / loud)
    return np.clip(low + (1.0 - low) * (db - floor_db) / -floor_db, low, high)
