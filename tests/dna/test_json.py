"""JSON DNA: lossless round trips, the reference writer's structure, reading its output, errors.

The golden corpus is found through ``DNARIG_CONFORMANCE`` (default: the copy in ``tests/data/conformance``).
"""

from __future__ import annotations

import base64
import copy
import dataclasses
import gzip
import json
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

import dnarig
from support.reference_view import corpus_dir
from dnarig.dna.binary import SELECTIONS, read_binary, write_binary
from dnarig.dna.codecs import Ragged
from dnarig.errors import DNAFormatError, DNASignatureError, DNAVersionError, DNAWarning
from dnarig.dna.jsonio import format_floats, read_json, write_json
from dnarig.dna.model import FileVersion, LayerEntry

CORPUS = corpus_dir()

DNA_FILES = sorted(CORPUS.glob("*.dna")) + sorted(CORPUS.glob("fixtures/*.dna"))
RIGS = ("tiny", "small", "medium", "metahuman_scale_behavior", "ml_ext")
SMALL_RIGS = ("tiny", "small", "ml_ext")


def _id(p: Path) -> str:
    return str(p.relative_to(CORPUS))


def _manifest() -> dict:
    return json.loads((CORPUS / "manifest.json").read_text())


def _reference_json(rig: str) -> bytes:
    for name in (f"{rig}.json", f"{rig}.json.gz"):
        p = CORPUS / name
        if p.is_file():
            return gzip.decompress(p.read_bytes()) if name.endswith(".gz") else p.read_bytes()
    pytest.skip(f"no reference JSON for {rig}")


def _load(text: bytes):
    """Our JSON must be valid JSON (raw bytes of invalid UTF-8 names come back as such)."""
    return json.loads(text.decode("utf-8", "surrogateescape"))


def _dumps(doc) -> bytes:
    return json.dumps(doc, ensure_ascii=False, indent=1).encode("utf-8", "surrogateescape")


def _index_table(binary: bytes) -> list:
    (n,) = struct.unpack_from(">I", binary, 7)
    return [list(struct.unpack_from(">4I", binary, 11 + 16 * i)) for i in range(n)]


def _shape(v):
    """Member names (in order), array lengths and strings; numbers only as 'n'."""
    if isinstance(v, dict):
        return ("{", [(k, _shape(x)) for k, x in v.items()])
    if isinstance(v, list):
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            return ("n", len(v))
        return ("[", [_shape(x) for x in v])
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return "n"
    return v


