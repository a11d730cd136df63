"""WAV audio in: any rate, channel count and sample format, as mono float32 at the rate asked.

:func:`read_audio` reads a RIFF/RIFX/RF64 WAV (PCM 8/16/24/32-bit, float 32/64) with
:func:`scipy.io.wavfile.read`, mixes channels down to mono and resamples with
:func:`scipy.signal.resample_poly`. Anything unusable (not a WAV, a broken header, data shorter
than the header says, no samples) raises one :class:`~dnarig.errors.AudioError` naming the file.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from math import gcd
from typing import Optional, Union

import numpy as np

from dnarig.errors import AudioError

__all__ = ["Audio", "read_audio", "resample", "to_mono_float"]

PathLike = Union[str, os.PathLike]


@dataclass(frozen=True, eq=False)
class Audio:
    """Mono samples ``(N,)`` float32 in [-1, 1] at ``rate`` Hz."""

    samples: np.ndarray
    rate: int

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return len(self.samples) / float(self.rate)


def to_mono_float(data: np.ndarray) -> np.ndarray:
    """WAV sample data ``(N,)`` or ``(N, channels)`` of any wavfile dtype as mono ``(N,)``
    float32 in [-1, 1] (integers scaled by their full range, unsigned 8-bit centred)."""
    data = np.asarray(data)
    if data.dtype == np.uint8:
        x = (data.astype(np.float32) - 128.0) / 128.0
    elif np.issubdtype(data.dtype, np.integer):
        x = data.astype(np.float32) / float(-np.iinfo(data.dtype).min)
    else:
        x = data.astype(np.float32)
    if x.ndim == 2:
        x = x.mean(axis=1, dtype=np.float32)
    return np.clip(np.nan_to_num(x), -1.0, 1.0)


def resample(samples: np.ndarray, rate: int, target: int) -> np.ndarray:
    """``samples (N,)`` float32 at ``rate`` Hz resampled to ``target`` Hz (polyphase FIR,
    anti-aliased), ``(round(N * target / rate),)`` float32."""
    if rate == target:
        return np.asarray(samples, np.float32)
    from scipy.signal import resample_poly
    g = gcd(int(rate), int(target))
    return resample_poly(np.asarray(samples, np.float64), target // g, rate // g).astype(np.float32)


def read_audio(path: PathLike, rate: Optional[int] = 16000) -> Audio:
    """The WAV at ``path`` as mono float32 at ``rate`` Hz (its own rate when ``rate`` is None).

    Raises :class:`AudioError` naming the file for anything that is not usable audio,
    including a file with no samples."""
    from scipy.io import wavfile
    try:
        with warnings.catch_warnings():
            # scipy warns (and goes on) about truncated data and chunks it skips: both mean
            # the file is not what its header says
            warnings.simplefilter("error", wavfile.WavFileWarning)
            file_rate, data = wavfile.read(os.fspath(path))
    except FileNotFoundError:
        raise
    except wavfile.WavFileWarning as exc:
        raise AudioError(f"not a usable WAV file: {exc}", path=path) from None
    except ValueError as exc:
        raise AudioError(f"not a usable WAV file: {exc}", path=path) from None
    except Exception:  # scipy's parser fails on some broken headers with struct.error and the like
        raise AudioError("not a usable WAV file: broken or truncated header", path=path) from None
    if data.ndim not in (1, 2) or data.shape[0] == 0 or (data.ndim == 2 and data.shape[1] == 0):
        raise AudioError("the file holds no audio samples", path=path)
    if file_rate <= 0:
        raise AudioError(f"sample rate {file_rate} Hz is not positive", path=path)
    samples = to_mono_float(data)
    target = int(file_rate) if rate is None else int(rate)
    return Audio(resample(samples, int(file_rate), target), target)
