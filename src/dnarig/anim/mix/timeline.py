"""The timeline: layers compiled for a rig, mixed in control space, evaluated through the rig.

Mixing happens on controls, never on outputs: the rig is non-linear (GUI → raw clamps, PSD
products, LOD-pruned joint groups), so a mix is evaluated by the rig as a whole.

>>> timeline = Timeline(rig, spec)                  # spec from parse_timeline / read_timeline
>>> clip = timeline.bake()                          # frames k / fps, 0 .. duration, as a Clip
>>> outputs = timeline.evaluate(lod=0)              # the same frames through the rig, batched
>>> timeline.trigger("light", intensity=1.0)        # live: an event at the playhead
>>> frame = timeline.step()                         # live: evaluate the playhead, advance a frame

Order: GUI-space layers apply in order, the result is clamped to each GUI control's range and
mapped to raw controls, then raw-space layers apply in order. ``timeline.step()`` gives, frame
by frame, bit for bit the frames ``evaluate`` gives in one batch, given the same events.
"""

from __future__ import annotations

import math
from typing import Any, Optional, Sequence

import numpy as np

from dnarig.errors import TimelineError
from dnarig.anim.clip import Clip
from dnarig.anim.mix.layers import ClipSource, Layer, PoseSource, ProceduralSource, apply
from dnarig.anim.mix.procedural import look_at, make_procedural
from dnarig.anim.mix.reactions import EMOTIONS, REACTIONS, reaction_pose
from dnarig.anim.mix.spec import LayerSpec, TimelineSpec

__all__ = ["Timeline", "gui_ranges", "reaction_spec", "LOOKAHEAD"]

#: frames the live playhead mixes ahead in one batch (dropped when an event is triggered)
LOOKAHEAD = 64


def gui_ranges(rig: Any) -> tuple[np.ndarray, np.ndarray]:
    """Each GUI control's range ``(lo (G,), hi (G,))`` float64: the lowest ``from`` and highest
    ``to`` over its GUI → raw rows (``[0, 0]`` for a control no row reads)."""
    table = rig.gui_to_raw_table
    g = len(rig.gui_names)
    lo, hi = np.full(g, np.inf), np.full(g, -np.inf)
    np.minimum.at(lo, np.asarray(table.inputs, np.intp), np.asarray(table.lo, np.float64))
    np.maximum.at(hi, np.asarray(table.inputs, np.intp), np.asarray(table.hi, np.float64))
    unused = ~np.isfinite(lo)
    lo[unused] = hi[unused] = 0.0
    return lo, hi