def _compare(a, b, path: str, rel: list) -> None:
    """Walk two models: everything exact except floats, whose relative deviations are collected."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), path
        for f in dataclasses.fields(a):
            _compare(getattr(a, f.name), getattr(b, f.name), f"{path}/{f.name}", rel)
    elif isinstance(a, Ragged):
        _compare(a.values, b.values, path + "/values", rel)
        _compare(a.offsets, b.offsets, path + "/offsets", rel)
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{path}/{i}", rel)
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, path
        if a.dtype.kind == "f":
            x, y = a.astype(np.float64), b.astype(np.float64)
            nz = x != 0
            assert np.array_equal(x[~nz], y[~nz]), path
            if nz.any():
                rel.append(float(np.max(np.abs(x[nz] - y[nz]) / np.abs(x[nz]))))
        else:
            assert np.array_equal(a, b), path
    elif isinstance(a, float):
        assert isinstance(b, float), path
        if a == 0:
            assert b == 0, path
        else:
            rel.append(abs(a - b) / abs(a))
    else:
        assert type(a) is type(b) and a == b, (path, a, b)


def _quiet_write_binary(dna, version):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DNAWarning)
        return write_binary(dna, version)


def _quiet_write_json(dna, version, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DNAWarning)
        return write_json(dna, version, **kw)


# --------------------------------------------------------------------------------------------
# Float text


def test_float_text_is_shortest_exact_decimal():
    rng = np.random.default_rng(7)
    special = np.array([0.1, 1.0, 0.0, 16777216.0, 1e-5, 3.4028235e38, 1.4e-45, 1e-40, 0.5, 1234567.5,
                        100.0, 1e10, 123456789.0, 2.5e-7, -1.5, 45.0, 0.001], np.float32)
    values = np.concatenate([
        special,
        rng.standard_normal(3000).astype(np.float32),
        (rng.random(3000) * 10.0 ** rng.integers(-45, 39, 3000)).astype(np.float32),
        rng.integers(0, 2 ** 32, 3000, dtype=np.uint64).astype(np.uint32).view(np.float32),
    ])
    values = values[np.isfinite(values)]
    texts = format_floats(values)
    assert texts[:9] == ["0.1", "1", "0", "16777216", "1e-05", "3.4028235e+38", "1.4013e-45", "9.99995e-41",
                         "0.5"]
    for x, text in zip(values.astype(np.float64).tolist(), texts):
        bits = np.float32(x).view(np.uint32)
        assert np.float32(float(text)).view(np.uint32) == bits, (x, text)
        if x == 0:
            continue
        with np.errstate(over="ignore"):
            shortest = next(p for p in range(6, 10) if np.float32(float("%.*g" % (p, x))).view(np.uint32) == bits)
        assert text == "%.*g" % (shortest, x), (x, text)


def test_float_text_special_values():
    a = np.array([-0.0, np.inf, -np.inf, np.nan, 0.0], np.float32)
    assert format_floats(a) == ["-0.0", '"Infinity"', '"-Infinity"', '"NaN"', "0"]
    assert format_floats(np.array([0.1, 1234567.0, -0.0], np.float32), digits=6) == ["0.1", "1.23457e+06", "-0"]


# --------------------------------------------------------------------------------------------
# Every corpus file: binary -> JSON -> binary


@pytest.mark.parametrize("path", DNA_FILES, ids=_id)
def test_binary_json_binary_is_identical(path):
    raw = path.read_bytes()
    dna = read_binary(raw)
    text = write_json(dna, dna.version)
    doc = _load(text)
    back = read_json(text)
    assert back.version == dna.version
    assert write_binary(back, back.version) == raw
    assert [e.key for e in back.layers] == [e.key for e in dna.layers]
    assert [e.blob for e in back.layers] == [e.blob for e in dna.layers]

    keys = list(doc)
    assert keys[:2] == ["signature", "version"]
    assert doc["signature"] == {"data": {"value": ["D", "N", "A"]}}
    assert doc["version"] == {"generation": 2, "version": dna.version.version}
    if dna.version.layout == 1:
        assert keys[2:] == ["sections", "descriptor", "definition", "behavior", "geometry", "footer"]
        assert list(doc["sections"].values()) == list(struct.unpack_from(">8I", raw, 7))
        assert list(doc["behavior"]) == ["controls", "joints", "blendShapeChannels", "animatedMaps"]
    else:
        entries = doc["index"]["entries"]
        assert [[e["id"], e["version"], e["offset"], e["size"]] for e in entries] == _index_table(raw)
        assert keys[2:] == ["index"] + [LayerEntry(e["id"], e["version"]).key for e in entries]


@pytest.mark.parametrize("path", [p for p in DNA_FILES if p.stat().st_size < 1_000_000], ids=_id)
def test_json_through_the_io_functions(path, tmp_path):
    raw = path.read_bytes()
    dna = dnarig.read(path)
    out = tmp_path / "rig.json"
    dnarig.write(dna, out)
    text = out.read_bytes()
    assert text[:1] == b"{"
    assert text == dnarig.to_bytes(dna, format="json")
    assert write_binary(dnarig.read(out)) == raw
    assert write_binary(dnarig.read(text)) == raw


def test_dropped_layers_warn_like_the_binary_writer():
    dna = read_binary((CORPUS / "tiny.dna").read_bytes())
    with pytest.warns(DNAWarning) as caught:
        text = write_json(dna, "2.2")
    assert sorted(str(w.message).split("'")[1] for w in caught) == ["jbmd", "mlbh", "rbfb", "rbfe", "twsw"]
    assert [e.key for e in read_json(text).layers] == ["desc1.1", "defn1.1", "bhvr1.1", "geom1.1"]
    with pytest.raises(DNAVersionError):
        write_json(dna, "3.0")
    with pytest.raises(ValueError):
        write_json(dna, "2.8", digits=0)


def test_written_numbers_are_the_binary_ones():
    m = _manifest()
    tiny = read_binary((CORPUS / "tiny.dna").read_bytes())
    doc = _load(write_json(tiny, tiny.version))
    layers = m["rigs"]["tiny"]["files"]["dna"]["header"]["layers"]
    assert [(e["offset"], e["size"]) for e in doc["index"]["entries"]] == [(l["offset"], l["size"]) for l in layers]
    assert doc["index"]["entries"][0] == {"id": 1684370275, "version": 65537, "offset": 187, "size": 196}
    assert [mesh["size"] for mesh in doc["geom1.1"]["meshes"]] == [540, 374]
    assert doc["rbfb1.0"]["solvers"][0]["size"] == 109
    assert doc["mlbh1.0"]["neuralNetworks"][0]["size"] == 144
    assert doc["dsce1.0"]["rotationSign"] == {"x": 1, "y": 1, "z": 1}

    v21 = next(v for v in m["rigs"]["tiny"]["files"]["versions"] if v["version"] == "2.1")
    dna21 = read_binary((CORPUS / v21["file"]).read_bytes())
    doc21 = _load(write_json(dna21, dna21.version))
    assert list(doc21["sections"].values()) == v21["header"]["sections"] == [39, 235, 1351, 1351, 1565, 1969,
                                                                            2003, 2097]
    # a 2.1 mesh starts with its absolute end offset; the last one ends where the footer starts
    raw21 = (CORPUS / v21["file"]).read_bytes()
    assert doc21["geometry"]["meshes"][-1]["offset"] == len(raw21) - 3
    assert list(doc21["geometry"]["meshes"][0])[:2] == ["offset", "positions"]


@pytest.mark.parametrize("rig", SMALL_RIGS)
@pytest.mark.parametrize("minor", range(1, 9))
def test_writing_older_versions_matches_the_corpus(rig, minor):
    """JSON at 2.N of the 2.8 rig reads back as the reference's own 2.N file."""
    dna = read_binary((CORPUS / f"{rig}.dna").read_bytes())
    text = _quiet_write_json(dna, FileVersion(2, minor))
    back = read_json(text)
    assert back.version == FileVersion(2, minor)
    assert write_binary(back, back.version) == (CORPUS / f"{rig}.v2{minor}.dna").read_bytes()


