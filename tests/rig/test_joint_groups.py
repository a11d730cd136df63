"""Joint groups: the column reordering of riglogic-eval 7.3 step 4, and the linear kernel's
batch and single-frame paths (bit-identical results)."""

from __future__ import annotations

import copy
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dnarig.dna.model import JointGroup
from dnarig.dna.rotations import DEG2RAD, euler_to_quaternion
from dnarig.rig import joint_kernels
from dnarig.rig.rig import Rig
from dnarig.rig.stages.base import Frame
from dnarig.rig.stages.joint_groups import lod_column_order
from support.golden import compiled, dna_of


def spec_column_order(nonzero: np.ndarray, rows_per_lod) -> tuple[np.ndarray, np.ndarray]:
    """The specification's pseudo-code, transcribed literally (quadratic, but obviously right)."""
    cols = nonzero.shape[1]
    order, nz = np.arange(cols), nonzero.copy()
    counts = np.zeros(len(rows_per_lod), np.intp)
    start, lod = cols - 1, 0
    while start >= 0 and lod < len(rows_per_lod):
        unused = np.nonzero(~nz[:rows_per_lod[lod], :start + 1].any(axis=0))[0]
        if len(unused):
            c = unused[-1]
            order[[c, start]] = order[[start, c]]
            nz[:, [c, start]] = nz[:, [start, c]]
            start -= 1
        else:
            counts[lod] = start + 1
            lod += 1
    return order, counts


