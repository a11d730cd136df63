"""The mixing algebra: weights, override and additive, masks, crossfades, clamping, seeds,
batched equals stepped, and the rig's non-linearity."""

from __future__ import annotations

import numpy as np
import pytest

from dnarig.anim.clip import Clip
from support.mixing import demo_rig, make_timeline, ramp_clip  # noqa: F401 (fixtures)

MOUTH = ("CTRL_L_mouth_cornerPull.ty", "CTRL_R_mouth_cornerPull.ty", "CTRL_C_jaw.ty")
BROWS = ("CTRL_L_brow_raiseIn.ty", "CTRL_R_brow_raiseIn.ty")


def columns(rig, names):
    return [rig.gui_names.index(n) for n in names]


@pytest.fixture()
def base_clips():
    return {"base.json": ramp_clip(MOUTH + BROWS, frames=31, lo=0.1, hi=0.6),
            "layer.json": ramp_clip(MOUTH + BROWS, frames=31, lo=0.9, hi=0.3)}


@pytest.mark.parametrize("mode", ["override", "additive"])
def test_weight_zero_layer_leaves_the_base_exactly(make_timeline, base_clips, mode):
    alone = make_timeline({"fps": 30, "duration": 1.0, "layers": [{"clip": "base.json"}]}, base_clips)
    mixed = make_timeline({"fps": 30, "duration": 1.0, "layers": [
        {"clip": "base.json"}, {"clip": "layer.json", "mode": mode, "weight": 0.0},
        {"clip": "layer.json", "mode": mode, "weight": {"times": [0, 1], "values": [0, 0]}}]}, base_clips)
    assert np.array_equal(alone.controls(), mixed.controls())


def test_override_at_weight_one_is_the_layer_inside_its_mask_and_the_base_outside(make_timeline, base_clips,
                                                                                   demo_rig):
    tl = make_timeline({"fps": 30, "duration": 1.0, "layers": [
        {"clip": "base.json"},
        {"clip": "layer.json", "mode": "override", "weight": 1.0,
         "mask": {"regions": ["mouth"], "sides": ["L"], "controls": ["CTRL_C_jaw.ty"]}}]}, base_clips)
    out = tl.controls()  # frames k / 30 = clip frames k
    base, layer = base_clips["base.json"].values, base_clips["layer.json"].values
    inside = ["CTRL_L_mouth_cornerPull.ty", "CTRL_C_jaw.ty"]
    outside = ["CTRL_R_mouth_cornerPull.ty", "CTRL_L_brow_raiseIn.ty", "CTRL_R_brow_raiseIn.ty"]
    names = list(MOUTH + BROWS)
    for n in inside:
        assert np.array_equal(out[:, demo_rig.gui_names.index(n)], layer[:, names.index(n)]), n
    for n in outside:
        assert np.array_equal(out[:, demo_rig.gui_names.index(n)], base[:, names.index(n)]), n
    untouched = [i for i, n in enumerate(demo_rig.gui_names) if n not in names]
    assert not out[:, untouched].any()


def test_override_blends_linearly(make_timeline, base_clips, demo_rig):
    tl = make_timeline({"fps": 30, "duration": 1.0, "layers": [
        {"clip": "base.json"}, {"clip": "layer.json", "weight": 0.25}]}, base_clips)
    expected = 0.75 * base_clips["base.json"].values.astype(np.float64) + 0.25 * base_clips["layer.json"].values
    np.testing.assert_allclose(tl.controls()[:, columns(demo_rig, MOUTH + BROWS)], expected, rtol=0, atol=1e-7)


def test_additive_of_the_reference_pose_changes_nothing(make_timeline, base_clips):
    rest = Clip(30.0, MOUTH, np.zeros((5, 3), np.float32))
    pose = Clip(30.0, MOUTH, np.tile(np.float32([0.3, 0.7, 0.2]), (5, 1)))
    clips = dict(base_clips, **{"rest.json": rest, "pose.json": pose})
    alone = make_timeline({"fps": 30, "duration": 1.0, "layers": [{"clip": "base.json"}]}, clips)
    mixed = make_timeline({"fps": 30, "duration": 1.0, "layers": [
        {"clip": "base.json"},
        {"clip": "rest.json", "mode": "additive", "reference": "rest", "weight": 0.8},
        {"clip": "pose.json", "mode": "additive", "reference": "first_frame", "weight": 1.0}]}, clips)
    assert np.array_equal(alone.controls(), mixed.controls())