class Timeline:
    """A :class:`TimelineSpec` compiled for ``rig`` (a :class:`dnarig.Rig`), with a live
    playhead for :meth:`step` and :meth:`trigger`. The layers are immutable; events added by
    :meth:`trigger` become layers on top, in the order they were triggered."""

    def __init__(self, rig: Any, spec: TimelineSpec, lod: int = 0) -> None:
        self.rig, self.spec = rig, spec
        self.fps, self.duration, self.space = spec.fps, spec.duration, spec.space
        self.lo, self.hi = (r.astype(np.float32) for r in gui_ranges(rig))
        self._gui_index = {n: i for i, n in enumerate(rig.gui_names)}
        self._raw_index = {n: i for i, n in enumerate(rig.raw_names)}
        self._specs = list(spec.layers)
        self.lod = lod
        self.layers: list[Layer] = self.compile_layers(self._specs)
        self.reset()

    # ------------------------------------------------------------------ compiling

    def _fail(self, where: str, message: str) -> TimelineError:
        return TimelineError(message, path=self.spec.path, where=where)

    def _names(self, space: str) -> list:
        return self.rig.gui_names if space == "gui" else self.rig.raw_names

    def _columns(self, spec: LayerSpec, names: Sequence[str], where: str) -> tuple[np.ndarray, np.ndarray]:
        """``(columns in the mix, positions in names)`` of the names the layer's mask keeps."""
        index = self._gui_index if spec.space == "gui" else self._raw_index
        for k, c in enumerate(spec.mask.controls):
            if c not in index:
                raise self._fail(f"{spec.where}.mask.controls[{k}]", f"unknown {spec.space} control {c!r}")
        present = [k for k, n in enumerate(names) if n in index]
        keep = spec.mask.select([names[k] for k in present])
        picks = np.array([k for k, ok in zip(present, keep) if ok], np.intp)
        return np.array([index[names[k]] for k in picks], np.intp), picks

    def _layer(self, spec: LayerSpec, emotion_end: tuple) -> Layer:
        base = dict(name=spec.name, mode=spec.mode, space=spec.space, weight=spec.weight, start=spec.start,
                    end=spec.end, fade_in=spec.fade_in, fade_out=spec.fade_out, fade=spec.fade,
                    enabled=spec.enabled, where=spec.where)
        if spec.kind == "clip":
            clip = spec.clip
            index = self._gui_index if spec.space == "gui" else self._raw_index
            unknown = [n for n in clip.names if n not in index]
            if unknown:
                raise self._fail(f"{spec.where}.clip", f"{len(unknown)} {clip.kind} control(s) the rig does not have: "
                                                       f"{', '.join(unknown[:8])}")
            columns, picks = self._columns(spec, clip.names, spec.where)
            source = ClipSource.of(clip, picks, spec.trim, loop=spec.loop, speed=spec.speed, warp=spec.warp)
            if spec.reference == "first_frame":
                reference = source.at_start()
            else:
                rest = np.zeros(len(self.rig.gui_names)) if spec.space == "gui" else self.rig.rest_raw
                reference = np.asarray(rest, np.float32)[columns]
            return Layer(columns=columns, source=source, reference=reference, **base)
        if spec.kind == "procedural":
            params = dict(spec.params)
            if spec.procedural == "saccade":
                if "target" in params:
                    params["gaze"], params["degrees"] = look_at(self.rig, params.pop("target"), self.lod)
                elif "gaze" in params:
                    tx, ty = params["gaze"]
                    params["gaze"] = (tx, ty, tx, ty)
            generator = make_procedural(spec.procedural, spec.seed, **params)
            columns, picks = self._columns(spec, generator.controls, spec.where)
            return Layer(columns=columns, source=ProceduralSource(generator, picks),
                         reference=np.zeros(len(columns), np.float32), **base)
        if spec.pose:
            pose = dict(spec.pose)
            for name in pose:
                if name not in self._gui_index:
                    raise self._fail(f"{spec.where}.pose.{name}", f"unknown gui control {name!r}")
        else:
            pose = reaction_pose(spec.event, spec.emotion or "neutral")
        names = list(pose)
        columns, picks = self._columns(spec, names, spec.where)
        values = (np.array([pose[names[k]] for k in picks], np.float64) * spec.intensity).astype(np.float32)
        if spec.event == "emotion":
            base["end"], base["fade_out"] = emotion_end
        return Layer(columns=columns, source=PoseSource(values), reference=np.zeros(len(columns), np.float32), **base)

    def compile_layers(self, specs: Sequence[LayerSpec]) -> list:
        """Layers of ``specs`` for this rig; each emotion event ends where the next one (by
        time) starts, fading out over that one's crossfade."""
        emotions = sorted((s.start, k) for k, s in enumerate(specs) if s.kind == "event" and s.event == "emotion")
        ends: dict = {}
        for (at, k), nxt in zip(emotions, emotions[1:] + [None]):
            ends[k] = (math.inf, 0.0) if nxt is None else (specs[nxt[1]].start + specs[nxt[1]].fade_in,
                                                             specs[nxt[1]].fade_in)
        return [self._layer(s, ends.get(k, (s.end, s.fade_out))) for k, s in enumerate(specs)]

    # ------------------------------------------------------------------ mixing

    @property
    def kind(self) -> str:
        """``"gui"``, or ``"raw"`` when the timeline or one of its layers works on raw controls."""
        return "raw" if self.space == "raw" or any(l.space == "raw" for l in self.layers) else "gui"

    def frame_times(self) -> np.ndarray:
        """``(F,)`` float64: ``k / fps`` for ``k = 0 .. floor(duration · fps)``."""
        return np.arange(self.spec.frame_count, dtype=np.float64) / self.fps

    def controls(self, times: Optional[np.ndarray] = None, layers: Optional[Sequence[Layer]] = None) -> np.ndarray:
        """The mix at ``times (N,)`` seconds (default: :meth:`frame_times`): ``(N, G)`` float32
        GUI values, or ``(N, R)`` raw values when :attr:`kind` is ``"raw"``."""
        t = self.frame_times() if times is None else np.asarray(times, np.float64).reshape(-1)
        layers = self.layers if layers is None else layers
        if self.space == "gui":
            mix = np.zeros((len(t), len(self.rig.gui_names)), np.float32)
            for layer in layers:
                if layer.space == "gui":
                    apply(mix, layer, t)
            gui = np.clip(mix, self.lo, self.hi, out=mix)
            if not any(l.space == "raw" for l in layers):
                return gui
            raw = self.rig.gui_to_raw(gui)
            raw[:, self.rig.undriven_raw] = self.rig.rest_raw[self.rig.undriven_raw]
        else:
            raw = np.tile(self.rig.rest_raw, (len(t), 1))
        for layer in layers:
            if layer.space == "raw":
                apply(raw, layer, t)
        return raw

    def _evaluate(self, controls: np.ndarray, lod: int) -> Any:
        if self.kind == "gui":
            return self.rig.evaluate(gui=controls, raw=self.rig.rest_raw, lod=lod)
        return self.rig.evaluate(raw=controls, lod=lod)

    def evaluate(self, lod: Optional[int] = None, times: Optional[np.ndarray] = None) -> Any:
        """Rig outputs of the mix at ``times`` (default: every frame), batched."""
        return self._evaluate(self.controls(times), self.lod if lod is None else lod)

    def bake(self) -> Clip:
        """The mix at every frame as a clip of the controls some layer writes, in rig order (for
        a raw mix, also every raw control the GUI layers moved off its rest value)."""
        values = self.controls()
        used = [l.columns for l in self.layers if l.space == self.kind]
        if self.kind == "raw":
            used.append(np.flatnonzero((values != np.asarray(self.rig.rest_raw, np.float32)).any(axis=0)))
        used = np.unique(np.concatenate(used + [np.zeros(0, np.intp)]).astype(np.intp))
        names = self._names(self.kind)
        if not len(used):
            used = np.arange(len(names))
        return Clip(self.fps, tuple(names[i] for i in used), values[:, used], self.kind)

    # ------------------------------------------------------------------ live

    def reset(self) -> None:
        """Put the playhead back at 0 (triggered events stay)."""
        self._frame = 0
        self._free_clock = False
        self.time = 0.0
        self._ahead: Optional[np.ndarray] = None  # mixed controls of frames _ahead_from ...
        self._ahead_from = 0

    def _controls_now(self) -> np.ndarray:
        """The mix at the playhead, ``(1, C)``. On the frame grid the next :data:`LOOKAHEAD`
        frames are mixed in one batch and kept until an event changes the timeline (the same
        elementwise arithmetic as a batch of any size, so the same numbers)."""
        if self._free_clock:
            return self.controls(np.array([self.time]))
        k = self._frame
        if self._ahead is None or not self._ahead_from <= k < self._ahead_from + len(self._ahead):
            self._ahead = self.controls(np.arange(k, k + LOOKAHEAD, dtype=np.float64) / self.fps)
            self._ahead_from = k
        return self._ahead[k - self._ahead_from][None]

    def step(self, dt: Optional[float] = None) -> Any:
        """Evaluate the frame at the playhead (outputs of one frame, batch shape ``(1,)``), then
        advance it by ``dt`` seconds (default one frame: the playhead stays on ``k / fps``)."""
        out = self._evaluate(self._controls_now(), self.lod)
        if dt is None and not self._free_clock:
            self._frame += 1
            self.time = self._frame / self.fps
        else:
            self._free_clock = True
            self.time += 1.0 / self.fps if dt is None else float(dt)
        return out

    def trigger(self, event: str, **fields: Any) -> LayerSpec:
        """Start a reaction (``light``, ``startle`` or ``emotion``) at the playhead (or ``at=``),
        with the fields of :func:`reaction_spec`: the same as an event layer with these fields
        at the end of the timeline's layers."""
        fields.setdefault("at", self.time)
        spec = reaction_spec(event, index=len(self._specs), **fields)
        self._specs.append(spec)
        self.layers = self.compile_layers(self._specs)
        self._ahead = None
        return spec


