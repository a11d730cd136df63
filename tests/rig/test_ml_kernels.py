"""The compiled ML stages (:mod:`dnarig.rig.ml_kernels`): what the golden-data tests of
``test_ml.py`` do not reach: the packed work rows, masks and stale state in a batch, views of
one state array, Euler ML rotations through the coordinate conversion, and rotation controls
past the end of the control vector."""

from __future__ import annotations


import numpy as np

from dnarig.dna.rotations import DEG2RAD, euler_to_quaternion, quaternion_multiply, quaternion_normalize
from dnarig.rig import ml_kernels
from dnarig.rig.rig import Rig
from dnarig.rig.stages.ml import MLNetworks
from support.golden import compiled, dna_of, golden, ml_joints_dna

F32 = np.float32
M0 = 34  # ml_ext: first ML control
JOINT = 3  # in every LOD of ml_ext


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, F32).view(np.uint32)


def test_work_is_one_row_per_frame_and_the_inexact_mode_has_no_packed_arrays() -> None:
    rig = compiled("ml_ext")
    stage = rig.ml_networks
    ints, floats = stage.packed
    assert ints.dtype == np.int64 and floats.dtype == F32 and not ints.flags.writeable
    # ml_ext: 4 MLPs (two ping-pong halves of their width each) and a weighted sum
    widths = [2 * op.width if hasattr(op, "layers") else op.count for op in stage._slots]
    assert stage.work_width == sum(widths) == ints[ml_kernels.WIDTH]
    frame = rig.new_frame(3)
    frame.controls[:, :rig.layout.raw] = golden("ml_ext")[0]["raw/inputs"][:3]
    stage.run(frame, 0)
    assert frame.ml_work.shape == (3, stage.work_width) and frame.ml_work.dtype == F32
    assert np.count_nonzero(frame.ml_work) > 0
    assert MLNetworks(dna_of("ml_ext"), rig.layout, exact=False).packed is None


def test_batch_with_masks_and_carried_state_equals_single_frames() -> None:
    """Per-frame masks and LOD changes over three calls: each frame of the batch is, bit for
    bit, that frame evaluated alone, work rows included."""
    rig = compiled("ml_ext")
    stage, lay = rig.ml_networks, rig.layout
    rng = np.random.default_rng(3)
    n = 9
    calls = [(rng.uniform(-1.5, 1.5, (n, lay.controls)).astype(F32), lod,
              rng.choice(np.array([0, 1], F32), (n, stage.region_count))) for lod in (0, 3, 1)]
    batch = rig.new_frame(n)
    for v, lod, mask in calls:
        batch.controls[:] = v
        stage.run(batch, lod, mask)
    for f in range(n):
        one = rig.new_frame(1)
        for v, lod, mask in calls:
            one.controls[:] = v[f]
            stage.run(one, lod, mask[f])
        np.testing.assert_array_equal(bits(batch.controls[f]), bits(one.controls[0]))
        np.testing.assert_array_equal(bits(batch.ml_work[f]), bits(one.ml_work[0]))


def test_kernels_take_column_views_of_one_state_array() -> None:
    rig = compiled("ml_ext")
    stage, lay = rig.ml_networks, rig.layout
    raw = golden("ml_ext")[0]["raw/inputs"][:4]
    frame = rig.new_frame(4)
    frame.controls[:, :lay.raw] = raw
    stage.run(frame, 0)
    state = np.zeros((4, 5 + lay.controls + stage.work_width), F32)
    state[:, 5:5 + lay.controls] = rig.initial_controls
    state[:, 5:5 + lay.raw] = raw
    ml_kernels.ml_networks(state[:, 5:5 + lay.controls], state[:, 5 + lay.controls:], 0, *stage.packed)
    np.testing.assert_array_equal(bits(state[:, 5:5 + lay.controls]), bits(frame.controls))
    np.testing.assert_array_equal(state[:, :5], 0)




