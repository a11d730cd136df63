"""Compiled layers: a source of control values over time, where they go, and a weight.

A layer writes ``columns (K,)`` of the mix (GUI or raw control indices). At times ``t (N,)``
float64 its :meth:`Layer.weights` are ``(N,)`` float64 and its :meth:`Layer.values` ``(N, K)``
(mixed in float32);
:func:`apply` folds it into the mix below it:

- ``override`` at weight ``w``: ``(1 − w)·below + w·layer``;
- ``additive``: ``below + w·(layer − reference)``.

Outside ``[start, end)`` the weight is 0 (the layer contributes nothing); ``fade_in`` and
``fade_out`` ramp it (linear or smoothstep) at both ends, times the weight curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Optional

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.anim.mix.curves import Curve, ramp

__all__ = ["Layer", "ClipSource", "ProceduralSource", "PoseSource", "apply"]


@dataclass(frozen=True, eq=False)
class ClipSource:
    """A clip's frames ``values (F, S)`` float32 at ``fps``, read at local time ``u``:
    clip time ``trim_in + warp(u)·speed`` (``u·speed`` without a warp), looping over
    ``[trim_in, trim_out)`` or holding ``trim_out`` (the last frame by default)."""

    values: np.ndarray
    fps: float
    trim_in: float = 0.0
    trim_out: float = 0.0
    loop: bool = False
    speed: float = 1.0
    warp: Optional[Curve] = None

    @classmethod
    def of(cls, clip: Clip, columns: np.ndarray, trim: tuple = (0.0, None), **kw: Any) -> "ClipSource":
        last = (clip.frame_count - 1) / clip.fps
        out = last if trim[1] is None else min(float(trim[1]), last)
        return cls(np.ascontiguousarray(clip.values[:, columns], np.float32), clip.fps, float(trim[0]), out, **kw)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        local = self.warp(u) if self.warp is not None else u
        c = self.trim_in + local * self.speed
        span = self.trim_out - self.trim_in
        if self.loop and span > 0:
            c = self.trim_in + np.mod(c - self.trim_in, span)
        p = np.clip(c, self.trim_in, self.trim_out) * self.fps
        nearest = np.rint(p)
        p = np.where(np.abs(p - nearest) < 1e-6, nearest, p)  # a time on a frame gives that frame
        last = len(self.values) - 1
        i0 = np.clip(np.floor(p), 0, last).astype(np.intp)
        i1 = np.minimum(i0 + 1, last)
        frac = (p - i0).astype(np.float32)[:, None]
        v0 = self.values[i0]
        return v0 + frac * (self.values[i1] - v0)

    def at_start(self) -> np.ndarray:
        """The values at the trim start, ``(S,)``: the ``first_frame`` reference."""
        return replace(self, warp=None, loop=False)(np.zeros(1))[0]


@dataclass(frozen=True, eq=False)
class ProceduralSource:
    """A procedural generator's columns ``picks`` (of its ``controls``) at local times."""

    generator: Any
    picks: np.ndarray

    def __call__(self, u: np.ndarray) -> np.ndarray:
        return self.generator.values(u)[:, self.picks]


@dataclass(frozen=True, eq=False)
class PoseSource:
    """A constant pose ``(K,)``: the values of a reaction at full intensity."""

    pose: np.ndarray

    def __call__(self, u: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.pose, (len(u), len(self.pose)))


@dataclass(frozen=True, eq=False)
class Layer:
    """One compiled layer (see the module docstring); ``where`` is its JSON path."""

    name: str
    mode: str
    space: str
    columns: np.ndarray
    source: Any
    reference: np.ndarray
    weight: Curve
    start: float = 0.0
    end: float = math.inf
    fade_in: float = 0.0
    fade_out: float = 0.0
    fade: str = "smoothstep"
    enabled: bool = True
    where: str = ""

    def weights(self, t: np.ndarray) -> np.ndarray:
        """``(N,)`` float64 weight at times ``t``: 0 outside ``[start, end)``."""
        w = self.weight(t)
        if self.fade_in > 0:
            w = w * ramp((t - self.start) / self.fade_in, self.fade)
        if self.fade_out > 0 and math.isfinite(self.end):
            w = w * ramp((self.end - t) / self.fade_out, self.fade)
        return np.where((t >= self.start) & (t < self.end), w, 0.0)

    def values(self, t: np.ndarray) -> np.ndarray:
        """``(N, K)`` float64 values at times ``t`` (local time ``t − start``)."""
        return self.source(t - self.start)

    def with_weight(self, scale: float, enabled: bool) -> "Layer":
        """The layer with its weight curve scaled and enabled or not."""
        return replace(self, weight=Curve(self.weight.times, self.weight.values * scale, self.weight.shape),
                       enabled=enabled)


def apply(mix: np.ndarray, layer: Layer, t: np.ndarray) -> None:
    """Fold ``layer`` into ``mix (N, C)`` float32 in place at times ``t (N,)`` float64 (only the
    frames where its weight is not 0 are touched)."""
    if not layer.enabled or not len(layer.columns):
        return
    w = layer.weights(t)
    rows = np.flatnonzero(w)
    if not len(rows):
        return
    if len(rows) < len(t):
        t, w = t[rows], w[rows]
        index = np.ix_(rows, layer.columns)
    else:
        index = (slice(None), layer.columns)
    v = np.asarray(layer.values(t), np.float32)
    below = mix[index]
    w = w.astype(np.float32)[:, None]
    if layer.mode == "override":
        mix[index] = (1.0 - w) * below + w * v
    else:
        mix[index] = below + w * (v - layer.reference)
