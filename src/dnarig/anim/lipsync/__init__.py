"""Lip sync: speech (or phone / viseme timings) to jaw, lip and tongue GUI curves.

The pipeline, each step a module:

1. :mod:`~dnarig.anim.lipsync.recognizer` — phones from 16 kHz PCM with pocketsphinx (forced
   alignment of a transcript, or hama's phoneme recogniser plus alignment without one);
2. :mod:`~dnarig.anim.lipsync.visemes` — phones to the 15 visemes through the fixed table;
3. :mod:`~dnarig.anim.lipsync.coarticulation` and :mod:`~dnarig.anim.lipsync.poses` —
   dominance-blended targets per channel (jaw, lips, tongue) on MetaHuman's controls;
4. :mod:`~dnarig.anim.lipsync.loudness` — the jaw's opening follows the speech level.

:func:`lipsync` runs them on audio samples; files are read above, in :mod:`dnarig.exchange`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.anim.lipsync.animate import frame_times, pose_controls, viseme_clip
from dnarig.anim.lipsync.loudness import jaw_gain
from dnarig.anim.lipsync.visemes import VISEMES, PHONE_TO_VISEME, Spans, cover, labels_at, visemes_from_phones

__all__ = ["LipSync", "lipsync", "lipsync_from_timings", "Spans", "VISEMES", "PHONE_TO_VISEME",
           "visemes_from_phones", "labels_at", "pose_controls", "viseme_clip", "ANTICIPATION"]

#: the face leads the sound by this much (seconds)
ANTICIPATION = 0.02


@dataclass(frozen=True, eq=False)
class LipSync:
    """A lip-sync result: the GUI ``clip``, the ``visemes`` covering the audio without gaps,
    and the ``phones`` they came from (None when timings were given as visemes)."""

    clip: Clip
    visemes: Spans
    phones: Optional[Spans]


def lipsync(samples: np.ndarray, rate: int, text: Optional[str] = None, *, controls: Optional[Sequence[str]] = None,
            fps: float = 60.0, recognizer=None, progress: bool = False) -> LipSync:
    """Lip sync ``samples (N,)`` float32 mono in [-1, 1] at ``rate`` Hz (16 kHz expected by the
    recogniser; resample first), saying ``text`` if known. ``controls``: the rig's GUI names
    (default: every control a viseme drives)."""
    from dnarig.anim.lipsync.recognizer import SAMPLE_RATE, default_recognizer
    if rate != SAMPLE_RATE:
        raise ValueError(f"lip sync needs {SAMPLE_RATE} Hz audio, got {rate} Hz: resample first")
    samples = np.asarray(samples, np.float32).reshape(-1)
    rec = recognizer or default_recognizer()
    pcm = np.clip(np.round(samples * 32768.0), -32768, 32767).astype(np.int16)
    duration = len(samples) / float(rate)
    if not np.any(pcm):
        phones = Spans(("SIL",), [0.0], [duration])
    elif text is not None and text.strip():
        phones = rec.align(pcm, text, progress=progress)
    else:
        phones = rec.recognize(pcm, progress=progress)
    visemes = visemes_from_phones(phones, duration)
    gain = jaw_gain(samples, rate, frame_times(duration, fps))
    clip = viseme_clip(visemes, duration, pose_controls(controls), fps=fps, jaw_gain=gain, lead=ANTICIPATION)
    return LipSync(clip, visemes, phones)


def lipsync_from_timings(timings: Spans, duration: Optional[float] = None, *, controls: Optional[Sequence[str]] = None,
                         fps: float = 60.0, visemes: bool = False, samples: Optional[np.ndarray] = None,
                         rate: int = 16000) -> LipSync:
    """Lip sync from timings a TTS engine gave: ARPAbet phone spans, or viseme spans when
    ``visemes`` is true. ``duration`` defaults to the last span's end. With the audio
    (``samples (N,)`` at ``rate`` Hz) the jaw follows its loudness; without, the visemes alone."""
    end = float(np.max(timings.end)) if len(timings) else 0.0
    duration = end if duration is None else float(duration)
    if visemes:
        phones = None
        vis = cover(timings, duration)
    else:
        phones = timings
        vis = visemes_from_phones(timings, duration)
    gain = None if samples is None else jaw_gain(samples, rate, frame_times(duration, fps))
    clip = viseme_clip(vis, duration, pose_controls(controls), fps=fps, jaw_gain=gain, lead=ANTICIPATION)
    return LipSync(clip, vis, phones)

