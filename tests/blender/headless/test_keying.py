"""Animation keyed onto the face board from every source dnarig makes (a take, a mixed timeline,
lip sync of phone timings), placed at the scene's frame rate with the timecode offset, and the
board baked GUI -> raw and keyed back raw -> GUI. One import of the demo head serves the module."""

from __future__ import annotations

import gzip
from pathlib import Path

import bpy
import numpy as np
import pytest

from test_addon import _import

#: the repository's test data (these tests run from the repository root)
DATA = Path(__file__).resolve().parents[2] / "data"
TAKE = DATA / "anim" / "llf_jmtechart_MySlate_3_Jason_Millers_iPhone.csv.gz"
FPS = 24


@pytest.fixture(scope="module")
def demo(extension, data):
    """The demo head's armature (active), imported once, in a scene at 24 fps."""
    d = bpy.data
    d.batch_remove([*d.objects, *d.meshes, *d.armatures, *d.actions])
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    rig_ob = _import(data / "demo_head.dna")
    bpy.context.view_layer.objects.active = rig_ob
    return rig_ob


@pytest.fixture()
def board(demo):
    """The demo armature with no keys on its board and every control at 0."""
    if demo.animation_data is not None and demo.animation_data.action is not None:
        bpy.data.actions.remove(demo.animation_data.action)
    import dnarig
    for name in dnarig.read(demo["dnarig_source"]).definition.gui_control_names:
        demo[name] = 0.0
    return demo


def _keys(rig_ob) -> dict:
    """Control name -> ``(frames, values)`` of its board F-curve."""
    from bl_ext.user_default.dnarig_blender.live import board_curves
    import dnarig
    names = list(dnarig.read(rig_ob["dnarig_source"]).definition.gui_control_names)
    out = {}
    for g, fc in board_curves(rig_ob, {f'["{n}"]': g for g, n in enumerate(names)}):
        co = np.empty(len(fc.keyframe_points) * 2, np.float32)
        fc.keyframe_points.foreach_get("co", co)
        out[names[g]] = (co[0::2].astype(np.float64), co[1::2])
    return out


def test_key_take_at_its_timecode(board):
    # the first row's Live Link Face timecode, HH:MM:SS:FF.fff with frames counted at 60 fps
    with gzip.open(TAKE, "rt") as f:
        f.readline()
        hh, mm, ss, ff = f.readline().split(",")[0].split(":")
    start = int(hh) * 3600 + int(mm) * 60 + int(ss) + float(ff) / 60
    offset = -1929.0  # the scene starts at timecode 00:32:09:00
    assert bpy.ops.dnarig.key_take(filepath=str(TAKE), frame_start=1.0, offset=offset,
                                   use_timecode=True) == {"FINISHED"}
    keys = _keys(board)
    assert {"CTRL_C_jaw.ty", "CTRL_L_eye_blink.ty", "CTRL_R_eye_blink.ty"} <= set(keys)
    frames, values = keys["CTRL_L_eye_blink.ty"]
    assert frames[0] == pytest.approx(1 + (start + offset) * FPS, abs=1e-3)
    assert np.diff(frames) == pytest.approx(FPS / 59.94, abs=1e-3)  # the take's 59.94 fps at the scene's 24
    assert 300 < len(frames) < 330 and values.max() > 0.5  # the performer blinks
    assert all(np.array_equal(f, frames) for f, _ in keys.values())
    # without the timecode, time 0 lands on frame_start
    assert bpy.ops.dnarig.key_take(filepath=str(TAKE), frame_start=10.0) == {"FINISHED"}
    assert _keys(board)["CTRL_L_eye_blink.ty"][0][0] == pytest.approx(10.0)