def reaction_spec(event: str, at: float, *, index: int = 0, intensity: float = 1.0, emotion: Optional[str] = None,
                  attack: Optional[float] = None, hold: Optional[float] = None, release: Optional[float] = None,
                  crossfade: Optional[float] = None) -> LayerSpec:
    """The event layer of a reaction at ``at`` seconds (what a timeline file's
    ``{"event": ..., "at": ...}`` gives), named as layer ``index``; fields left out take the
    reaction's defaults (:data:`dnarig.anim.mix.reactions.REACTIONS`)."""
    if event not in REACTIONS:
        raise ValueError(f"unknown reaction {event!r}; choose from {', '.join(REACTIONS)}")
    if event == "emotion" and emotion not in EMOTIONS:
        raise ValueError(f"unknown emotion {emotion!r}; choose from {', '.join(EMOTIONS)}")
    _, a, h, r = REACTIONS[event]
    if event == "emotion":
        a = r = a if crossfade is None else float(crossfade)
    else:
        a, h, r = (a if attack is None else attack), (h if hold is None else hold), (r if release is None else release)
    at = float(at)
    return LayerSpec(where=f"$.layers[{index}]", kind="event", name=emotion or event, mode="additive", event=event,
                     emotion=emotion or "", intensity=float(intensity), start=at, fade_in=a, fade_out=r,
                     end=at + a + h + r)
