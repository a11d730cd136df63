"""Decoded content, LOD filtering and the Ignore policy against the reference's golden dumps.

For every rig of the corpus manifest and every ``<rig>.content*.json`` it lists (the
unfiltered load, the versioned files and every filtered load except ``coordsys_transform``),
the DNA is read with the matching options and :func:`reference_view.reference_view` must equal
the golden getters exactly (floats bit-exact as float32).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import dnarig
from dnarig.dna import derived
from dnarig.dna.io import to_bytes
from dnarig.dna.lods import has_impact, lod_constraint, loaded_controls
from support.reference_view import corpus_dir, diff_paths, load_json, reference_view

CORPUS = corpus_dir()
MANIFEST = json.loads((CORPUS / "manifest.json").read_text()) if (CORPUS / "manifest.json").exists() else {"rigs": {}}

#: ``dnarig.read`` options reproducing each golden reader configuration (README "Filtered loads")
FILTER_OPTIONS = {
    "descriptor": dict(layers="descriptor"),
    "definition": dict(layers="definition"),
    "behavior": dict(layers="behavior"),
    "geometry": dict(layers="geometry"),
    "geometry_without_blend_shapes": dict(layers="geometry_without_blend_shapes"),
    "ml": dict(layers="ml"),
    "rbf": dict(layers="rbf"),
    "twist_swing": dict(layers="twist_swing"),
    "joint_behavior_metadata": dict(layers="joint_behavior_metadata"),
    "behavior_ignore_unknown": dict(layers="behavior", unknown_layers="ignore"),
    "maxlod1": dict(max_lod=1),
    "minlod1": dict(max_lod=0, min_lod=1),
    "lods_0_2": dict(lods=[0, 2]),
    "lods_3_1": dict(lods=[3, 1]),
    "behavior_maxlod2_minlod3": dict(layers="behavior", max_lod=2, min_lod=3),
}
SKIPPED_FILTERS = {"coordsys_transform"}  # covered by the coordinate-system tests


def _options(rig: dict, name: str) -> dict:
    if name == "maxlod_last":
        return dict(max_lod=rig["dimensions"]["lod_count"] - 1)
    return FILTER_OPTIONS[name]


def _cases() -> list:
    """(test id, dna file, golden content file, read options) for every golden content file."""
    cases = []
    for rig_name, rig in MANIFEST["rigs"].items():
        files = rig["files"]
        cases.append(pytest.param(files["dna"]["file"], files["content"], {}, id=f"{rig_name}-all"))
        for v in files.get("versions", []):
            cases.append(pytest.param(v["file"], v["content"], {}, id=f"{rig_name}-v{v['version'].replace('.', '')}"))
        for name, entry in files["filtered_content"].items():
            if name in SKIPPED_FILTERS:
                continue
            cases.append(pytest.param(files["dna"]["file"], entry["file"], _options(rig, name),
                                      id=f"{rig_name}-{name}"))
    return cases


CASES = _cases()
FILTERED = [c for c in CASES if c.values[2]]


def _assert_same(golden: dict, ours: dict) -> None:
    diffs = diff_paths(golden, ours, limit=20)
    assert not diffs, "differs from the golden content at:\n  " + "\n  ".join(diffs)


@pytest.mark.parametrize("dna_file, content_file, options", CASES)
def test_content_matches_golden(corpus, dna_file: str, content_file: str, options: dict) -> None:
    dna = dnarig.read(corpus / dna_file, **options)
    _assert_same(load_json(corpus / content_file), reference_view(dna))


@pytest.mark.parametrize("dna_file, content_file, options", FILTERED)
def test_filtered_load_is_stable(corpus, dna_file: str, content_file: str, options: dict) -> None:
    """A filtered load written back to binary reads back to the same content."""
    dna = dnarig.read(corpus / dna_file, **options)
    again = dnarig.read(to_bytes(dna))
    _assert_same(reference_view(dna), reference_view(again))


def test_every_golden_content_file_is_covered(corpus) -> None:
    listed = {c.values[1] for c in CASES}
    on_disk = {p.name for p in corpus.glob("*.content*.json*") if ".coordsys_transform." not in p.name}
    assert on_disk <= listed, sorted(on_disk - listed)


# ------------------------------------------------------------------------ spec 10.7

def test_worked_example_maxlod1(corpus) -> None:
    """``dna-format.md`` 10.7: the reference fixture V28 loaded with maxLOD = 1."""
    dna = dnarig.read(corpus / "fixtures" / "fx_v28.dna", max_lod=1)
    d, b = dna.definition, dna.behavior
    assert (dna.descriptor.lod_count, dna.descriptor.db_max_lod) == (1, 1)
    assert d.joint_names == ["JA", "JB", "JC", "JD", "JG", "JI"]
    assert [x.tolist() for x in derived.lod_indices(d.lod_joint_mapping, 1)] == [[0, 1, 2, 3, 4, 5]]
    assert d.joint_hierarchy.tolist() == [0, 0, 0, 1, 2, 2]
    assert b.joint_row_count == 54
    groups = b.joint_groups
    assert (groups[1].output_indices.tolist(), groups[1].lods.tolist(), groups[1].joint_indices.tolist()) == \
        ([18, 20], [2], [2])
    assert groups[2].output_indices.tolist() == [37, 38]
    assert groups[3].lods.tolist() == [0]
    assert [len(groups[3].input_indices), len(groups[3].output_indices), len(groups[3].values),
            len(groups[3].joint_indices)] == [0, 0, 0, 0]
    assert b.blend_shape_output_indices.tolist() == [0, 1, 2, 3]  # not renumbered
    assert d.blend_shape_channel_names == ["BC", "BF", "BH", "BI"]
    assert d.mesh_names == ["MC"] and len(dna.geometry.meshes) == 1
    sw = dna.geometry.meshes[0].skin_weights
    full = dnarig.read(corpus / "fixtures" / "fx_v28.dna").geometry.meshes[2].skin_weights
    assert (full.joint_indices[1].tolist(), full.weights[1].tolist()) == ([3, 4], np.float32([0.3, 0.7]).tolist())
    assert (full.joint_indices[2].tolist(), full.weights[2].tolist()) == ([5, 6], np.float32([0.2, 0.8]).tolist())
    assert (sw.joint_indices[1].tolist(), sw.weights[1].tolist()) == ([3], [1.0])
    assert (sw.joint_indices[2].tolist(), sw.weights[2].tolist()) == ([4], [1.0])


# ------------------------------------------------------------------------ constraint (10.1)

@pytest.mark.parametrize("kwargs, expected", [
    (dict(), [0, 1, 2, 3]),
    (dict(max_lod=1), [1, 2, 3]),
    (dict(max_lod=0, min_lod=1), [0, 1]),
    (dict(max_lod=3), [3]),
    (dict(max_lod=7), []),
    (dict(lods=[3, 1]), [1, 3]),
    (dict(lods=[2, 9, 0]), [0, 2]),
    (dict(lods=[], max_lod=2), [2, 3]),
])
def test_lod_constraint(kwargs: dict, expected: list) -> None:
    assert lod_constraint(4, **kwargs) == expected


def test_lod_constraint_rejects_inverted_range() -> None:
    with pytest.raises(ValueError):
        lod_constraint(4, max_lod=3, min_lod=1)


@pytest.mark.parametrize("constraint, impact", [
    ([0, 1, 2], False), ([0, 0, 1, 2], False), ([0, 1], True), ([1, 2], True), ([], True),
])
def test_has_impact(constraint: list, impact: bool) -> None:
    assert has_impact(constraint, 3) is impact


def test_descriptor_changes_without_impact(corpus) -> None:
    dna = dnarig.read(corpus / "tiny.dna", lods=[0, 1, 2])
    assert (dna.descriptor.lod_count, dna.descriptor.db_max_lod) == (3, 0)
    assert reference_view(dna) == reference_view(dnarig.read(corpus / "tiny.dna"))


# ------------------------------------------------------------------------ Ignore policy (11)

def test_ignore_counts_unselected_ml_controls(corpus) -> None:
    """With RBF loaded but not ML, the ML controls still occupy their place in the loaded
    list (as False), so ML-driven channels go and RBF-driven ones stay."""
    full = dnarig.read(corpus / "small.dna")
    r, p, m, q = full.raw_control_count, full.psd_count, full.ml_control_count, full.rbf_pose_control_count
    dna = dnarig.read(corpus / "small.dna", layers="rbf")
    runs = loaded_controls(dna, (corpus / "small.dna").read_bytes())
    assert runs == [(r, True), (p, True), (m, False), (q, True)]
    ignored = dnarig.read(corpus / "small.dna", layers="rbf", unknown_layers="ignore")
    inputs = set(ignored.behavior.blend_shape_input_indices.tolist())
    original = set(dna.behavior.blend_shape_input_indices.tolist())
    assert inputs == {c for c in original if not r + p <= c < r + p + m}


# ------------------------------------------------------------------------ ML joints (8.3, 10.6)

def _with_ml_joints(corpus):
    dna = dnarig.read(corpus / "ml_ext.dna")
    ml = dna.ml
    ml.joint_parameter_keys = np.array([0, 1, 2], np.uint16)
    ml.joint_parameter_values = np.array([0, 1, 0], np.uint16)  # quaternion rotation: 10 attributes
    # joint 2: tx (20), qx (23), qw (26), sx (27); joint 13: ty (131)
    ml.joint_output_indices = np.array([20, 23, 26, 27, 131], np.uint16)
    ml.joint_input_indices = np.array([34, 35, 36, 37, 38], np.uint16)
    return dna


def test_ml_joints_in_variable_attribute_indices(corpus) -> None:
    dna = _with_ml_joints(corpus)
    plain = derived.joint_variable_attribute_indices(dnarig.read(corpus / "ml_ext.dna"))
    ours = derived.joint_variable_attribute_indices(dna)
    lists = derived.lod_indices(dna.definition.lod_joint_mapping, dna.lod_count)
    for lod in range(dna.lod_count):
        extra = set()
        if 2 in lists[lod]:
            extra |= {18, 21, 24}
        if 13 in lists[lod]:
            extra |= {13 * 9 + 1}
        assert set(ours[lod].tolist()) == set(plain[lod].tolist()) | extra
        assert ours[lod].tolist() == sorted(set(ours[lod].tolist()))


def test_ml_joints_follow_lod_filter(corpus) -> None:
    data = to_bytes(_with_ml_joints(corpus))
    dna = dnarig.read(data, max_lod=3)  # neither joint 2 nor joint 13 is in LOD 3
    assert dna.ml.joint_output_indices.tolist() == [] and dna.ml.joint_input_indices.tolist() == []
    dna = dnarig.read(data, max_lod=1)  # joint 12 is dropped: joint 13 becomes 12
    names = dnarig.read(data).definition.joint_names
    assert dna.definition.joint_names.index(names[13]) == 12
    assert dna.ml.joint_output_indices.tolist() == [20, 23, 26, 27, 121]
    assert dna.ml.joint_input_indices.tolist() == [34, 35, 36, 37, 38]
    dna = dnarig.read(data, max_lod=2)  # joint 13 is not in LOD 2
    assert dna.ml.joint_output_indices.tolist() == [20, 23, 26, 27]
    assert dna.ml.joint_input_indices.tolist() == [34, 35, 36, 37]


def test_legacy_ml_view_has_one_type_per_rig_with_networks(corpus) -> None:
    dna = dnarig.read(corpus / "tiny.dna")
    assert not dna.ml.type_data
    (view,) = derived.ml_type_data(dna.ml)
    assert [op.operation_type for ops in view.operations for op in ops] == [1, 3, 2]
    assert derived.ml_type_data(None) == []