def test_additive_adds_the_difference_and_clamps_to_each_range(make_timeline, demo_rig):
    clips = {"a.json": Clip(30.0, ("CTRL_C_jaw.ty", "CTRL_L_eye.tx"), np.float32([[0.5, -0.5]])),
             "b.json": Clip(30.0, ("CTRL_C_jaw.ty", "CTRL_L_eye.tx"), np.float32([[0.25, -0.75]]))}
    tl = make_timeline({"fps": 10, "duration": 0.2, "layers": [
        {"clip": "a.json"}, {"clip": "b.json", "mode": "additive", "weight": 2.0}]}, clips)
    out = tl.controls()
    jaw, eye = columns(demo_rig, ("CTRL_C_jaw.ty", "CTRL_L_eye.tx"))
    assert np.array_equal(out[:, jaw], np.full(3, 1.0, np.float32))  # 0.5 + 2·0.25, range [0, 1]
    assert np.array_equal(out[:, eye], np.full(3, -1.0, np.float32))  # -0.5 − 1.5 clamped to -1


def test_clip_time_start_speed_trim_loop_and_hold(make_timeline, demo_rig):
    frames = np.arange(10, dtype=np.float32)[:, None] / 10  # frame k holds k / 10
    clips = {"c.json": Clip(10.0, ("CTRL_C_jaw.ty",), frames)}
    jaw = demo_rig.gui_names.index("CTRL_C_jaw.ty")
    times = np.array([0.0, 0.5, 0.95, 1.0, 1.25, 1.5, 3.0])

    def at(layer):
        return make_timeline({"fps": 10, "duration": 3.0, "layers": [dict(clip="c.json", **layer)]},
                             clips).controls(times)[:, jaw]

    # start 0.5: nothing before it, frame k at 0.5 + k / 10, the last frame (0.9) holds
    np.testing.assert_array_equal(at({"start": 0.5}), np.float32([0, 0, 0.45, 0.5, 0.75, 0.9, 0.9]))
    # speed 2 from 0: frame 2k at k / 10
    np.testing.assert_array_equal(at({"speed": 2.0}), np.float32([0, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9]))
    # trim [0.2, 0.6], loop: frames 2..6, period 0.4 s
    np.testing.assert_allclose(at({"trim": [0.2, 0.6], "loop": True}),
                               [0.2, 0.3, 0.35, 0.4, 0.25, 0.5, 0.4], atol=1e-7)
    # end 1.0: contributes nothing from 1.0 on
    np.testing.assert_array_equal(at({"end": 1.0}), np.float32([0, 0.5, 0.9, 0, 0, 0, 0]))


def test_weight_curve_interpolates_and_holds(make_timeline, demo_rig):
    clips = {"one.json": Clip(30.0, ("CTRL_C_jaw.ty",), np.ones((1, 1), np.float32))}
    tl = make_timeline({"fps": 4, "duration": 4.0, "layers": [
        {"clip": "one.json", "weight": {"times": [1.0, 1.5, 3.0, 3.5], "values": [0.2, 1, 1, 0.4]}}]}, clips)
    got = tl.controls(np.array([0.0, 1.0, 1.25, 2.0, 3.25, 3.5, 4.0]))[:, demo_rig.gui_names.index("CTRL_C_jaw.ty")]
    np.testing.assert_allclose(got, [0.2, 0.2, 0.6, 1.0, 0.7, 0.4, 0.4], atol=1e-7)