# --------------------------------------------------------------------------------------------
# The reference's JSON


@pytest.mark.parametrize("rig", RIGS)
def test_member_structure_matches_the_reference(rig):
    reference = _reference_json(rig)
    dna = read_binary((CORPUS / f"{rig}.dna").read_bytes())
    ours = write_json(dna, dna.version)
    assert _shape(_load(ours)) == _shape(json.loads(reference))


@pytest.mark.parametrize("rig", RIGS)
def test_reference_layout_reproduced_with_six_digits(rig):
    """With the reference's lossy %g floats the text is the reference's, byte for byte."""
    dna = read_binary((CORPUS / f"{rig}.dna").read_bytes())
    assert write_json(dna, dna.version, digits=6) == _reference_json(rig)


@pytest.mark.parametrize("rig", RIGS)
def test_reading_the_reference_json(rig):
    record = _manifest()["rigs"][rig]["files"]["oracle_json"]
    from_json = read_json(_reference_json(rig), path=record["file"])
    from_binary = read_binary((CORPUS / f"{rig}.dna").read_bytes())
    rel: list = []
    _compare(from_binary, from_json, "", rel)  # ints, strings, index, shapes: exact
    assert record["read_back_non_float_differences"] == []
    assert max(rel) <= 5e-6
    assert max(rel) == pytest.approx(record["read_back_max_relative_float_deviation"], rel=1e-9)
    # re-encoded, only float bytes can differ: same length and same index
    again = write_binary(from_json, from_json.version)
    original = write_binary(from_binary, from_binary.version)
    assert len(again) == len(original) and _index_table(again) == _index_table(original)


def test_reference_quirks_on_input():
    """Bare nan/inf tokens and the unlabelled 2.1 footer (both invalid JSON) are read."""
    text = _reference_json("tiny").decode()
    doctored = text.replace('"radius": 45,', '"radius": nan,').replace('"weightThreshold": 0.001,',
                                                                      '"weightThreshold": -inf,')
    dna = read_json(doctored.encode())
    assert np.isnan(dna.rbf.solvers[0].radius) and dna.rbf.solvers[0].weight_threshold == -np.inf

    dna21 = read_binary((CORPUS / "tiny.v21.dna").read_bytes())
    ours = write_json(dna21, dna21.version).decode("utf-8", "surrogateescape")
    assert ours.count(',\n  "footer": {') == 1
    quirky = ours.replace(',\n  "footer": {', "\n  {")
    with pytest.raises(json.JSONDecodeError):
        json.loads(quirky)
    back = read_json(quirky.encode("utf-8", "surrogateescape"))
    assert write_binary(back, back.version) == (CORPUS / "tiny.v21.dna").read_bytes()
    # the same footer after the closing brace
    i = ours.index(',\n  "footer": {')
    footer = ours[i + len(',\n  "footer": '):-2]
    trailing = ours[:i] + "\n}\n" + footer
    back = read_json(trailing.encode("utf-8", "surrogateescape"))
    assert write_binary(back, back.version) == (CORPUS / "tiny.v21.dna").read_bytes()


