"""The timeline parser: defaults, and one error naming the file and JSON path for bad input
(with a property test over random documents and random corruptions)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dnarig.anim.clip import Clip
from dnarig.anim.mix import MASK_REGIONS, parse_timeline
from dnarig.anim.mix.spec import MODES
from dnarig.errors import ClipError, DNAError, TimelineError

CLIP = Clip(30.0, ("CTRL_C_jaw.ty",), np.zeros((31, 1), np.float32))


def parse(doc):
    return parse_timeline(doc, path="scene/t.json", load_clip=lambda ref, where: CLIP)


def test_defaults():
    spec = parse({"layers": [{"clip": "a.json"}, {"procedural": "blink"}, {"event": "light", "at": 2.0}]})
    clip, blink, light = spec.layers
    assert (spec.fps, spec.space) == (30.0, "gui")
    assert spec.duration == 3.72  # the light's end: 2 + 0.12 + 1.0 + 0.6, after the clip's 1 s
    assert (clip.start, clip.speed, clip.loop, clip.mode, clip.reference) == (0.0, 1.0, False, "override", "rest")
    assert clip.mask.everything and float(clip.weight(np.zeros(1))[0]) == 1.0
    assert (blink.mode, blink.seed) == ("additive", 0)
    assert (light.start, light.fade_in, light.fade_out, light.end) == (2.0, 0.12, 0.6, 2.0 + 0.12 + 1.0 + 0.6)
    assert spec.frame_count == math.floor(3.72 * 30) + 1
    assert parse({"duration": 4.0, "fps": 30, "layers": []}).frame_count == 121


BAD = [
    ([], "$", "expected an object"),
    ({"layers": [], "fsp": 30}, "$.fsp", "unknown key"),
    ({"layers": [], "fps": 0}, "$.fps", "above 0"),
    ({"layers": [], "fps": "30"}, "$.fps", "finite number"),
    ({"fps": 30}, "$.layers", "missing"),
    ({"layers": [{"clip": "a.json", "mode": "mix"}]}, "$.layers[0].mode", "'override', 'additive'"),
    ({"layers": [{"clip": "a.json", "weight": {"times": [0, 1], "values": [1]}}]}, "$.layers[0].weight.values",
     "expected 2 items"),
    ({"layers": [{"clip": "a.json", "weight": {"times": [1, 0], "values": [1, 1]}}]}, "$.layers[0].weight.times[1]",
     "increase"),
    ({"layers": [{"clip": "a.json", "mask": {"regions": ["lips"]}}]}, "$.layers[0].mask.regions[0]", "'brow'"),
    ({"layers": [{"clip": "a.json", "mask": {"sides": ["X"]}}]}, "$.layers[0].mask.sides[0]", "'L'"),
    ({"layers": [{"clip": "a.json", "speed": -1}]}, "$.layers[0].speed", "above 0"),
    ({"layers": [{"clip": "a.json", "loop": 1}]}, "$.layers[0].loop", "true or false"),
    ({"layers": [{"clip": "a.json", "trim": [0.5, 0.2]}]}, "$.layers[0].trim[1]", "at least 0.5"),
    ({"layers": [{"clip": "a.json", "procedural": "blink"}]}, "$.layers[0]", "exactly one"),
    ({"layers": [{"procedural": "yawn"}]}, "$.layers[0].procedural", "'blink'"),
    ({"layers": [{"procedural": "blink", "partial": 2}]}, "$.layers[0].partial", "probability"),
    ({"layers": [{"procedural": "saccade", "target": [0, 1]}]}, "$.layers[0].target", "expected 3 items"),
    ({"layers": [{"event": "light"}]}, "$.layers[0].at", "missing"),
    ({"layers": [{"event": "emotion", "at": 1, "emotion": "bored"}]}, "$.layers[0].emotion", "'happy'"),
    ({"layers": [{"event": "light", "at": 1, "crossfade": 1}]}, "$.layers[0].crossfade", "unknown key"),
    ({"layers": [{"procedural": "blink"}]}, "$.duration", "missing"),
]


@pytest.mark.parametrize("doc, where, words", BAD)
def test_bad_documents_name_the_file_and_the_json_path(doc, where, words):
    with pytest.raises(TimelineError) as info:
        parse(doc)
    err = info.value
    assert err.where == where and err.path == "scene/t.json"
    assert str(err).startswith(f"scene/t.json: {where}: ") and words in str(err)
    assert isinstance(err, ClipError) and isinstance(err, DNAError)


# ------------------------------------------------------------------------------ property test

finite = st.floats(min_value=0, max_value=100, allow_nan=False)
curve = st.one_of(finite, st.lists(finite, min_size=1, max_size=4, unique=True).flatmap(
    lambda ts: st.fixed_dictionaries({"times": st.just(sorted(ts)), "values": st.lists(
        finite, min_size=len(ts), max_size=len(ts))})))
mask = st.fixed_dictionaries({}, optional={"regions": st.lists(st.sampled_from(MASK_REGIONS), max_size=3),
                                           "sides": st.lists(st.sampled_from(["L", "R", "C"]), max_size=3)})
clip_layer = st.fixed_dictionaries({"clip": st.just("a.json")}, optional={
    "mode": st.sampled_from(MODES), "start": finite, "speed": st.floats(0.1, 4), "loop": st.booleans(),
    "weight": curve, "mask": mask, "reference": st.sampled_from(["rest", "first_frame"]),
    "fade_in": finite, "fade_out": finite})
procedural_layer = st.fixed_dictionaries({"procedural": st.sampled_from(["blink", "saccade", "breathing", "idle"])},
                                         optional={"seed": st.integers(0, 2 ** 32), "weight": curve})
event_layer = st.fixed_dictionaries({"event": st.sampled_from(["light", "startle"]), "at": finite},
                                    optional={"intensity": finite, "hold": finite})
documents = st.fixed_dictionaries({"layers": st.lists(st.one_of(clip_layer, procedural_layer, event_layer),
                                                      max_size=5)},
                                  optional={"fps": st.floats(1, 240), "duration": finite})


def _paths(value, where="$"):
    """Every (JSON path, container, key) inside ``value``."""
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, child in items:
        path = f"{where}.{key}" if isinstance(value, dict) else f"{where}[{key}]"
        yield path, value, key
        yield from _paths(child, path)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents)
def test_valid_documents_parse(doc):
    if "duration" not in doc:
        doc["duration"] = 1.0
    spec = parse(doc)
    assert len(spec.layers) == len(doc["layers"])
    for layer, src in zip(spec.layers, doc["layers"]):
        assert layer.kind == next(k for k in ("clip", "procedural", "event") if k in src)
        assert layer.start == src.get("start", src.get("at", 0.0))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents, st.data(), st.sampled_from([None, "x", [], {}, -1.5, True]))
def test_a_corrupted_value_gives_one_error_at_or_above_its_path(doc, data, junk):
    doc["duration"] = 1.0
    paths = [p for p in _paths(doc) if not (isinstance(p[1], dict) and p[2] in ("clip",))]
    path, container, key = data.draw(st.sampled_from(paths))
    bad = copy.deepcopy(doc)
    target = bad
    for part in _steps(path):
        target = target[part]
    parent = bad
    for part in _steps(path)[:-1]:
        parent = parent[part]
    parent[_steps(path)[-1]] = junk
    try:
        parse(bad)
    except TimelineError as err:
        assert err.path == "scene/t.json"
        assert path.startswith(err.where) or err.where.startswith(path), (err.where, path)
        assert "\n" not in str(err)
    # a junk value can still be valid there (e.g. -1.5 as a weight): then it parses


def _steps(path: str) -> list:
    """``$.layers[2].weight`` → ``["layers", 2, "weight"]``."""
    out = []
    for token in path[2:].replace("[", ".[").split("."):
        if token:
            out.append(int(token[1:-1]) if token.startswith("[") else token)
    return out
