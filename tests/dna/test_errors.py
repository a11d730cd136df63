"""Malformed input, failed writes and semantic validation.

The malformed files are the reference's own TestMalformedInput cases (``dna-format.md`` 13),
rebuilt from real corpus bytes, plus truncation at every layer boundary and inside arrays.
Every error must be the documented :class:`dnarig.DNAError` subclass and say where: the
file path, the byte offset and the field.
"""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import pytest

import dnarig
from support.reference_view import corpus_dir
from dnarig import DNAFormatError, DNASignatureError, DNAValidationError, DNAVersionError
from dnarig.dna.binary import read_binary

CORPUS = corpus_dir()
if not (CORPUS / "manifest.json").exists():
    raise RuntimeError(f"conformance corpus not found at {CORPUS} (set DNARIG_CONFORMANCE)")

TINY = (CORPUS / "tiny.dna").read_bytes()
TINY_V21 = (CORPUS / "tiny.v21.dna").read_bytes()


# ------------------------------------------------------------------------------------ byte helpers

def index_table(data: bytes) -> dict[str, tuple[int, int, int]]:
    """Layer tag -> (offset, size, position of its index entry) of a 2.2+ file."""
    (n,) = struct.unpack_from(">I", data, 7)
    table = {}
    for i in range(n):
        at = 11 + 16 * i
        tag = data[at:at + 4].decode("latin-1")
        offset, size = struct.unpack_from(">II", data, at + 8)
        table[tag] = (offset, size, at)
    return table


def descriptor_offsets(data: bytes, start: int) -> dict[str, int]:
    """Byte positions of the descriptor's name, metadata and lodCount fields."""
    (name_len,) = struct.unpack_from(">I", data, start)
    metadata = start + 4 + name_len + 6  # name, archetype, gender, age
    (pairs,) = struct.unpack_from(">I", data, metadata)
    pos = metadata + 4
    for _ in range(2 * pairs):
        (n,) = struct.unpack_from(">I", data, pos)
        pos += 4 + n
    return {"name": start, "metadata": metadata, "lod_count": pos + 4 + 6}  # units, coordinate system


def patched(data: bytes, at: int, fmt: str, value: int) -> bytes:
    out = bytearray(data)
    struct.pack_into(fmt, out, at, value)
    return bytes(out)


def assert_located(err: dnarig.DNAFormatError, path: str, size: int, field: Optional[str] = None,
                   offset: Optional[int] = None) -> None:
    """The error names the file, a byte offset within the data and the field."""
    message = str(err)
    assert path in message
    assert err.offset is not None and 0 <= err.offset <= max(size, 7)
    assert f"offset {err.offset}" in message
    assert err.field and f"field {err.field}" in message
    if field is not None:
        assert err.field == field
    if offset is not None:
        assert err.offset == offset


def read_expecting(tmp_path: Path, data: bytes, kind: type, **where) -> DNAFormatError:
    """Write ``data`` to a file, read it, and check the error's exact type and location."""
    path = tmp_path / "broken.dna"
    path.write_bytes(data)
    with pytest.raises(DNAFormatError) as info:
        dnarig.read(path)
    assert type(info.value) is kind, f"{type(info.value).__name__}: {info.value}"
    assert_located(info.value, str(path), len(data), **where)
    return info.value


# ------------------------------------------------------------------------------------ reference cases

DESC = index_table(TINY)["desc"][0]
DEFN = index_table(TINY)["defn"][0]
FIELDS = descriptor_offsets(TINY, DESC)
V21_FIELDS = descriptor_offsets(TINY_V21, struct.unpack_from(">I", TINY_V21, 7)[0])

