"""Joint groups authored from a joint matrix: exact rebuild, LOD prefixes, pruning report."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import dnarig
from dnarig.edit.joint_groups import joint_groups_from_matrix, joint_matrix, lod_joint_lists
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


@pytest.mark.parametrize("name", RIGS)
def test_rebuild_at_threshold_zero(name):
    dna = rig_file(name)
    dense = _dense_from_groups(dna)
    assert np.array_equal(joint_matrix(dna).toarray(), dense)
    lods = lod_joint_lists(dna)
    authored = joint_groups_from_matrix(sp.csr_array(dense), lods)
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
    # evaluation: the same deltas up to float32 summation order, at every LOD
    quaternion = dna.joint_behavior_metadata.rotation_representation(len(dna.definition.joint_names)) == 1
    x = np.random.default_rng(1).uniform(-0.2, 1.2, (32, dna.raw_control_count)).astype(np.float32)
    for lod in range(dna.lod_count):
        a, b = evaluate(dna, x, lod).joints[:, ~quaternion], evaluate(out, x, lod).joints[:, ~quaternion]
        ok = np.isfinite(a)
        assert np.array_equal(ok, np.isfinite(b))
        assert (np.abs(a - b)[ok] <= 1e-5 * np.maximum(1, np.abs(a[ok]))).all()
    assert authored.report.values_kept == authored.report.values_in == np.count_nonzero(dense)
    assert authored.report.error.max() == 0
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


def test_column_order_reproduces_the_quaternion_joints():
    from dnarig.edit.joint_groups import joint_column_order
    dna = rig_file("tiny")  # one quaternion-represented joint: its column order decides its rotation
    authored = joint_groups_from_matrix(joint_matrix(dna), lod_joint_lists(dna), column_order=joint_column_order(dna))
    out = dna.copy()
    out.behavior.joint_groups = authored.groups
    x = np.random.default_rng(2).uniform(0, 1, (16, dna.raw_control_count)).astype(np.float32)
    for lod in range(dna.lod_count):
        assert np.array_equal(evaluate(dna, x, lod).joints, evaluate(out, x, lod).joints, equal_nan=True)