# --------------------------------------------------------------------------------------------
# Strings, special floats, unknown and repeated layers


def test_strings_round_trip():
    dna = read_binary((CORPUS / "tiny.dna").read_bytes())
    names = ['quo"te', "back\\slash", "tab\tnew\nline", "café – über ✓ 😀", "raw\udcff\udcfebytes", "\x01ctl", ""]
    dna.descriptor.name = names[0]
    dna.descriptor.metadata = [(n, names[-1 - i]) for i, n in enumerate(names)]
    dna.definition.joint_names[:len(names)] = names
    expected = write_binary(dna, dna.version)
    text = write_json(dna, dna.version)
    assert b"raw\xff\xfebytes" in text  # invalid UTF-8 kept as the very bytes
    doc = _load(text)
    assert doc["desc1.1"]["name"] == 'quo"te'
    assert doc["defn1.1"]["jointNames"][:len(names)] == names
    assert '"quo\\"te"' in text.decode("utf-8", "surrogateescape")
    back = read_json(text)
    assert back.descriptor.metadata == dna.descriptor.metadata
    assert write_binary(back, back.version) == expected


def test_non_finite_and_negative_zero_floats_round_trip():
    dna = read_binary((CORPUS / "tiny.dna").read_bytes())
    values = dna.behavior.joint_groups[0].values
    values[:4] = [np.nan, np.inf, -np.inf, -0.0]
    dna.rbf.solvers[0].radius = float("inf")
    expected = write_binary(dna, dna.version)
    text = write_json(dna, dna.version)
    def bare_token(name):
        raise AssertionError(f"bare {name} in the JSON")

    doc = json.loads(text, parse_constant=bare_token)  # strict JSON: no bare NaN/Infinity tokens
    assert doc["bhvr1.1"]["joints"]["jointGroups"][0]["values"][:4] == ["NaN", "Infinity", "-Infinity", -0.0]
    assert write_binary(read_json(text), dna.version) == expected


def test_unknown_layers_preserved_or_ignored():
    raw = (CORPUS / "fixtures" / "fx_v22.dna").read_bytes()
    dna = read_binary(raw)
    unknown = [e for e in dna.layers if e.blob is not None]
    assert [(e.key, len(e.blob)) for e in unknown] == [("unk11.3", 16), ("unk21.2", 32)]
    text = write_json(dna, dna.version)
    doc = _load(text)
    for e in unknown:
        assert base64.b64decode(doc[e.key]) == e.blob
    kept = read_json(text)
    assert [(e.key, e.blob) for e in kept.layers] == [(e.key, e.blob) for e in dna.layers]
    ignored = read_json(text, unknown_layers="ignore")
    assert [e.key for e in ignored.layers] == ["desc1.1", "defn1.1", "bhvr1.1", "geom1.1"]
    assert write_binary(ignored) == write_binary(read_binary(raw, unknown_layers="ignore"))
    with pytest.raises(ValueError):
        read_json(text, unknown_layers="drop")


def test_repeated_layer_keys_round_trip():
    dna = read_binary((CORPUS / "tiny.dna").read_bytes())
    ident = int.from_bytes(b"zzzz", "big")
    dna.layers += [LayerEntry(ident, 0x00030002, b"first"), LayerEntry(ident, 0x00030002, b"second!")]
    expected = write_binary(dna, dna.version)
    text = write_json(dna, dna.version)
    assert text.count(b'"zzzz3.2": ') == 2
    back = read_json(text)
    assert [e.blob for e in back.layers[-2:]] == [b"first", b"second!"]
    assert write_binary(back, back.version) == expected


# --------------------------------------------------------------------------------------------
# Loading options and versions


