"""Animation clips: CSV/JSON reading and writing, bad input, evaluation in chunks."""

from __future__ import annotations

import json

import numpy as np
import pytest

import dnarig
from dnarig.anim.clip import DEFAULT_FPS, Clip, evaluate_clip
from dnarig.errors import ClipError
from dnarig.exchange.clip_files import read_clip, write_clip
from dnarig.rig.rig import Rig
from support.reference_view import corpus_dir


@pytest.fixture(scope="module")
def small():
    """The small corpus rig, its compiled rig and the golden raw inputs/joint outputs."""
    dna = dnarig.read(corpus_dir() / "small.dna")
    golden = np.load(corpus_dir() / "small.eval.npz")
    return dna, Rig(dna, rotation="euler"), golden


def _clip(rng: np.random.Generator, frames: int = 7) -> Clip:
    values = rng.normal(size=(frames, 3)).astype(np.float32) * np.float32(1e3) ** rng.integers(-3, 3, (frames, 3))
    return Clip(29.97, ("CTRL_C_jaw.ty", "CTRL_L_eye.tx", "a,b \"quoted\""), values, "raw")


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_round_trip_is_exact(tmp_path, suffix):
    clip = _clip(np.random.default_rng(1))
    path = write_clip(clip, tmp_path / f"clip{suffix}")
    back = read_clip(path)
    assert back.fps == clip.fps and back.kind == "raw" and back.names == clip.names
    np.testing.assert_array_equal(back.values, clip.values)
    assert back.values.dtype == np.float32
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left behind


def test_csv_conventions(tmp_path):
    path = tmp_path / "take.csv"
    path.write_text("# recorded by hand\n# fps=24\n\ntime,CTRL_C_jaw.ty, CTRL_L_eye.tx\n"
                    "0.0,0.5,1\n0.0417,-0.25,2e-3\n\n")
    clip = read_clip(path)
    assert clip.fps == 24 and clip.kind == "gui" and clip.names == ("CTRL_C_jaw.ty", "CTRL_L_eye.tx")
    np.testing.assert_array_equal(clip.values, np.float32([[0.5, 1], [-0.25, 2e-3]]))
    np.testing.assert_array_equal(clip.times, np.float32([0, 1 / 24]))
    assert read_clip(path, fps=60, kind="raw").fps == 60
    no_fps = tmp_path / "plain.csv"
    no_fps.write_text("CTRL_C_jaw.ty\n0.5\n")  # no index column, no comments
    plain = read_clip(no_fps)
    assert plain.fps == DEFAULT_FPS and plain.names == ("CTRL_C_jaw.ty",)


def test_json_reading(tmp_path):
    path = tmp_path / "take.json"
    path.write_text(json.dumps({"fps": 30, "kind": "gui", "controls": {"CTRL_C_jaw.ty": [0, 0.5, 1],
                                                                       "CTRL_L_eye.tx": [1, 0, -1]}}))
    clip = read_clip(path)
    assert clip.fps == 30 and clip.names == ("CTRL_C_jaw.ty", "CTRL_L_eye.tx")
    np.testing.assert_array_equal(clip.values, np.float32([[0, 1], [0.5, 0], [1, -1]]))


@pytest.mark.parametrize("text, pattern", [
    ("a,b\n1,x\n", r"row 2, column 'b': 'x' is not a number"),
    ("a,b\n1,2\n3\n", r"row 3: expected 2 values like the header, got 1"),
    ("frame,a\n0,1\n1,nan\n", r"row 3, column 'a': 'nan' is not a finite float32 number"),
    ("a\ninf\n", r"row 2, column 'a': 'inf' is not a finite float32 number"),
    ("# fps=fast\na\n1\n", r"row 1, column 'fps': 'fast' is not a number"),
    ("# fps=0\na\n1\n", r"fps must be a positive number"),
    ("# kind=both\na\n1\n", r"kind must be one of"),
    ("# only a comment\n", r"no header row"),
    ("a,b\n", r"no frames after the header"),
    ("a,a\n1,2\n", r"control names appear more than once: a"),
    ("a,,b\n1,2,3\n", r"row 1: empty control name"),
])
def test_bad_csv(tmp_path, text, pattern):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ClipError, match=pattern) as info:
        read_clip(path)
    assert str(path) in str(info.value) and info.value.path == str(path)


