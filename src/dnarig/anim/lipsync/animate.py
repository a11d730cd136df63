"""Visemes to a GUI clip: coarticulated jaw, lip and tongue curves at a frame rate."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.anim.lipsync.coarticulation import blend
from dnarig.anim.lipsync.poses import (CHANNELS, JAW_OPEN_CONTROL, VISEME_DOMINANCE, VISEME_POSES, channel_of,
                                       expand_sides)
from dnarig.anim.lipsync.visemes import Spans
from dnarig.errors import ClipError

__all__ = ["pose_controls", "frame_times", "viseme_clip"]


def pose_controls(available: Optional[Sequence[str]] = None) -> tuple[str, ...]:
    """Every GUI control a viseme pose drives, sides expanded, in first-use order; only those
    in ``available`` (a rig's GUI names) when given."""
    names = dict.fromkeys(n for pose in VISEME_POSES.values() for key in pose for n in expand_sides(key))
    if available is not None:
        have = set(available)
        names = {n: None for n in names if n in have}
    return tuple(names)


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Frame times ``k / fps`` covering ``[0, duration]``: ``(F,)`` float64, F >= 1."""
    return np.arange(int(np.floor(duration * fps + 1e-9)) + 1, dtype=np.float64) / fps


def _targets(labels: Sequence[str], names: Sequence[str]) -> np.ndarray:
    """``(S, C)`` targets of each span's viseme on each control."""
    table = {}
    for v, pose in VISEME_POSES.items():
        row = dict.fromkeys(names, 0.0)
        for key, value in pose.items():
            for n in expand_sides(key):
                if n in row:
                    row[n] = value
        table[v] = [row[n] for n in names]
    return np.array([table[v] for v in labels], np.float64).reshape(len(labels), len(names))


def viseme_clip(visemes: Spans, duration: float, names: Sequence[str], fps: float = 60.0,
                jaw_gain: Optional[np.ndarray] = None, lead: float = 0.0) -> Clip:
    """A GUI clip of ``names`` (a subset of :func:`pose_controls`) over ``[0, duration]`` at
    ``fps`` from viseme spans: each channel coarticulated on its own, the jaw opening scaled by
    ``jaw_gain`` ``(F,)`` (one per frame of :func:`frame_times`; 1 when None), all spans shown
    ``lead`` seconds early (the face moves before the sound it makes)."""
    names = tuple(names)
    if not names:
        raise ClipError("the rig has none of the mouth, jaw or tongue controls lip sync drives")
    times = frame_times(duration, fps)
    order = np.argsort(visemes.start, kind="stable")
    labels = [visemes.labels[i] for i in order]
    start, end = visemes.start[order] - lead, visemes.end[order] - lead
    targets = _targets(labels, names)
    values = np.zeros((len(times), len(names)))
    for channel in CHANNELS:
        cols = [k for k, n in enumerate(names) if channel_of(n) == channel]
        if not cols:
            continue
        dom = [VISEME_DOMINANCE[v][channel] for v in labels]
        values[:, cols] = blend(times, start, end, targets[:, cols], np.array([d.alpha for d in dom]),
                                np.array([d.rate_before for d in dom]), np.array([d.rate_after for d in dom]))
    if jaw_gain is not None and JAW_OPEN_CONTROL in names:
        values[:, names.index(JAW_OPEN_CONTROL)] *= np.asarray(jaw_gain, np.float64)
    return Clip(fps=float(fps), names=names, values=values.astype(np.float32), kind="gui")
