"""Procedural layers and reactions: plausible statistics, look-at, envelopes, crossfades."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dnarig.anim.mix import look_at
from dnarig.anim.mix.procedural import Blinks, Breathing, Idle, Saccades
from support.mixing import demo_rig, make_timeline  # noqa: F401 (fixtures)


def _runs(mask: np.ndarray) -> list:
    """(start, length) of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)))


def test_blinks_rate_duration_and_partial_blinks():
    fps, seconds = 1000.0, 600.0
    t = np.arange(int(seconds * fps)) / fps
    v = Blinks(seed=11).values(t)[:, 0]
    assert v.min() == 0.0 and v.max() == 1.0
    blinks = _runs(v > 0)
    per_minute = len(blinks) / (seconds / 60)
    assert 14 <= per_minute <= 20  # 17 a minute by default
    durations = np.array([n for _, n in blinks]) / fps
    assert 0.2 <= durations.min() and durations.max() <= 0.45
    peaks = np.array([v[s:s + n].max() for s, n in blinks])
    partial = np.mean(peaks < 0.999)
    assert 0.1 <= partial <= 0.3 and peaks.min() >= 0.5
    assert np.all(np.diff([s for s, _ in blinks]) / fps > 0.35)  # never two blinks at once


def test_blink_rate_follows_its_parameter():
    t = np.arange(0, 600.0, 0.01)
    count = lambda rate: len(_runs(Blinks(seed=2, rate=rate).values(t)[:, 0] > 0))  # noqa: E731
    assert count(30.0) > 1.6 * count(12.0)


def test_saccades_move_fast_and_fixate_around_the_gaze():
    t = np.arange(0, 120.0, 0.001)
    s = Saccades(seed=5, gaze=(0.1, 0.0, 0.1, 0.0), degrees=(20.0, 18.0, 20.0, 18.0))
    v = s.values(t)
    yaw = (v[:, 0] - 0.1) * 20.0  # degrees
    assert abs(np.median(yaw)) < 1.5 and 1.5 < yaw.std() < 6.0
    speed = np.abs(np.diff(yaw)) / 0.001  # degrees per second
    moving = speed > 20.0
    assert 0.02 < moving.mean() < 0.25  # the eyes are still most of the time
    assert speed.max() > 150.0  # saccades are fast
    assert np.array_equal(v[:, 0] - 0.1, v[:, 2] - 0.1)  # both eyes together


def test_look_at_points_the_eyes_of_the_demo_head(demo_rig):
    world = demo_rig.skeleton.world_matrices(demo_rig.skeleton.local_matrices())
    eye = world[demo_rig.joint_names.index("FACIAL_L_Eye"), :3, 3]
    right = world[demo_rig.joint_names.index("FACIAL_R_Eye"), :3, 3]
    far = 1e6
    gaze, degrees = look_at(demo_rig, [0.0, float(eye[1]), far])
    assert degrees == (20.0, 18.0, 20.0, 18.0)  # the demo head's eye joints: 20° and 18° per unit
    assert np.allclose(gaze, 0.0, atol=1e-5)
    d = 50.0  # 10° to the character's left and 9° up, seen from the left eye
    target = eye + np.array([d * math.tan(math.radians(10.0)), 0.0, d])
    target[1] += math.hypot(target[0] - eye[0], d) * math.tan(math.radians(9.0))
    gaze, _ = look_at(demo_rig, target)
    assert gaze[0] == pytest.approx(0.5) and gaze[1] == pytest.approx(0.5)
    assert eye[0] > 0 > right[0]  # the left eye on +x
    assert gaze[2] > 0.5  # the right eye, further right, turns further left to reach the same point
    expected = math.degrees(math.atan2(target[0] - right[0], target[2] - right[2])) / 20.0
    assert gaze[2] == pytest.approx(expected)


def test_breathing_rate_and_idle_amplitude():
    t = np.arange(0, 120.0, 0.01)
    b = Breathing(seed=1).values(t)
    nose = b[:, 0]
    peaks = len(_runs(nose > 0.9 * 0.12 * 0.8))
    assert 25 <= peaks <= 35  # 15 breaths a minute
    assert nose.min() >= 0.0 and nose.max() <= 0.12 * 1.2 + 1e-12
    idle = Idle(seed=1).values(t)
    assert idle.min() >= 0 and 0.005 < idle.mean() < 0.05
    assert np.abs(np.diff(idle, axis=0)).max() < 0.01  # smooth: no jumps at 100 Hz


def test_light_reaction_envelope(make_timeline, demo_rig):
    tl = make_timeline({"fps": 100, "duration": 4.0, "layers": [{"event": "light", "at": 1.0, "intensity": 0.5}]})
    t = np.array([0.99, 1.0, 1.06, 1.12, 1.5, 2.12, 2.42, 2.72, 3.0])
    blink = tl.controls(t)[:, demo_rig.gui_names.index("CTRL_L_eye_blink.ty")]
    brow = tl.controls(t)[:, demo_rig.gui_names.index("CTRL_R_brow_down.ty")]
    full = 0.45 * 0.5  # the light pose's lids at intensity 0.5
    np.testing.assert_allclose(blink, np.float32([0, 0, full / 2, full, full, full, full / 2, 0, 0]), atol=1e-7)
    np.testing.assert_allclose(brow[4], 0.6 * 0.5, atol=1e-7)


def test_emotion_events_crossfade(make_timeline, demo_rig):
    tl = make_timeline({"fps": 30, "duration": 4.0, "layers": [
        {"event": "emotion", "at": 0.5, "emotion": "happy", "crossfade": 0.5},
        {"event": "emotion", "at": 2.0, "emotion": "sad", "crossfade": 1.0},
        {"event": "emotion", "at": 3.5, "emotion": "neutral", "crossfade": 0.2}]})
    pull = demo_rig.gui_names.index("CTRL_L_mouth_cornerPull.ty")
    depress = demo_rig.gui_names.index("CTRL_L_mouth_cornerDepress.ty")
    v = tl.controls(np.array([0.25, 0.75, 1.5, 2.5, 3.0, 3.5, 3.8]))
    np.testing.assert_allclose(v[:, pull], [0, 0.35, 0.7, 0.35, 0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(v[:, depress], [0, 0, 0, 0.3, 0.6, 0.6, 0], atol=1e-6)