@pytest.mark.parametrize("doc, pattern", [
    ({"controls": {"a": [1, 2], "b": [1]}}, r"column 'b': has 1 frames, another control has 2"),
    ({"controls": {"a": [1, "2"]}}, r"row 1, column 'a': '2' is not a number"),
    ({"controls": {"a": [True]}}, r"row 0, column 'a': True is not a number"),
    ({"controls": {"a": [1, float("inf")]}}, r"row 1, column 'a': inf is not a finite float32 number"),
    ({"controls": {"a": 3}}, r"column 'a': expected a list"),
    ({"fps": "30", "controls": {"a": [1]}}, r"fps must be a number"),
    ({"controls": {"a": []}}, r"no frames"),
    ({"frames": []}, r'expected an object with a "controls" object'),
])
def test_bad_json(tmp_path, doc, pattern):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ClipError, match=pattern):
        read_clip(path)


def test_unreadable_inputs(tmp_path):
    with pytest.raises(ClipError, match="unknown clip format '.txt'"):
        read_clip(tmp_path / "clip.txt")
    with pytest.raises(ClipError, match="cannot read"):
        read_clip(tmp_path / "missing.csv")
    broken = tmp_path / "broken.json"
    broken.write_text("{\n  oops")
    with pytest.raises(ClipError, match="row 2: not valid JSON"):
        read_clip(broken)
    with pytest.raises(ClipError, match="unknown clip format"):
        write_clip(Clip(30, ("a",), [[1]]), tmp_path / "clip.bvh")


def test_clip_checks_its_values():
    with pytest.raises(ClipError, match=r"shape \(frames, 2\)"):
        Clip(30, ("a", "b"), np.zeros((3, 3)))
    with pytest.raises(ClipError, match="at least one frame"):
        Clip(30, ("a",), np.zeros((0, 1)))
    with pytest.raises(ClipError, match="row 1, column 'b': value nan is not finite"):
        Clip(30, ("a", "b"), [[0, 0], [0, np.nan]])


def test_to_controls(small):
    _, rig, _ = small
    names = (rig.gui_names[3], rig.gui_names[0])
    clip = Clip(30, names, [[0.5, -1.0], [0.25, 1.0]], "gui")
    controls = clip.to_controls(rig)
    assert controls.shape == (2, len(rig.gui_names)) and controls.dtype == np.float32
    np.testing.assert_array_equal(controls[:, 3], [0.5, 0.25])
    np.testing.assert_array_equal(controls[:, 0], [-1.0, 1.0])
    assert not controls[:, [i for i in range(len(rig.gui_names)) if i not in (0, 3)]].any()
    raw = Clip(30, (rig.raw_names[1],), [[2.0]], "raw").to_controls(rig)
    assert raw.shape == (1, len(rig.raw_names)) and raw[0, 1] == 2.0
    with pytest.raises(ClipError, match=r"2 gui control\(s\) the rig does not have: nope, CTRL_missing"):
        Clip(30, ("nope", rig.gui_names[0], "CTRL_missing"), np.zeros((1, 3)), "gui").to_controls(rig)


def test_evaluate_clip_in_chunks_equals_one_call(small, capsys):
    dna, rig, golden = small
    inputs = golden["raw/inputs"]
    clip = Clip(30, tuple(rig.raw_names), inputs, "raw")
    whole = rig.evaluate(raw=inputs, lod=1)
    for chunk in (1, 5, len(inputs), 1000):
        chunked = evaluate_clip(rig, clip, lod=1, chunk_size=chunk, progress=chunk == 5)
        for field in ("raw", "psd", "ml", "rbf", "joints", "blend_shapes", "animated_maps"):
            np.testing.assert_array_equal(getattr(chunked, field), getattr(whole, field), err_msg=field)
    assert "evaluating clip" in capsys.readouterr().err  # the tqdm bar went to stderr
    # and the numbers are the reference's (golden RigLogic output for these frames)
    at_lod0 = evaluate_clip(rig, clip, lod=0)
    np.testing.assert_allclose(at_lod0.joints.reshape(len(inputs), -1), golden["raw/lod0/joints_euler"],
                               rtol=0, atol=1e-5)
    np.testing.assert_allclose(at_lod0.blend_shapes, golden["raw/lod0/blend_shapes"], rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="chunk_size"):
        evaluate_clip(rig, clip, chunk_size=0)
