"""The timeline file, parsed: a JSON document (already decoded) into a :class:`TimelineSpec`.

Shape (keys left out take the defaults shown)::

    {"fps": 30, "duration": 4.0, "space": "gui",
     "layers": [
       {"clip": "talk.json", "mode": "override", "weight": 1.0},
       {"clip": "smile.json", "mode": "additive", "reference": "rest", "start": 1.0, "speed": 1.0,
        "loop": false, "trim": [0.0, null], "warp": {"times": [...], "values": [...]},
        "weight": {"times": [1.0, 1.5, 3.0, 3.5], "values": [0, 1, 1, 0], "shape": "linear"},
        "fade_in": 0.0, "fade_out": 0.0, "fade": "smoothstep", "end": null,
        "mask": {"regions": ["mouth", "cheek"], "sides": ["L", "R", "C"], "controls": []}},
       {"procedural": "blink", "seed": 3, "weight": 1.0, "rate": 17, "partial": 0.2},
       {"procedural": "saccade", "seed": 1, "target": [0, 160, 60]},
       {"event": "light", "at": 2.0, "intensity": 1.0, "attack": 0.12, "hold": 1.0, "release": 0.6},
       {"event": "emotion", "at": 1.0, "emotion": "happy", "crossfade": 0.5}]}

Every layer also takes ``name``, ``enabled`` and (clip layers) ``space``. Parsing checks types,
ranges and names that need no rig (modes, regions, sides, procedures, reactions, emotions);
control names are checked when the timeline is compiled for a rig. A problem raises
:class:`dnarig.errors.TimelineError` naming the file and the JSON path (``$.layers[1].weight``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import numpy as np

from dnarig.errors import TimelineError
from dnarig.anim.clip import Clip
from dnarig.anim.mix.curves import SHAPES, Curve
from dnarig.anim.mix.masks import MASK_REGIONS, SIDES, Mask
from dnarig.anim.mix.procedural import PROCEDURES
from dnarig.anim.mix.reactions import EMOTIONS, REACTIONS

__all__ = ["LayerSpec", "TimelineSpec", "parse_timeline", "MODES", "REFERENCES", "SPACES"]

MODES = ("override", "additive")
REFERENCES = ("rest", "first_frame")
SPACES = ("gui", "raw")

#: a clip loader: (the "clip" string, its JSON path) -> Clip
ClipLoader = Callable[[str, str], Clip]

_COMMON = {"name", "enabled", "mode", "weight", "mask", "start", "end", "fade_in", "fade_out", "fade"}
_CLIP_KEYS = _COMMON | {"clip", "reference", "space", "speed", "loop", "trim", "warp"}
_PROCEDURAL_KEYS = {
    "blink": {"rate", "partial"}, "saccade": {"target", "gaze", "spread"},
    "breathing": {"rate"}, "idle": {"period", "amplitude"},
}
_EVENT_KEYS = {"event", "at", "intensity", "attack", "hold", "release", "name", "enabled", "weight", "mask"}
_EMOTION_KEYS = _EVENT_KEYS - {"attack", "hold", "release"} | {"emotion", "pose", "crossfade"}


@dataclass(frozen=True)
class LayerSpec:
    """One parsed layer (``kind``: ``"clip"``, ``"procedural"`` or ``"event"``) and the JSON
    path ``where`` it came from. Fields that do not apply to a kind keep their defaults."""

    where: str
    kind: str
    name: str
    mode: str = "override"
    reference: str = "rest"
    space: str = "gui"
    start: float = 0.0
    end: float = math.inf
    fade_in: float = 0.0
    fade_out: float = 0.0
    fade: str = "smoothstep"
    weight: Curve = field(default_factory=lambda: Curve.constant(1.0))
    mask: Mask = Mask.EVERYTHING  # type: ignore[attr-defined]
    enabled: bool = True
    clip: Optional[Clip] = None
    trim: tuple = (0.0, None)
    loop: bool = False
    speed: float = 1.0
    warp: Optional[Curve] = None
    procedural: str = ""
    seed: int = 0
    params: tuple = ()  # ((name, value), ...) for the generator
    event: str = ""
    intensity: float = 1.0
    emotion: str = ""
    pose: tuple = ()  # ((control, value), ...) for emotion events with their own pose


@dataclass(frozen=True)
class TimelineSpec:
    """A parsed timeline: frames ``k / fps`` for ``k = 0 .. floor(duration · fps)``."""

    fps: float
    duration: float
    space: str
    layers: tuple
    path: Optional[str] = None

    @property
    def frame_count(self) -> int:
        return int(math.floor(self.duration * self.fps + 1e-9)) + 1


class _Parser:
    def __init__(self, path: Optional[str], load_clip: Optional[ClipLoader]) -> None:
        self.path, self.load_clip = path, load_clip

    def fail(self, where: str, message: str) -> TimelineError:
        return TimelineError(message, path=self.path, where=where)

    def object(self, v: Any, where: str, allowed: set) -> dict:
        if not isinstance(v, dict):
            raise self.fail(where, f"expected an object, got {_kind(v)}")
        extra = sorted(set(v) - allowed)
        if extra:
            raise self.fail(f"{where}.{extra[0]}", f"unknown key (expected one of {', '.join(sorted(allowed))})")
        return v

    def number(self, v: Any, where: str, lo: float = -math.inf, positive: bool = False,
               none: bool = False) -> Optional[float]:
        if v is None and none:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(where, f"expected a finite number, got {_kind(v)}")
        if positive and not v > 0:
            raise self.fail(where, f"expected a number above 0, got {v!r}")
        if v < lo:
            raise self.fail(where, f"expected a number of at least {lo}, got {v!r}")
        return float(v)

    def integer(self, v: Any, where: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2 ** 63:
            raise self.fail(where, f"expected a non-negative integer, got {_kind(v)}")
        return v

    def boolean(self, v: Any, where: str) -> bool:
        if not isinstance(v, bool):
            raise self.fail(where, f"expected true or false, got {_kind(v)}")
        return v

    def choice(self, v: Any, where: str, choices: tuple) -> str:
        if not isinstance(v, str) or v not in choices:
            raise self.fail(where, f"expected one of {', '.join(map(repr, choices))}, got {_kind(v)}")
        return v

    def string(self, v: Any, where: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.fail(where, f"expected a non-empty string, got {_kind(v)}")
        return v

    def array(self, v: Any, where: str, length: Optional[int] = None, minimum: int = 0) -> list:
        if not isinstance(v, list):
            raise self.fail(where, f"expected a list, got {_kind(v)}")
        if (length is not None and len(v) != length) or len(v) < minimum:
            want = f"{length}" if length is not None else f"at least {minimum}"
            raise self.fail(where, f"expected {want} items, got {len(v)}")
        return v

    def numbers(self, v: Any, where: str, length: Optional[int] = None, minimum: int = 0) -> list:
        return [self.number(x, f"{where}[{k}]") for k, x in enumerate(self.array(v, where, length, minimum))]

    def curve(self, v: Any, where: str) -> Curve:
        if not isinstance(v, dict):
            return Curve.constant(self.number(v, where))
        self.object(v, where, {"times", "values", "shape"})
        for key in ("times", "values"):
            if key not in v:
                raise self.fail(f"{where}.{key}", "missing")
        times = self.numbers(v["times"], f"{where}.times", minimum=1)
        values = self.numbers(v["values"], f"{where}.values", length=len(times))
        for k in range(1, len(times)):
            if not times[k] > times[k - 1]:
                raise self.fail(f"{where}.times[{k}]", f"times must increase, got {times[k]!r} after {times[k - 1]!r}")
        shape = self.choice(v.get("shape", "linear"), f"{where}.shape", SHAPES)
        return Curve(np.array(times), np.array(values), shape)

    def mask(self, v: Any, where: str) -> Mask:
        self.object(v, where, {"regions", "sides", "controls"})
        regions = sides = None
        if "regions" in v:
            regions = tuple(self.choice(r, f"{where}.regions[{k}]", MASK_REGIONS)
                            for k, r in enumerate(self.array(v["regions"], f"{where}.regions")))
        if "sides" in v:
            sides = tuple(self.choice(s, f"{where}.sides[{k}]", SIDES)
                          for k, s in enumerate(self.array(v["sides"], f"{where}.sides")))
        controls = tuple(self.string(c, f"{where}.controls[{k}]")
                         for k, c in enumerate(self.array(v.get("controls", []), f"{where}.controls")))
        if regions is None and sides is None and not controls and "controls" not in v:
            return Mask.EVERYTHING  # type: ignore[attr-defined]
        return Mask(regions, sides, controls)

    def common(self, v: dict, where: str, name: str, default_mode: str) -> dict:
        out: dict = {"where": where, "name": name}
        if "name" in v:
            out["name"] = self.string(v["name"], f"{where}.name")
        if "enabled" in v:
            out["enabled"] = self.boolean(v["enabled"], f"{where}.enabled")
        out["mode"] = self.choice(v.get("mode", default_mode), f"{where}.mode", MODES)
        if "weight" in v:
            out["weight"] = self.curve(v["weight"], f"{where}.weight")
        if "mask" in v:
            out["mask"] = self.mask(v["mask"], f"{where}.mask")
        for key in ("start", "fade_in", "fade_out"):
            if key in v:
                out[key] = self.number(v[key], f"{where}.{key}", lo=0.0)
        if v.get("end") is not None:
            out["end"] = self.number(v["end"], f"{where}.end", lo=out.get("start", 0.0))
        if "fade" in v:
            out["fade"] = self.choice(v["fade"], f"{where}.fade", SHAPES)
        return out

    def clip_layer(self, v: dict, where: str, space: str) -> LayerSpec:
        self.object(v, where, _CLIP_KEYS)
        ref = self.string(v["clip"], f"{where}.clip")
        out = self.common(v, where, ref, "override")
        out["reference"] = self.choice(v.get("reference", "rest"), f"{where}.reference", REFERENCES)
        out["space"] = self.choice(v.get("space", space), f"{where}.space", SPACES)
        if "speed" in v:
            out["speed"] = self.number(v["speed"], f"{where}.speed", positive=True)
        if "loop" in v:
            out["loop"] = self.boolean(v["loop"], f"{where}.loop")
        if "warp" in v:
            out["warp"] = self.curve(v["warp"], f"{where}.warp")
        if "trim" in v:
            trim = self.array(v["trim"], f"{where}.trim", length=2)
            start = self.number(trim[0], f"{where}.trim[0]", lo=0.0)
            end = self.number(trim[1], f"{where}.trim[1]", lo=start, none=True)
            out["trim"] = (start, end)
        if self.load_clip is None:
            raise self.fail(f"{where}.clip", "clip layers need a clip loader (read the timeline from a file)")
        clip = self.load_clip(ref, f"{where}.clip")
        if clip.kind != out["space"]:
            raise self.fail(f"{where}.clip", f"a {clip.kind} clip in a {out['space']} layer")
        if out.get("trim", (0.0, None))[0] > (clip.frame_count - 1) / clip.fps:
            raise self.fail(f"{where}.trim[0]", f"starts after the clip's end ({(clip.frame_count - 1) / clip.fps} s)")
        return LayerSpec(kind="clip", clip=clip, **out)

    def procedural_layer(self, v: dict, where: str) -> LayerSpec:
        kind = self.choice(v["procedural"], f"{where}.procedural", tuple(PROCEDURES))
        self.object(v, where, _COMMON | {"procedural", "seed"} | _PROCEDURAL_KEYS[kind])
        out = self.common(v, where, kind, "additive")
        out["seed"] = self.integer(v.get("seed", 0), f"{where}.seed")
        params = []
        for key in sorted(_PROCEDURAL_KEYS[kind] & set(v)):
            at = f"{where}.{key}"
            if key == "target":
                params.append((key, tuple(self.numbers(v[key], at, length=3))))
            elif key == "gaze":
                params.append((key, tuple(self.numbers(v[key], at, length=2))))
            elif key == "spread":
                params.append((key, tuple(self.number(x, f"{at}[{k}]", lo=0.0)
                                          for k, x in enumerate(self.array(v[key], at, length=2)))))
            elif key == "partial":
                p = self.number(v[key], at, lo=0.0)
                if p > 1:
                    raise self.fail(at, f"expected a probability from 0 to 1, got {p!r}")
                params.append((key, p))
            else:
                params.append((key, self.number(v[key], at, positive=True)))
        if "target" in v and "gaze" in v:
            raise self.fail(f"{where}.gaze", "give a target point or a gaze, not both")
        return LayerSpec(kind="procedural", procedural=kind, params=tuple(params), **out)

    def event_layer(self, v: dict, where: str) -> LayerSpec:
        kind = self.choice(v["event"], f"{where}.event", tuple(REACTIONS))
        self.object(v, where, _EMOTION_KEYS if kind == "emotion" else _EVENT_KEYS)
        if "at" not in v:
            raise self.fail(f"{where}.at", "missing: the time of the event")
        at = self.number(v["at"], f"{where}.at", lo=0.0)
        out = self.common({k: x for k, x in v.items() if k != "at"}, where, kind, "additive")
        out["intensity"] = self.number(v.get("intensity", 1.0), f"{where}.intensity", lo=0.0)
        _, attack, hold, release = REACTIONS[kind]
        if kind == "emotion":
            if ("emotion" in v) == ("pose" in v):
                raise self.fail(f"{where}.emotion", "give exactly one of emotion (a name) or pose (controls)")
            if "emotion" in v:
                out["emotion"] = self.choice(v["emotion"], f"{where}.emotion", tuple(EMOTIONS))
            else:
                pose = self.object(v["pose"], f"{where}.pose", set(v["pose"]) if isinstance(v["pose"], dict) else set())
                out["pose"] = tuple((n, self.number(x, f"{where}.pose.{n}")) for n, x in pose.items())
            attack = release = self.number(v.get("crossfade", attack), f"{where}.crossfade", lo=0.0)
        else:
            attack = self.number(v.get("attack", attack), f"{where}.attack", lo=0.0)
            hold = self.number(v.get("hold", hold), f"{where}.hold", lo=0.0)
            release = self.number(v.get("release", release), f"{where}.release", lo=0.0)
        return LayerSpec(kind="event", event=kind, start=at, fade_in=attack, fade_out=release,
                         end=at + attack + hold + release, **out)

    def layer(self, v: Any, where: str, space: str) -> LayerSpec:
        if not isinstance(v, dict):
            raise self.fail(where, f"expected a layer object, got {_kind(v)}")
        kinds = [k for k in ("clip", "procedural", "event") if k in v]
        if len(kinds) != 1:
            raise self.fail(where, "a layer needs exactly one of 'clip', 'procedural' or 'event'")
        if kinds[0] == "clip":
            return self.clip_layer(v, where, space)
        return self.procedural_layer(v, where) if kinds[0] == "procedural" else self.event_layer(v, where)

    def timeline(self, doc: Any) -> TimelineSpec:
        self.object(doc, "$", {"fps", "duration", "space", "layers"})
        fps = self.number(doc.get("fps", 30.0), "$.fps", positive=True)
        space = self.choice(doc.get("space", "gui"), "$.space", SPACES)
        if "layers" not in doc:
            raise self.fail("$.layers", "missing: the list of layers")
        layers = tuple(self.layer(v, f"$.layers[{k}]", space) for k, v in enumerate(self.array(doc["layers"], "$.layers")))
        raw_seen = False
        for layer in layers:
            if layer.kind != "clip" or layer.space == "gui":
                if raw_seen and space == "gui":
                    raise self.fail(layer.where, "a GUI-space layer after a raw-space one: raw layers come last "
                                                 "(they apply after the GUI → raw mapping)")
            else:
                raw_seen = True
            if space == "raw" and layer.kind != "clip":
                raise self.fail(layer.where, "procedural layers and events drive GUI controls: use space 'gui'")
        if "duration" in doc:
            duration = self.number(doc["duration"], "$.duration", lo=0.0)
        else:
            ends = [l.start + ((l.clip.frame_count - 1) / l.clip.fps - l.trim[0]) / l.speed
                    for l in layers if l.kind == "clip" and not l.loop and l.warp is None]
            ends += [l.end for l in layers if l.kind == "event" and math.isfinite(l.end)]
            if not ends:
                raise self.fail("$.duration", "missing, and no clip or event gives an end to take it from")
            duration = max(ends)
        if duration * fps > 10_000_000:
            raise self.fail("$.duration", f"{duration} s at {fps} fps is over ten million frames")
        return TimelineSpec(fps, duration, space, layers, self.path)


def _kind(v: Any) -> str:
    """A short description of a JSON value for error messages."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return repr(v) if len(v) <= 40 else repr(v[:37] + "...")
    return {dict: "an object", list: "a list"}.get(type(v), type(v).__name__)


def parse_timeline(doc: Any, *, path: Optional[str] = None, load_clip: Optional[ClipLoader] = None) -> TimelineSpec:
    """Check a decoded timeline document and return its :class:`TimelineSpec`. ``load_clip``
    turns a layer's ``"clip"`` string into a :class:`dnarig.anim.clip.Clip` (raising
    :class:`TimelineError` itself); ``path`` is named in errors."""
    return _Parser(path, load_clip).timeline(doc)