@pytest.mark.parametrize("selection", sorted(SELECTIONS))
@pytest.mark.parametrize("name", ("tiny.dna", "ml_ext.dna", "small.v21.dna", "small.v24.dna", "fixtures/fx_v22.dna"))
def test_layer_selection_matches_the_binary_reader(name, selection):
    raw = (CORPUS / name).read_bytes()
    from_binary = read_binary(raw, layers=selection)
    dna = read_binary(raw)
    from_json = read_json(write_json(dna, dna.version), layers=selection)
    for attr in dnarig.dna.model.LAYER_ATTRIBUTES:
        assert (getattr(from_json, attr) is None) == (getattr(from_binary, attr) is None), attr
    rel: list = []
    _compare(from_binary, from_json, "", rel)
    assert max(rel, default=0.0) == 0.0


def test_face_winding_order_only_from_2_8():
    dna = read_binary((CORPUS / "tiny.dna").read_bytes())
    dna.descriptor.face_winding_order = 1
    doc27 = _load(_quiet_write_json(dna, "2.7"))
    doc28 = _load(write_json(dna, "2.8"))
    assert list(doc27["dsce1.0"]) == ["rotationSequence", "rotationSign"]
    assert doc28["dsce1.0"]["faceWindingOrder"] == {"value": 1}
    assert read_json(_dumps(doc28)).descriptor.face_winding_order == 1
    # a 2.7 document never reads the member, even when one is there
    doc27["dsce1.0"]["faceWindingOrder"] = {"value": 1}
    assert read_json(_dumps(doc27)).descriptor.face_winding_order == 0


def test_pose_controls_synthesised_for_2_4():
    content = json.loads((CORPUS / "tiny.v24.content.json").read_text())["rbfBehavior"]
    dna = read_json(write_json(read_binary((CORPUS / "tiny.v24.dna").read_bytes()), "2.4"))
    rbf = dna.rbf
    assert [pc.output_control_indices.tolist() for pc in rbf.pose_controls] == \
        content["getRBFPoseOutputControlIndices"] == [[18], [19], [20]]
    assert [pc.output_control_weights.tolist() for pc in rbf.pose_controls] == content["getRBFPoseOutputControlWeights"]
    assert rbf.pose_control_names == content["getRBFPoseControlName"]
    assert read_json(write_json(dna, "2.4"), layers="descriptor").rbf is None


# --------------------------------------------------------------------------------------------
# Errors


@pytest.fixture(scope="module")
def tiny_doc() -> dict:
    return _load(write_json(read_binary((CORPUS / "tiny.dna").read_bytes()), "2.8"))


def _error(doc_or_text, **kw) -> DNAFormatError:
    data = doc_or_text if isinstance(doc_or_text, bytes) else _dumps(doc_or_text)
    with pytest.raises(DNAFormatError) as info:
        read_json(data, **kw)
    return info.value