MALFORMED = {
    # name: (bytes, exception type, expected field, expected offset)
    "bad_signature": (b"DNB" + TINY[3:], DNASignatureError, "signature", 0),
    "v21_generation_99": (patched(TINY_V21, 3, ">H", 99), DNAFormatError, None, None),
    "generation_99_empty_index": (b"DNA" + struct.pack(">HHI", 99, 1, 0), DNAVersionError, "generation", 3),
    "index_count_ffffffff": (patched(TINY, 7, ">I", 0xFFFFFFFF), DNAFormatError, "index.count", 7),
    "index_offset_deadbeef": (patched(TINY, 11 + 8, ">I", 0xDEADBEEF), DNAFormatError, "index entry desc1.1", 11),
    "single_entry_offset_deadbeef": (b"DNA" + struct.pack(">HHI4sIII", 2, 8, 1, b"desc", 0x10001, 0xDEADBEEF, 0),
                                     DNAFormatError, "index entry desc1.1", 11),
    "name_length_ffffffff": (patched(TINY, FIELDS["name"], ">I", 0xFFFFFFFF), DNAFormatError, "name", FIELDS["name"]),
    "lod_count_256": (patched(TINY, FIELDS["lod_count"], ">H", 256), DNAFormatError, "lod_count",
                      FIELDS["lod_count"]),
    "lod_count_34_v21": (patched(TINY_V21, V21_FIELDS["lod_count"], ">H", 34), DNAFormatError, "lod_count",
                         V21_FIELDS["lod_count"]),
    "metadata_count_3e9": (patched(TINY, FIELDS["metadata"], ">I", 3_200_000_000), DNAFormatError, "metadata",
                           FIELDS["metadata"]),
    "huge_count_definition_start": (patched(TINY, DEFN, ">I", 0xFFFFFFF0), DNAFormatError, "lods", DEFN),
    "empty_stream": (b"", DNASignatureError, "signature", 0),
    "v21_header_only": (TINY_V21[:7], DNAFormatError, "sections", 7),
    # the reference accepts a header-only 2.2+ file as an empty DNA; we reject it
    "v28_header_only": (TINY[:7], DNAFormatError, "index.count", 7),
    "v22_header_only": (b"DNA\x00\x02\x00\x02", DNAFormatError, "index.count", 7),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_reference_malformed_inputs(tmp_path: Path, name: str) -> None:
    data, kind, field, offset = MALFORMED[name]
    read_expecting(tmp_path, data, kind, field=field, offset=offset)


def test_lod_count_limit_is_inclusive() -> None:
    """33 LODs are accepted (the reference's limit), 34 are not."""
    assert dnarig.read(patched(TINY, FIELDS["lod_count"], ">H", 33)).lod_count == 33
    with pytest.raises(DNAFormatError, match="at most 33"):
        dnarig.read(patched(TINY, FIELDS["lod_count"], ">H", 34))


def test_generation_checked_after_parsing() -> None:
    """A parseable file of another generation names the version it found (reference error 201)."""
    with pytest.raises(DNAVersionError, match=r"got 99\.1"):
        dnarig.read(b"DNA" + struct.pack(">HHI", 99, 1, 0))


def test_errors_from_bytes_still_name_offset_and_field() -> None:
    with pytest.raises(DNAFormatError) as info:
        dnarig.read(patched(TINY, 7, ">I", 0xFFFFFFFF))
    assert info.value.path is None and info.value.offset == 7 and info.value.field == "index.count"


# ------------------------------------------------------------------------------------ truncation

def cut_points(start: int, end: int, dense: int = 48) -> list[int]:
    """Every position of a small range, else its ends and ``dense`` positions inside."""
    if end - start <= dense:
        return list(range(start, end))
    inner = np.linspace(start, end - 1, dense).astype(int).tolist()
    return sorted({start, start + 1, end - 2, end - 1, *inner})


TRUNCATED_FILES = ["tiny.dna", "small.v25.dna", "ml_ext.v26.dna", "fixtures/fx_v28.dna", "fixtures/fx_v23.dna"]


@pytest.mark.parametrize("name", TRUNCATED_FILES)
def test_file_truncated_at_layer_boundaries(tmp_path: Path, name: str) -> None:
    """Cutting a 2.2+ file at or inside any layer leaves an index entry past the end."""
    data = (CORPUS / name).read_bytes()
    cuts = set()
    for offset, size, _ in index_table(data).values():
        cuts |= {offset, offset + size // 2, offset + size - 1}
    cuts |= set(range(7, 11 + 16 * len(index_table(data)) + 1, 5))  # inside the index table
    for cut in sorted(c for c in cuts if c < len(data)):
        with pytest.raises(DNAFormatError) as info:
            read_binary(data[:cut], path="cut.dna")
        assert type(info.value) is DNAFormatError
        assert_located(info.value, "cut.dna", cut)
    read_expecting(tmp_path, data[:len(data) // 2], DNAFormatError)


@pytest.mark.parametrize("name", TRUNCATED_FILES)
def test_layer_cut_short_inside_its_arrays(name: str) -> None:
    """A known layer whose index size ends anywhere before its last field fails inside that
    layer, naming the field being read."""
    data = (CORPUS / name).read_bytes()
    fields = set()
    for tag, (offset, size, at) in index_table(data).items():
        for cut in cut_points(0, size):
            broken = patched(data, at + 12, ">I", cut)
            with pytest.raises(DNAFormatError) as info:
                read_binary(broken, path="short.dna")
            err = info.value
            assert type(err) is DNAFormatError
            assert_located(err, "short.dna", len(data))
            assert offset <= err.offset <= offset + cut, (tag, cut, str(err))
            fields.add(err.field)
    assert len(fields) > 10  # failures are attributed to many different fields


@pytest.mark.parametrize("name", ["tiny.v21.dna", "fixtures/fx_v21.dna"])
def test_v21_truncated_at_every_byte(name: str) -> None:
    """2.1 has no sizes: a cut anywhere before the footer fails while parsing an array; only
    the ``AND`` footer may be missing (the reference never checks it)."""
    data = (CORPUS / name).read_bytes()
    assert data.endswith(b"AND")
    fields = set()
    for cut in range(len(data) - 3):
        with pytest.raises(DNAFormatError) as info:
            read_binary(data[:cut], path="v21.dna")
        assert type(info.value) is (DNASignatureError if cut < 3 else DNAFormatError)
        assert_located(info.value, "v21.dna", cut)
        fields.add(info.value.field)
    assert len(fields) > 20  # failures are attributed to many different fields
    for cut in range(len(data) - 3, len(data) + 1):
        assert dnarig.to_bytes(read_binary(data[:cut])) == data


def test_v21_section_offsets_past_the_end() -> None:
    for k in range(8):
        if k == 2:  # the behavior offset is not read (its parts have their own)
            continue
        broken = patched(TINY_V21, 7 + 4 * k, ">I", len(TINY_V21) + 1)
        with pytest.raises(DNAFormatError) as info:
            read_binary(broken, path="v21.dna")
        assert_located(info.value, "v21.dna", len(broken), field=f"sections[{k}]")


def test_sized_record_overrunning_its_layer() -> None:
    """A mesh whose size runs past the geometry layer is reported at the size field."""
    offset, size, _ = index_table(TINY)["geom"]
    mesh = offset + 4
    broken = patched(TINY, mesh, ">I", size)
    with pytest.raises(DNAFormatError, match="record size") as info:
        read_binary(broken, path="mesh.dna")
    assert_located(info.value, "mesh.dna", len(broken), field="meshes", offset=mesh)


# ------------------------------------------------------------------------------------ failed writes

def leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


@pytest.fixture
def tiny_dna() -> dnarig.DNA:
    return dnarig.read(CORPUS / "tiny.dna")


@pytest.mark.parametrize("existing", [False, True])
def test_encoder_failing_midway_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               tiny_dna: dnarig.DNA, existing: bool) -> None:
    dest = tmp_path / "out.dna"
    if existing:
        dest.write_bytes(b"previous content")
    calls = {"n": 0}
    original = dnarig.dna.codecs.NumArray.write

    def failing(self, out, value):  # fail after part of the file has been encoded
        calls["n"] += 1
        if calls["n"] == 20:
            raise RuntimeError("encoder failed")
        return original(self, out, value)

    monkeypatch.setattr(dnarig.dna.codecs.NumArray, "write", failing)
    with pytest.raises(RuntimeError, match="encoder failed"):
        dnarig.write(tiny_dna, dest)
    assert calls["n"] == 20
    assert leftovers(tmp_path) == (["out.dna"] if existing else [])
    if existing:
        assert dest.read_bytes() == b"previous content"


@pytest.mark.parametrize("existing", [False, True])
def test_rename_failing_leaves_no_temp_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            tiny_dna: dnarig.DNA, existing: bool) -> None:
    dest = tmp_path / "out.dna"
    if existing:
        dest.write_bytes(b"previous content")

    def refuse(*args, **kwargs):
        raise OSError("rename refused")

    monkeypatch.setattr(os, "replace", refuse)
    monkeypatch.setattr(os, "rename", refuse)
    with pytest.raises(OSError, match="rename refused"):
        dnarig.write(tiny_dna, dest)
    assert leftovers(tmp_path) == (["out.dna"] if existing else [])
    if existing:
        assert dest.read_bytes() == b"previous content"


_DISK_FULL = textwrap.dedent("""
    import resource, signal, sys
    import dnarig
    dna = dnarig.read(sys.argv[1])
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # get EFBIG instead of being killed
    resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[3]), resource.RLIM_INFINITY))
    try:
        dnarig.write(dna, sys.argv[2])
    except OSError as e:
        print("OSError", e.errno)
    else:
        print("written")
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE semantics are Linux's")
@pytest.mark.parametrize("existing", [False, True])
def test_disk_full_midway_leaves_destination_untouched(tmp_path: Path, existing: bool) -> None:
    """The file system refuses bytes halfway through the data (RLIMIT_FSIZE in a child)."""
    dest = tmp_path / "out.dna"
    if existing:
        dest.write_bytes(TINY)
    source = CORPUS / "medium.dna"
    limit = source.stat().st_size // 2
    result = subprocess.run([sys.executable, "-c", _DISK_FULL, str(source), str(dest), str(limit)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[0] == "OSError", result.stdout
    assert leftovers(tmp_path) == (["out.dna"] if existing else [])
    if existing:
        assert dest.read_bytes() == TINY


def test_successful_write_replaces_destination(tmp_path: Path, tiny_dna: dnarig.DNA) -> None:
    dest = tmp_path / "out.dna"
    dest.write_bytes(b"old")
    dnarig.write(tiny_dna, dest)
    assert dest.read_bytes() == TINY and leftovers(tmp_path) == ["out.dna"]


# ------------------------------------------------------------------------------------ validate()

NATIVE = sorted(p.name for p in CORPUS.glob("*.dna") if not re.search(r"\.v2[1-3]\.dna$", p.name))
DOWNGRADED = sorted(p.name for p in CORPUS.glob("*.v2[1-3].dna"))
FIXTURES = sorted(p.name for p in (CORPUS / "fixtures").glob("fx_v2*.dna"))


@pytest.mark.parametrize("name", NATIVE)
def test_corpus_validates_clean(name: str) -> None:
    dna = dnarig.read(CORPUS / name)
    assert dnarig.validate(dna) == []
    assert dnarig.validate(dna, raise_on_error=True) == []


@pytest.mark.parametrize("layers", ["descriptor", "definition", "behavior", "geometry", "ml", "rbf",
                                    "twist_swing", "joint_behavior_metadata"])
@pytest.mark.parametrize("name", ["tiny.dna", "ml_ext.dna", "small.v24.dna"])
def test_partial_loads_validate_clean(name: str, layers: str) -> None:
    """Bounds that depend on layers not loaded are not checked (not reported as broken)."""
    assert dnarig.validate(dnarig.read(CORPUS / name, layers=layers)) == []


@pytest.mark.parametrize("name", DOWNGRADED)
def test_downgraded_files_only_reference_dropped_controls(name: str) -> None:
    """The reference writes 2.1-2.3 by dropping the ML/RBF layers but not the behavior rows that
    read their controls; those indices, and only those, are out of range."""
    dna = dnarig.read(CORPUS / name)
    full = dnarig.read(CORPUS / (name.split(".")[0] + ".dna"))
    available = dna.raw_control_count + dna.psd_count + dna.ml_control_count
    problems = dnarig.validate(dna)
    assert problems
    for p in problems:
        assert "not a control index" in p, p
        m = re.search(r"\] = (\d+) is not", p)
        if m:
            value = int(m.group(1))
            assert available <= value < available + (full.ml_control_count - dna.ml_control_count) \
                + full.rbf_pose_control_count, p


@pytest.mark.parametrize("name", FIXTURES)
def test_reference_fixtures_known_inconsistencies(name: str) -> None:
    """The reference's hand-written byte fixtures test the layout, not the semantics: PSD rows
    start at raw control 8 (< R = 9), and 2.4+ quaternion RBF solvers have 1 or 2 inputs."""
    problems = dnarig.validate(dnarig.read(CORPUS / "fixtures" / name))
    expected = [f"behavior.psd_rows[{i}] = 8 is not a PSD control" for i in range(3)]
    if int(name[5]) >= 4:
        expected += [f"rbf.solvers[{s}].raw_control_indices has {n} entries; a quaternion distance"
                     for s, n in ((0, 2), (1, 1), (2, 2))]
    assert len(problems) == len(expected)
    for p, e in zip(problems, expected):
        assert p.startswith(e), p


def test_spec_worked_example_validates_clean() -> None:
    from dnarig.rigs.examples import two_joint_rig
    assert dnarig.validate(two_joint_rig()) == []


def test_fresh_dna_validates_clean() -> None:
    assert dnarig.validate(dnarig.DNA()) == []


@pytest.fixture(scope="module")
def base_tiny() -> dnarig.DNA:
    dna = dnarig.read(CORPUS / "tiny.dna")
    assert dnarig.validate(dna) == []
    return dna


@pytest.fixture(scope="module")
def base_ml_ext() -> dnarig.DNA:
    dna = dnarig.read(CORPUS / "ml_ext.dna")
    assert dnarig.validate(dna) == []
    return dna


def _u16(*v: int) -> np.ndarray:
    return np.array(v, np.uint16)


def _drop_last(obj, name: str) -> None:
    setattr(obj, name, getattr(obj, name)[:-1])


def _reorder_group_rows(d: dnarig.DNA) -> None:
    group = d.behavior.joint_groups[1]  # rows of joints 6, 6, 6, 6, 4, 4, 4, 4, 2, ...
    order = [0, 1, 2, 4, 3] + list(range(5, len(group.output_indices)))
    group.output_indices = group.output_indices[order]


def _ancestor_case(d: dnarig.DNA) -> None:
    # joint 6's parent is joint 4: LOD 1 without joint 4 (and so without its rows)
    d.definition.lod_joint_mapping.indices[1] = _u16(0, 1, 6, 7)


def _mutate(path: str, value) -> Callable[[dnarig.DNA], None]:
    """Set the array element or attribute at a dotted/indexed path, e.g.
    ``behavior.joint_groups[0].output_indices[1]``."""
    parts = re.findall(r"\w+|\[\d+\]", path)

    def apply(d: dnarig.DNA) -> None:
        obj = d
        for part in parts[:-1]:
            obj = obj[int(part[1:-1])] if part.startswith("[") else getattr(obj, part)
        last = parts[-1]
        if last.startswith("["):
            obj[int(last[1:-1])] = value
        else:
            setattr(obj, last, value)
    return apply


# (rule family, mutation of tiny.dna, expected text of one problem)
TINY_CASES = [
    ("hierarchy root", _mutate("definition.joint_hierarchy[0]", 1),
     "definition.joint_hierarchy[0] = 1: the root (joint 0) must be its own parent"),
    ("hierarchy order", _mutate("definition.joint_hierarchy[2]", 5),
     "definition.joint_hierarchy[2] = 5: parent does not precede its child"),
    ("hierarchy cycle", _mutate("definition.joint_hierarchy[1]", 1),
     "definition.joint_hierarchy[1] = 1: parent is its own parent (a second root)"),
    ("hierarchy range", _mutate("definition.joint_hierarchy[3]", 99),
     "definition.joint_hierarchy[3] = 99 is not a joint (< 8)"),
    ("hierarchy length", lambda d: _drop_last(d.definition, "joint_hierarchy"),
     "definition.joint_hierarchy has 7 entries, expected one per joint (8)"),
    ("LOD mapping count", _mutate("definition.lod_joint_mapping.lods", _u16(0, 1)),
     "definition.lod_joint_mapping.lods has 2 entries, expected one per LOD (3)"),
    ("LOD mapping list", _mutate("definition.lod_animated_map_mapping.lods[2]", 5),
     "definition.lod_animated_map_mapping.lods[2] = 5 is not an index list (< 2 lists)"),
    ("LOD mapping element", _mutate("definition.lod_blend_shape_mapping.indices[1][0]", 4),
     "definition.lod_blend_shape_mapping.indices[1][0] = 4 is not a blend shape channel (< 4)"),
    ("LOD mapping mesh", _mutate("definition.lod_mesh_mapping.indices[1][0]", 2),
     "definition.lod_mesh_mapping.indices[1][0] = 2 is not a mesh (< 2)"),
    ("LOD sets nested", _mutate("definition.lod_joint_mapping.indices[2]", _u16(0, 1, 2, 7)),
     "definition.lod_joint_mapping (LOD 2): joints [2] are not in LOD 1"),
    ("LOD sets ancestor-closed", _ancestor_case,
     "definition.lod_joint_mapping (LOD 1): joints 6 (parent 4) lack their parent; LOD joint sets must be "
     "ancestor-closed"),
    ("GUI index", _mutate("behavior.gui_to_raw.input_indices[0]", 4),
     "behavior.gui_to_raw.input_indices[0] = 4 is not a GUI control (< 4)"),
    ("raw index", _mutate("behavior.gui_to_raw.output_indices[5]", 12),
     "behavior.gui_to_raw.output_indices[5] = 12 is not a raw control (< 12)"),
    ("control index (joint group)", _mutate("behavior.joint_groups[0].input_indices[3]", 21),
     "behavior.joint_groups[0].input_indices[3] = 21 is not a control index (< 21 = 12 raw + 3 psd + 3 ml + 3 rbf)"),
    ("control index (PSD column)", _mutate("behavior.psd_columns[2]", 400),
     "behavior.psd_columns[2] = 400 is not a control index"),
    ("control index (blend shape)", _mutate("behavior.blend_shape_input_indices[1]", 21),
     "behavior.blend_shapes.input_indices[1] = 21 is not a control index"),
    ("control index (animated map)", _mutate("behavior.animated_maps.input_indices[0]", 30),
     "behavior.animated_maps.input_indices[0] = 30 is not a control index"),
    ("control index (network)", _mutate("ml.neural_networks[0].output_indices[1]", 21),
     "ml.neural_networks[0].output_indices[1] = 21 is not a control index"),
    ("control index (RBF input)", _mutate("rbf.solvers[0].raw_control_indices[2]", 60000),
     "rbf.solvers[0].raw_control_indices[2] = 60000 is not a control index"),
    ("control index (pose output)", _mutate("rbf.pose_controls[1].output_control_indices[0]", 21),
     "rbf.pose_controls[1].output_control_indices[0] = 21 is not a control index"),
    ("control index (twist input)", _mutate("twist_swing.twists[0].input_control_indices[3]", 22),
     "twist_swing.twists[0].input_control_indices[3] = 22 is not a control index"),
    ("joint attribute", _mutate("behavior.joint_groups[0].output_indices[3]", 9000),
     "behavior.joint_groups[0].output_indices[3] = 9000 is not a joint attribute (< 9 * 8)"),
    ("joint (group joint list)", _mutate("behavior.joint_groups[1].joint_indices[0]", 8),
     "behavior.joint_groups[1].joint_indices[0] = 8 is not a joint (< 8)"),
    ("joint (twist output)", _mutate("twist_swing.swings[0].output_joint_indices[0]", 8),
     "twist_swing.swings[0].output_joint_indices[0] = 8 is not a joint (< 8)"),
    ("blend shape channel", _mutate("behavior.blend_shape_output_indices[2]", 4),
     "behavior.blend_shapes.output_indices[2] = 4 is not a blend shape channel (< 4)"),
    ("blend shape mapping", _mutate("definition.mesh_blend_shape_channel_indices[0]", 7),
     "definition.mesh_blend_shape_channel_indices[0] = 7 is not a blend shape channel (< 4)"),
    ("animated map", _mutate("behavior.animated_maps.output_indices[2]", 2),
     "behavior.animated_maps.output_indices[2] = 2 is not an animated map (< 2)"),
    ("mesh", _mutate("definition.mesh_blend_shape_mesh_indices[0]", 2),
     "definition.mesh_blend_shape_mesh_indices[0] = 2 is not a mesh (< 2)"),
    ("region network", _mutate("ml.mesh_region_network_indices[1][0][0]", 1),
     "ml.mesh_region_network_indices[1][0][0] = 1 is not a neural network (< 1)"),
    ("layout position", _mutate("geometry.meshes[0].layout_positions[4]", 5),
     "geometry.meshes[0].layout_positions[4] = 5 is not a position (< 5)"),
    ("layout normal", _mutate("geometry.meshes[1].layout_normals[0]", 4),
     "geometry.meshes[1].layout_normals[0] = 4 is not a normal (< 4)"),
    ("face corner", _mutate("geometry.meshes[0].faces.values[5]", 5),
     "geometry.meshes[0].faces[1].layout_indices[2] = 5 is not a layout index (< 5)"),
    ("skin weight joint", _mutate("geometry.meshes[1].skin_weights.joint_indices.values[6]", 8),
     "geometry.meshes[1].skin_weights[3].joint_indices[1] = 8 is not a joint (< 8)"),
    ("skin weight influences", _mutate("geometry.meshes[0].maximum_influence_per_vertex", 1),
     "geometry.meshes[0].skin_weights[0] has 2 influences, more than maximum_influence_per_vertex = 1"),
    ("blend shape target vertex", _mutate("geometry.meshes[0].blend_shape_targets[0].vertex_indices[0]", 5),
     "geometry.meshes[0].blend_shape_targets[0].vertex_indices[0] = 5 is not a vertex (< 5)"),
    ("blend shape target channel", _mutate("geometry.meshes[1].blend_shape_targets[0].blend_shape_channel_index", 4),
     "geometry.meshes[1].blend_shape_targets[0].blend_shape_channel_index = 4 is not a blend shape channel (< 4)"),
    ("parallel (conditional table)", lambda d: _drop_last(d.behavior.gui_to_raw, "cut_values"),
     "behavior.gui_to_raw: parallel arrays differ in length (input_indices 6, output_indices 6, from_values 6, "
     "to_values 6, slope_values 6, cut_values 5)"),
    ("parallel (PSD)", lambda d: _drop_last(d.behavior, "psd_values"),
     "behavior.psd: parallel arrays differ in length (rows 7, columns 7, values 6)"),
    ("parallel (blend shapes)", lambda d: _drop_last(d.behavior, "blend_shape_output_indices"),
     "behavior.blend_shapes: parallel arrays differ in length"),
    ("parallel (mesh mapping)", lambda d: _drop_last(d.definition, "mesh_blend_shape_mesh_indices"),
     "definition.mesh_blend_shape_mapping: parallel arrays differ in length (meshes 4, channels 5)"),
    ("parallel (layouts)", lambda d: _drop_last(d.geometry.meshes[0], "layout_normals"),
     "geometry.meshes[0].layouts: parallel arrays differ in length"),
    ("parallel (twist weights)", lambda d: _drop_last(d.twist_swing.twists[0], "blend_weights"),
     "twist_swing.twists[0]: parallel arrays differ in length (blend_weights 0, output_joint_indices 1)"),
    ("parallel (pose weights)", lambda d: _drop_last(d.rbf.pose_controls[2], "output_control_weights"),
     "rbf.pose_controls[2]: parallel arrays differ in length"),
    ("values = rows * cols", lambda d: _drop_last(d.behavior.joint_groups[1], "values"),
     "behavior.joint_groups[1].values has 41 entries, expected rows * columns = 14 * 3 = 42"),
    ("group lods count", _mutate("behavior.joint_groups[0].lods", _u16(4, 0)),
     "behavior.joint_groups[0].lods has 2 entries, expected one per LOD (3)"),
    ("group lods non-increasing", _mutate("behavior.joint_groups[1].lods[2]", 9),
     "behavior.joint_groups[1].lods[2] = 9 exceeds lods[1] = 8; row counts per LOD must not increase"),
    ("group lods[0] == rows", _mutate("behavior.joint_groups[1].lods[0]", 13),
     "behavior.joint_groups[1].lods[0] = 13, expected the row count 14"),
    ("blend shape lods", _mutate("behavior.blend_shape_lods[0]", 5),
     "behavior.blend_shapes.lods[0] = 5 exceeds the row count 4"),
    ("rows in LOD order", _mutate("behavior.joint_groups[1].lods[1]", 9),
     "behavior.joint_groups[1].output_indices[8] = 19 (joint 2) is one of the first lods[1] = 9 rows but joint 2 "
     "is not in LOD 1"),
    ("rows of a joint contiguous", _reorder_group_rows,
     "behavior.joint_groups[1].output_indices: the rows of joint 6 are not contiguous"),
    ("one row per attribute", _mutate("behavior.joint_groups[1].output_indices[1]", 54),
     "behavior.joint_groups[1].output_indices[1] = 54 repeats row 0"),
    ("joint list of a group", _mutate("behavior.joint_groups[1].joint_indices", _u16(2, 4)),
     "behavior.joint_groups[1].joint_indices = [2, 4] differ from the joints of its rows [2, 4, 6]"),
    ("row count", _mutate("behavior.joint_row_count", 71),
     "behavior.joint_row_count = 71, expected 9 * 8 joints = 72"),
    ("PSD rows", _mutate("behavior.psd_rows[0]", 11),
     "behavior.psd_rows[0] = 11 is not a PSD control (in [12, 15)"),
    ("twist inputs = 4", _mutate("twist_swing.twists[0].input_control_indices", _u16(8, 9, 10)),
     "twist_swing.twists[0].input_control_indices has 3 entries, expected exactly 4 (one quaternion)"),
    ("RBF values = poses * inputs", lambda d: _drop_last(d.rbf.solvers[0], "raw_control_values"),
     "rbf.solvers[0].raw_control_values has 11 entries, expected poses * inputs = 3 * 4"),
    ("RBF quaternion inputs", _mutate("rbf.solvers[0].raw_control_indices", _u16(4, 5, 6)),
     "rbf.solvers[0].raw_control_indices has 3 entries; a quaternion distance method (1) needs a multiple of 4"),
    ("RBF pose index", _mutate("rbf.solvers[0].pose_indices[2]", 3),
     "rbf.solvers[0].pose_indices[2] = 3 is not a pose (< 3 poses)"),
    ("RBF LOD mapping", _mutate("rbf.lod_solver_mapping.indices[0][0]", 1),
     "rbf.lod_solver_mapping.indices[0][0] = 1 is not an RBF solver (< 1)"),
    ("NN weights shape", lambda d: _drop_last(d.ml.neural_networks[0].layers[1], "weights"),
     "ml.neural_networks[0].layers[1].weights has 5 entries, expected outputs * inputs = 2 * 3"),
    ("NN LOD mapping", _mutate("ml.lod_neural_network_mapping.lods", _u16(0, 0)),
     "ml.lod_neural_network_mapping.lods has 2 entries, expected one per LOD (3)"),
    ("NaN neutral joint", _mutate("definition.neutral_joint_translations[2]", np.float32([0, np.nan, 0])),
     "definition.neutral_joint_translations[2, 1] = nan is not a finite number"),
    ("Inf joint value", _mutate("behavior.joint_groups[1].values[4]", np.inf),
     "behavior.joint_groups[1].values[4] = inf is not a finite number"),
    ("NaN conditional", _mutate("behavior.gui_to_raw.from_values[1]", np.nan),
     "behavior.gui_to_raw.from_values[1] = nan is not a finite number"),
    ("NaN animated map", _mutate("behavior.animated_maps.slope_values[0]", -np.inf),
     "behavior.animated_maps.slope_values[0] = -inf is not a finite number"),
    ("neutral shape", lambda d: _drop_last(d.definition, "neutral_joint_rotations"),
     "definition.neutral_joint_rotations has shape (7, 3), expected (8, 3)"),
    ("lodCount", _mutate("descriptor.lod_count", 40), "descriptor.lod_count = 40 is out of range (0..33)"),
    ("enum archetype", _mutate("descriptor.archetype", 6), "descriptor.archetype = 6 is not a valid archetype (0..5)"),
    ("enum gender", _mutate("descriptor.gender", 3), "descriptor.gender = 3 is not a valid gender (0..2)"),
    ("enum unit", _mutate("descriptor.rotation_unit", 2), "descriptor.rotation_unit = 2 is not a valid rotation unit"),
    ("enum axes", _mutate("descriptor.coordinate_system", (1, 0, 4)),
     "descriptor.coordinate_system = (1, 0, 4) does not name three perpendicular axes"),
    ("enum direction", _mutate("descriptor.coordinate_system", (1, 2, 6)),
     "descriptor.coordinate_system.z = 6 is not a valid direction (0..5)"),
    ("enum sequence", _mutate("descriptor.rotation_sequence", 6),
     "descriptor.rotation_sequence = 6 is not a valid rotation sequence (0..5)"),
    ("enum sign", _mutate("descriptor.rotation_sign", (1, 0, 1)),
     "descriptor.rotation_sign.y = 0 is not a rotation sign (-1 or 1)"),
    ("enum winding", _mutate("descriptor.face_winding_order", 2),
     "descriptor.face_winding_order = 2 is not a valid face winding order (0..1)"),
    ("enum activation", _mutate("ml.neural_networks[0].layers[0].activation_function", 5),
     "ml.neural_networks[0].layers[0].activation_function = 5 is not a valid activation function (0..4)"),
    ("enum RBF function", _mutate("rbf.solvers[0].function_type", 5),
     "rbf.solvers[0].function_type = 5 is not a valid RBF function type (0..4)"),
    ("enum RBF distance", _mutate("rbf.solvers[0].distance_method", 4),
     "rbf.solvers[0].distance_method = 4 is not a valid RBF distance method (0..3)"),
    ("enum twist axis", _mutate("twist_swing.swings[0].twist_axis", 3),
     "twist_swing.swings[0].twist_axis = 3 is not a valid twist axis (0..2)"),
    ("enum joint representation", _mutate("joint_behavior_metadata.representations[1]", _u16(0, 2, 0)),
     "joint_behavior_metadata.representations[1].rotation = 2 is not a rotation representation (0..1)"),
    ("mesh count", lambda d: d.geometry.meshes.pop(),
     "geometry.meshes has 1 meshes, expected one per mesh name (2)"),
    ("pose controls per pose", lambda d: d.rbf.pose_controls.pop(),
     "rbf.pose_controls has 2 entries, expected one per pose (3)"),
    ("version", _mutate("version", dnarig.FileVersion(3, 0)),
     "version = 3.0 is not a DNA file format version (generation must be 2)"),
]



@pytest.mark.parametrize("rule,mutate,expected", TINY_CASES, ids=[c[0] for c in TINY_CASES])
def test_validate_catches_broken_tiny(base_tiny: dnarig.DNA, rule: str, mutate, expected: str) -> None:
    dna = base_tiny.copy()
    mutate(dna)
    problems = dnarig.validate(dna)
    assert any(p.startswith(expected) for p in problems), problems
    with pytest.raises(DNAValidationError) as info:
        dnarig.validate(dna, raise_on_error=True)
    assert info.value.problems == problems
    assert dnarig.validate(base_tiny) == []  # the corpus DNA itself was not touched


ML_EXT_CASES = [
    ("Gather control", _mutate("ml.type_data[0].operations[0][1].parameters[2]", 51),
     "ml.type_data[0].operations[0][1].parameters[2] = 51 is not a control index (< 51 = 24 raw + 10 psd + 13 ml"),
    ("Scatter control", _mutate("ml.type_data[0].operations[4][0].parameters[0]", 70),
     "ml.type_data[0].operations[4][0].parameters[0] = 70 is not a control index"),
    ("MLP network", _mutate("ml.type_data[0].operations[1][0].parameters[0]", 4),
     "ml.type_data[0].operations[1][0].parameters must start with a neural network index (< 4)"),
    ("MLP rows per LOD", lambda d: _drop_last(d.ml.type_data[0].operations[1][2], "parameters"),
     "ml.type_data[0].operations[1][2].parameters has 8 entries, expected 1 or 1 + layers * lodCount = 9"),
    ("weighted sum weights", lambda d: _drop_last(d.ml.type_data[0].operations[2][0], "parameters"),
     "ml.type_data[0].operations[2][0].parameters has 2 entries, expected 1 + one weight per dependency = 3"),
    ("dependency set", _mutate("ml.type_data[0].operations[1][0].dependency_set_indices[0]", 1),
     "ml.type_data[0].operations[1][0].dependency_set_indices[0] = 1 is not an earlier operation set (< 1)"),
    ("dependency operation", _mutate("ml.type_data[0].operations[1][0].dependency_operation_indices[0]", 3),
     "ml.type_data[0].operations[1][0].dependency_operation_indices[0] = 3 is not an operation of set 0 (< 3)"),
    ("dependency parallel", lambda d: _drop_last(d.ml.type_data[0].operations[2][0], "dependency_set_indices"),
     "ml.type_data[0].operations[2][0]: parallel arrays differ in length"),
    ("operation LOD mapping", _mutate("ml.type_data[0].lod_operation_mappings[2].indices[0][0]", 1),
     "ml.type_data[0].lod_operation_mappings[2].indices[0][0] = 1 is not an operation (< 1)"),
    ("operation type", _mutate("ml.type_data[0].operations[3][0].operation_type", 9),
     "ml.type_data[0].operations[3][0].operation_type = 9 is not a valid ML operation type (0..4)"),
    ("operation set count", lambda d: d.ml.type_data[0].lod_operation_mappings.pop(),
     "ml.type_data[0]: 5 operation sets but 4 LOD mappings"),
    ("ML joints", lambda d: setattr(d.ml, "joint_output_indices", _u16(0, 240)) or setattr(
        d.ml, "joint_input_indices", _u16(34, 35)),
     "ml.joint_output_indices[1] = 240 is not an ML joint attribute (< 10 * 24)"),
    ("ML joint keys", lambda d: setattr(d.ml, "joint_parameter_keys", _u16(10)) or setattr(
        d.ml, "joint_parameter_values", _u16(0)),
     "ml.joint_parameter_keys[0] = 10 is not an ML parameter key (< 10)"),
]


@pytest.mark.parametrize("rule,mutate,expected", ML_EXT_CASES, ids=[c[0] for c in ML_EXT_CASES])
def test_validate_catches_broken_ml_ext(base_ml_ext: dnarig.DNA, rule: str, mutate, expected: str) -> None:
    dna = base_ml_ext.copy()
    mutate(dna)
    problems = dnarig.validate(dna)
    assert any(p.startswith(expected) for p in problems), problems


def test_validate_reports_many_errors_compactly(base_tiny: dnarig.DNA) -> None:
    dna = base_tiny.copy()
    group = dna.behavior.joint_groups[1]
    group.output_indices = np.full_like(group.output_indices, 9000)
    problems = [p for p in dnarig.validate(dna) if "output_indices" in p]
    assert problems[:3] == [f"behavior.joint_groups[1].output_indices[{i}] = 9000 is not a joint attribute "
                            f"(< 9 * 8)" for i in range(3)]
    assert problems[3] == ("behavior.joint_groups[1].output_indices: 11 more entries are not a joint attribute "
                           "(< 9 * 8)")


def test_validation_error_message(base_tiny: dnarig.DNA) -> None:
    dna = base_tiny.copy()
    dna.behavior.psd_rows = dna.behavior.psd_rows + 100
    with pytest.raises(DNAValidationError, match=r"validation problem\(s\): behavior\.psd_rows\[0\] = 112") as info:
        dnarig.validate(dna, raise_on_error=True)
    assert len(info.value.problems) == 4 and isinstance(info.value, dnarig.DNAError)


def test_validate_survives_wrong_structure(base_tiny: dnarig.DNA) -> None:
    """A layer whose attributes have the wrong type is reported, not a crash."""
    dna = base_tiny.copy()
    dna.behavior.joint_groups = [None]
    problems = dnarig.validate(dna)
    assert len(problems) == 1 and problems[0].startswith("behavior: cannot be checked")


def test_control_vector_beyond_u16(base_tiny: dnarig.DNA) -> None:
    dna = base_tiny.copy()
    dna.behavior.psd_count = 65535
    assert any("more than u16 indices can address" in p for p in dnarig.validate(dna))


def test_pose_controls_synthesised_past_u16_wrap() -> None:
    """Fuzzer find: a 2.4 file whose PSD count makes R + P + M + pose exceed u16 crashed the
    reader with OverflowError; the index now wraps as in the reference, and validate() says why."""
    data = (CORPUS / "tiny.v24.dna").read_bytes()
    broken = patched(data, index_table(data)["bhvr"][0], ">H", 0xFFFF)
    dna = dnarig.read(broken)
    assert dna.rbf.pose_controls[0].output_control_indices.tolist() == [(12 + 0xFFFF + 3) & 0xFFFF]
    assert any("more than u16 indices can address" in p for p in dnarig.validate(dna))
