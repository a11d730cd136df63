"""The face board's layers panel: a timeline mixed live for the page.

The served timeline is the package's demo timeline (the bundled take with an emotion layer,
blinks, saccades and a light reaction) when the rig has the take's controls, else procedural
life alone (blinks, saccades, breathing, idle). The page keeps the clock and the panel's state
and asks for one frame at a time; the server mixes it (stateless: the same request gives the
same controls) and the page shows it on the sliders, which the pose transport evaluates.

Routes
------
``GET  /api/layers``        ``{"fps", "duration", "layers": [{"name", "kind", "mode"}], "reactions", "emotions"}``
``POST /api/layers/frame``  ``{"time", "layers": [{"enabled", "weight", "solo"}], "events": [{"event", "at", "emotion"?}]}``
                            in, ``{"time", "controls": {name: value}}`` (the non-zero GUI values) out
"""

from __future__ import annotations

import json
import math
from importlib.resources import as_file, files
from typing import Any, Optional

import numpy as np
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from dnarig.anim.mix import EMOTIONS, REACTIONS, Timeline, parse_timeline, reaction_spec
from dnarig.anim.mix.spec import TimelineSpec
from dnarig.exchange.timeline_files import read_timeline
from dnarig.viewer.board import Board
from dnarig.viewer.protocol import ProtocolError

__all__ = ["LayersPanel", "layer_routes", "default_timeline"]

#: most events one frame request may carry
MAX_EVENTS = 256
MAX_BODY = 64 * 1024
_LIFE = {"fps": 30, "duration": 20.0, "layers": [
    {"name": "blinks", "procedural": "blink", "seed": 1}, {"name": "gaze", "procedural": "saccade", "seed": 1},
    {"name": "breathing", "procedural": "breathing", "seed": 1}, {"name": "idle", "procedural": "idle", "seed": 1}]}


def default_timeline(rig: Any) -> TimelineSpec:
    """The demo timeline when ``rig`` has every control of the bundled take, else procedural life."""
    with as_file(files("dnarig.anim") / "data") as data:
        take = json.loads((data / "demo_take.json").read_text())
        if set(take["controls"]) <= set(rig.gui_names):
            return read_timeline(data / "demo_timeline.json")
    return parse_timeline(_LIFE, path="<procedural life>")


def _number(v: Any, what: str, lo: float = 0.0, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise ProtocolError(f"{what} must be a number from {lo} to {hi}, got {v!r}")
    return float(v)


def _flag(v: Any, what: str) -> bool:
    if not isinstance(v, bool):
        raise ProtocolError(f"{what} must be true or false, got {v!r}")
    return v


class LayersPanel:
    """The mixing behind the panel for one board."""

    def __init__(self, board: Board, spec: Optional[TimelineSpec] = None) -> None:
        self.timeline = Timeline(board.rig, spec or default_timeline(board.rig))
        self.base = list(self.timeline.spec.layers)
        self._compiled: dict = {}

    def describe(self) -> dict:
        return {"fps": self.timeline.fps, "duration": self.timeline.duration,
                "layers": [{"name": s.name, "kind": s.kind, "mode": s.mode} for s in self.base],
                "reactions": [r for r in REACTIONS if r != "emotion"], "emotions": list(EMOTIONS)}

    def _layers(self, events: tuple) -> list:
        """The compiled layers of the base timeline plus ``events`` (cached by the events)."""
        if events not in self._compiled:
            if len(self._compiled) > 64:
                self._compiled.clear()
            specs = self.base + [reaction_spec(e, at, index=len(self.base) + k, emotion=emotion or None)
                                 for k, (e, at, emotion) in enumerate(events)]
            self._compiled[events] = self.timeline.compile_layers(specs)
        return self._compiled[events]

    def frame(self, data: Any) -> dict:
        """Check a frame request (see the module docstring) and mix it."""
        if not isinstance(data, dict) or set(data) - {"time", "layers", "events"}:
            raise ProtocolError("a frame request is an object with 'time', 'layers' and 'events'")
        t = _number(data.get("time", 0.0), "time", 0.0, 1e7)
        states = data.get("layers", [])
        if not isinstance(states, list) or len(states) != len(self.base):
            raise ProtocolError(f"layers must list the {len(self.base)} layers' states")
        events = data.get("events", [])
        if not isinstance(events, list) or len(events) > MAX_EVENTS:
            raise ProtocolError(f"events must be a list of at most {MAX_EVENTS} events")
        checked = []
        for k, e in enumerate(events):
            if not isinstance(e, dict) or set(e) - {"event", "at", "emotion"} or e.get("event") not in REACTIONS:
                raise ProtocolError(f"event {k} must be {{'event': one of {list(REACTIONS)}, 'at': seconds}}")
            emotion = e.get("emotion", "")
            if (e["event"] == "emotion") != (emotion in EMOTIONS):
                raise ProtocolError(f"event {k}: an emotion event names one of {list(EMOTIONS)}, others none")
            checked.append((e["event"], _number(e.get("at"), f"event {k} at", 0.0, 1e7), emotion))
        layers = list(self._layers(tuple(checked)))
        parsed = []
        for k, s in enumerate(states):
            if not isinstance(s, dict) or set(s) - {"enabled", "weight", "solo"}:
                raise ProtocolError(f"layer {k} state must be an object with 'enabled', 'weight' and 'solo'")
            parsed.append((_flag(s.get("enabled", True), f"layer {k} enabled"),
                           _number(s.get("weight", 1.0), f"layer {k} weight", 0.0, 1.0),
                           _flag(s.get("solo", False), f"layer {k} solo")))
        soloing = any(solo for _, _, solo in parsed)
        for k, (enabled, weight, solo) in enumerate(parsed):
            layers[k] = layers[k].with_weight(weight, enabled and (solo or not soloing))
        values = self.timeline.controls(np.array([t]), layers)[0]
        names = self.timeline.rig.gui_names
        return {"time": t, "controls": {names[i]: float(values[i]) for i in np.flatnonzero(values)}}


def layer_routes(board: Board, spec: Optional[TimelineSpec] = None) -> list:
    """The panel's routes for ``board`` (see the module docstring)."""
    panel = LayersPanel(board, spec)

    async def describe(request: Request) -> Response:
        return JSONResponse(panel.describe())

    async def frame(request: Request) -> Response:
        body = await request.body()
        if len(body) > MAX_BODY:
            return JSONResponse({"error": f"request body too large (limit {MAX_BODY} bytes)"}, status_code=413)
        try:
            data = json.loads(body.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            return JSONResponse({"error": "request body is not valid JSON"}, status_code=400)
        try:
            return JSONResponse(await run_in_threadpool(panel.frame, data))
        except ProtocolError as e:
            return JSONResponse({"error": str(e)}, status_code=400)

    return [Route("/api/layers", describe), Route("/api/layers/frame", frame, methods=["POST"])]
