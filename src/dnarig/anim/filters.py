"""Smoothing of control curves as clip operations: the One-Euro filter (causal, adaptive: strong
smoothing when a curve rests, little lag when it moves) and Savitzky-Golay (zero-phase, from
scipy.signal). Both act on every curve of a :class:`dnarig.anim.clip.Clip` at its own fps and
return a new clip."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from dnarig.anim.clip import Clip
from dnarig.errors import ClipError

__all__ = ["one_euro", "savgol", "FILTERS", "ONE_EURO_DEFAULTS", "SAVGOL_DEFAULTS", "apply_filter",
           "high_frequency_energy", "peak_lags"]

FILTERS = ("one-euro", "savgol", "none")
#: defaults: min_cutoff (Hz) at rest, beta (cutoff gain per unit/s of speed), d_cutoff (Hz)
ONE_EURO_DEFAULTS = {"min_cutoff": 6.0, "beta": 0.5, "d_cutoff": 4.0}
#: defaults: window in seconds (rounded to an odd frame count >= order + 2), polynomial order
SAVGOL_DEFAULTS = {"window_s": 0.2, "order": 3}


@nb.njit(cache=True, nogil=True)
def _one_euro(x, rate, min_cutoff, beta, d_cutoff):
    n, c = x.shape
    out = np.empty_like(x)
    k = 2.0 * math.pi / rate  # alpha = 1 / (1 + 1 / (2 pi fc Te)) = k fc / (1 + k fc)
    a_d = k * d_cutoff / (1.0 + k * d_cutoff)
    prev = x[0].copy()
    dprev = np.zeros(c)
    out[0] = prev
    for i in range(1, n):
        for j in range(c):
            dprev[j] = a_d * (x[i, j] - prev[j]) * rate + (1.0 - a_d) * dprev[j]
            kc = k * (min_cutoff + beta * abs(dprev[j]))
            prev[j] += kc / (1.0 + kc) * (x[i, j] - prev[j])
            out[i, j] = prev[j]
    return out


def one_euro(clip: Clip, min_cutoff: float = ONE_EURO_DEFAULTS["min_cutoff"],
             beta: float = ONE_EURO_DEFAULTS["beta"], d_cutoff: float = ONE_EURO_DEFAULTS["d_cutoff"]) -> Clip:
    """The One-Euro filter (Casiez, Roussel, Vogel 2012) on every curve of ``clip``: a first-order
    low-pass whose cutoff is ``min_cutoff + beta * |speed|`` Hz (speed in units per second,
    itself low-passed at ``d_cutoff`` Hz). Causal; the first frame passes unchanged."""
    for name, v in (("min_cutoff", min_cutoff), ("d_cutoff", d_cutoff)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number of Hz, got {v}")
    if not (math.isfinite(beta) and beta >= 0):
        raise ValueError(f"beta must be a number >= 0, got {beta}")
    values = _one_euro(np.ascontiguousarray(clip.values, np.float64), float(clip.fps), float(min_cutoff),
                       float(beta), float(d_cutoff))
    return Clip(clip.fps, clip.names, values.astype(np.float32), clip.kind)


def savgol(clip: Clip, window_s: float = SAVGOL_DEFAULTS["window_s"], order: int = SAVGOL_DEFAULTS["order"]) -> Clip:
    """Savitzky-Golay smoothing (``scipy.signal.savgol_filter``, zero phase) of every curve over a
    window of ``window_s`` seconds (an odd frame count, at least ``order + 2``; a clip shorter
    than the window is returned unchanged)."""
    try:
        from scipy.signal import savgol_filter
    except ImportError:
        raise ClipError("Savitzky-Golay filtering needs scipy: pip install 'dnarig[take]'") from None

    frames = max(int(round(window_s * clip.fps)) | 1, (order + 2) | 1)
    if clip.frame_count < frames:
        return clip
    values = savgol_filter(clip.values.astype(np.float64), frames, order, axis=0, mode="interp")
    return Clip(clip.fps, clip.names, values.astype(np.float32), clip.kind)


def apply_filter(clip: Clip, name: str) -> Clip:
    """``clip`` through the filter called ``name`` (one of :data:`FILTERS`) at its defaults."""
    if name == "one-euro":
        return one_euro(clip)
    if name == "savgol":
        return savgol(clip)
    if name == "none":
        return clip
    raise ValueError(f"unknown filter {name!r}: expected one of {', '.join(FILTERS)}")


# ---------------------------------------------------------------------------------- measures

def high_frequency_energy(values: np.ndarray, fps: float, above_hz: float = 8.0) -> float:
    """Spectral energy above ``above_hz`` of ``values (F, C)`` sampled at ``fps`` (each curve's
    mean removed): the jitter a filter should take out."""
    x = np.asarray(values, np.float64)
    spectrum = np.fft.rfft(x - x.mean(axis=0), axis=0)
    return float((np.abs(spectrum[np.fft.rfftfreq(len(x), 1.0 / fps) > above_hz]) ** 2).sum())


def peak_lags(raw: np.ndarray, filtered: np.ndarray, prominence: float = 0.1, search: int = 6) -> np.ndarray:
    """Frames from each peak of ``raw (F, C)`` (prominence at least ``prominence``) to the
    highest ``filtered`` value within ``search`` frames of it: the lag a filter adds at peaks
    (int64, positive = late)."""
    from scipy.signal import find_peaks

    lags = []
    for j in range(raw.shape[1]):
        for k in find_peaks(raw[:, j], prominence=prominence)[0]:
            a, b = max(0, k - search), min(len(filtered), k + search + 1)
            lags.append(a + int(np.argmax(filtered[a:b, j])) - k)
    return np.asarray(lags, np.int64)
