"""Messages between the page and the server, checked by hand.

Client -> server (WebSocket text, JSON)::

    {"type": "pose", "id": 7, "lod": 0, "controls": {"CTRL_C_jaw.ty": 0.4}, "skeleton": false}

``id`` (optional, integer ``0 <= id < 2**32``) is echoed back; ``controls`` maps GUI control
names to finite numbers inside the control's range (controls left out are 0); ``skeleton``
(optional) asks for the joint world positions.

Server -> client: a binary *frame* per evaluated pose (:func:`encode_frame`), or a text
``{"type": "error", "id": ..., "error": "..."}`` for a rejected message.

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
           "encode_frame", "decode_frame", "pose_document", "FRAME_VERSION", "POSE_FORMAT"]

FRAME_VERSION = 1
POSE_FORMAT = "dnarig-pose"
_HEADER = struct.Struct("<5I")  # version, id, json bytes (padded to 4), vertex count, joint count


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


def parse_message(text: Any, ranges: dict, lod_count: int, max_bytes: int) -> PoseRequest:
    """Check one WebSocket message (see the module docstring)."""
    msg = _load_json(text, max_bytes)
    if not isinstance(msg, dict):
        raise ProtocolError("a message must be a JSON object")
    raw_id = msg.get("id", 0)
    id = raw_id if isinstance(raw_id, int) and not isinstance(raw_id, bool) and 0 <= raw_id < 2 ** 32 else None
    if id is None:
        raise ProtocolError(f"id must be an integer from 0 to 2**32 - 1, got {raw_id!r}")
    kind = msg.get("type")
    if kind != "pose":
        raise ProtocolError(f"unknown message type {kind!r} (expected 'pose')", id)
    extra = set(msg) - {"type", "id", "lod", "controls", "skeleton"}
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
    return PoseRequest(id, lod, controls, skeleton)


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


def encode_frame(id: int, summary: dict, positions: np.ndarray, normals: np.ndarray,
                 joints: Optional[np.ndarray]) -> bytes:
    """A binary frame: the header (5 little-endian uint32: version, id, JSON length, vertex
    count, joint count), the summary as UTF-8 JSON padded with spaces to 4 bytes, then float32
    ``positions (V, 3)``, ``normals (V, 3)`` and joint positions ``(J, 3)``."""
    text = json.dumps(summary, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    j = np.zeros((0, 3), np.float32) if joints is None else np.asarray(joints, "<f4")
    v = len(positions)
    return b"".join([_HEADER.pack(FRAME_VERSION, id, len(text), v, len(j)), text,
                     np.ascontiguousarray(positions, "<f4").tobytes(),
                     np.ascontiguousarray(normals, "<f4").tobytes(), np.ascontiguousarray(j).tobytes()])


def decode_frame(data: bytes) -> dict:
    """The inverse of :func:`encode_frame` (for tests and tools): ``id``, ``summary``,
    ``positions``, ``normals``, ``joints``."""
    version, id, n, v, j = _HEADER.unpack_from(data, 0)
    if version != FRAME_VERSION:
        raise ValueError(f"unknown frame version {version}")
    at = _HEADER.size
    summary = json.loads(data[at:at + n].decode("utf-8"))
    floats = np.frombuffer(data, "<f4", offset=at + n)
    return {"id": id, "summary": summary, "positions": floats[:v * 3].reshape(v, 3),
            "normals": floats[v * 3:v * 6].reshape(v, 3), "joints": floats[v * 6:v * 6 + j * 3].reshape(j, 3)}
