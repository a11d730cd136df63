"""Baking: a control clip evaluated on a rig into the curves an engine would otherwise store,
the joints' deltas, the blend-shape weights and the animated-map values of every frame."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from dnarig.anim.clip import Clip, evaluate_clip
from dnarig.errors import ClipError

__all__ = ["OUTPUTS", "bake_clip"]

#: what a bake can hold: the output array and the name list that labels its curves
OUTPUTS = {"joints": "joint_names", "blend_shapes": "blend_shape_names", "animated_maps": "animated_map_names"}


def bake_clip(rig: Any, clip: Clip, lod: int = 0, outputs: Sequence[str] = tuple(OUTPUTS), *,
              start: int = 0, stop: Optional[int] = None, progress: bool = False) -> dict[str, np.ndarray]:
    """Evaluate frames ``start:stop`` (default all) of ``clip`` on ``rig`` at ``lod``.

    Returns, for each name in ``outputs`` (of :data:`OUTPUTS`): ``joints`` ``(frames, joints, 9)``
    float32 (deltas from the neutral pose: translation, Euler rotation, scale), ``blend_shapes``
    ``(frames, channels)`` float32, ``animated_maps`` ``(frames, maps)`` float32, with their
    ``*_names`` ``(n,)`` str; and ``fps`` (0-d float64). Frames are independent, so baking a
    clip in pieces (``start``/``stop``) and concatenating equals one bake, bit for bit."""
    unknown = [o for o in outputs if o not in OUTPUTS]
    if unknown:
        raise ClipError(f"unknown bake output(s) {', '.join(unknown)}: expected {', '.join(OUTPUTS)}")
    stop = clip.frame_count if stop is None else stop
    if not 0 <= start < stop <= clip.frame_count:
        raise ClipError(f"frames {start}:{stop} outside the clip's {clip.frame_count} frames")
    part = Clip(clip.fps, clip.names, clip.values[start:stop], clip.kind)
    evaluated = evaluate_clip(rig, part, lod=lod, progress=progress)
    baked: dict[str, np.ndarray] = {"fps": np.float64(clip.fps)}
    for name in outputs:
        baked[name] = np.ascontiguousarray(getattr(evaluated, name), np.float32)
        baked[OUTPUTS[name]] = np.asarray(getattr(rig, OUTPUTS[name]), dtype=str)
    return baked
