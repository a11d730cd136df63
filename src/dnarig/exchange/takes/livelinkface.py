"""Live Link Face takes: the iPhone app's CSV recordings and its UDP packets.

**CSV** (``Timecode,BlendShapeCount,`` + 61 channels): one row per captured frame. The
timecode ``HH:MM:SS:FF.fff`` counts frames at a 60 fps base whatever the capture rate (a 30 fps
take advances ``FF`` by 2 per row); the capture rate is the median step. A row with
``BlendShapeCount`` 0 and no values is a face-lost dropout: kept as an invalid frame.

**UDP packets** (protocol version 6, big-endian): ``uint8`` version, device id and subject
name (``int32`` length + UTF-8), frame time (``int32`` frame, ``float32`` sub-frame, ``int32``
rate numerator and denominator), ``uint8`` value count (61), then that many ``float32``
values in ARKit's order (:data:`PACKET_CHANNELS`: ``JawLeft`` before ``JawRight`` and
``MouthLeft`` before ``MouthRight``, the reverse of the CSV header). A ``.gesichter`` capture
(think-biq/LLV) is a gzip stream of ``uint8`` version, ``uint32`` packet count, then per packet
its ``uint32`` size and bytes.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from typing import Union

import numpy as np

from dnarig.errors import ClipError, PacketError
from dnarig.anim.take import Take
from dnarig.exchange.takes.names import ARKIT_SHAPES, ROTATIONS, canonical
from dnarig.exchange.takes.scan import parse_timecodes, scan_numeric

__all__ = ["read_livelinkface_csv", "read_llv", "sniff_llv", "decode_packet", "Packet", "PacketFormatError",
           "PACKET_CHANNELS", "PACKET_NAMES", "CSV_HEADER_START"]

PathLike = Union[str, os.PathLike]
CSV_HEADER_START = "Timecode,BlendShapeCount"
#: the 61 values of a UDP packet, in order (ARKit's enumeration, then head and eye angles)
PACKET_CHANNELS = tuple(n[0].upper() + n[1:] for n in ARKIT_SHAPES + ROTATIONS)
PACKET_NAMES = tuple(canonical(n) for n in PACKET_CHANNELS)
#: Live Link Face's timecode frame field counts at this rate
TIMECODE_BASE_FPS = 60.0


def _rate(times: np.ndarray) -> float:
    """Nominal capture rate from the median step of ``times`` (s), to 3 decimals."""
    steps = np.diff(times)
    if len(steps) == 0:
        return 60.0
    return float(round(1.0 / float(np.median(steps)), 3))


def read_livelinkface_csv(path: PathLike, data: bytes) -> Take:
    """A Live Link Face CSV recording (see the module docstring) as a :class:`Take`."""
    buf = np.frombuffer(data, np.uint8)
    end = data.find(b"\n")
    head = (data if end < 0 else data[:end]).decode("utf-8", "replace").strip().lstrip("\ufeff")
    header = [c.strip() for c in head.split(",")]
    if header[:2] != ["Timecode", "BlendShapeCount"] or len(header) < 3:
        raise ClipError(f"expected a header starting {CSV_HEADER_START!r}, got {head[:60]!r}", path=path, row=1)
    channels = header[2:]
    names = tuple(canonical(c) for c in channels)
    if len(set(names)) != len(names) or any(not c for c in channels):
        raise ClipError("the header names a channel twice or has an empty name", path=path, row=1)
    if end < 0:
        raise ClipError("no frames after the header", path=path)
    scan = scan_numeric(buf, end + 1, 1 + len(channels), ntext=1, first_line=2)
    if len(scan.lines) == 0:
        raise ClipError("no frames after the header", path=path)
    count = scan.values[:, 0]
    full = scan.cells == len(header)
    dropout = (scan.cells == 2) & (count == 0)
    wrong = ~(full | dropout)
    if wrong.any():
        k = int(np.argmax(wrong))
        got = int(scan.cells[k])
        column = header[got] if got < len(header) else None
        raise ClipError(f"expected {len(header)} cells (or 2 for a BlendShapeCount=0 dropout), got {got}",
                        path=path, row=int(scan.lines[k]), column=column)
    bad = scan.bad >= 0
    if bad.any():
        k = int(np.argmax(bad))
        raise ClipError("not a finite number", path=path, row=int(scan.lines[k]), column=header[scan.bad[k]])
    times = parse_timecodes(buf, scan.spans[:, 0], TIMECODE_BASE_FPS)
    if np.isnan(times).any():
        k = int(np.argmax(np.isnan(times)))
        s, e = scan.spans[k, 0]
        raise ClipError(f"{data[s:e].decode('utf-8', 'replace')!r} is not an HH:MM:SS:FF.fff timecode",
                        path=path, row=int(scan.lines[k]), column="Timecode")
    times = _unwrap_midnight(times)
    _check_increasing(times, scan.lines, path)
    valid = full & (count != 0)
    values = scan.values[:, 1:].astype(np.float32)
    return Take(names, values, times - times[0], valid, _rate(times), "livelinkface", os.fspath(path),
                {"timecode_start": float(times[0])})


def _unwrap_midnight(times: np.ndarray) -> np.ndarray:
    """Timecodes that pass midnight (a drop of nearly a day) continue the next day."""
    drops = np.diff(times) < -43200.0
    if drops.any():
        times = times + 86400.0 * np.concatenate([[0], np.cumsum(drops)])
    return times


def _check_increasing(times: np.ndarray, rows: np.ndarray, path: PathLike, column: str = "Timecode") -> None:
    steps = np.diff(times)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0)) + 1
        raise ClipError(f"time does not increase ({times[k] - times[0]:.6f} s after {times[k - 1] - times[0]:.6f} s"
                        f" from the start)", path=path, row=int(rows[k]), column=column)


@dataclass(frozen=True)
class Packet:
    """One decoded UDP packet: frame time ``frame + sub_frame`` at ``rate`` fps, and
    ``values (count,)`` float32 in :data:`PACKET_CHANNELS` order."""

    version: int
    device: str
    subject: str
    frame: int
    sub_frame: float
    rate: float
    values: np.ndarray

    @property
    def names(self) -> tuple:
        return PACKET_NAMES[:len(self.values)]

    @property
    def time(self) -> float:
        return (self.frame + self.sub_frame) / self.rate


class PacketFormatError(ValueError):
    """A malformed packet; ``field`` names the packet field at fault."""

    def __init__(self, message: str, field: str) -> None:
        super().__init__(message)
        self.field = field


def decode_packet(data: bytes) -> Packet:
    """Decode one Live Link Face UDP packet; ``ValueError`` (with ``.field``) when malformed."""
    view = memoryview(data)
    pos = 0

    def take(n: int, field: str) -> memoryview:
        nonlocal pos
        if pos + n > len(view):
            raise PacketFormatError(f"truncated: {field} needs {n} bytes at byte {pos}, packet has {len(view)}", field)
        out = view[pos:pos + n]
        pos += n
        return out

    def text(field: str) -> str:
        (n,) = struct.unpack(">i", take(4, field))
        if n < 0 or n > 4096:
            raise PacketFormatError(f"{field} length {n} is not plausible", field)
        try:
            return bytes(take(n, field)).decode("utf-8")
        except UnicodeDecodeError:
            raise PacketFormatError(f"{field} is not UTF-8", field) from None

    version = take(1, "version")[0]
    device, subject = text("device id"), text("subject name")
    frame, sub, num, den = struct.unpack(">ifii", take(16, "frame time"))
    if num <= 0 or den <= 0:
        raise PacketFormatError(f"frame rate {num}/{den} is not positive", "frame time")
    count = take(1, "value count")[0]
    if count > len(PACKET_CHANNELS):
        raise PacketFormatError(f"{count} values, at most {len(PACKET_CHANNELS)} are known", "value count")
    values = np.frombuffer(take(4 * count, "values"), ">f4").astype(np.float32)
    if pos != len(view):
        raise PacketFormatError(f"{len(view) - pos} bytes after the values", "values")
    if not np.isfinite(values).all():
        k = int(np.argmin(np.isfinite(values)))
        raise PacketFormatError(f"value {values[k]} is not finite", PACKET_CHANNELS[k])
    if not (np.isfinite(sub)):
        raise PacketFormatError("sub-frame is not finite", "frame time")
    return Packet(version, device, subject, frame, float(sub), num / den, values)


def read_llv(path: PathLike, data: bytes) -> Take:
    """A ``.gesichter`` capture of Live Link Face UDP packets (``data`` already gunzipped)."""
    if len(data) < 5:
        raise ClipError(f"{len(data)} bytes: too short for a packet capture header", path=path)
    (count,) = struct.unpack(">I", data[1:5])
    pos, packets = 5, []
    for k in range(count):
        if pos + 4 > len(data):
            raise PacketError(f"truncated capture: {count} packets announced, {k} present", path=path,
                              packet=k, column="size")
        (size,) = struct.unpack(">I", data[pos:pos + 4])
        if pos + 4 + size > len(data):
            raise PacketError(f"truncated: {size} bytes announced, {len(data) - pos - 4} left", path=path,
                              packet=k, column="size")
        try:
            packets.append(decode_packet(data[pos + 4:pos + 4 + size]))
        except PacketFormatError as exc:
            raise PacketError(str(exc), path=path, packet=k, column=exc.field) from None
        pos += 4 + size
    if pos != len(data):
        raise ClipError(f"{len(data) - pos} bytes after the {count} announced packets", path=path)
    if not packets:
        raise ClipError("the capture holds no packets", path=path)
    width = max(len(p.values) for p in packets)
    values = np.full((len(packets), width), np.nan, np.float32)
    for k, p in enumerate(packets):
        values[k, :len(p.values)] = p.values
    valid = np.array([len(p.values) == width for p in packets])
    rate = packets[0].rate
    times = np.array([(p.frame - packets[0].frame + p.sub_frame) / p.rate for p in packets])
    steps = np.diff(times)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0)) + 1
        raise PacketError(f"frame time does not increase ({times[k]:.6f} s after {times[k - 1]:.6f} s)",
                          path=path, packet=k, column="frame time")
    return Take(PACKET_NAMES[:width], values, times - times[0], valid, rate, "llv", os.fspath(path),
                {"subject": packets[0].subject, "device": packets[0].device})


def sniff_llv(data: bytes) -> bool:
    """Whether ``data`` (gunzipped) looks like a packet capture: header then a plausible packet."""
    if len(data) < 10:
        return False
    (size,) = struct.unpack(">I", data[5:9])
    return 0 < size <= 4096 and data[9] == data[0]

