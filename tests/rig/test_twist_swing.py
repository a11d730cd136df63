"""Twist and swing (``riglogic-eval.md`` 7.6) against the reference's golden outputs.

Stage test: the golden control vector ``[raw | psd | ml | rbf]`` of every frame is fed to the
joint stage (reset, joint groups, twist/swing, ML joints) and the rotation attributes of the
twist/swing output joints are compared with ``joints_euler`` / ``joints_quaternion``. The
reference's arithmetic is reproduced operation by operation, so the comparison is bit for bit
(the issue's tolerance, 1e-4 + 1e-5 |ref|, is checked as well).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from dnarig.dna.model import TwistSwingBehavior, TwistSwingSetup
from dnarig.rig.rig import Rig
from dnarig.dna.rotations import quaternion_multiply
from dnarig.rig import twist_swing_kernels
from support.reference_view import corpus_dir
from support.golden import compiled, dna_of, golden

F32 = np.float32
CORPUS = corpus_dir()
RIGS = ["tiny", "small", "medium", "ml_ext", "metahuman_scale_behavior"]
ROTATIONS = ["euler", "quaternion"]


def golden_controls(z, key: str) -> np.ndarray:
    return np.concatenate([z[f"{key}/raw"], z[f"{key}/psd"], z[f"{key}/ml"], z[f"{key}/rbf"]], axis=1).astype(F32)


def joint_stage(rig: Rig, controls: np.ndarray, lod: int) -> np.ndarray:
    """The joint stage alone on given control vectors (the order of ``Rig.calculate``)."""
    frame = rig.new_frame(len(controls))
    frame.controls[:] = controls
    rig.calculate_joints(frame, lod)
    return frame.joints


def rotation_columns(rig: Rig, joints: np.ndarray) -> np.ndarray:
    a = rig.layout.attributes
    width = 4 if rig.layout.quaternion else 3
    return (np.asarray(joints)[:, None] * a + 3 + np.arange(width)).reshape(-1)


CASES = [(rig, rot) for rig in RIGS for rot in ROTATIONS]


@pytest.mark.parametrize("rig_name,rotation", CASES, ids=[f"{r}-{o}" for r, o in CASES])
def test_twist_swing_joints_match_golden(rig_name: str, rotation: str) -> None:
    z, _ = golden(rig_name)
    rig = compiled(rig_name, rotation)
    if rig.twist_swing is None:
        ts = dna_of(rig_name).twist_swing
        assert ts is None or not (len(ts.twists) or len(ts.swings))
        return
    cols = rotation_columns(rig, rig.twist_swing.output_joints())
    worst = 0.0
    for mode in ("raw", "gui"):
        for lod in z["eval_lods"]:
            key = f"{mode}/lod{lod}"
            ours = joint_stage(rig, golden_controls(z, key), int(lod))[:, cols]
            ref = z[f"{key}/joints_{rotation}"][:, cols]
            err = np.abs(ours.astype(np.float64) - ref)
            worst = max(worst, float(err.max()))
            assert (err <= 1e-4 + 1e-5 * np.abs(ref)).all(), f"{key}: max err {err.max():.3g}"
            np.testing.assert_array_equal(ours.view(np.uint32), ref.view(np.uint32), err_msg=key)
    assert worst == 0.0


@pytest.mark.parametrize("rig_name", ["tiny", "small", "medium", "ml_ext"])
def test_load_twist_swing_off_matches_golden(rig_name: str) -> None:
    """``flags/loadTwistSwingBehavior_off``: the output joints keep their joint-group values."""
    z, meta = golden(rig_name)
    rig = compiled(rig_name, "euler", load_twist_swing=False)
    assert rig.twist_swing is None
    flags = meta["flag_frames"]
    inst = rig.instance()
    inst.set_lod(int(flags["lod"]))
    prefix = "flags/loadTwistSwingBehavior_off"
    for row, f in enumerate(z["flags/raw_frame_indices"]):
        inst.set_raw(z["raw/inputs"][f])
        out = inst.calculate()
        for name, tol in (("raw", 1e-6), ("psd", 1e-6), ("ml", 1e-6), ("rbf", 1e-5), ("blend_shapes", 1e-6),
                          ("animated_maps", 1e-6)):
            np.testing.assert_allclose(getattr(out, name), z[f"{prefix}/{name}"][row], rtol=0, atol=tol,
                                       err_msg=name)
        ref = z[f"{prefix}/joints_euler"][row]
        got = out.joints.reshape(-1)
        assert (np.abs(got - ref) <= 1e-4 + 1e-5 * np.abs(ref)).all()
    # and with the flag on, the same frames differ exactly at the twist/swing joints
    on = compiled(rig_name, "euler")
    cols = rotation_columns(on, on.twist_swing.output_joints())
    frames = z["raw/inputs"][z["flags/raw_frame_indices"]]
    ref_off = z[f"{prefix}/joints_euler"]
    ours_on = on.evaluate(raw=frames, lod=int(flags["lod"])).joints.reshape(len(frames), -1)
    assert not np.allclose(ours_on[:, cols], ref_off[:, cols])


def test_stage_exists_only_with_data_and_flag() -> None:
    assert compiled("metahuman_scale_behavior", "euler").twist_swing is None  # no twists or swings
    assert compiled("tiny", "euler").twist_swing is not None
    assert compiled("tiny", "euler", load_twist_swing=False).twist_swing is None
    assert compiled("tiny", "euler", load_joints=False).twist_swing is None


def test_merging_and_setup_order() -> None:
    """tiny: twist and swing share inputs -> one set-up; medium: one twist merges, one not."""
    tiny = compiled("tiny", "euler").twist_swing
    assert len(tiny.setups) == 1 and tiny.setups[0].swing is not None and tiny.setups[0].twist is not None
    medium = compiled("medium", "euler").twist_swing
    kinds = [(s.swing is not None, s.twist is not None) for s in medium.setups]
    assert kinds == [(True, True), (True, False), (False, True)]


def twist_of(q: np.ndarray, axis: int) -> np.ndarray:
    """The twist of unit-ish quaternions ``q`` (N, 4) about ``axis``, written here in float64
    (axis component and w kept, the rest zeroed, normalised; identity for a zero part)."""
    q = np.asarray(q, np.float64)
    t = np.zeros_like(q)
    t[:, axis], t[:, 3] = q[:, axis], q[:, 3]
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    return np.where(norm > 0, t / np.where(norm > 0, norm, 1), [0, 0, 0, 1])


def inverse(q: np.ndarray) -> np.ndarray:
    """``conjugate(q) / |q|^2`` in float64."""
    q = np.asarray(q, np.float64)
    return q * [-1, -1, -1, 1] / (q * q).sum(axis=1, keepdims=True)


def _identity(n: int) -> np.ndarray:
    return np.tile(np.array([0, 0, 0, 1], F32), (n, 1))


def _custom(twists, swings, rotation: str = "quaternion") -> Rig:
    dna = copy.deepcopy(dna_of("tiny"))
    dna.twist_swing = TwistSwingBehavior(twists=twists, swings=swings)
    return Rig(dna, rotation=rotation)


def _setup(weights, joints, inputs, axis) -> TwistSwingSetup:
    return TwistSwingSetup(np.asarray(weights, F32), np.asarray(joints, np.uint16), np.asarray(inputs, np.uint16), axis)


def _run_stage(rig: Rig, quats: np.ndarray, inputs=(8, 9, 10, 11)) -> np.ndarray:
    frame = rig.new_frame(len(quats))
    frame.controls[:, list(inputs)] = quats
    rig.twist_swing.run(frame, 0)
    return frame.joints.reshape(len(quats), -1, rig.layout.attributes)


def test_blend_weights_go_from_the_part_to_the_identity() -> None:
    """``slerp(X, identity, w)``: weight 0 gives the whole part X, weight 1 the identity. So a
    swing output of weight 0 is ``T^-1 S^-1`` (the inverse of the input), of weight 1 ``T^-1``;
    a stand-alone twist output of weight 0 is ``twistOf(q)`` itself."""
    rig = _custom([_setup([0.0, 1.0], [3, 4], (4, 5, 6, 7), 1)], [_setup([0.0, 1.0], [2, 5], (8, 9, 10, 11), 2)])
    rng = np.random.default_rng(3)
    q = rng.standard_normal((20, 4)).astype(F32)
    q[:, 3] = np.abs(q[:, 3])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    frame = rig.new_frame(len(q))
    frame.controls[:, [4, 5, 6, 7]] = q
    frame.controls[:, [8, 9, 10, 11]] = q
    rig.twist_swing.run(frame, 0)
    out = frame.joints.reshape(len(q), -1, 10)
    t_inv = inverse(twist_of(q, 2))
    s_inv = inverse(quaternion_multiply(q, t_inv))
    np.testing.assert_allclose(out[:, 2, 3:7], quaternion_multiply(t_inv, s_inv), atol=1e-6)
    np.testing.assert_allclose(out[:, 2, 3:7], inverse(q), atol=1e-6)
    np.testing.assert_allclose(out[:, 5, 3:7], t_inv, atol=1e-6)
    np.testing.assert_allclose(out[:, 3, 3:7], twist_of(q, 1), atol=1e-6)
    np.testing.assert_allclose(out[:, 4, 3:7], _identity(len(q)), atol=1e-6)


def test_later_setup_wins_and_lod_is_ignored() -> None:
    rig = _custom([], [_setup([1.0], [2], (4, 5, 6, 7), 0), _setup([0.5], [2], (8, 9, 10, 11), 1)])
    q = np.array([[0.3, 0.4, 0.1, 0.86]], F32)
    alone = _custom([], [_setup([0.5], [2], (8, 9, 10, 11), 1)])
    for lod in range(rig.layout.lod_count):
        frame = rig.new_frame(1)
        frame.controls[:, 4:12] = np.concatenate([q, q], axis=1)
        rig.twist_swing.run(frame, lod)
        ref = alone.new_frame(1)
        ref.controls[:, 8:12] = q
        alone.twist_swing.run(ref, lod)
        np.testing.assert_array_equal(frame.joints, ref.joints)


def test_degenerate_inputs_follow_the_reference_arithmetic() -> None:
    """Zero quaternion: a stand-alone twist gives the identity (twistOf of a zero vector is
    defined as identity); a swing divides 0 by 0 and gives NaN, as the reference does."""
    zero = np.zeros((1, 4), F32)
    twist_rig = _custom([_setup([0.5], [3], (8, 9, 10, 11), 0)], [])
    np.testing.assert_array_equal(_run_stage(twist_rig, zero)[0, 3, 3:7], [0, 0, 0, 1])
    swing_rig = _custom([], [_setup([0.5], [3], (8, 9, 10, 11), 0)])
    assert np.isnan(_run_stage(swing_rig, zero)[0, 3, 3:7]).all()
    # a pure twist input about z: the swing part is the identity, so the swing output is T^-1;
    # the merged twist (own axis x, ignored) uses the swing's axis z and the *inverse* twist
    pure = np.array([[0.0, 0.0, np.sin(0.4), np.cos(0.4)]], F32)
    merged = _custom([_setup([0.0], [4], (8, 9, 10, 11), 0)], [_setup([0.5], [3], (8, 9, 10, 11), 2)])
    out = _run_stage(merged, pure)[0]
    np.testing.assert_allclose(out[3, 3:7], inverse(pure)[0], atol=1e-7)
    np.testing.assert_allclose(out[4, 3:7], inverse(pure)[0], atol=1e-7)
    # NaN in, NaN out (Euler: q2e's gimbal branch sets one outer angle to 0)
    nan = np.full((1, 4), np.nan, F32)
    e = _run_stage(_custom([], [_setup([0.5], [3], (8, 9, 10, 11), 0)], "euler"), nan)[0, 3, 3:6]
    assert np.isnan(e).sum() == 2 and (e[~np.isnan(e)] == 0).all()


def test_twist_of_and_inverse() -> None:
    """The kernel's scalar pieces, in float32: the twist part is normalised (identity when its
    length is 0, NaN stays NaN), the inverse is the conjugate times the reciprocal norm."""
    t = twist_swing_kernels.twist_of
    np.testing.assert_allclose(t(F32(0.1), F32(0.2), F32(0.3), F32(0.9), 1), np.array([0, 0.2, 0, 0.9]) / np.hypot(0.2, 0.9),
                               rtol=1e-6)
    assert t(F32(0), F32(0.5), F32(0), F32(0), 1) == (0, 1, 0, 0)
    assert t(F32(0.3), F32(0), F32(0.2), F32(0), 1) == (0, 0, 0, 1)  # no y or w: the identity
    assert t(F32(1e-30), F32(0), F32(0), F32(1e-30), 0) == (0, 0, 0, 1)  # squared length underflows to 0
    assert np.isnan(t(F32(0), F32(0), F32(np.nan), F32(1), 2)).all()  # NaN in the part: all NaN
    assert t(F32(0), F32(np.nan), F32(0), F32(1), 2) == (0, 0, 0, 1)  # NaN outside it: ignored
    q = np.array([0.1, 0.2, 0.3, 0.9], F32)
    inv = np.array(twist_swing_kernels.inverse(*q))  # float32 values, returned as Python floats
    r = F32(1) / (((q[0] * q[0] + q[1] * q[1]) + q[2] * q[2]) + q[3] * q[3])
    np.testing.assert_array_equal(inv, [-q[0] * r, -q[1] * r, -q[2] * r, q[3] * r])
    np.testing.assert_allclose(quaternion_multiply(q, inv), [0, 0, 0, 1], atol=1e-7)


@pytest.mark.parametrize("rotation", ROTATIONS)
def test_batch_equals_single_frames_on_degenerate_inputs(rotation: str) -> None:
    """Frames are independent: a batch of N gives the bits of N one-frame calls, also on zero,
    tiny, huge, NaN, infinite and gimbal-lock input quaternions (medium: merged, swing-only and
    stand-alone twist set-ups)."""
    rig = compiled("medium", rotation)
    h = np.sqrt(F32(0.5))
    special = np.array([[0, 0, 0, 0], [0, 0, 0, -1], [np.nan, 0, 0, 1], [0, h, 0, h], [h, 0, 0, h], [0, 0, h, h],
                        [1e-30, 1e-30, 1e-30, 1e-30], [1e20, 1e20, 0, 1e20], [np.inf, 0, 0, 1], [0, 1, 0, 0],
                        [0.5, -0.5, 0.5, -0.5], [3, 4, 0, 0]], F32)
    rng = np.random.default_rng(5)
    frame = rig.new_frame(len(special) + 8)
    for s in rig.twist_swing.setups:
        frame.controls[:, s.inputs] = np.concatenate([special, rng.standard_normal((8, 4)).astype(F32)])
    whole = rig.new_frame(frame.count)
    whole.controls[:] = frame.controls
    rig.twist_swing.run(whole, 0)
    for f in range(frame.count):
        one = rig.new_frame(1)
        one.controls[:] = frame.controls[f]
        rig.twist_swing.run(one, 0)
        np.testing.assert_array_equal(one.joints[0].view(np.uint32), whole.joints[f].view(np.uint32))
    cols = rotation_columns(rig, rig.twist_swing.output_joints())
    assert np.isnan(whole.joints[:, cols]).any() and np.isfinite(whole.joints[-8:, cols]).all()


@pytest.mark.parametrize("kind", ["swings", "twists"])
def test_an_input_beyond_the_controls_is_refused_when_the_rig_is_built(kind: str) -> None:
    """The compiled kernel reads its four input controls unchecked: a set-up reading past the
    control vector (a corrupt or hand-edited DNA) is a ValueError naming it, not a wild read."""
    dna = copy.deepcopy(dna_of("medium"))
    setup = getattr(dna.twist_swing, kind)[1]
    setup.input_control_indices = np.array([0, 1, 2, 60000], np.uint16)
    with pytest.raises(ValueError, match=f"{kind[:-1]} 1: input control 60000 is beyond the rig's 281 controls"):
        Rig(dna)