def test_spec_example() -> None:
    """Three columns where only c0 is unused by LOD 1 become [c2, c1, c0], cols = [3, 2]."""
    nz = np.array([[False, True, True], [True, False, False]])
    order, counts = lod_column_order(nz, [2, 1])
    assert order.tolist() == [2, 1, 0] and counts.tolist() == [3, 2]


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 10), st.integers(0, 10), st.integers(1, 5), st.floats(0, 1), st.integers(0, 2**31 - 1))
def test_matches_the_specification(rows: int, cols: int, lods: int, density: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    nz = rng.random((rows, cols)) < density
    per_lod = np.sort(rng.integers(0, rows + 1, lods))[::-1]
    order, counts = lod_column_order(nz, per_lod)
    want_order, want_counts = spec_column_order(nz, per_lod)
    assert order.tolist() == want_order.tolist() and counts.tolist() == want_counts.tolist()


# ------------------------------------------------------------------ the linear joint-group kernel
# Batches go through tiles of TILE_FRAMES frames (zero-padded when at least MIN_TILE_FRAMES are
# left), single frames and the frames left over through the frame-by-frame path; both sum every
# value in the same order, so the numbers must agree to the bit.

TILE, MIN_TILE = joint_kernels.TILE_FRAMES, joint_kernels.MIN_TILE_FRAMES
#: batch sizes around every path boundary: frame path only, a padded tile, whole tiles and
#: leftovers of either kind
BATCH_SIZES = sorted({1, 3, 5, MIN_TILE - 1, MIN_TILE, 17, 64, TILE - 1, TILE, TILE + 1,
                      TILE + MIN_TILE - 1, TILE + MIN_TILE, 2 * TILE + 37})


@lru_cache(maxsize=None)
def scale_rig(parallel: bool) -> Rig:
    return Rig(dna_of("metahuman_scale_behavior"), parallel=parallel)


def assert_batch_equals_single(rig: Rig, x: np.ndarray, lod: int) -> None:
    """Each frame of ``evaluate(raw=x)`` has exactly (bit for bit) the joints of its own call."""
    batch = rig.evaluate(raw=x, lod=lod).joints
    for f in range(len(x)):
        single = rig.evaluate(raw=x[f], lod=lod).joints
        np.testing.assert_array_equal(batch[f].view(np.uint32), single.view(np.uint32),
                                      err_msg=f"frame {f} of {len(x)}")


@pytest.mark.parametrize("parallel", [False, True], ids=["one-thread", "parallel"])
def test_batch_equals_single_bit_for_bit(parallel: bool) -> None:
    rig = scale_rig(parallel)
    rng = np.random.default_rng(7)
    sizes = BATCH_SIZES + sorted(rng.integers(2, 3 * TILE, 3).tolist())
    for k, n in enumerate(sizes):
        x = rng.uniform(-0.2, 1.2, (n, rig.layout.raw)).astype(np.float32)
        assert_batch_equals_single(rig, x, lod=k % rig.layout.lod_count)


def test_batch_equals_single_at_every_lod() -> None:
    rig = scale_rig(False)
    x = np.random.default_rng(3).random((TILE + MIN_TILE + 1, rig.layout.raw)).astype(np.float32)
    for lod in range(rig.layout.lod_count):
        assert_batch_equals_single(rig, x, lod)


@pytest.mark.parametrize("rig_name", ["tiny", "small", "medium"])
@pytest.mark.parametrize("rotation", ["euler", "quaternion"])
def test_small_rigs_batch_equals_single(rig_name: str, rotation: str) -> None:
    """Rigs whose groups share joints (quaternion output runs the kernel part by part)."""
    rig = compiled(rig_name, rotation)
    x = np.random.default_rng(5).random((TILE + MIN_TILE, rig.layout.raw)).astype(np.float32)
    for lod in range(rig.layout.lod_count):
        assert_batch_equals_single(rig, x, lod)


def test_batch_matches_float64_sums() -> None:
    """The tile path against a float64 evaluation of the same pruned parts (7.3)."""
    rig = scale_rig(False)
    lay = rig.layout
    x = np.random.default_rng(11).random((2 * TILE + 5, lay.raw)).astype(np.float32)
    frame = rig.new_frame(len(x))
    frame.controls[:, :lay.raw] = x
    rig.psds.run(frame, 0)
    for lod in (0, 3, lay.lod_count - 1):
        frame.joints[:] = 0
        rig.linear_groups.run(frame, lod)
        want = np.zeros(frame.joints.shape, np.float64)
        for p in rig.linear_groups.parts:
            r, c = p.rows[lod], p.cols[lod]
            want[:, lay.output_attribute(p.outputs[:r])] = frame.controls[:, p.inputs[:c]].astype(np.float64) \
                @ p.matrix[:r, :c].T.astype(np.float64)
        np.testing.assert_allclose(frame.joints, want, rtol=1e-5, atol=1e-4)


def test_lanes_past_the_columns_are_masked_off() -> None:
    """Non-finite values in columns a LOD does not use, and after the last row, change nothing."""
    rig = scale_rig(False)
    lg = rig.linear_groups
    p = int(np.argmax((lg.cols[:, 0] - lg.cols[:, -1]) * (lg.rows[:, -1] > 0)))
    lod = lg.rows.shape[1] - 1
    x = np.random.default_rng(2).random((TILE + MIN_TILE + 3, rig.layout.raw)).astype(np.float32)
    frame = rig.new_frame(len(x))
    frame.controls[:, :rig.layout.raw] = x
    lg.run(frame, lod)
    clean = frame.joints.copy()
    values = lg.values.copy()
    try:
        nc, at = lg.n_cols[p], lg.value_offsets[p]
        for i in range(lg.rows[p, lod]):
            lg.values[at + i * nc + lg.cols[p, lod]:at + (i + 1) * nc] = np.nan
        lg.values[lg.value_offsets[-1]:] = np.inf
        for n in (1, len(x)):
            frame.joints[:] = 0
            lg.run(Frame(frame.controls[:n], frame.joints[:n], frame.blend_shapes[:n], frame.animated_maps[:n]), lod)
            np.testing.assert_array_equal(frame.joints[:n].view(np.uint32), clean[:n].view(np.uint32))
    finally:
        lg.values[:] = values


def test_columns_sit_in_lanes_by_control_and_padding_reads_zero() -> None:
    """Every linear column reading control x sits at a position = x (mod LANES), a lane's
    columns in ascending x; padding (input -1, all-zero values) reads 0: a part's rows stay
    the same bits when every control the part does not read is NaN, tile and frame paths."""
    rig = scale_rig(False)
    lg, lanes = rig.linear_groups, joint_kernels.LANES
    for p in lg.parts:
        at = np.arange(len(p.inputs))
        real = p.inputs >= 0
        assert ((p.inputs[real] - at[real]) % lanes == 0).all()
        for lane in range(lanes):
            x = p.inputs[at % lanes == lane]
            pad = x < 0
            assert (np.diff(x[~pad]) > 0).all()
            assert not pad.any() or pad[np.argmax(pad):].all()  # padding after the lane's columns
        assert not p.matrix[:, ~real].any() and (p.used[~real] == 0).all()
    padded = [k for k, p in enumerate(lg.parts) if (p.inputs[:p.cols[0]] < 0).any()]
    assert len(padded) > len(lg.parts) // 2
    k = padded[0]
    part = lg.parts[k]
    read = np.zeros(rig.layout.controls, bool)
    read[part.inputs[part.inputs >= 0]] = True
    x = np.random.default_rng(3).random((TILE + MIN_TILE + 3, rig.layout.raw)).astype(np.float32)
    slots = rig.layout.output_attribute(part.outputs[:part.rows[0]])
    for n in (1, len(x)):
        frame = rig.new_frame(n)
        frame.controls[:, :rig.layout.raw] = x[:n]
        lg.run(frame, 0)
        clean = frame.joints[:, slots].copy()
        frame.controls[:, ~read] = np.nan
        frame.joints[:] = 0
        lg.run(frame, 0)
        np.testing.assert_array_equal(frame.joints[:, slots].view(np.uint32), clean.view(np.uint32))


def test_joint_written_by_two_groups_is_converted_after_each() -> None:
    """Quaternion output, a joint whose rotation rows are in two groups (``shared_joints``): as
    the reference does, each group's rows are written and its joints converted to a quaternion
    before the next group, so the second conversion reads the second group's ``ry`` with the
    first quaternion's ``x`` and ``z`` still in the other two slots."""
    dna = copy.deepcopy(dna_of("tiny"))  # joint 2's rx ry rz (rows 21-23) are in group 1
    weight = np.float32(0.75)
    extra = JointGroup(lods=np.array([1, 1, 1], np.uint16), input_indices=np.array([3], np.uint16),
                       output_indices=np.array([22], np.uint16), values=np.array([weight], np.float32),
                       joint_indices=np.array([2], np.uint16))
    dna.behavior.joint_groups = list(dna.behavior.joint_groups) + [extra]
    rig = Rig(dna, rotation="quaternion")
    assert rig.linear_groups.shared_joints
    rng = np.random.default_rng(2)
    controls = rng.uniform(0.1, 1, (5, rig.layout.controls)).astype(np.float32)
    frame = rig.new_frame(len(controls))
    frame.controls[:] = controls
    rig.calculate_joints(frame, 0)
    # the first group's Euler angles, from the unmodified rig in Euler mode
    first = compiled("tiny", "euler").new_frame(len(controls))
    first.controls[:] = controls
    compiled("tiny", "euler").calculate_joints(first, 0)
    e1 = first.joints.reshape(len(controls), -1, 9)[:, 2, 3:6]
    q1 = euler_to_quaternion(e1 * DEG2RAD, dna.descriptor.rotation_sequence, dna.descriptor.rotation_sign)
    e2 = np.stack([q1[:, 0], controls[:, 3] * weight, q1[:, 2]], axis=1)
    q2 = euler_to_quaternion(e2 * DEG2RAD, dna.descriptor.rotation_sequence, dna.descriptor.rotation_sign)
    got = frame.joints.reshape(len(controls), -1, 10)[:, 2, 3:7]
    np.testing.assert_array_equal(got.view(np.uint32), q2.view(np.uint32))
    once = np.stack([e1[:, 0], controls[:, 3] * weight, e1[:, 2]], axis=1)  # one conversion at the end
    for wrong in (q1, euler_to_quaternion(once * DEG2RAD, dna.descriptor.rotation_sequence,
                                          dna.descriptor.rotation_sign)):
        assert not np.allclose(got, wrong, atol=1e-3)


def test_a_group_input_beyond_the_controls_is_refused_when_the_rig_is_built() -> None:
    """The joint kernels gather controls[input] unchecked: a group column reading past the
    control vector is a ValueError naming the group, not a wild read."""
    dna = copy.deepcopy(dna_of("medium"))
    group = dna.behavior.joint_groups[3]
    group.input_indices = np.array(group.input_indices).copy()
    group.input_indices[0] = 60000
    with pytest.raises(ValueError, match="joint group 3 .* read control 60000, but the loaded layers give only 281"):
        Rig(dna)
