"""Procedural layers: blinks, eye saccades with look-at, breathing and idle micro-motion.

Each generator is seeded and deterministic, and a pure function of time: its random events
(blink onsets, fixations, breaths, noise keys) are drawn from ``numpy.random.Generator(PCG64(seed))``
in fixed chunks, in time order, as far as the latest time asked for, so the same seed gives the
same curves however the times are asked (all at once, or one frame at a time). Shapes are
piecewise polynomials (smoothstep), so batched and single-time values agree bit for bit.

Defaults and where they come from:

- **Blinks**: about 17 a minute (spontaneous blink rate at rest is 15–20/min, higher in
  conversation); a blink closes in about 0.1 s, stays closed up to a few tens of ms and opens
  more slowly (Stern, Walrath & Goldstein 1984: ~100 ms closing, ≤ 300 ms occluded, reopening);
  a fifth of the blinks are partial (the lids stop at 50–85 %).
- **Saccades**: fixations of 0.2 s plus a gamma-distributed rest (mean 0.45 s in all), each at a
  point drawn around the gaze centre (normal, 4° yaw and 2.5° pitch standard deviations, within
  15°), reached in the main-sequence duration ``21 ms + 2.2 ms/°`` (Carpenter 1988); and
  micro-saccades (0.2° standard deviation, 20 ms) about twice a second.
- **Breathing**: 15 breaths a minute (a resting adult breathes 12–20), inhale 40 % of a cycle.
- **Idle**: smooth value noise, a key every 0.8 s, a few hundredths of a control's range.
"""

from __future__ import annotations

import math
import re
import threading
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from dnarig.anim.mix.curves import smoothstep

__all__ = ["PROCEDURES", "Procedural", "Blinks", "Saccades", "Breathing", "Idle", "make_procedural", "look_at"]

_CHUNK = 64


