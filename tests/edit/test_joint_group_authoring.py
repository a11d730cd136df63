"""Joint groups authored from a joint matrix: exact rebuild, LOD prefixes, pruning report."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import dnarig
from dnarig.rig.rig import Rig
from dnarig.edit.joint_groups import (joint_groups_from_matrix, joint_matrix, lod_joint_lists, quaternion_column_orders,
                                    linear_joint_outputs, quaternion_joints)
from support.edits import evaluate, rig_file, round_trip

RIGS = ["tiny", "small", "medium", "ml_ext"]


def _dense_from_groups(dna):
    """The joint matrix read straight from the DNA's groups (independent of joint_matrix)."""
    m = np.zeros((9 * len(dna.definition.joint_names),
                  dna.raw_control_count + dna.psd_count + dna.ml_control_count + dna.rbf_pose_control_count), np.float32)
    for g in dna.behavior.joint_groups:
        n = int(g.lods[0])
        m[np.ix_(np.asarray(g.output_indices[:n], np.int64), np.asarray(g.input_indices, np.int64))] = g.matrix[:n]
    return m


def _joint_group_stage(dna, controls, lod):
    """Spec 7.3 in float64, rounded once to float32: per group and LOD, the first ``lods[l]``
    rows, each ``out[outIdx[r]] = sum_c M[r][c] v[inIdx[c]]`` unless the row is all zero (then
    it writes nothing), a later group overwriting an earlier one. ``controls`` ``(N, C)``
    (raw, psd, ml, rbf). Returns ``(N, joints * 9)`` float32, NaN where no row writes."""
    out = np.full((len(controls), 9 * len(dna.definition.joint_names)), np.nan)
    v = controls.astype(np.float64)
    for g in dna.behavior.joint_groups:
        n = int(g.lods[lod]) if lod < len(g.lods) else 0
        m = g.matrix[:n].astype(np.float64)
        live = (m != 0).any(axis=1)
        out[:, np.asarray(g.output_indices[:n], np.int64)[live]] = v[:, np.asarray(g.input_indices, np.int64)] @ m[live].T
    return out.astype(np.float32)


@pytest.mark.parametrize("name", RIGS + ["metahuman_scale_behavior"])
def test_rebuild_at_threshold_zero(name):
    dna = rig_file(name)
    dense = _dense_from_groups(dna)
    assert np.array_equal(joint_matrix(dna).toarray(), dense)
    lods = lod_joint_lists(dna)
    authored = joint_groups_from_matrix(sp.csr_array(dense), lods, quaternion_orders=quaternion_column_orders(dna))
    out = dna.copy()
    out.behavior.joint_groups = authored.groups
    assert dnarig.validate(out) == []
    assert np.array_equal(_dense_from_groups(out), dense)  # the same matrix, value for value
    # LOD rows are prefixes: the first lods[l] rows are exactly the rows of LOD l's joints
    for g in authored.groups:
        joints = np.asarray(g.output_indices, np.int64) // 9
        for lod, idx in enumerate(lods):
            inside = np.isin(joints, idx)
            assert inside[:g.lods[lod]].all() and not inside[g.lods[lod]:].any()
        assert (np.abs(g.matrix) > 0).any(axis=1).all() and (np.abs(g.matrix) > 0).any(axis=0).all()
    assert authored.report.values_kept == authored.report.values_in == np.count_nonzero(dense)
    assert authored.report.error.max() == 0
    quaternion = quaternion_joints(dna)
    linear = linear_joint_outputs(dna)
    x = np.random.default_rng(1).uniform(-0.2, 1.2, (32, dna.raw_control_count)).astype(np.float32)
    before, after = Rig(dna), Rig(out)
    for lod in range(dna.lod_count):
        e, f = before.evaluate(raw=x, lod=lod), after.evaluate(raw=x, lod=lod)
        v = np.concatenate([e.raw, e.psd, e.ml, e.rbf], axis=1)
        # the spec's sums accumulated in float64 and rounded once: the same outputs exactly
        a, b = _joint_group_stage(dna, v, lod), _joint_group_stage(out, v, lod)
        assert np.array_equal(a, b, equal_nan=True)
        # float32 evaluation: within the dot-product bound gamma_n * sum |m v| of the exact sums
        exact = v.astype(np.float64) @ dense.T.astype(np.float64)
        terms = np.abs(v).astype(np.float64) @ np.abs(dense).T.astype(np.float64)
        n = np.count_nonzero(dense, axis=1)
        gamma = n * 2.0 ** -24 / (1 - n * 2.0 ** -24)
        written = ~np.isnan(a) & linear
        err = np.abs(e.joints.reshape(len(x), -1).astype(np.float64) - exact)
        assert (err <= gamma * terms + 1e-30)[written].all()
        # and the same float32 numbers from both groupings: a row's sum order is fixed by its
        # controls, not its group; quaternion joints keep their multiplication order
        assert np.array_equal(e.joints.view(np.uint32), f.joints.view(np.uint32))
        assert quaternion.any() == (name != "metahuman_scale_behavior")  # the quaternion path is covered
    round_trip(out)


