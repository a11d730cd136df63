"""Animation clips: named control values per frame, and their evaluation on a rig.

A :class:`Clip` is ``fps`` plus ``values (F, C)`` float32 for ``C`` named GUI or raw controls;
frame ``k`` sits at ``k / fps``. Files of clips are read and written by
:mod:`dnarig.exchange.clip_files`.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, fields
from typing import Any, Iterator

import numpy as np

from dnarig.errors import ClipError

__all__ = ["Clip", "evaluate_clip", "evaluate_batches", "DEFAULT_FPS", "KINDS", "is_float32"]

DEFAULT_FPS = 30.0
KINDS = ("gui", "raw")
_FLOAT32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True, eq=False)
class Clip:
    """Values of named controls over ``F`` frames: ``values (F, len(names))`` float32.

    ``kind`` says whether the names are GUI or raw controls. Construction checks the shapes,
    that names are unique, that ``fps`` is positive and that every value is finite."""

    fps: float
    names: tuple[str, ...]
    values: np.ndarray
    kind: str = "gui"

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(str(n) for n in self.names))
        object.__setattr__(self, "values", np.asarray(self.values, np.float32))
        object.__setattr__(self, "fps", float(self.fps) if is_float32(self.fps) else math.nan)
        if self.kind not in KINDS:
            raise ClipError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise ClipError(f"fps must be a positive number, got {self.fps}")
        if self.values.ndim != 2 or self.values.shape[1] != len(self.names):
            raise ClipError(f"values must have shape (frames, {len(self.names)}), got {self.values.shape}")
        if self.values.shape[0] == 0:
            raise ClipError("a clip needs at least one frame")
        duplicates = sorted(n for n, count in Counter(self.names).items() if count > 1)
        if duplicates:
            raise ClipError(f"control names appear more than once: {', '.join(duplicates)}")
        bad = np.argwhere(~np.isfinite(self.values))
        if len(bad):
            frame, col = (int(x) for x in bad[0])
            raise ClipError(f"value {self.values[frame, col]} is not finite", row=frame, column=self.names[col])

    @property
    def frame_count(self) -> int:
        return self.values.shape[0]

    @property
    def times(self) -> np.ndarray:
        """Time of each frame in seconds, ``(F,)`` float32 (frame ``k`` at ``k / fps``)."""
        return (np.arange(self.frame_count, dtype=np.float64) / self.fps).astype(np.float32)

    def to_controls(self, rig: Any) -> np.ndarray:
        """The clip as the rig's full control vector per frame, ``(F, n)`` float32 with ``n``
        its GUI (or raw) control count; controls the clip does not name stay 0. Raises
        :class:`ClipError` listing every name the rig does not know."""
        rig_names = rig.gui_names if self.kind == "gui" else rig.raw_names
        index = {n: i for i, n in enumerate(rig_names)}
        unknown = [n for n in self.names if n not in index]
        if unknown:
            raise ClipError(f"{len(unknown)} {self.kind} control(s) the rig does not have: {', '.join(unknown)}")
        out = np.zeros((self.frame_count, len(rig_names)), np.float32)
        out[:, [index[n] for n in self.names]] = self.values
        return out


def is_float32(value: "int | float") -> bool:
    """Whether ``value`` is finite and within float32's range (huge ints included)."""
    try:
        return math.isfinite(value) and abs(value) <= _FLOAT32_MAX
    except OverflowError:
        return False


def evaluate_clip(rig: Any, clip: Clip, lod: int = 0, progress: bool = False, chunk_size: int = 256) -> Any:
    """Evaluate every frame of ``clip`` on ``rig`` (a :class:`dnarig.Rig`) at ``lod``.

    Frames go through ``rig.evaluate`` ``chunk_size`` at a time (:func:`evaluate_batches`; a
    tqdm progress bar when ``progress`` is true); frames are independent, so the result equals
    one call over all frames. Returns :class:`dnarig.Outputs` with a leading frame axis."""
    from tqdm import tqdm

    parts = []
    with tqdm(total=clip.frame_count, unit="frame", desc="evaluating clip", disable=not progress) as bar:
        for _, part in evaluate_batches(rig, clip, lod, chunk_size):
            parts.append(part)
            bar.update(len(part.raw))
    first = parts[0]
    return type(first)(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                          for f in fields(first)})


def evaluate_batches(rig: Any, clip: Clip, lod: int = 0, chunk_size: int = 256) -> Iterator[tuple[int, Any]]:
    """Evaluate ``clip`` on ``rig`` at ``lod`` ``chunk_size`` frames at a time, without joining
    the batches: yields ``(start, outputs)``, the :class:`dnarig.Outputs` of frames
    ``start:start + n`` (``n <= chunk_size``), in order."""
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be at least 1, got {chunk_size}")
    controls = clip.to_controls(rig)
    for s in range(0, clip.frame_count, chunk_size):
        chunk = controls[s:s + chunk_size]
        yield s, (rig.evaluate(gui=chunk, raw=rig.rest_raw, lod=lod) if clip.kind == "gui"
                  else rig.evaluate(raw=chunk, lod=lod))