class _Stream:
    """Events drawn lazily, in chunks of :data:`_CHUNK`, by ``draw(rng, n) -> {field: (n, ...)}``
    with a ``"length"`` field (seconds from one event to the next); ``starts (E,)`` and
    ``fields`` hold every event drawn so far."""

    def __init__(self, seed: int, draw: Callable[[np.random.Generator, int], dict]) -> None:
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self._draw = draw
        self._lock = threading.Lock()
        self.starts = np.zeros(0)
        self.fields: dict = {}
        self._end = 0.0

    def cover(self, t_max: float) -> None:
        """Draw chunks until the events reach past ``t_max``."""
        if t_max < self._end:
            return
        with self._lock:
            while t_max >= self._end:
                chunk = self._draw(self._rng, _CHUNK)
                lengths = chunk["length"]
                starts = self._end + np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
                self._end = float(starts[-1] + lengths[-1])
                self.starts = np.concatenate([self.starts, starts])
                for k, v in chunk.items():
                    self.fields[k] = np.concatenate([self.fields.get(k, np.zeros((0,) + v.shape[1:])), v])

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of the event each time falls in and the time since its start, ``(N,)`` each."""
        self.cover(float(np.max(t)) if len(t) else 0.0)
        i = np.maximum(np.searchsorted(self.starts, t, side="right") - 1, 0)
        return i, t - self.starts[i]


@dataclass(eq=False)
class Procedural:
    """A generator of control curves: ``controls`` it drives, ``values(t (N,)) -> (N, K)``."""

    controls: tuple
    seed: int = 0

    def values(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


# ------------------------------------------------------------------------------------- blinks

def _blink_draw(rate: float, partial: float) -> Callable:
    def draw(rng: np.random.Generator, n: int) -> dict:
        close = rng.uniform(0.07, 0.12, n)
        closed = rng.uniform(0.0, 0.06, n)
        opening = rng.uniform(0.14, 0.26, n)
        amplitude = np.where(rng.uniform(size=n) < partial, rng.uniform(0.5, 0.85, n), 1.0)
        busy = close + closed + opening
        mean_gap = max(60.0 / rate - 0.3, 0.3)
        gap = 0.15 + rng.gamma(2.0, (mean_gap - 0.15) / 2.0, n)
        return {"length": gap + busy, "lead": gap, "close": close, "closed": closed, "opening": opening,
                "amplitude": amplitude}
    return draw


@dataclass(eq=False)
class Blinks(Procedural):
    """Both eyelids closing and opening together (``CTRL_{L,R}_eye_blink.ty``, 1 = shut);
    ``rate`` blinks a minute, a ``partial`` fraction of them incomplete."""

    controls: tuple = ("CTRL_L_eye_blink.ty", "CTRL_R_eye_blink.ty")
    rate: float = 17.0
    partial: float = 0.2

    def __post_init__(self) -> None:
        self._stream = _Stream(self.seed, _blink_draw(self.rate, self.partial))

    def values(self, t: np.ndarray) -> np.ndarray:
        i, u = self._stream.at(t)
        f = self._stream.fields
        u = u - f["lead"][i]  # time since the lids started to move
        c, h, o, a = f["close"][i], f["closed"][i], f["opening"][i], f["amplitude"][i]
        shut = np.where(u < c, smoothstep(u / c), 1.0 - smoothstep((u - c - h) / o))
        v = np.where(u < 0, 0.0, a * shut)
        return np.repeat(v[:, None], len(self.controls), axis=1)


# ----------------------------------------------------------------------------------- saccades

def _steps(stream: _Stream, t: np.ndarray, duration_key: str) -> np.ndarray:
    """A step process: from the previous event's ``"to"`` (2,) to this one's, in its duration."""
    i, u = stream.at(t)
    to = stream.fields["to"]
    prev = np.where((i > 0)[:, None], to[np.maximum(i - 1, 0)], 0.0)
    s = smoothstep(u / stream.fields[duration_key][i])[:, None]
    return prev + (to[i] - prev) * s


def _fixation_draw(spread: tuple) -> Callable:
    def draw(rng: np.random.Generator, n: int) -> dict:
        to = rng.normal(0.0, 1.0, (n, 2)) * np.asarray(spread)
        to = np.clip(to, -15.0, 15.0)
        step = np.linalg.norm(np.diff(np.concatenate([to[:1] * 0, to]), axis=0), axis=1)
        return {"length": 0.2 + rng.gamma(2.0, 0.125, n), "to": to, "duration": 0.021 + 0.0022 * step}
    return draw


def _micro_draw(rng: np.random.Generator, n: int) -> dict:
    return {"length": 0.1 + rng.gamma(2.0, 0.2, n), "to": rng.normal(0.0, 0.2, (n, 2)), "duration": np.full(n, 0.02)}


#: the eye aim controls: (left tx, left ty, right tx, right ty)
EYE_CONTROLS = ("CTRL_L_eye.tx", "CTRL_L_eye.ty", "CTRL_R_eye.tx", "CTRL_R_eye.ty")


@dataclass(eq=False)
class Saccades(Procedural):
    """Saccades and micro-saccades of both eyes around a gaze: ``gaze`` (4,) are the eye aim
    controls at the centre (from :func:`look_at` for a 3D point), ``degrees (4,)`` how many
    degrees of eye rotation one control unit gives; ``spread`` (yaw, pitch) degrees is the
    standard deviation of the fixations around the centre."""

    controls: tuple = EYE_CONTROLS
    gaze: tuple = (0.0, 0.0, 0.0, 0.0)
    degrees: tuple = (30.0, 30.0, 30.0, 30.0)
    spread: tuple = (4.0, 2.5)

    def __post_init__(self) -> None:
        self._fixations = _Stream(self.seed, _fixation_draw(self.spread))
        self._micro = _Stream(self.seed + 0x5EED, _micro_draw)
        self._scale = 1.0 / np.asarray(self.degrees, np.float64)

    def values(self, t: np.ndarray) -> np.ndarray:
        yaw_pitch = _steps(self._fixations, t, "duration") + _steps(self._micro, t, "duration")  # (N, 2) degrees
        both = np.concatenate([yaw_pitch, yaw_pitch], axis=1)
        return np.asarray(self.gaze, np.float64) + both * self._scale


_EYE_JOINT = re.compile(r"^FACIAL_([LR])_Eye$", re.IGNORECASE)


def look_at(rig: Any, target: Sequence[float], lod: int = 0) -> tuple[tuple, tuple]:
    """Eye aim controls that point both eyes of ``rig`` at ``target`` (x, y, z in the rig's
    units and axes, the face looking along +z with +y up and its left at +x, as MetaHuman's
    y-up DNA). Each eye's degrees per control unit are measured on the rig (the eye joint's
    rotation at control value 1). Returns ``(gaze (4,), degrees (4,))`` in :data:`EYE_CONTROLS`
    order; gaze values are clipped to [-1, 1]."""
    names = {n: i for i, n in enumerate(rig.joint_names)}
    eyes = {m.group(1).upper(): names[n] for n in rig.joint_names for m in [_EYE_JOINT.match(n)] if m}
    world = rig.skeleton.world_matrices(rig.skeleton.local_matrices()) if eyes else None
    gaze, degrees = [], []
    for side in ("L", "R"):
        j = eyes.get(side)
        position = world[j, :3, 3] if j is not None else np.zeros(3)
        d = np.asarray(target, np.float64) - position
        yaw = math.degrees(math.atan2(d[0], d[2]))
        pitch = math.degrees(math.atan2(d[1], math.hypot(d[0], d[2])))
        for axis, angle in (("tx", yaw), ("ty", pitch)):
            name = f"CTRL_{side}_eye.{axis}"
            per_unit = 30.0
            if j is not None and name in rig.gui_names and rig.load_joints:
                moved = rig.evaluate(gui={name: 1.0}, raw=rig.rest_raw, lod=lod).joints[j, 3:6]
                if np.isfinite(moved).all() and np.abs(moved).max() > 0:
                    per_unit = float(np.abs(moved).max())
            degrees.append(per_unit)
            gaze.append(float(np.clip(angle / per_unit, -1.0, 1.0)))
    return tuple(gaze), tuple(degrees)


# ---------------------------------------------------------------------------------- breathing

def _breath_draw(rate: float) -> Callable:
    def draw(rng: np.random.Generator, n: int) -> dict:
        return {"length": 60.0 / rate * rng.uniform(0.85, 1.15, n), "amplitude": rng.uniform(0.8, 1.2, n)}
    return draw


#: (control, gain at a full breath)
BREATHING_CONTROLS = (("CTRL_L_nose.tx", 0.12), ("CTRL_R_nose.tx", 0.12), ("CTRL_L_nose.ty", 0.05),
                      ("CTRL_R_nose.ty", 0.05), ("CTRL_L_neck_stretch.ty", 0.08), ("CTRL_R_neck_stretch.ty", 0.08),
                      ("CTRL_neck_throatExhaleInhale.ty", 0.3), ("CTRL_C_jaw.ty", 0.01))


@dataclass(eq=False)
class Breathing(Procedural):
    """Nostrils flaring and the neck stretching with each breath: ``rate`` breaths a minute,
    inhaling over the first 40 % of each cycle."""

    controls: tuple = tuple(n for n, _ in BREATHING_CONTROLS)
    rate: float = 15.0

    def __post_init__(self) -> None:
        self._stream = _Stream(self.seed, _breath_draw(self.rate))
        self._gains = np.array([g for _, g in BREATHING_CONTROLS])

    def values(self, t: np.ndarray) -> np.ndarray:
        i, u = self._stream.at(t)
        f = self._stream.fields
        period = f["length"][i]
        inhale = 0.4 * period
        shape = np.where(u < inhale, smoothstep(u / inhale), 1.0 - smoothstep((u - inhale) / (period - inhale)))
        return (f["amplitude"][i] * shape)[:, None] * self._gains


# --------------------------------------------------------------------------------------- idle

#: (control, amplitude: the noise's standard deviation)
IDLE_CONTROLS = (("CTRL_L_brow_raiseIn.ty", 0.04), ("CTRL_R_brow_raiseIn.ty", 0.04),
                 ("CTRL_L_brow_raiseOut.ty", 0.03), ("CTRL_R_brow_raiseOut.ty", 0.03),
                 ("CTRL_L_brow_down.ty", 0.03), ("CTRL_R_brow_down.ty", 0.03),
                 ("CTRL_L_eye_squintInner.ty", 0.03), ("CTRL_R_eye_squintInner.ty", 0.03),
                 ("CTRL_L_mouth_cornerPull.ty", 0.03), ("CTRL_R_mouth_cornerPull.ty", 0.03),
                 ("CTRL_L_mouth_cornerDepress.ty", 0.02), ("CTRL_R_mouth_cornerDepress.ty", 0.02),
                 ("CTRL_C_jaw.ty", 0.012))


@dataclass(eq=False)
class Idle(Procedural):
    """Small smooth wandering of brows, lids, mouth corners and jaw: value noise with a key
    every ``period`` seconds (smoothstep between keys), ``amplitude`` times each control's
    gain; negative excursions are folded up for controls that only go one way (``abs``)."""

    controls: tuple = tuple(n for n, _ in IDLE_CONTROLS)
    period: float = 0.8
    amplitude: float = 1.0

    def __post_init__(self) -> None:
        k = len(self.controls)
        period = self.period
        self._stream = _Stream(self.seed, lambda rng, n: {"length": np.full(n, period),
                                                          "key": rng.normal(0.0, 1.0, (n, k))})
        self._gains = self.amplitude * np.array([g for _, g in IDLE_CONTROLS])

    def values(self, t: np.ndarray) -> np.ndarray:
        self._stream.cover(float(np.max(t)) + self.period if len(t) else self.period)
        i, u = self._stream.at(t)
        key = self._stream.fields["key"]
        s = smoothstep(u / self.period)[:, None]
        return np.abs(key[i] + (key[i + 1] - key[i]) * s) * self._gains


#: procedural layer kinds → generator class
PROCEDURES = {"blink": Blinks, "saccade": Saccades, "breathing": Breathing, "idle": Idle}


def make_procedural(kind: str, seed: int, **params: Any) -> Procedural:
    """The generator of ``kind`` (one of :data:`PROCEDURES`) with ``seed`` and its parameters."""
    return PROCEDURES[kind](seed=seed, **params)
