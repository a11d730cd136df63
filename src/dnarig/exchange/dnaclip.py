"""``.dnaclip``: a packed animation clip (named float32 curves, lossless or within a bound),
with random access to any frame or window.

Layout, version 3 (all numbers little-endian)
---------------------------------------------

====== ===================== ===============================================================
offset size                  field
====== ===================== ===============================================================
0      8                     magic ``b"DNACLIP\\0"``
8      2                     format version, u16 (3)
10     2                     flags, u16 (0; reserved)
12     8                     fps, f64 (positive, finite)
20     8                     error bound ``E``, f64 (0 = lossless)
28     4                     frame count ``F``, u32 (at least 1)
32     4                     curve count ``C``, u32
36     4                     frames per chunk ``N``, u32 (at least 1)
40     1                     kind, u8 (0 = GUI controls, 1 = raw controls)
41     3                     reserved, zero
44     ...                   ``C`` names: u16 byte length, then UTF-8 (unique)
...    ``5 C``               curve table, per curve: mode u8 (0 constant, 1 lossless,
                             2 lattice), then an f32: the value of a constant curve, the
                             lattice step of a lattice curve (positive, finite), else 0
...    ``16 K``              chunk table, ``K = ceil(F / N)`` entries: payload offset u64 (from
                             the start of the file), payload size u32, CRC-32 of the payload u32
...    4                     CRC-32 (zlib) of every byte above
...    ...                   the ``K`` chunk payloads, back to back, ending the file
====== ===================== ===============================================================

Chunk ``i`` holds frames ``i N`` to ``min((i + 1) N, F)``, ``m`` frames; its payload is
empty when every curve is constant. Else, for its ``n`` non-constant curves (``T = n m``
residuals): a layout byte (0 = planes, 1 = pairs), the sizes (u32) of all its zstd frames but
the last, then the frames:

* planes (4 frames): the plan and the top byte plane of the ``T`` zigzag residuals; then
  their other three byte planes, one frame each, high to low;
* pairs (2 frames): the plan and then ``ceil(T / 2)`` pair bytes; the four byte planes of the
  escaped residuals (less 15), ``4 e`` bytes for the ``e`` escapes the pair bytes call for.
  Pair byte ``j`` holds residuals ``2 j`` and ``2 j + 1`` (``a``, ``b``; a missing last one is
  0): ``15 a + b`` when both are below 15, ``225 + a`` when ``b`` escapes, ``240 + b`` when
  ``a`` escapes, 255 when both do (in that order in the escapes).

The plan is ``7 n`` bytes: the decoding order (``n`` u16 curve positions among the
non-constant curves), the prediction of each (``n`` u8: bits 0-1 the order, 0 to 3; bits 2-4
and 5-7 the weights of its reference and second reference, indices into 1, -1, 2, -2, 1/2,
-1/2), its reference and its second reference (``n`` u16 each, 0xFFFF for none). Residuals are
curve after curve in decoding order, frame after frame (see :mod:`dnarig.anim.codec.curves`
for the coding). Decoding frame ``k`` reads the header and chunk ``k // N`` only. Versions 1
and 2 are no longer read: no files of theirs were kept.

Every problem with a file (truncated, corrupt, wrong magic or version, inconsistent tables)
raises :class:`~dnarig.errors.ClipFormatError` (a :class:`~dnarig.errors.ClipError`) naming
the file and the byte offset.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

from dnarig.anim.clip import KINDS, Clip
from dnarig.anim.codec.curves import (CONSTANT, DEFAULT_CHUNK_FRAMES, LATTICE, MODES, EncodedCurves, chunk_min_bytes,
                                      decode_curves, encode_curves)
from dnarig.dna.io import atomic_write
from dnarig.errors import ClipError, ClipFormatError

__all__ = ["MAGIC", "VERSION", "CURVE_BYTES", "PackedClip", "pack_values", "pack_clip", "unpack", "read_dnaclip",
           "write_dnaclip"]

PathLike = Union[str, os.PathLike]
MAGIC = b"DNACLIP\0"
VERSION = 3
_HEAD = struct.Struct("<8sHHddIIIB3x")
_CURVE = np.dtype([("mode", "u1"), ("value", "<f4")])
#: bytes of one curve's entry in the curve table
CURVE_BYTES = _CURVE.itemsize
_CHUNK = np.dtype([("offset", "<u8"), ("size", "<u4"), ("crc", "<u4")])
#: a zstd frame cannot expand by more than this (128 KiB blocks of 4-byte RLE blocks), which
#: bounds what a file can make the decoder allocate
_MAX_EXPANSION = 1 << 15


@dataclass(frozen=True, eq=False)
class PackedClip:
    """A ``.dnaclip`` held in memory: curve names, fps, kind and the coded curves; frames are
    decoded on request (:meth:`frames`, :meth:`frame`)."""

    names: tuple[str, ...]
    fps: float
    kind: str
    curves: EncodedCurves
    path: Optional[str] = None

    @property
    def frame_count(self) -> int:
        return self.curves.frame_count

    @property
    def error(self) -> float:
        return self.curves.error

    def frames(self, start: int = 0, stop: Optional[int] = None) -> np.ndarray:
        """Frames ``start:stop`` (default all), ``(stop - start, curves)`` float32; decodes only
        the chunks they fall in."""
        try:
            return decode_curves(self.curves, start, stop)
        except ClipFormatError as exc:
            raise ClipFormatError(exc.reason, path=self.path, offset=exc.offset) from None
        except ClipError as exc:
            raise ClipError(exc.reason, path=self.path) from None

    def frame(self, k: int) -> np.ndarray:
        """Frame ``k`` (negative counts from the end), ``(curves,)`` float32."""
        k = k + self.frame_count if k < 0 else k
        return self.frames(k, k + 1)[0]

    def to_clip(self) -> Clip:
        """Every frame as a :class:`Clip` (which needs finite values)."""
        try:
            return Clip(self.fps, self.names, self.frames(), self.kind)
        except ClipFormatError:
            raise
        except ClipError as exc:
            raise ClipError(exc.reason, path=self.path, row=exc.row, column=exc.column) from None


def pack_values(names: Sequence[str], values: np.ndarray, fps: float, kind: str = "gui", error: float = 0.0,
                *, chunk_frames: int = DEFAULT_CHUNK_FRAMES) -> bytes:
    """The ``.dnaclip`` bytes of ``values`` ``(frames, len(names))`` float32 (any bits when
    lossless, ``error == 0``; else every value within ``error``)."""
    names = tuple(str(n) for n in names)
    if kind not in KINDS:
        raise ClipError(f"kind must be one of {KINDS}, got {kind!r}")
    if not (np.isfinite(fps) and fps > 0):
        raise ClipError(f"fps must be a positive number, got {fps}")
    values = np.asarray(values, np.float32)
    if values.ndim != 2 or values.shape[1] != len(names):
        raise ClipError(f"values must have shape (frames, {len(names)}), got {values.shape}")
    if len(set(names)) != len(names):
        raise ClipError("curve names must be unique")
    enc = encode_curves(values, error, chunk_frames=chunk_frames)
    head = [_HEAD.pack(MAGIC, VERSION, 0, float(fps), enc.error, enc.frame_count, len(names), chunk_frames,
                       KINDS.index(kind))]
    for name in names:
        raw = name.encode("utf-8")
        if len(raw) > 0xFFFF:
            raise ClipError(f"curve name longer than 65535 bytes: {name[:40]!r}...")
        head.append(struct.pack("<H", len(raw)) + raw)
    table = np.zeros(len(names), _CURVE)
    table["mode"] = enc.modes
    table["value"] = np.where(enc.modes == CONSTANT, enc.constants, enc.steps.astype(np.float32))
    head.append(table.tobytes())
    chunks = np.zeros(len(enc.chunks), _CHUNK)
    offset = sum(map(len, head)) + chunks.nbytes + 4
    for i, blob in enumerate(enc.chunks):
        chunks[i] = (offset, len(blob), zlib.crc32(blob))
        offset += len(blob)
    head.append(chunks.tobytes())
    header = b"".join(head)
    return header + struct.pack("<I", zlib.crc32(header)) + b"".join(enc.chunks)


def pack_clip(clip: Clip, error: float = 0.0, *, chunk_frames: int = DEFAULT_CHUNK_FRAMES) -> bytes:
    """The ``.dnaclip`` bytes of ``clip``."""
    return pack_values(clip.names, clip.values, clip.fps, clip.kind, error, chunk_frames=chunk_frames)


class _Reader:
    """Bounds-checked little-endian reads from a buffer, failing with the file and offset."""

    def __init__(self, data: bytes, path: Optional[str]) -> None:
        self.data, self.path, self.pos = data, path, 0

    def fail(self, message: str, offset: Optional[int] = None) -> ClipFormatError:
        return ClipFormatError(message, path=self.path, offset=self.pos if offset is None else offset)

    def take(self, n: int, what: str) -> bytes:
        if n > len(self.data) - self.pos:
            raise self.fail(f"truncated: {what} needs {n} bytes, the file has {len(self.data) - self.pos} left")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out


def unpack(data: bytes, path: Optional[PathLike] = None) -> PackedClip:
    """Parse ``.dnaclip`` bytes (``path`` only names the file in errors). Checks the header's
    CRC and every table; chunk payloads are checked (CRC) when decoded."""
    path = None if path is None else os.fspath(path)
    data = bytes(data)
    r = _Reader(data, path)
    if r.take(min(8, len(data)), "magic") != MAGIC:
        raise r.fail(f"not a .dnaclip file: expected magic {MAGIC!r}", 0)
    r.pos = 0
    magic, version, flags, fps, error, frames, count, chunk_frames, kind = _HEAD.unpack(r.take(_HEAD.size, "header"))
    if version != VERSION:
        raise r.fail(f"format version {version}, this reader knows version {VERSION}", 8)
    if flags:
        raise r.fail(f"unknown flags {flags:#x}", 10)
    if not (np.isfinite(fps) and fps > 0):
        raise r.fail(f"fps {fps} is not a positive number", 12)
    if not (error == 0 or (np.isfinite(error) and error > 0)):
        raise r.fail(f"error bound {error} is not 0 or a positive number", 20)
    if frames < 1:
        raise r.fail("a clip needs at least one frame", 28)
    if chunk_frames < 1:
        raise r.fail("frames per chunk must be at least 1", 36)
    if kind >= len(KINDS):
        raise r.fail(f"kind {kind} is not 0 (gui) or 1 (raw)", 40)
    if 2 * count > len(data):
        raise r.fail(f"{count} curves cannot fit in {len(data)} bytes", 32)
    names = []
    for i in range(count):
        at = r.pos
        (length,) = struct.unpack("<H", r.take(2, f"length of name {i}"))
        try:
            names.append(r.take(length, f"name {i}").decode("utf-8"))
        except UnicodeDecodeError:
            raise r.fail(f"name {i} is not UTF-8", at) from None
    table_at = r.pos
    table = np.frombuffer(r.take(count * _CURVE.itemsize, "curve table"), _CURVE)
    n_chunks = -(-frames // chunk_frames)
    chunks_at = r.pos
    if n_chunks * _CHUNK.itemsize > len(data) - r.pos:
        raise r.fail(f"truncated: {frames} frames in chunks of {chunk_frames} need a table of {n_chunks} entries")
    chunks = np.frombuffer(r.take(n_chunks * _CHUNK.itemsize, "chunk table"), _CHUNK)
    header_end = r.pos
    (crc,) = struct.unpack("<I", r.take(4, "header CRC"))
    if crc != zlib.crc32(data[:header_end]):
        raise r.fail("header CRC mismatch: the header is corrupt", header_end)
    if len(set(names)) != len(names):
        raise r.fail("curve names are not unique", 44)
    bad = np.flatnonzero(~np.isin(table["mode"], MODES))
    if len(bad):
        raise r.fail(f"curve {bad[0]} has unknown mode {table['mode'][bad[0]]}", table_at + bad[0] * _CURVE.itemsize)
    lattice = table["mode"] == LATTICE
    with np.errstate(invalid="ignore"):
        bad = np.flatnonzero(lattice & ~(np.isfinite(table["value"]) & (table["value"] > 0)))
    if len(bad):
        raise r.fail(f"lattice curve {bad[0]} has step {table['value'][bad[0]]}, not a positive number",
                     table_at + bad[0] * _CURVE.itemsize + 1)
    expected = r.pos
    coded = int(np.count_nonzero(table["mode"] != 0))
    for i, (offset, size, _) in enumerate(chunks):
        at = chunks_at + i * _CHUNK.itemsize
        if offset != expected:
            raise r.fail(f"chunk {i} starts at {offset}, expected {expected} (right after chunk {i - 1})", at)
        n = min(chunk_frames, frames - i * chunk_frames)
        if (coded == 0) != (size == 0) or chunk_min_bytes(coded, n) > _MAX_EXPANSION * int(size):
            raise r.fail(f"chunk {i} of {size} bytes cannot hold {n} frames of {coded} curves", at)
        expected += int(size)
    if expected != len(data):
        raise r.fail(f"the chunks end at byte {expected} but the file has {len(data)} bytes", min(expected, len(data)))
    blobs = []
    for i, (offset, size, chunk_crc) in enumerate(chunks):
        blob = data[int(offset):int(offset) + int(size)]
        if zlib.crc32(blob) != chunk_crc:
            raise r.fail(f"chunk {i} CRC mismatch: the payload is corrupt", int(offset))
        blobs.append(blob)
    constants = np.where(table["mode"] == CONSTANT, table["value"], np.float32(0)).astype(np.float32)
    steps = np.where(lattice, table["value"].astype(np.float64), 0.0)
    curves = EncodedCurves(frames, chunk_frames, error, table["mode"].copy(), constants, steps, tuple(blobs),
                           chunks["offset"].astype(np.int64))
    return PackedClip(tuple(names), fps, KINDS[kind], curves, path)


def read_dnaclip(path: PathLike) -> PackedClip:
    """Read a ``.dnaclip`` file (see the module docstring)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ClipError(f"cannot read: {exc.strerror or exc}", path=path) from None
    return unpack(data, path)


def write_dnaclip(clip: Clip, path: PathLike, error: float = 0.0, *,
                  chunk_frames: int = DEFAULT_CHUNK_FRAMES) -> Path:
    """Pack ``clip`` into ``path`` atomically; returns the path."""
    atomic_write(Path(path), pack_clip(clip, error, chunk_frames=chunk_frames))
    return Path(path)