def test_euler_ml_rotations_are_converted_through_matrices() -> None:
    """Euler ML rotations (degrees) in another convention: the controls become the DNA's Euler
    angles (the numpy conversion of :mod:`dnarig.dna.coordsys`, gimbal lock included), then
    the quaternion of those angles is multiplied onto the output."""
    c = M0 + 1
    seq = (int(dna_of("ml_ext").descriptor.rotation_sequence) + 2) % 6
    keys, values = [1, 3, 4, 5, 6, 7, 8, 9], [0, 1, 2, 5, 0, 1, 0, seq]  # right-up-back, signs - + -
    dna = ml_joints_dna(keys, values, [c, c + 1, c + 2], [JOINT * 9 + 3, JOINT * 9 + 4, JOINT * 9 + 5],
                         rotation_unit=0)
    rig = Rig(dna, rotation="quaternion")
    stage = rig.ml_joints
    assert stage.conversion is not None and not stage.quaternion_ml
    rng = np.random.default_rng(5)
    frame = rig.new_frame(6)
    frame.controls[:] = rng.uniform(-120, 120, frame.controls.shape).astype(F32)
    frame.controls[0, c:c + 3] = [0, 90, 0]  # gimbal lock in some sequences
    frame.controls[1, c:c + 3] = [0, -90, 45]
    frame.controls[2, c:c + 3] = 0
    v0 = frame.controls.copy()
    before = frame.joints.copy().reshape(6, -1, 10)[:, JOINT, 3:7]
    stage.run(frame, 0)
    converted = stage.conversion.rotations(v0[:, c:c + 3])
    np.testing.assert_array_equal(bits(frame.controls[:, c:c + 3]), bits(converted))
    assert not np.allclose(converted, v0[:, c:c + 3], atol=1e-3)
    lay = rig.layout
    q = euler_to_quaternion(converted * DEG2RAD, lay.rotation_sequence, lay.rotation_sign)
    np.testing.assert_array_equal(bits(frame.joints.reshape(6, -1, 10)[:, JOINT, 3:7]),
                                  bits(quaternion_multiply(q, before)))


def test_rotation_controls_past_the_end_read_zero() -> None:
    """A quaternion rotation whose first control is the last one: x = v[-1], y = z = w = 0."""
    rig0 = compiled("ml_ext", "quaternion")
    last = rig0.layout.controls - 1
    dna = ml_joints_dna([1], [1], [last], [JOINT * 10 + 3])
    rig = Rig(dna, rotation="quaternion")
    frame = rig.new_frame(2)
    frame.controls[:, last] = [0.5, -2.0]
    before = frame.joints.copy().reshape(2, -1, 10)[:, JOINT, 3:7]
    rig.ml_joints.run(frame, 0)
    q = quaternion_normalize(np.array([[0.5, 0, 0, 0], [-2.0, 0, 0, 0]], F32))
    np.testing.assert_array_equal(frame.joints.reshape(2, -1, 10)[:, JOINT, 3:7], quaternion_multiply(q, before))
    np.testing.assert_array_equal(q[:, 0], [1, -1])


def test_ml_joints_take_column_views_of_one_state_array() -> None:
    """Quaternion ML joints with a conversion, on ``[controls | joints]`` views of one array."""
    c = M0 + 1
    dna = ml_joints_dna([1, 3, 4, 5, 6, 7, 8, 9], [1, 0, 2, 4, 1, 1, 1, 0], [c, c + 1, c + 2, c + 3, c + 4],
                         [JOINT * 10 + 3, JOINT * 10 + 4, JOINT * 10 + 5, JOINT * 10 + 6, JOINT * 10 + 0])
    rig = Rig(dna, rotation="quaternion")
    lay = rig.layout
    frame = rig.new_frame(4)
    frame.controls[:] = np.random.default_rng(8).uniform(-1, 1, frame.controls.shape).astype(F32)
    state = np.concatenate([frame.controls, frame.joints], axis=1)
    rig.ml_joints.run(frame, 0)
    ml_kernels.ml_joints(state[:, :lay.controls], state[:, lay.controls:], 0, *rig.ml_joints.packed)
    np.testing.assert_array_equal(bits(state), bits(np.concatenate([frame.controls, frame.joints], axis=1)))
    assert rig.ml_joints.conversion is not None and np.count_nonzero(frame.joints.reshape(4, -1, 10)[:, JOINT, :6])