@pytest.mark.parametrize("threshold", [1e-4, 1e-3])
def test_pruning_report_bounds_the_error(threshold):
    dna = rig_file("medium")
    dense = _dense_from_groups(dna)
    authored = joint_groups_from_matrix(dense, lod_joint_lists(dna), threshold=threshold, samples=128)
    r = authored.report
    small = (dense != 0) & (np.abs(dense) < threshold)
    assert r.values_kept == np.count_nonzero(dense) - small.sum() and small.sum() > 0
    bound = np.where(small, np.abs(dense), 0).sum(axis=1)  # controls in [0, 1]: |error| <= sum |pruned|
    assert (r.error <= bound + 1e-9).all()
    assert (r.error[bound > 0] > 0).all() and (r.error[bound == 0] == 0).all()
    out = dna.copy()
    out.behavior.joint_groups = authored.groups
    assert dnarig.validate(out) == []
    stored = _dense_from_groups(out)
    assert np.array_equal(stored, np.where(small, 0, dense))
    assert set(r.max_error()) == {"translation", "rotation", "scale"}
    assert r.size_bytes <= joint_groups_from_matrix(dense, lod_joint_lists(dna)).report.size_bytes


def test_regions_never_share_a_group():
    dna = rig_file("small")
    dense = _dense_from_groups(dna)
    joints = len(dna.definition.joint_names)
    regions = ["left" if "_L_" in n else "right" if "_R_" in n else "centre" for n in dna.definition.joint_names]
    authored = joint_groups_from_matrix(dense, lod_joint_lists(dna), regions=regions)
    for g in authored.groups:
        assert len({regions[j] for j in g.joint_indices}) == 1
    assert sorted(np.concatenate([g.joint_indices for g in authored.groups]).tolist()) == \
        sorted(np.unique(np.nonzero(dense.any(axis=1))[0] // 9).tolist())
    assert joints == len(regions)


def test_quaternion_joints_need_their_order():
    """Without the multiplication order (the matrix alone), medium's quaternion joints turn
    differently; with it they evaluate as before (see test_rebuild_at_threshold_zero)."""
    dna = rig_file("medium")
    orders = quaternion_column_orders(dna)
    quaternion = quaternion_joints(dna)
    dense = _dense_from_groups(dna)
    rotating = dense.reshape(len(quaternion), 9, -1)[:, 3:6].any(axis=(1, 2))
    assert sorted(orders) == np.nonzero(quaternion & rotating)[0].tolist() and len(orders) > 20
    for j, order in orders.items():  # each order lists exactly the joint's non-zero rotation columns
        used = np.nonzero(dense[9 * j + 3:9 * j + 6].any(axis=0))[0]
        assert sorted(order.tolist()) == used.tolist()
    x = np.random.default_rng(2).uniform(0, 1, (16, dna.raw_control_count)).astype(np.float32)
    plain = dna.copy()
    plain.behavior.joint_groups = joint_groups_from_matrix(joint_matrix(dna), lod_joint_lists(dna)).groups
    assert np.nanmax(np.abs(evaluate(dna, x).joints[:, quaternion] - evaluate(plain, x).joints[:, quaternion])) > 1