@pytest.mark.parametrize("shape", ["linear", "smoothstep"])
def test_crossfades_are_continuous_and_smoothstep_is_c1(make_timeline, demo_rig, shape):
    clips = {"a.json": Clip(30.0, ("CTRL_C_jaw.ty",), np.float32([[0.2]])),
             "b.json": Clip(30.0, ("CTRL_C_jaw.ty",), np.float32([[0.8]]))}
    tl = make_timeline({"fps": 30, "duration": 3.0, "layers": [
        {"clip": "a.json"}, {"clip": "b.json", "start": 1.0, "end": 2.5, "fade_in": 0.5, "fade_out": 0.5,
                             "fade": shape}]}, clips)
    h = 1e-4
    t = np.arange(0.0, 3.0, h)
    y = tl.controls(t)[:, demo_rig.gui_names.index("CTRL_C_jaw.ty")].astype(np.float64)
    assert y[0] == np.float32(0.2) and y[int(1.75 / h)] == np.float32(0.8) and y[-1] == np.float32(0.2)
    slope = np.diff(y) / h
    assert np.abs(slope).max() < 0.6 / 0.5 * 1.5 + 0.01  # no jump: 0.6 over 0.5 s, at most 1.5x that for smoothstep
    kinks = [int(round(x / h)) for x in (1.0, 1.5, 2.0, 2.5)]
    jumps = [abs(slope[k] - slope[k - 2]) for k in kinks]
    if shape == "smoothstep":
        assert max(jumps) < 0.01  # the slope is continuous: C1
    else:
        assert min(jumps) > 1.1  # linear fades have kinks of 0.6 / 0.5 = 1.2 per second


def test_same_seed_same_result_and_another_seed_differs(make_timeline):
    doc = lambda seed: {"fps": 30, "duration": 20.0, "layers": [  # noqa: E731
        {"procedural": p, "seed": seed} for p in ("blink", "saccade", "idle", "breathing")]}
    a, b, c = (make_timeline(doc(s)).controls() for s in (7, 7, 8))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.abs(a).max() > 0.1


def test_batched_equals_stepped_with_the_same_events(make_timeline, base_clips):
    doc = {"fps": 30, "duration": 3.0, "layers": [
        {"clip": "base.json", "loop": True},
        {"clip": "layer.json", "mode": "additive", "reference": "first_frame", "start": 0.5,
         "weight": {"times": [0.5, 1.0], "values": [0, 1], "shape": "smoothstep"}, "mask": {"regions": ["brow"]}},
        {"procedural": "blink", "seed": 3}, {"procedural": "saccade", "seed": 4, "target": [0, 5, 80]},
        {"procedural": "idle", "seed": 5}, {"procedural": "breathing", "seed": 6},
        {"event": "light", "at": 0.4, "intensity": 0.7}, {"event": "emotion", "at": 0.2, "emotion": "happy"}]}
    live = make_timeline(doc, base_clips)
    frames = []
    for k in range(91):
        if k == 30:
            live.trigger("startle")
        if k == 50:
            live.trigger("emotion", emotion="sad", crossfade=0.3)
        frames.append(live.step())
    given = dict(doc, layers=doc["layers"] + [{"event": "startle", "at": 1.0},
                                             {"event": "emotion", "emotion": "sad", "at": 50 / 30, "crossfade": 0.3}])
    batched = make_timeline(given, base_clips).evaluate()
    for field in ("raw", "psd", "joints", "blend_shapes", "animated_maps"):
        stepped = np.concatenate([getattr(f, field) for f in frames])
        assert np.array_equal(stepped, getattr(batched, field)), field
    assert np.array_equal(np.concatenate([f.raw for f in frames]), live.evaluate().raw)


def test_mixing_controls_is_not_mixing_outputs_psd(make_timeline, demo_rig):
    """jawOpen × mouthCornerPullL drives a PSD corrective: half of each pose mixed in GUI
    space gives the corrective 0.5 · 0.5; the mix of the two poses' outputs gives 0."""
    clips = {"jaw.json": Clip(30.0, ("CTRL_C_jaw.ty",), np.float32([[1.0]])),
             "pull.json": Clip(30.0, ("CTRL_L_mouth_cornerPull.ty",), np.float32([[1.0]]))}
    tl = make_timeline({"fps": 30, "duration": 0.0, "layers": [
        {"clip": "jaw.json", "weight": 0.5}, {"clip": "pull.json", "weight": 0.5}]}, clips)
    mixed = tl.evaluate()
    jaw = demo_rig.evaluate(gui={"CTRL_C_jaw.ty": 1.0})
    pull = demo_rig.evaluate(gui={"CTRL_L_mouth_cornerPull.ty": 1.0})
    psd = demo_rig.raw_names.index("CTRL_expressions.jawOpen"), demo_rig.raw_names.index("CTRL_expressions.mouthCornerPullL")
    assert mixed.raw[0, psd[0]] == 0.5 and mixed.raw[0, psd[1]] == 0.5
    assert mixed.psd[0, 0] == pytest.approx(0.25)  # the jawOpen × mouthCornerPullL corrective
    assert 0.5 * jaw.psd[0] + 0.5 * pull.psd[0] == 0.0
    channel = demo_rig.blend_shape_names.index("jawOpen_mouthCornerPullL")
    assert mixed.blend_shapes[0, channel] == pytest.approx(0.25)
    assert 0.5 * jaw.blend_shapes[channel] + 0.5 * pull.blend_shapes[channel] == 0.0


