"""ARKit-name takes (CSV or JSON with the 52 shape names as columns or keys, from ML tools such
as NeuroSync or MediaPipe exports) and NVIDIA Audio2Face JSON exports.

**CSV**: a header row; every column whose name is an ARKit shape (any case, Apple's
``eyeBlink_L`` form too) or a head/eye angle is a curve; an optional ``time`` / ``timestamp`` /
``seconds`` column gives seconds, else a ``frame`` column or the row order at ``fps``; other
columns are ignored. Empty or ``nan`` cells make that frame a dropout.

**JSON**: ``{"fps": 60, "time": [...], "curves": {"jawOpen": [...], ...}}`` (the curves object
may also be called ``blendshapes``, ``weights`` or ``values``, or its keys may sit at the top
level), or a list of frames ``[{"jawOpen": 0.1, ...}, ...]`` (also under a ``"frames"`` key).
``null`` makes that frame a dropout.

**Audio2Face**: ``{"exportFps": 30, "numPoses": P, "numFrames": F, "facsNames": [P names],
"weightMat": [F lists of P weights]}``.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Optional, Union

import numpy as np

from dnarig.errors import ClipError
from dnarig.anim.take import Take
from dnarig.exchange.takes.names import arkit_name
from dnarig.exchange.takes.table import read_table

__all__ = ["read_arkit_csv", "read_arkit_json", "read_a2f", "parse_json", "DEFAULT_FPS", "TIME_COLUMNS"]

PathLike = Union[str, os.PathLike]
DEFAULT_FPS = 30.0
TIME_COLUMNS = ("time", "timestamp", "seconds", "time_s")
_CURVE_KEYS = ("curves", "blendshapes", "weights", "values")
_F32_MAX = float(np.finfo(np.float32).max)


def parse_json(path: PathLike, data: bytes) -> Any:
    try:
        return json.loads(data.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise ClipError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    except json.JSONDecodeError as exc:
        raise ClipError(f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})", path=path,
                        row=exc.lineno) from None
    except RecursionError:
        raise ClipError("JSON nested too deeply", path=path) from None


def _fps(value: Any, path: PathLike, column: str = "fps") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ClipError(f"fps must be a positive number, got {value!r}", path=path, column=column)
    return float(value)


def _times_from(times: Optional[np.ndarray], count: int, fps: Optional[float], path: PathLike) -> tuple:
    """``(times from 0, nominal fps)``: given stamps (rate from their median step) or row order."""
    if times is None:
        rate = DEFAULT_FPS if fps is None else fps
        return np.arange(count) / rate, rate
    times = np.asarray(times, np.float64)
    if count > 1 and fps is None:
        step = float(np.median(np.diff(times)))
        rate = round(1.0 / step, 3) if step > 0 else DEFAULT_FPS
    else:
        rate = DEFAULT_FPS if fps is None else fps
    return times - times[0], rate


def _number(v: Any, path: PathLike, row: int, column: str) -> float:
    """A JSON cell: a number, or ``None`` (NaN: a dropout)."""
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ClipError(f"{v!r} is not a number", path=path, row=row, column=column)
    if not (math.isfinite(v) and abs(v) <= _F32_MAX):
        raise ClipError(f"{v!r} is not a finite float32 number", path=path, row=row, column=column)
    return float(v)


def _take(names: list, values: np.ndarray, times: np.ndarray, rate: float, source: str, path: PathLike,
          meta: Optional[dict] = None) -> Take:
    valid = ~np.isnan(values).any(axis=1)
    if not valid.any():
        raise ClipError("no frame has every curve's value", path=path)
    return Take(tuple(names), values.astype(np.float32), times, valid, rate, source, os.fspath(path), meta or {})


def _curve_columns(header: list, path: PathLike) -> tuple:
    found = [(i, arkit_name(h)) for i, h in enumerate(header) if arkit_name(h)]
    names = [n for _, n in found]
    if not found:
        raise ClipError("no column is an ARKit shape name (eyeBlinkLeft, jawOpen, ...)", path=path, row=1)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ClipError(f"columns spell the same ARKit shape twice: {', '.join(dup)}", path=path, row=1)
    return [header[i] for i, _ in found], names


def read_arkit_csv(path: PathLike, data: bytes, fps: Optional[float] = None) -> Take:
    """An ARKit-name CSV (see the module docstring)."""
    table = read_table(path, data)
    columns, names = _curve_columns(table.header, path)
    values = table.numbers(columns)
    lower = {h.lower(): h for h in table.header}
    time_col = next((lower[c] for c in TIME_COLUMNS if c in lower), None)
    times = None
    if time_col is not None:
        times = table.numbers([time_col])[:, 0]
    elif "frame" in lower:
        frames = table.numbers([lower["frame"]])[:, 0]
        times, time_col = frames / (DEFAULT_FPS if fps is None else fps), lower["frame"]
    if times is not None:
        if np.isnan(times).any():
            k = int(np.argmax(np.isnan(times)))
            raise ClipError("missing time stamp", path=path, row=table.lines[k], column=time_col)
        steps = np.diff(times)
        if (steps <= 0).any():
            k = int(np.argmax(steps <= 0)) + 1
            raise ClipError("time does not increase", path=path, row=table.lines[k], column=time_col)
    t, rate = _times_from(times, len(values), fps, path)
    if time_col is not None and time_col.lower() == "frame" and fps is None:
        rate = DEFAULT_FPS
    return _take(names, values, t, rate, "arkit", path)


def read_arkit_json(path: PathLike, data: bytes, fps: Optional[float] = None) -> Take:
    """An ARKit-name JSON take (see the module docstring)."""
    doc = parse_json(path, data)
    rate = fps
    if isinstance(doc, dict) and "fps" in doc and fps is None:
        rate = _fps(doc["fps"], path)
    frames = doc.get("frames") if isinstance(doc, dict) else doc
    times = None
    if isinstance(frames, list):
        if not frames:
            raise ClipError("no frames", path=path)
        keys: dict = {}
        for k, frame in enumerate(frames):
            if not isinstance(frame, dict):
                raise ClipError("each frame must be an object of shape name -> value", path=path, row=k)
            for key in frame:
                if arkit_name(key):
                    keys.setdefault(key, arkit_name(key))
        if not keys:
            raise ClipError("no key is an ARKit shape name (eyeBlinkLeft, jawOpen, ...)", path=path)
        values = np.array([[_number(f.get(key), path, k, key) for key in keys] for k, f in enumerate(frames)])
        stamp = next((c for c in TIME_COLUMNS if all(c in f for f in frames)), None)
        if stamp:
            times = np.array([_number(f[stamp], path, k, stamp) for k, f in enumerate(frames)])
        names = list(keys.values())
    elif isinstance(doc, dict):
        curves = next((doc[k] for k in _CURVE_KEYS if isinstance(doc.get(k), dict)), None)
        if curves is None:
            curves = {k: v for k, v in doc.items() if arkit_name(k)}
        keys = {k: arkit_name(k) for k in curves if arkit_name(k)}
        if not keys:
            raise ClipError("no key is an ARKit shape name (eyeBlinkLeft, jawOpen, ...)", path=path)
        lengths = {k: len(curves[k]) if isinstance(curves[k], list) else -1 for k in keys}
        bad = [k for k, n in lengths.items() if n < 0]
        if bad:
            raise ClipError("expected a list of values, one per frame", path=path, column=bad[0])
        count = max(lengths.values())
        if count == 0:
            raise ClipError("no frames", path=path)
        for k, n in lengths.items():
            if n != count:
                raise ClipError(f"has {n} frames, another curve has {count}", path=path, column=k)
        values = np.array([[_number(v, path, r, k) for r, v in enumerate(curves[k])] for k in keys]).T
        stamp = next((c for c in TIME_COLUMNS if isinstance(doc.get(c), list)), None)
        if stamp:
            if len(doc[stamp]) != count:
                raise ClipError(f"has {len(doc[stamp])} stamps for {count} frames", path=path, column=stamp)
            times = np.array([_number(v, path, r, stamp) for r, v in enumerate(doc[stamp])])
        names = list(keys.values())
    else:
        raise ClipError("expected an object of curves or a list of frames", path=path)
    if len(set(names)) != len(names):
        raise ClipError("keys spell the same ARKit shape twice", path=path)
    if times is not None:
        if np.isnan(times).any() or (np.diff(times) <= 0).any():
            k = int(np.argmax(np.isnan(times))) if np.isnan(times).any() else int(np.argmax(np.diff(times) <= 0)) + 1
            raise ClipError("time stamps must be numbers that increase", path=path, row=k, column="time")
    t, r = _times_from(times, len(values), rate, path)
    return _take(names, values, t, r, "arkit", path)


def read_a2f(path: PathLike, data: bytes, fps: Optional[float] = None) -> Take:
    """An NVIDIA Audio2Face blendshape JSON export (see the module docstring)."""
    doc = parse_json(path, data)
    if not isinstance(doc, dict):
        raise ClipError("expected an Audio2Face object with facsNames and weightMat", path=path)
    for key in ("facsNames", "weightMat"):
        if not isinstance(doc.get(key), list):
            raise ClipError(f"expected a list under {key!r}", path=path, column=key)
    rate = fps if fps is not None else _fps(doc.get("exportFps", DEFAULT_FPS), path, "exportFps")
    raw_names = doc["facsNames"]
    if not raw_names or not all(isinstance(n, str) and n.strip() for n in raw_names):
        raise ClipError("facsNames must be a non-empty list of names", path=path, column="facsNames")
    names = [arkit_name(n) or n.strip() for n in raw_names]
    if len(set(names)) != len(names):
        raise ClipError("facsNames names a pose twice", path=path, column="facsNames")
    rows = doc["weightMat"]
    if not rows:
        raise ClipError("weightMat has no frames", path=path, column="weightMat")
    for key, expected in (("numPoses", len(names)), ("numFrames", len(rows))):
        if key in doc and doc[key] != expected:
            raise ClipError(f"{key} is {doc[key]!r} but the data holds {expected}", path=path, column=key)
    values = np.empty((len(rows), len(names)))
    for r, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != len(names):
            got = len(row) if isinstance(row, list) else type(row).__name__
            raise ClipError(f"expected {len(names)} weights, got {got}", path=path, row=r, column="weightMat")
        values[r] = [_number(v, path, r, names[k]) for k, v in enumerate(row)]
    return _take(names, values, np.arange(len(rows)) / rate, rate, "a2f", path)
