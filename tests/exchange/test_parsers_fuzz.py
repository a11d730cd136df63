"""Property tests for the text parsers beside the DNA reader: animation clips (CSV, JSON) and
the face board's messages. Whatever the input, the parser returns a value that honours its
contract or raises its own error — never another exception."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dnarig.anim.clip import Clip
from dnarig.errors import ClipError
from dnarig.exchange.clip_files import read_clip, write_clip
from dnarig.viewer.protocol import ProtocolError, parse_message

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

NAMES = st.text(st.characters(blacklist_categories=("Cs", "Cc"), blacklist_characters=',"#\r\n'),
                min_size=1, max_size=12).filter(lambda s: s.strip() == s and s not in ("frame", "time"))
CSV_CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=6),
                      st.sampled_from(["", "1e39", "-0", "0x10", " 1 ", "nan", "1,2"]))
JSON_VALUES = st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
                           lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner,
                                                                                          max_size=4),
                           max_leaves=20)


def _check(clip: Clip) -> None:
    assert clip.values.dtype == np.float32 and clip.values.shape == (clip.frame_count, len(clip.names))
    assert np.isfinite(clip.values).all() and clip.fps > 0 and clip.kind in ("gui", "raw")


@SETTINGS
@given(names=st.lists(NAMES, min_size=1, max_size=4), rows=st.lists(st.lists(CSV_CELLS, max_size=5), max_size=5),
       header=st.sampled_from(["", "# fps=24\n", "# kind=raw\n", "# fps=-1\n", "# fps=x\n", "# kind=nope\n"]))
def test_any_csv_is_a_clip_or_a_clip_error(tmp_path_factory, names, rows, header) -> None:
    path = Path(tmp_path_factory.mktemp("csv")) / "clip.csv"
    path.write_text(header + ",".join(names) + "\n" + "".join(",".join(r) + "\n" for r in rows), encoding="utf-8")
    try:
        clip = read_clip(path)
    except ClipError as e:
        assert str(path) in str(e)
        return
    _check(clip)
    assert clip.names == tuple(names) and clip.frame_count == sum(1 for r in rows if ",".join(r).strip())


@SETTINGS
@given(doc=JSON_VALUES, controls=st.dictionaries(NAMES, st.lists(st.floats(width=32), max_size=4), max_size=3),
       fps=st.one_of(st.floats(), st.integers(), st.text(max_size=3), st.none()))
def test_any_json_is_a_clip_or_a_clip_error(tmp_path_factory, doc, controls, fps) -> None:
    folder = Path(tmp_path_factory.mktemp("json"))
    deep = {"controls": {"a": [[[0]] * 2] * 2}, "fps": 10 ** 400}
    for i, candidate in enumerate((doc, {"fps": fps, "kind": "gui", "controls": controls}, {"controls": doc}, deep)):
        path = folder / f"clip{i}.json"
        path.write_text(json.dumps(candidate), encoding="utf-8")
        try:
            clip = read_clip(path)
        except ClipError as e:
            assert str(path) in str(e)
            continue
        _check(clip)


@SETTINGS
@given(frames=st.integers(1, 6), names=st.lists(NAMES, min_size=1, max_size=4, unique=True),
       fps=st.floats(0.5, 240, width=32), data=st.data(), suffix=st.sampled_from([".csv", ".json"]))
def test_written_clips_read_back_exactly(tmp_path_factory, frames, names, fps, data, suffix) -> None:
    values = np.asarray(data.draw(st.lists(st.lists(st.floats(-1e30, 1e30, allow_subnormal=False).map(lambda v: float(np.float32(v))), min_size=len(names),
                                                    max_size=len(names)), min_size=frames, max_size=frames)),
                        np.float32)
    clip = Clip(fps, tuple(names), values, data.draw(st.sampled_from(["gui", "raw"])))
    path = Path(tmp_path_factory.mktemp("rt")) / f"clip{suffix}"
    back = read_clip(write_clip(clip, path))
    assert back.names == clip.names and back.kind == clip.kind and back.fps == clip.fps
    np.testing.assert_array_equal(back.values, clip.values)


RANGES = {"CTRL_C_jaw.ty": (0.0, 1.0), "CTRL_L_eye.tx": (-1.0, 1.0)}
MESSAGE_PARTS = st.fixed_dictionaries({}, optional={
    "type": st.sampled_from(["pose", "Pose", "", None, 1]),
    "id": st.one_of(st.integers(-2, 2 ** 33), st.booleans(), st.floats(), st.text(max_size=3)),
    "lod": st.one_of(st.integers(-2, 4), st.floats(), st.booleans(), st.none()),
    "controls": st.one_of(st.dictionaries(st.sampled_from([*RANGES, "CTRL_x"]),
                                          st.one_of(st.floats(), st.integers(-10 ** 30, 10 ** 30), st.booleans(),
                                                    st.text(max_size=2), st.none()), max_size=3), JSON_VALUES),
    "skeleton": st.one_of(st.booleans(), st.integers(0, 1), st.none()),
    "extra": JSON_VALUES})


@SETTINGS
@given(message=st.one_of(MESSAGE_PARTS.map(lambda m: json.dumps(m)), JSON_VALUES.map(json.dumps),
                         st.text(max_size=40), st.binary(max_size=20)))
def test_any_message_is_a_pose_or_a_protocol_error(message) -> None:
    try:
        request = parse_message(message, RANGES, 3, 4096)
    except ProtocolError:
        return
    assert 0 <= request.id < 2 ** 32 and 0 <= request.lod < 3 and isinstance(request.skeleton, bool)
    for name, value in request.controls.items():
        lo, hi = RANGES[name]
        assert isinstance(value, float) and math.isfinite(value) and lo <= value <= hi