def test_key_timeline_and_lipsync(board):
    assert bpy.ops.dnarig.key_timeline(filepath=str(DATA / "anim" / "timeline.json"), frame_start=1.0,
                                       offset=0.5) == {"FINISHED"}
    keys = _keys(board)
    # talk.json drives the jaw (0 -> 0.6 -> 0 over the first second at 10 fps); the timeline runs
    # 4 s at 30 fps, moved by the 0.5 s offset
    frames, jaw = keys["CTRL_C_jaw.ty"]
    assert frames[0] == pytest.approx(1 + 0.5 * FPS) and frames[-1] == pytest.approx(1 + 4.5 * FPS, abs=FPS / 30)
    assert np.diff(frames) == pytest.approx(FPS / 30, abs=1e-4)  # float32 keyframe times
    t = (frames - 1) / FPS - 0.5
    first = t <= 1.0
    talk = np.interp(t[first], np.arange(11) / 10, [0, .2, .4, .6, .4, .2, 0, .2, .4, .2, 0])
    np.testing.assert_allclose(jaw[first], talk, atol=1e-6)  # the override layer alone: the smile starts at 1 s
    assert any("blink" in n for n in keys)  # the procedural blink layer
    board.animation_data.action = None
    phones = DATA / "speech" / "librivox_0880.phone.json"
    assert bpy.ops.dnarig.key_lipsync(filepath=str(phones), frame_start=1.0, fps=60.0) == {"FINISHED"}
    frames, jaw = _keys(board)["CTRL_C_jaw.ty"]
    assert frames[0] == pytest.approx(1.0) and np.diff(frames) == pytest.approx(FPS / 60, abs=1e-4)
    assert frames[-1] == pytest.approx(1 + 2.99 * FPS, abs=2 * FPS / 60)  # the utterance ends at 2.99 s
    assert jaw.max() > 0.1  # "he was not an ill disposed young man" opens the jaw


def test_bake_raw_and_key_it_back(board, tmp_path):
    import dnarig
    from dnarig.anim.clip import Clip
    from dnarig.exchange.clip_files import read_clip, write_clip
    names = ("CTRL_C_jaw.ty", "CTRL_L_mouth_cornerPull.ty", "CTRL_R_brow_raiseIn.ty")
    values = np.array([[0, 0, 0], [0.3, 0.5, 0.2], [0.6, 1.0, 0.4], [0.9, 0.5, 0.8], [0.4, 0.0, 1.0]], np.float32)
    gui = tmp_path / "gui.csv"
    write_clip(Clip(float(FPS), names, values), gui)  # one clip frame per scene frame
    assert bpy.ops.dnarig.key_clip(filepath=str(gui), frame_start=1.0) == {"FINISHED"}
    raw_path = tmp_path / "raw.csv"
    assert bpy.ops.dnarig.bake_raw(filepath=str(raw_path), frame_start=1, frame_end=5) == {"FINISHED"}
    raw = read_clip(raw_path)
    assert raw.kind == "raw" and raw.fps == FPS and raw.frame_count == 5
    # the demo head maps each of these GUI controls linearly onto raw controls over [0, 1]
    dna = dnarig.read(board["dnarig_source"])
    table = dna.behavior.gui_to_raw
    gui_names = list(dna.definition.gui_control_names)
    raw_names = list(dna.definition.raw_control_names)
    for c, name in enumerate(names):
        rows = np.flatnonzero(np.asarray(table.input_indices) == gui_names.index(name))
        for r in rows:
            out = raw_names[int(table.output_indices[r])]
            want = np.clip(values[:, c] * table.slope_values[r] + table.cut_values[r], 0, 1)
            np.testing.assert_allclose(raw.values[:, raw.names.index(out)], want, atol=1e-6)
    # raw -> GUI: the raw clip keyed on a clean board gives the GUI curves back
    board.animation_data.action = None
    assert bpy.ops.dnarig.key_clip(filepath=str(raw_path), frame_start=1.0) == {"FINISHED"}
    keys = _keys(board)
    for c, name in enumerate(names):
        np.testing.assert_allclose(keys[name][1], values[:, c], atol=1e-6)