def test_truncated_document_names_the_open_member(tiny_doc):
    text = write_json(read_binary((CORPUS / "tiny.dna").read_bytes()), "2.8")
    cut = text.index(b'"jointNames": [') + 40  # inside the second name
    err = _error(text[:cut], path="rig.json")
    assert err.path == "rig.json" and err.offset == text.index(b'"FACIAL_C_eyelidUpper4')
    assert err.field == "/defn1.1/jointNames/1"
    cut = text.index(b'"neutralJointRotations"')
    assert _error(text[:cut]).field == "/defn1.1"
    for n in (0, 1, 10, len(text) // 2, len(text) - 1):
        assert isinstance(_error(text[:n]), DNAFormatError)


def test_missing_member_is_named(tiny_doc):
    doc = copy.deepcopy(tiny_doc)
    del doc["desc1.1"]["lodCount"]
    assert _error(doc).field == "/desc1.1/lodCount"
    doc = copy.deepcopy(tiny_doc)
    del doc["bhvr1.1"]
    assert _error(doc).field == "/bhvr1.1"
    doc = copy.deepcopy(tiny_doc)
    del doc["geom1.1"]["meshes"][1]["layouts"]["normals"]
    assert _error(doc).field == "/geom1.1/meshes/1/layouts/normals"
    doc = copy.deepcopy(tiny_doc)
    del doc["index"]
    assert _error(doc).field == "/index"


@pytest.mark.parametrize("where, value, field", [
    (("desc1.1", "lodCount"), "three", "/desc1.1/lodCount"),
    (("desc1.1", "lodCount"), 1.5, "/desc1.1/lodCount"),
    (("desc1.1", "lodCount"), 70000, "/desc1.1/lodCount"),
    (("desc1.1", "name"), 7, "/desc1.1/name"),
    (("desc1.1", "metadata", 0), ["only one"], "/desc1.1/metadata/0"),
    (("defn1.1", "jointNames", 2), None, "/defn1.1/jointNames/2"),
    (("defn1.1", "jointHierarchy", 1), -1, "/defn1.1/jointHierarchy/1"),
    (("defn1.1", "neutralJointTranslations", "ys"), [1, 2], "/defn1.1/neutralJointTranslations"),
    (("geom1.1", "meshes", 0, "positions", "xs", 3), "x", "/geom1.1/meshes/0/positions/xs/3"),
    (("geom1.1", "meshes", 0, "skinWeights", 1, "jointIndices"), {}, "/geom1.1/meshes/0/skinWeights/1/jointIndices"),
    (("bhvr1.1", "joints", "jointGroups"), {}, "/bhvr1.1/joints/jointGroups"),
    (("bhvr1.1", "joints", "jointGroups", 0, "values"), [[1.0]], "/bhvr1.1/joints/jointGroups/0/values/0"),
    (("twsw1.0", "twists", 0, "twistAxis"), True, "/twsw1.0/twists/0/twistAxis"),
    (("dsce1.0", "rotationSign", "y"), "-1", "/dsce1.0/rotationSign/y"),
    (("jbmd1.0", "jointRepresentations", 0), 0, "/jbmd1.0/jointRepresentations/0"),
    (("index", "entries", 1, "id"), "defn", "/index/entries/1/id"),
    (("version",), [2, 8], "/version"),
])
def test_wrong_type_is_named(tiny_doc, where, value, field):
    doc = copy.deepcopy(tiny_doc)
    node = doc
    for k in where[:-1]:
        node = node[k]
    node[where[-1]] = value
    err = _error(doc)
    assert type(err) is DNAFormatError
    assert err.field == field, err


def test_signature_version_and_top_level(tiny_doc):
    doc = copy.deepcopy(tiny_doc)
    doc["signature"]["data"]["value"] = ["A", "N", "D"]
    assert isinstance(_error(doc), DNASignatureError)
    doc = copy.deepcopy(tiny_doc)
    del doc["signature"]
    assert isinstance(_error(doc), DNASignatureError)
    doc = copy.deepcopy(tiny_doc)
    doc["version"]["generation"] = 3
    err = _error(doc, path="x.json")
    assert isinstance(err, DNAVersionError) and err.path == "x.json"
    assert _error(b"[1, 2]").field == "/"
    assert _error(b"").offset == 0
    assert _error(b"{}").field == "/signature"
    unknown = copy.deepcopy(tiny_doc)
    unknown["index"]["entries"].append({"id": int.from_bytes(b"zzzz", "big"), "version": 1, "offset": 0, "size": 3})
    unknown["zzzz0.1"] = "not base64!"
    assert _error(unknown).field == "/zzzz0.1"
    assert len(read_json(_dumps(unknown), unknown_layers="ignore").layers) == 11


def test_error_names_the_file_through_read(tmp_path, tiny_doc):
    doc = copy.deepcopy(tiny_doc)
    doc["desc1.1"]["lodCount"] = "three"
    p = tmp_path / "broken.json"
    p.write_bytes(_dumps(doc))
    with pytest.raises(DNAFormatError) as info:
        dnarig.read(p)
    assert info.value.path == str(p) and info.value.field == "/desc1.1/lodCount"


def _paths(v, path=()):
    if isinstance(v, dict):
        for k, x in v.items():
            yield path + (k,)
            yield from _paths(x, path + (k,))
    elif isinstance(v, list) and v:
        if all(isinstance(x, (int, float)) for x in v):
            yield path + (0,)
        else:
            for i, x in enumerate(v):
                yield path + (i,)
                yield from _paths(x, path + (i,))


def test_only_format_errors_escape(tiny_doc):
    """Any member removed or given a value of the wrong kind: a DNA or a DNAFormatError."""
    base = json.dumps(tiny_doc)
    replacements = (None, "x", -1, {}, [], 1.5, [None], {"a": 1}, True, 1e300)
    failures = 0
    for n, where in enumerate(list(_paths(tiny_doc))):
        for change in ("delete", replacements[n % len(replacements)]):
            doc = json.loads(base)
            node = doc
            for k in where[:-1]:
                node = node[k]
            if change == "delete":
                if not isinstance(node, dict):
                    continue
                del node[where[-1]]
            else:
                node[where[-1]] = change
            try:
                read_json(_dumps(doc))
            except DNAFormatError:
                failures += 1
    assert failures > 500
