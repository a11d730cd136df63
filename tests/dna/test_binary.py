"""Binary container: byte-exact round trips, version conversion, selective loading.

Every expectation here is a file or figure produced by the reference implementation
(copied into ``tests/data/conformance``) or printed in the specification.
"""

from __future__ import annotations

import hashlib
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import dnarig
from support.reference_view import corpus_dir
from dnarig.rigs.examples import two_joint_rig

CORPUS = corpus_dir()
MANIFEST = json.loads((CORPUS / "manifest.json").read_text())
ALL_DNA = sorted(p.relative_to(CORPUS).as_posix() for p in CORPUS.rglob("*.dna"))
SPEC_README = CORPUS.parent / "spec" / "README.md"


def spec_example_bytes() -> bytes:
    """The 881-byte hex test vector printed in the specification's README."""
    text = SPEC_README.read_text()
    block = text[text.index("### The file (DNA 2.8"):]
    block = block[block.index("```") + 3:]
    return bytes.fromhex("".join(block[:block.index("```")].split()))


@pytest.mark.parametrize("name", ALL_DNA)
def test_read_write_identical_bytes(name: str) -> None:
    data = (CORPUS / name).read_bytes()
    dna = dnarig.read(CORPUS / name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # writing at the file's own version drops nothing
        assert dnarig.to_bytes(dna) == data


def test_corpus_covers_every_version() -> None:
    versions = {dnarig.read(CORPUS / n, layers="descriptor").version for n in ALL_DNA}
    assert {str(v) for v in versions} == {f"2.{i}" for i in range(1, 9)}


VERSIONED = [(rig, v["file"], v["version"]) for rig, r in MANIFEST["rigs"].items()
             for v in r["files"].get("versions", [])]


@pytest.mark.parametrize("rig,file,version", VERSIONED)
def test_convert_matches_reference_writer(rig: str, file: str, version: str) -> None:
    """The 2.8 file written at 2.N gives the bytes the reference writer produced for 2.N."""
    dna = dnarig.read(CORPUS / f"{rig}.dna")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = dnarig.to_bytes(dna, version=version)
    assert out == (CORPUS / file).read_bytes()
    dropped = {re.search(r"'(\w{4})'", str(w.message)).group(1) for w in caught
               if issubclass(w.category, dnarig.DNAWarning)}
    since = {"mlbh": 3, "rbfb": 4, "jbmd": 4, "twsw": 4, "rbfe": 5, "mlbe": 6, "dsce": 7}
    unsupported = {t for t, v in since.items() if v > int(version[2])}
    dims = MANIFEST["rigs"][rig]["dimensions"]
    holding = {"mlbh": dims["neural_networks"] > 0, "rbfb": dims["rbf_solvers"] > 0,
               "rbfe": dims["rbf_pose_controls"] > 0, "twsw": dims["twists"] + dims["swings"] > 0,
               "jbmd": dims["quaternion_representation_joints"] > 0, "mlbe": dims["ml_ext_layer"]}
    # every layer with data that the target cannot hold is announced, and nothing else
    # (2.7 keeps dsce but not its face winding byte)
    allowed = unsupported | ({"dsce"} if version == "2.7" else set())
    assert {t for t, held in holding.items() if held} & unsupported <= dropped <= allowed


@pytest.mark.parametrize("rig,file,version", VERSIONED)
def test_header_matches_manifest(rig: str, file: str, version: str) -> None:
    dna = dnarig.read(CORPUS / file)
    assert str(dna.version) == version
    entry = next(v for v in MANIFEST["rigs"][rig]["files"]["versions"] if v["file"] == file)
    if version == "2.1":
        assert dna.layers == []
    else:
        assert [e.tag for e in dna.layers] == [x["id"] for x in entry["header"]["layers"]]
        assert [f"{e.layer_version >> 16}.{e.layer_version & 0xFFFF}" for e in dna.layers] == \
            [x["version"] for x in entry["header"]["layers"]]


def test_spec_worked_example_built_in_code() -> None:
    data = dnarig.to_bytes(two_joint_rig())
    assert len(data) == 881
    assert hashlib.sha256(data).hexdigest() == "0d67fe831c41e5248c4d189895c088aa596345c66359eaa51567ced0eacbb7eb"
    assert data == spec_example_bytes()


def test_spec_worked_example_decodes() -> None:
    dna = dnarig.read(spec_example_bytes())
    assert dna.descriptor.name == "tiny" and dna.descriptor.age == 30 and dna.descriptor.metadata == [("k", "v")]
    assert dna.definition.joint_names == ["root", "jaw"]
    np.testing.assert_array_equal(dna.definition.neutral_joint_translations[1], [0, 10, 2])
    np.testing.assert_array_equal(dna.behavior.psd_values, np.float32([4, 3, 0.5, 2]))
    group = dna.behavior.joint_groups[0]
    np.testing.assert_array_equal(group.output_indices, [12, 10, 14])
    np.testing.assert_array_equal(group.matrix, np.float32([[20, 0, 10], [-1, 0.5, 0], [0, -6, 0]]))
    assert group.values.dtype == np.float32 and group.output_indices.dtype == np.uint16
    assert [(e.tag, e.layer_version) for e in dna.layers][:4] == [
        ("desc", 0x10001), ("defn", 0x10001), ("bhvr", 0x10001), ("geom", 0x10001)]


def test_v21_layout_matches_spec_example() -> None:
    """Spec 3.2: fixture RawV21 has these section offsets, 3 meshes, the first ending at 2616."""
    dna = dnarig.read(CORPUS / "fixtures" / "fx_v21.dna")
    assert dna.version == dnarig.FileVersion(2, 1)
    data = (CORPUS / "fixtures" / "fx_v21.dna").read_bytes()
    assert list(np.frombuffer(data, ">u4", 8, 7)) == [39, 126, 920, 920, 1450, 1894, 1938, 2270]
    assert len(dna.geometry.meshes) == 3 and data.endswith(b"AND")
    assert int.from_bytes(data[2270 + 4:2270 + 8], "big") == 2616


LAYER_ATTRS = {
    "descriptor": {"descriptor"},
    "definition": {"descriptor", "definition"},
    "behavior": {"descriptor", "definition", "behavior"},
    "geometry": {"descriptor", "definition", "geometry"},
    "geometry_without_blend_shapes": {"descriptor", "definition", "geometry"},
    "ml": {"descriptor", "definition", "ml"},
    "rbf": {"descriptor", "definition", "behavior", "rbf"},
    "twist_swing": {"descriptor", "definition", "twist_swing"},
    "joint_behavior_metadata": {"descriptor", "definition", "joint_behavior_metadata"},
}


@pytest.mark.parametrize("layers", sorted(LAYER_ATTRS))
def test_layer_selection_loads_dependencies_only(layers: str) -> None:
    dna = dnarig.read(CORPUS / "tiny.dna", layers=layers)
    loaded = {a for a in ("descriptor", "definition", "behavior", "geometry", "ml", "rbf", "twist_swing",
                          "joint_behavior_metadata") if getattr(dna, a) is not None}
    assert loaded == LAYER_ATTRS[layers]
    if layers == "geometry_without_blend_shapes":
        assert all(m.blend_shape_targets == [] for m in dna.geometry.meshes)
        assert sum(len(m.skin_weights) for m in dna.geometry.meshes) == 9
    if layers == "geometry":
        assert sum(len(m.blend_shape_targets) for m in dna.geometry.meshes) == 5


def test_unselected_layers_are_skipped_not_parsed() -> None:
    """Garbage in the geometry layer does not matter when only behavior is read."""
    data = bytearray((CORPUS / "tiny.dna").read_bytes())
    geom = next(x for x in MANIFEST["rigs"]["tiny"]["files"]["dna"]["header"]["layers"] if x["id"] == "geom")
    data[geom["offset"]:geom["offset"] + geom["size"]] = b"\xff" * geom["size"]
    with pytest.raises(dnarig.DNAFormatError, match="geom|offset"):
        dnarig.read(bytes(data))
    dna = dnarig.read(bytes(data), layers="behavior")
    clean = dnarig.read(CORPUS / "tiny.dna", layers="behavior")
    assert dna.geometry is None
    for a, b in zip(dna.behavior.joint_groups, clean.behavior.joint_groups):
        np.testing.assert_array_equal(a.values, b.values)


def test_layer_list_selection_is_union() -> None:
    dna = dnarig.read(CORPUS / "tiny.dna", layers=["behavior", "twist_swing"])
    assert dna.behavior is not None and dna.twist_swing is not None and dna.geometry is None
    with pytest.raises(ValueError, match="unknown layer selection"):
        dnarig.read(CORPUS / "tiny.dna", layers="behaviour")


def test_v24_synthesises_pose_controls() -> None:
    """A 2.4 file has no rbfe: one pose control per pose at R + P + M + pose (spec 8.1)."""
    dna = dnarig.read(CORPUS / "tiny.v24.dna")
    content = json.loads((CORPUS / "tiny.v24.content.json").read_text())["rbfBehavior"]
    assert dna.rbf.pose_control_names == content["getRBFPoseControlName"]
    assert [c.output_control_indices.tolist() for c in dna.rbf.pose_controls] == content["getRBFPoseOutputControlIndices"]
    assert [c.output_control_weights.tolist() for c in dna.rbf.pose_controls] == content["getRBFPoseOutputControlWeights"]


def test_unknown_layers_preserved_or_ignored() -> None:
    """A layer this library does not know survives a read/write (Preserve) or is dropped (Ignore)."""
    base = dnarig.read(CORPUS / "tiny.dna")
    blob = bytes(range(7)) * 3
    base.layers.insert(2, dnarig.LayerEntry(int.from_bytes(b"zzzz", "big"), 0x00030002, blob))
    data = dnarig.to_bytes(base)
    again = dnarig.read(data)
    assert [e.tag for e in again.layers][2] == "zzzz" and again.layers[2].blob == blob
    assert dnarig.to_bytes(again) == data
    ignored = dnarig.read(data, unknown_layers="ignore")
    assert "zzzz" not in [e.tag for e in ignored.layers]
    assert dnarig.to_bytes(ignored) == (CORPUS / "tiny.dna").read_bytes()


def test_newer_minor_version_parsed_with_latest_layout() -> None:
    data = bytearray((CORPUS / "tiny.dna").read_bytes())
    data[5:7] = (9).to_bytes(2, "big")
    dna = dnarig.read(bytes(data))
    assert str(dna.version) == "2.9" and dna.descriptor.face_winding_order == 0
    assert dnarig.to_bytes(dna) == bytes(data)


def test_write_is_atomic_and_picks_format_by_suffix(tmp_path: Path) -> None:
    dna = dnarig.read(CORPUS / "tiny.dna")
    out = tmp_path / "rig.dna"
    dnarig.write(dna, out)
    assert out.read_bytes() == (CORPUS / "tiny.dna").read_bytes()
    with pytest.warns(dnarig.DNAWarning) as caught:
        dnarig.write(dna, out, version="2.3")
    assert {re.search(r"'(\w{4})'", str(w.message)).group(1) for w in caught} == {"rbfb", "rbfe", "jbmd", "twsw"}
    assert dnarig.read(out).version == dnarig.FileVersion(2, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig.dna"]
