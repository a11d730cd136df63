"""A performance take: source curves (ARKit shapes, FACS action units, head and eye angles)
sampled at the capture's own time stamps, with a validity flag per frame.

Readers in :mod:`dnarig.exchange.takes` build a :class:`Take` from a file; :meth:`Take.resample`
puts it on a regular grid at any rate, filling dropouts and gaps by interpolation or hold
(never by zeros). Mapping onto a rig's controls is :func:`dnarig.anim.mapping.map_take`.

Curve names are canonical: the 52 ARKit shapes in ARKit's lowerCamel spelling
(``jawOpen``, ``eyeLookOutLeft``), the head and eye angles as ``headYaw`` ... ``rightEyeRoll``
(radians), FACS action units as ``AU01`` ... (intensity 0..1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from dnarig.errors import ClipError

__all__ = ["Take", "FILLS"]

#: how :meth:`Take.resample` fills dropouts and gaps
FILLS = ("linear", "hold")
#: a step longer than this many nominal frames is a gap
_GAP_STEPS = 1.5


@dataclass(frozen=True, eq=False)
class Take:
    """``values (N, C)`` float32 source curves at ``times (N,)`` float64 seconds from the first
    row (strictly increasing); ``valid (N,)`` bool marks frames the capture measured (rows of a
    dropout hold NaN). ``fps`` is the capture's nominal rate, ``source`` the format read and
    ``path`` the file. Construction checks shapes, order and that some frame is valid."""

    names: tuple
    values: np.ndarray
    times: np.ndarray
    valid: np.ndarray
    fps: float
    source: str = ""
    path: Optional[str] = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(str(n) for n in self.names))
        values = np.array(self.values, np.float32, copy=True).reshape(-1, len(self.names))
        times = np.asarray(self.times, np.float64).reshape(-1)
        valid = np.asarray(self.valid, bool).reshape(-1)
        where = {"path": self.path}
        if not (len(values) == len(times) == len(valid)):
            raise ClipError(f"values, times and valid disagree on the frame count "
                            f"({len(values)}, {len(times)}, {len(valid)})", **where)
        if len(set(self.names)) != len(self.names):
            raise ClipError("curve names appear more than once", **where)
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise ClipError(f"fps must be a positive number, got {self.fps}", **where)
        if not valid.any():
            raise ClipError("a take needs at least one valid frame", **where)
        if not np.isfinite(times).all():
            raise ClipError("time stamps must be finite", row=int(np.argmin(np.isfinite(times))), **where)
        steps = np.diff(times)
        if (steps <= 0).any():
            k = int(np.argmax(steps <= 0)) + 1
            raise ClipError(f"time stamps must increase: {times[k]:.6f} s after {times[k - 1]:.6f} s",
                            row=k, **where)
        finite = np.isfinite(values)
        if not finite[valid].all():
            bad = np.argwhere(valid[:, None] & ~finite)
            raise ClipError("value is not finite", row=int(bad[0, 0]), column=self.names[bad[0, 1]], **where)
        values[~valid] = np.nan
        for name, a in (("values", values), ("times", times), ("valid", valid)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def frame_count(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        """Seconds from the first row to the last."""
        return float(self.times[-1] - self.times[0])

    def curve(self, name: str) -> np.ndarray:
        """One curve ``(N,)`` float32 (NaN on invalid frames)."""
        return self.values[:, self.names.index(name)]

    def resample(self, fps: Optional[float] = None, fill: str = "linear") -> "Take":
        """The take on a regular grid: frame ``k`` at ``times[0] + k / fps`` through the last
        row (``fps`` defaults to the capture's). Every output frame gets values: between valid
        source frames by linear interpolation; across a dropout or gap (a step over 1.5
        nominal frames) by ``fill`` (``"linear"`` or ``"hold"`` the last valid value); before
        the first / after the last valid frame by holding it. Every frame of the result is
        valid; ``meta["filled"]`` ``(F,)`` bool marks those that fell in a dropout or gap."""
        if fill not in FILLS:
            raise ValueError(f"fill must be one of {FILLS}, got {fill!r}")
        rate = self.fps if fps is None else float(fps)
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"fps must be a positive number, got {fps}")
        t0 = self.times[0]
        count = int(math.floor(self.duration * rate + 1e-6)) + 1
        t = t0 + np.arange(count) / rate
        tv, v = self.times[self.valid], self.values[self.valid]
        i = np.clip(np.searchsorted(tv, t, side="right") - 1, 0, len(tv) - 1)
        j = np.minimum(i + 1, len(tv) - 1)
        span = tv[j] - tv[i]
        w = np.where(span > 0, (t - tv[i]) / np.where(span > 0, span, 1.0), 0.0)
        w = np.clip(w, 0.0, 1.0)
        gap = span > _GAP_STEPS / self.fps
        if fill == "hold":
            w = np.where(gap & (w < 1.0), 0.0, w)
        out = v[i] * (1.0 - w[:, None]).astype(np.float32) + v[j] * w[:, None].astype(np.float32)
        filled = gap | (t < tv[0]) | (t > tv[-1])
        return Take(self.names, out, t - t0, np.ones(count, bool), rate, self.source, self.path,
                    dict(self.meta, filled=filled, source_fps=self.fps))

    def select(self, names) -> "Take":
        """The take with only ``names`` (in that order)."""
        idx = [self.names.index(n) for n in names]
        return Take(tuple(names), self.values[:, idx], self.times, self.valid, self.fps, self.source,
                    self.path, dict(self.meta))
