"""Timeline files: clip paths relative to the file, and errors naming the file and JSON path."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dnarig.anim.mix import Timeline
from dnarig.errors import TimelineError
from dnarig.exchange.timeline_files import read_timeline
from support.mixing import demo_rig, make_timeline  # noqa: F401 (fixtures)

DATA = Path(__file__).resolve().parents[1] / "data" / "anim"


def test_reads_the_issue_example_with_relative_clip_paths():
    spec = read_timeline(DATA / "timeline.json")
    assert [l.kind for l in spec.layers] == ["clip", "clip", "procedural", "event"]
    talk, smile = spec.layers[0].clip, spec.layers[1].clip
    assert talk.fps == 10.0 and talk.names == ("CTRL_C_jaw.ty", "CTRL_L_mouth_cornerPull.ty")
    np.testing.assert_array_equal(talk.values[:4, 0], np.float32([0, 0.2, 0.4, 0.6]))
    assert smile.frame_count == 1 and spec.frame_count == 121


def test_mixes_the_example_on_the_demo_head(demo_rig):
    tl = Timeline(demo_rig, read_timeline(DATA / "timeline.json"))
    out = tl.controls(np.array([0.1, 0.3, 2.0]))
    g = demo_rig.gui_names.index
    # talk frame 1 and 3 (10 fps); at 2.0 s the smile is fully in (weight 1): 0.1 + 0.5
    np.testing.assert_allclose(out[:, g("CTRL_C_jaw.ty")][:2], [0.2, 0.6], atol=1e-7)
    assert out[2, g("CTRL_L_mouth_cornerPull.ty")] == pytest.approx(0.6)
    assert out[2, g("CTRL_R_mouth_cornerPull.ty")] == pytest.approx(0.5)
    assert out[2, g("CTRL_C_jaw.ty")] == 0.0  # talk.json ended at 1 s: its last frame holds; outside the mask


def _write(tmp: Path, doc, name="t.json") -> Path:
    path = tmp / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


@pytest.mark.parametrize("doc, where, words", [
    ('{"layers": [', "$", "not valid JSON"),
    ({"layers": [{"clip": "missing.json"}]}, "$.layers[0].clip", "missing.json"),
    ({"layers": [{"clip": "bad.json"}]}, "$.layers[0].clip", "not a number"),
])
def test_file_errors_name_the_file_and_json_path(tmp_path, doc, where, words):
    (tmp_path / "bad.json").write_text('{"controls": {"CTRL_C_jaw.ty": [0, "x"]}}')
    path = _write(tmp_path, doc)
    with pytest.raises(TimelineError) as info:
        read_timeline(path)
    assert info.value.where == where and info.value.path == str(path)
    assert str(info.value).startswith(f"{path}: {where}: ") and words in str(info.value)


def test_unknown_controls_are_named_when_compiled_for_a_rig(tmp_path, demo_rig):
    (tmp_path / "c.json").write_text('{"controls": {"CTRL_C_jaw.ty": [0], "CTRL_X_nope.ty": [1]}}')
    spec = read_timeline(_write(tmp_path, {"duration": 1, "layers": [{"clip": "c.json"}]}))
    with pytest.raises(TimelineError, match=r"t\.json: \$\.layers\[0\]\.clip: 1 gui control.*CTRL_X_nope\.ty"):
        Timeline(demo_rig, spec)
    spec = read_timeline(_write(tmp_path, {"duration": 1, "layers": [
        {"procedural": "idle", "mask": {"controls": ["CTRL_C_jaw.ty", "CTRL_Q.ty"]}}]}))
    with pytest.raises(TimelineError, match=r"\$\.layers\[0\]\.mask\.controls\[1\]: unknown gui control 'CTRL_Q\.ty'"):
        Timeline(demo_rig, spec)
    spec = read_timeline(_write(tmp_path, {"duration": 1, "layers": [
        {"event": "emotion", "at": 0, "pose": {"CTRL_Z.ty": 1}}]}))
    with pytest.raises(TimelineError, match=r"\$\.layers\[0\]\.pose\.CTRL_Z\.ty: unknown gui control"):
        Timeline(demo_rig, spec)
