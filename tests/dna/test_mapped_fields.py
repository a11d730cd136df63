"""Joint-group values left in the file's bytes at read and converted on first use
(``dnarig.dna.bulk.MappedFields``), and the rig compiled straight from them."""

from __future__ import annotations

import copy
import pickle
import struct
from pathlib import Path

import numpy as np
import pytest

import dnarig
from dnarig.dna import bulk
from dnarig.dna.bulk import stored_array
from dnarig.rig.rig import Rig

CORPUS = Path(__file__).resolve().parents[1] / "data" / "conformance"
BIG = CORPUS / "metahuman_scale_behavior.dna"  # 2,003,332 joint-group values (8 MB)


def _file_values(raw: bytes, group) -> np.ndarray:
    """The group's values as the file stores them: ``u32 n`` then ``n`` big-endian float32
    right after its output indices (``lods, inputIndices, outputIndices, values, jointIndices``)."""
    n = len(group.output_indices) * len(group.input_indices)
    head = struct.pack(f">I{len(group.output_indices)}H", len(group.output_indices), *group.output_indices)
    at = raw.index(head + struct.pack(">I", n)) + len(head) + 4
    return np.array(struct.unpack_from(f">{n}f", raw, at), np.float32)


def test_values_stay_in_the_file_until_first_used() -> None:
    raw = BIG.read_bytes()
    for dna in (dnarig.read(BIG), dnarig.read(raw)):  # a memory-mapped file, and immutable bytes
        groups = dna.behavior.joint_groups
        assert len(groups) == 122
        assert all(stored_array(g, "values") is not None and "values" not in vars(g) for g in groups)
        g = groups[5]
        values = g.values  # converted now, once
        assert values.dtype == np.float32 and values.dtype.isnative and values.flags.writeable
        assert values.shape == (len(g.output_indices) * len(g.input_indices),) and values.size > 0
        assert np.array_equal(values, _file_values(raw, g))
        assert g.values is values and stored_array(g, "values") is None
        assert stored_array(groups[6], "values") is not None  # the others are untouched


def test_small_matrices_and_mutable_buffers_are_copied_at_read() -> None:
    medium = dnarig.read(CORPUS / "medium.dna")  # 20 groups, far below bulk.MAPPED_MIN_BYTES
    assert all("values" in vars(g) for g in medium.behavior.joint_groups)
    mutable = dnarig.read(bytearray(BIG.read_bytes()))  # the caller may change a bytearray later
    assert all("values" in vars(g) for g in mutable.behavior.joint_groups)


def test_the_rig_compiles_the_same_from_stored_and_converted_values() -> None:
    mapped = dnarig.read(BIG)
    converted = dnarig.read(BIG)
    for g in converted.behavior.joint_groups:
        g.values  # noqa: B018 - convert every group first
    a, b = Rig(mapped), Rig(converted)
    assert all(stored_array(g, "values") is not None for g in mapped.behavior.joint_groups)  # not converted
    for name in ("values", "value_offsets", "n_cols", "inputs", "targets", "rows", "cols"):
        x, y = getattr(a.linear_groups, name), getattr(b.linear_groups, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    # every non-zero of the file's matrices reaches the kernel (zero rows, columns and lane
    # padding are the only values dropped or added)
    assert np.count_nonzero(a.linear_groups.values) == sum(np.count_nonzero(g.values)
                                                           for g in converted.behavior.joint_groups)
    raw = np.random.default_rng(0).random((3, a.layout.raw)).astype(np.float32)
    assert np.array_equal(a.evaluate(raw=raw).joints, b.evaluate(raw=raw).joints)


def test_copies_assignment_and_writes(tmp_path: Path) -> None:
    dna = dnarig.read(BIG)
    deep, pickled = copy.deepcopy(dna), pickle.loads(pickle.dumps(dna))
    g = dna.behavior.joint_groups[3]
    for other in (deep, pickled):
        theirs = other.behavior.joint_groups[3]
        assert theirs.values.dtype == np.float32 and np.array_equal(theirs.values, g.values)
        theirs.values[:] = 7  # a copy's values are its own
        assert not np.array_equal(theirs.values, g.values)
    fresh = dnarig.read(BIG).behavior.joint_groups[4]
    fresh.values = np.zeros(3, np.float32)  # replaces the stored values before they were used
    assert stored_array(fresh, "values") is None and fresh.values.tolist() == [0, 0, 0]
    out = tmp_path / "big.dna"
    dnarig.write(dnarig.read(BIG), out)  # written from the stored values: byte for byte
    assert out.read_bytes() == BIG.read_bytes()
    dnarig.write(dnarig.read(out), out)  # over the file it was read (mapped) from
    assert out.read_bytes() == BIG.read_bytes()


def test_forced_mapping_on_a_small_file(monkeypatch: pytest.MonkeyPatch) -> None:
    path = CORPUS / "medium.dna"  # 20 joint groups, far below bulk.MAPPED_MIN_BYTES
    monkeypatch.setattr(bulk, "MAPPED_MIN_BYTES", 0)
    mapped = dnarig.read(path)
    assert all(stored_array(g, "values") is not None for g in mapped.behavior.joint_groups)
    monkeypatch.undo()
    plain = dnarig.read(path)
    assert all("values" in vars(g) for g in plain.behavior.joint_groups)
    a, b = Rig(mapped), Rig(plain)
    assert np.array_equal(a.linear_groups.values, b.linear_groups.values)
    assert dnarig.to_bytes(mapped) == path.read_bytes()
