"""Messages between the page and the server, checked by hand.

Client -> server (WebSocket text, JSON)::

    {"type": "pose", "id": 7, "epoch": 1, "lod": 0, "controls": {"CTRL_C_jaw.ty": 0.4}, "skeleton": false}

``id`` (optional, integer ``0 <= id < 2**32``) is echoed back; ``controls`` maps GUI control
names to finite numbers inside the control's range (controls left out are 0); ``skeleton``
(optional) asks for the joint world positions. ``epoch`` (optional, integer, default 0) names
the vertex buffer the page holds: the page picks a new one whenever it starts from empty
buffers (a new LOD geometry, a reconnect).

Server -> client: a binary *frame* per evaluated pose (:func:`encode_frame`), or a text
``{"type": "error", "id": ..., "error": "..."}`` for a rejected message. Per connection the
server remembers the last vertices it sent (:class:`FrameStream`): the first frame of an epoch
or LOD is *full* (every vertex), later ones carry only the vertices whose position or normal
changed since the previous frame, with their uint32 indices. The page applies every frame of
its epoch in order (frames are small and cheap to apply) and draws only the newest.

Vertices are *quantised* to int16 by default (12 bytes a vertex instead of 24): positions on a
grid ``origin + (q + 32768) * step`` per axis that the stream fixes on a full frame (the pose's
bounding box widened by :data:`GRID_MARGIN` of its size each way; a pose that leaves it gets a
full frame on a new grid), normals as ``q / 32767``. A position is then within ``step / 2``
(plus float32 rounding) of the evaluated one, at most 3.4 micrometres on the 22 cm MetaHuman-scale head, and a normal
within ``0.5 / 32767`` per component; "moved" means a quantised value changed. Poses with a
non-finite position or normal, and streams made with ``quantise=False``, send float32.

Pose files (download/upload) are ``{"format": "dnarig-pose", "version": 1, "lod": 0,
"controls": {...}}`` and go through :func:`parse_pose`.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

__all__ = ["ProtocolError", "PoseRequest", "parse_message", "parse_pose", "check_controls", "check_lod",
           "encode_frame", "decode_frame", "pose_document", "FrameStream", "Grid", "FRAME_VERSION", "POSE_FORMAT", "FULL",
           "QUANTISED"]

FRAME_VERSION = 3
POSE_FORMAT = "dnarig-pose"
#: version, id, epoch, flags, json bytes (padded to 4), LOD vertex count, vertices sent, joint count
_HEADER = struct.Struct("<8I")
#: header flag: the frame carries every vertex (no index block)
FULL = 1
#: header flag: int16 vertices on the grid that follows the summary (6 float32: origin, step)
QUANTISED = 2
#: a quantisation grid spans the bounding box of the pose that set it and this share of its
#: size on each side, so that most later poses stay on it
GRID_MARGIN = 0.5
_NORMAL_SCALE = 32767.0


class ProtocolError(ValueError):
    """A rejected message; ``id`` is the request id when it could be read."""

    def __init__(self, message: str, id: Optional[int] = None) -> None:
        super().__init__(message)
        self.id = id


@dataclass(frozen=True)
class PoseRequest:
    """A checked ``pose`` message."""

    id: int
    lod: int
    controls: dict
    skeleton: bool
    epoch: int = 0


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_lod(value: Any, lod_count: int) -> int:
    """``value`` as a LOD index in ``[0, lod_count)``, or :class:`ProtocolError`."""
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < lod_count:
        raise ProtocolError(f"lod must be an integer from 0 to {lod_count - 1}, got {value!r}")
    return value


def check_controls(value: Any, ranges: dict) -> dict:
    """``value`` as ``{name: float}`` with known names and finite in-range values;
    ``ranges`` maps each control name to ``(min, max)``."""
    if not isinstance(value, dict):
        raise ProtocolError("controls must be an object of control name -> number")
    out = {}
    for name, v in value.items():
        if name not in ranges:
            raise ProtocolError(f"unknown control {name!r}")
        if not _is_number(v) or not math.isfinite(v):
            raise ProtocolError(f"control {name!r} needs a finite number, got {v!r}")
        lo, hi = ranges[name]
        if not lo <= v <= hi:
            raise ProtocolError(f"control {name!r} = {v!r} is outside its range [{lo}, {hi}]")
        out[name] = float(v)
    return out


def _load_json(text: Any, max_bytes: int) -> Any:
    if not isinstance(text, str):
        raise ProtocolError("messages must be JSON text")
    if len(text.encode("utf-8")) > max_bytes:
        raise ProtocolError(f"message too large ({len(text.encode('utf-8'))} bytes, limit {max_bytes})")
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as e:
        raise ProtocolError(f"message is not valid JSON: {e}") from None


def _uint32(value: Any) -> Optional[int]:
    """``value`` if it is an integer in ``[0, 2**32)``, else None."""
    return value if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2 ** 32 else None


def parse_message(text: Any, ranges: dict, lod_count: int, max_bytes: int) -> PoseRequest:
    """Check one WebSocket message (see the module docstring)."""
    msg = _load_json(text, max_bytes)
    if not isinstance(msg, dict):
        raise ProtocolError("a message must be a JSON object")
    raw_id = msg.get("id", 0)
    id = _uint32(raw_id)
    if id is None:
        raise ProtocolError(f"id must be an integer from 0 to 2**32 - 1, got {raw_id!r}")
    kind = msg.get("type")
    if kind != "pose":
        raise ProtocolError(f"unknown message type {kind!r} (expected 'pose')", id)
    extra = set(msg) - {"type", "id", "epoch", "lod", "controls", "skeleton"}
    if extra:
        raise ProtocolError(f"unknown fields in a pose message: {sorted(extra)}", id)
    try:
        lod = check_lod(msg.get("lod", 0), lod_count)
        controls = check_controls(msg.get("controls", {}), ranges)
    except ProtocolError as e:
        raise ProtocolError(str(e), id) from None
    skeleton = msg.get("skeleton", False)
    if not isinstance(skeleton, bool):
        raise ProtocolError("skeleton must be true or false", id)
    epoch = _uint32(msg.get("epoch", 0))
    if epoch is None:
        raise ProtocolError(f"epoch must be an integer from 0 to 2**32 - 1, got {msg.get('epoch')!r}", id)
    return PoseRequest(id, lod, controls, skeleton, epoch)


def parse_pose(data: Any, ranges: dict, lod_count: int) -> dict:
    """Check a pose document (already parsed JSON); returns ``{"lod": int, "controls": {...}}``."""
    if not isinstance(data, dict):
        raise ProtocolError("a pose file must be a JSON object")
    if data.get("format") != POSE_FORMAT:
        raise ProtocolError(f"not a pose file: format must be {POSE_FORMAT!r}")
    if data.get("version") != 1:
        raise ProtocolError(f"unsupported pose version {data.get('version')!r}")
    extra = set(data) - {"format", "version", "rig", "lod", "controls"}
    if extra:
        raise ProtocolError(f"unknown fields in a pose file: {sorted(extra)}")
    return {"lod": check_lod(data.get("lod", 0), lod_count), "controls": check_controls(data.get("controls"), ranges)}


def pose_document(controls: dict, lod: int, rig: str) -> dict:
    """A pose file for ``controls`` (non-zero values only)."""
    return {"format": POSE_FORMAT, "version": 1, "rig": rig, "lod": lod,
            "controls": {k: float(v) for k, v in controls.items() if v != 0}}


@dataclass(frozen=True, eq=False)
class Grid:
    """An int16 position grid: ``origin`` and ``step`` ``(3,)`` float32, value ``origin + (q + 32768) * step``."""

    origin: np.ndarray
    step: np.ndarray

    @classmethod
    def around(cls, positions: np.ndarray) -> "Grid":
        """A grid over the bounding box of ``positions (V, 3)`` (finite), widened by
        :data:`GRID_MARGIN` of its size on each side (a flat axis gets a unit-size margin)."""
        lo, hi = positions.min(axis=0).astype(np.float64), positions.max(axis=0).astype(np.float64)
        margin = np.maximum(hi - lo, 1.0) * GRID_MARGIN
        lo, hi = lo - margin, hi + margin
        return cls(lo.astype(np.float32), ((hi - lo) / 65535).astype(np.float32))

    def quantise(self, positions: np.ndarray) -> Optional[np.ndarray]:
        """``positions (K, 3)`` as int16 grid indices, or None when one lies off the grid."""
        q = np.rint((positions - self.origin) / self.step) - 32768
        if len(q) and (q.min() < -32768 or q.max() > 32767):
            return None
        return q.astype(np.int16)

    def positions(self, q: np.ndarray) -> np.ndarray:
        """The float32 positions of grid indices ``q (K, 3)`` int16."""
        return self.origin + (q.astype(np.float32) + np.float32(32768)) * self.step


def quantise_normals(normals: np.ndarray) -> np.ndarray:
    """Unit normals ``(K, 3)`` float32 as snorm16 ``(K, 3)`` int16."""
    return np.rint(np.clip(normals, -1, 1) * _NORMAL_SCALE).astype(np.int16)


def encode_frame(id: int, summary: dict, positions: np.ndarray, normals: np.ndarray,
                 joints: Optional[np.ndarray], indices: Optional[np.ndarray] = None,
                 vertex_count: Optional[int] = None, epoch: int = 0, grid: Optional[Grid] = None) -> bytes:
    """A binary frame: the header (8 little-endian uint32: version, id, epoch, flags, JSON
    length, LOD vertex count ``V``, vertices sent ``K``, joint count ``J``), the summary as UTF-8
    JSON padded with spaces to 4 bytes, with a ``grid`` (:data:`QUANTISED`) its float32 origin
    and step ``(3,)`` each, then (unless the frame is :data:`FULL`) uint32 ``indices (K,)``, then
    ``positions (K, 3)`` and ``normals (K, 3)`` (int16 grid indices and snorm16 values with a
    grid, else float32), then float32 joint positions ``(J, 3)``.
    ``indices=None`` makes a full frame (``K = V = len(positions)``)."""
    text = json.dumps(summary, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    j = np.zeros((0, 3), np.float32) if joints is None else np.asarray(joints, "<f4")
    k = len(positions)
    flags = (FULL if indices is None else 0) | (QUANTISED if grid is not None else 0)
    v = k if vertex_count is None else vertex_count
    parts = [_HEADER.pack(FRAME_VERSION, id, epoch, flags, len(text), v, k, len(j)), text]
    if grid is not None:
        parts.append(np.concatenate([grid.origin, grid.step]).astype("<f4").tobytes())
    if indices is not None:
        parts.append(np.ascontiguousarray(indices, "<u4").tobytes())
    if grid is not None:
        vertices = np.concatenate([np.asarray(positions, "<i2").reshape(-1), np.asarray(normals, "<i2").reshape(-1)])
        parts.append(vertices.tobytes())  # 12 bytes a vertex: the joints stay 4-byte aligned
    else:
        parts += [np.ascontiguousarray(positions, "<f4").tobytes(), np.ascontiguousarray(normals, "<f4").tobytes()]
    parts.append(np.ascontiguousarray(j).tobytes())
    return b"".join(parts)


def decode_frame(data: bytes, previous: Optional[dict] = None) -> dict:
    """The inverse of :func:`encode_frame` (for tests and tools): ``id``, ``epoch``, ``full``,
    ``summary``, ``grid`` (a :class:`Grid` or None), ``indices (K,)`` of the vertices sent,
    whole-LOD ``positions``/``normals (V, 3)`` float32 (dequantised) and ``joints (J, 3)``. A
    frame that is not full is applied on top of ``previous`` (the decoded frame before it on
    the connection), which it then needs."""
    version, id, epoch, flags, n, v, k, j = _HEADER.unpack_from(data, 0)
    if version != FRAME_VERSION:
        raise ValueError(f"unknown frame version {version}")
    at = _HEADER.size
    summary = json.loads(data[at:at + n].decode("utf-8"))
    at += n
    full = bool(flags & FULL)
    grid = None
    if flags & QUANTISED:
        g = np.frombuffer(data, "<f4", count=6, offset=at)
        grid = Grid(g[:3].copy(), g[3:].copy())
        at += 24
    if full:
        indices = np.arange(v, dtype=np.uint32)
    else:
        indices = np.frombuffer(data, "<u4", count=k, offset=at)
        at += 4 * k
    if grid is not None:
        q = np.frombuffer(data, "<i2", count=6 * k, offset=at)
        sent_p = grid.positions(q[:3 * k].reshape(k, 3))
        sent_n = q[3 * k:].reshape(k, 3).astype(np.float32) / np.float32(_NORMAL_SCALE)
        at += 12 * k
    else:
        floats = np.frombuffer(data, "<f4", count=6 * k, offset=at)
        sent_p, sent_n = floats[:k * 3].reshape(k, 3), floats[k * 3:].reshape(k, 3)
        at += 24 * k
    if full:
        positions, normals = sent_p, sent_n
    else:
        if previous is None or len(previous["positions"]) != v:
            raise ValueError(f"frame {id} carries {k} of {v} vertices and needs the frame before it")
        positions, normals = previous["positions"].copy(), previous["normals"].copy()
        positions[indices], normals[indices] = sent_p, sent_n
    return {"id": id, "epoch": epoch, "full": full, "summary": summary, "grid": grid, "indices": indices,
            "positions": positions, "normals": normals, "joints": np.frombuffer(data, "<f4", count=3 * j, offset=at).reshape(j, 3)}


class FrameStream:
    """One connection's frames: remembers the vertices last sent and encodes each new pose as
    a full frame (a new ``(epoch, lod)``, a pose off the quantisation grid, or always when
    ``deltas`` is false) or as the vertices whose position or normal changed (unless so many
    changed that a full frame is smaller). ``quantise`` sends int16 vertices (see the module
    docstring)."""

    def __init__(self, deltas: bool = True, quantise: bool = True) -> None:
        self.deltas = deltas
        self.quantise = quantise
        self._key: Optional[tuple] = None
        self._grid: Optional[Grid] = None
        self._positions = np.zeros((0, 3), np.float32)  # as sent: float32, or int16 on the grid
        self._normals = np.zeros((0, 3), np.float32)

    def encode(self, id: int, epoch: int, lod: int, summary: dict, positions: np.ndarray, normals: np.ndarray,
               joints: Optional[np.ndarray]) -> bytes:
        """The frame for ``positions``/``normals (V, 3)`` float32 (see :func:`encode_frame`);
        ``summary["vertices_sent"]`` gets the count sent."""
        same = self._key == (epoch, lod) and len(self._positions) == len(positions)
        grid = None
        if self.quantise and len(positions) and np.isfinite(positions).all() and np.isfinite(normals).all():
            grid = self._grid if same and self._grid is not None else Grid.around(positions)
            q = grid.quantise(positions)
            if q is None:  # off the grid: a new one, and a full frame on it
                grid, same = Grid.around(positions), False
                q = grid.quantise(positions)
            positions, normals = q, quantise_normals(normals)
        same = same and (grid is None) == (self._grid is None)
        indices = None
        if self.deltas and same:
            indices = np.flatnonzero((positions != self._positions).any(axis=1) | (normals != self._normals).any(axis=1))
            vertex = 12 if grid is not None else 24  # bytes of a vertex in a full frame; +4 for its index
            if (vertex + 4) * len(indices) >= vertex * len(positions):
                indices = None
        if indices is None:
            summary["vertices_sent"] = len(positions)
            frame = encode_frame(id, summary, positions, normals, joints, epoch=epoch, grid=grid)
        else:
            summary["vertices_sent"] = len(indices)
            frame = encode_frame(id, summary, positions[indices], normals[indices], joints, indices,
                                 len(positions), epoch, grid)
        self._key, self._grid, self._positions, self._normals = (epoch, lod), grid, positions, normals
        return frame