def test_raw_space_layers_apply_after_the_gui_mapping(make_timeline, demo_rig):
    clips = {"jaw.json": Clip(30.0, ("CTRL_C_jaw.ty",), np.float32([[0.5]])),
             "raw.json": Clip(30.0, ("CTRL_expressions.jawOpen",), np.float32([[0.3]]), kind="raw")}
    tl = make_timeline({"fps": 30, "duration": 0.0, "layers": [
        {"clip": "jaw.json"}, {"clip": "raw.json", "space": "raw", "mode": "additive"}]}, clips)
    assert tl.kind == "raw"
    raw = tl.controls()[0]
    jaw_open = demo_rig.raw_names.index("CTRL_expressions.jawOpen")
    assert raw[jaw_open] == np.float32(0.8)  # jaw.ty 0.5 maps to jawOpen 0.5 on the demo head, + 0.3
    assert tl.bake().names == tuple(demo_rig.raw_names[i] for i in [jaw_open])
    assert tl.evaluate().raw[0, jaw_open] == np.float32(0.8)
    only_raw = make_timeline({"fps": 30, "duration": 0.0, "space": "raw", "layers": [{"clip": "raw.json"}]}, clips)
    assert only_raw.controls()[0, jaw_open] == np.float32(0.3)


def test_masks_by_region_side_and_name():
    from dnarig.anim.mix import Mask
    names = ["CTRL_L_brow_down.ty", "CTRL_R_brow_down.ty", "CTRL_L_eye_cheekRaise.ty", "CTRL_C_jaw.ty",
             "CTRL_neck_throatUpDown.ty", "CTRL_C_headTurn.ty", "CTRL_L_ear_up.ty"]
    pick = lambda mask: [n for n, keep in zip(names, mask.select(names)) if keep]  # noqa: E731
    assert pick(Mask(("brow",), ("L",))) == ["CTRL_L_brow_down.ty"]
    assert pick(Mask(("cheek", "neck", "head"))) == ["CTRL_L_eye_cheekRaise.ty", "CTRL_neck_throatUpDown.ty",
                                                     "CTRL_C_headTurn.ty"]
    assert pick(Mask(None, ("C",))) == ["CTRL_C_jaw.ty", "CTRL_neck_throatUpDown.ty", "CTRL_C_headTurn.ty"]
    assert pick(Mask(controls=("CTRL_L_ear_up.ty",))) == ["CTRL_L_ear_up.ty"]
    assert pick(Mask(("jaw",), controls=("CTRL_L_ear_up.ty",))) == ["CTRL_C_jaw.ty", "CTRL_L_ear_up.ty"]


def test_time_warp_maps_layer_time_to_clip_time(make_timeline, demo_rig):
    frames = np.arange(10, dtype=np.float32)[:, None] / 10  # frame k holds k / 10
    clips = {"c.json": Clip(10.0, ("CTRL_C_jaw.ty",), frames)}
    tl = make_timeline({"fps": 10, "duration": 3.0, "layers": [
        {"clip": "c.json", "start": 1.0, "warp": {"times": [0.0, 1.0, 2.0], "values": [0.0, 0.2, 0.8]}}]}, clips)
    got = tl.controls(np.array([1.0, 1.5, 2.0, 2.5, 3.0]))[:, demo_rig.gui_names.index("CTRL_C_jaw.ty")]
    # layer time 0, 0.5, 1, 1.5, 2 → clip time 0, 0.1, 0.2, 0.5, 0.8 → frames 0, 1, 2, 5, 8
    np.testing.assert_allclose(got, [0.0, 0.1, 0.2, 0.5, 0.8], atol=1e-7)
