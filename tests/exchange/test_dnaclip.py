"""``.dnaclip``: the documented byte layout, round trips through files, random access, and
bad input (truncated, corrupt, wrong version, mutated) as one ClipFormatError."""

from __future__ import annotations

import struct
import tracemalloc
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from dnarig.anim.clip import Clip
from dnarig.errors import ClipError, ClipFormatError
from dnarig.exchange.clip_files import read_clip, write_clip
from dnarig.exchange.dnaclip import pack_values, read_dnaclip, unpack, write_dnaclip
from support.mutations import edits, mutated
from support.takes import llf_take


@pytest.fixture(scope="module")
def take() -> tuple[list[str], np.ndarray]:
    return llf_take()


@pytest.fixture(scope="module")
def packed(take) -> bytes:
    names, values = take
    return pack_values(names, values, 60.0, "gui", 0.0, chunk_frames=48)


def test_header_fields_at_documented_offsets(packed: bytes, take) -> None:
    names, values = take
    assert packed[:8] == b"DNACLIP\0"
    assert struct.unpack_from("<HHddIIIB", packed, 8) == (3, 0, 60.0, 0.0, 180, 61, 48, 0)
    assert packed[41:44] == b"\0\0\0"
    length, = struct.unpack_from("<H", packed, 44)
    assert packed[46:46 + length].decode() == names[0] == "EyeBlinkLeft"
    # after the names: 5-byte curve entries, then 4 chunk entries of 16 bytes and the header CRC
    at = 44 + sum(2 + len(n.encode()) for n in names) + 5 * 61
    entries = [struct.unpack_from("<QII", packed, at + 16 * i) for i in range(4)]
    assert entries[0][0] == at + 16 * 4 + 4
    assert struct.unpack_from("<I", packed, at + 64)[0] == zlib.crc32(packed[:at + 64])
    for (offset, size, crc), nxt in zip(entries, entries[1:] + [(len(packed), 0, 0)]):
        assert offset + size == nxt[0] and zlib.crc32(packed[offset:offset + size]) == crc


def test_file_round_trip_and_random_access(tmp_path, take) -> None:
    names, values = take
    clip = Clip(60.0, names, values, "gui")
    path = write_dnaclip(clip, tmp_path / "take.dnaclip", chunk_frames=40)
    packed = read_dnaclip(path)
    assert packed.names == tuple(names) and packed.fps == 60.0 and packed.kind == "gui"
    assert np.array_equal(packed.frames().view(np.uint32), values.view(np.uint32))
    assert np.array_equal(packed.frame(-1), values[-1]) and np.array_equal(packed.frame(77), values[77])
    assert np.array_equal(packed.frames(39, 121), values[39:121])
    again = read_clip(path)                         # read_clip takes .dnaclip
    assert again.names == clip.names and np.array_equal(again.values, values)
    lossy = read_dnaclip(write_dnaclip(clip, tmp_path / "lossy.dnaclip", 1e-3))
    assert lossy.error == 1e-3 and np.abs(lossy.frames().astype(np.float64) - values).max() <= 1e-3
    assert (tmp_path / "lossy.dnaclip").stat().st_size * 4 < path.stat().st_size   # names weigh 1.5 kB


def test_npz_clips(tmp_path, take) -> None:
    names, values = take
    clip = Clip(30.0, names, values, "raw")
    back = read_clip(write_clip(clip, tmp_path / "take.npz"))
    assert back.names == clip.names and back.kind == "raw" and back.fps == 30.0
    assert np.array_equal(back.values, values)
    np.savez(tmp_path / "bad.npz", names=np.array(names), values=values)
    with pytest.raises(ClipError, match=r"bad\.npz.*missing array\(s\) fps, kind"):
        read_clip(tmp_path / "bad.npz")


def test_truncated_at_any_length_names_file_and_offset(packed: bytes) -> None:
    for n in list(range(0, 120, 7)) + list(range(120, len(packed), 97)):
        with pytest.raises(ClipFormatError) as info:
            unpack(packed[:n], "cut.dnaclip")
        assert str(info.value).startswith("cut.dnaclip: offset ") and 0 <= info.value.offset <= n


def test_wrong_version_and_corrupt_payload(packed: bytes) -> None:
    for version in (2, 4):                          # version 2 had no pair bytes; 4 is the future
        other = bytearray(packed)
        other[8:10] = struct.pack("<H", version)
        with pytest.raises(ClipFormatError, match=rf"x\.dnaclip: offset 8: format version {version}, this reader "
                                                  r"knows version 3"):
            unpack(bytes(other), "x.dnaclip")
    corrupt = bytearray(packed)
    corrupt[-10] ^= 0x40                            # inside the last chunk's payload
    with pytest.raises(ClipFormatError, match="chunk 3 CRC mismatch") as info:
        unpack(bytes(corrupt), "x.dnaclip")
    assert info.value.offset > len(packed) - 10 - 4 * 4000


def test_lattice_step_must_be_positive(take) -> None:
    names, values = take
    packed = bytearray(pack_values(names, values, 60.0, "gui", 1e-3, chunk_frames=48))
    table = 44 + sum(2 + len(n.encode()) for n in names)
    lattice = [i for i in range(61) if packed[table + 5 * i] == 2]
    at = table + 5 * lattice[0] + 1
    assert 1e-3 < struct.unpack_from("<f", packed, at)[0] < 2e-3          # a step just under 2E
    struct.pack_into("<f", packed, at, -1.0)
    end = table + 5 * 61 + 16 * 4
    struct.pack_into("<I", packed, end, zlib.crc32(packed[:end]))
    with pytest.raises(ClipFormatError, match=rf"offset {at}: lattice curve {lattice[0]} has step -1.0"):
        unpack(bytes(packed), "s.dnaclip")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(changes=edits(4))
def test_mutations_raise_clip_errors_only_and_allocate_little(packed: bytes, changes) -> None:
    data = mutated(packed, changes)
    tracemalloc.start()
    try:
        decoded = unpack(data, "m.dnaclip").frames()
        assert decoded.shape[0] >= 1
    except ClipError as exc:
        assert str(exc).startswith("m.dnaclip")
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < 40 * len(packed) + (1 << 20)      # no allocation a mutated header asks for
