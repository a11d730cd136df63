"""FACS action-unit takes: OpenFace 2 ``FeatureExtraction`` CSVs and py-feat CSVs.

**OpenFace 2**: columns ``frame, timestamp, confidence, success, ...`` (names may carry a
leading space) with intensities ``AU01_r`` ... ``AU45_r`` on 0..5; they become curves ``AU01``
... divided by 5. Rows with ``success`` 0 are dropouts. OpenFace writes ``timestamp`` steps of
1 ms when it does not know the video rate (image sequences); such stamps, like any rate over
240 fps, are replaced by ``frame`` at ``fps`` (default 30).

**py-feat**: ``AU01`` ... intensities on 0..1 and, from newer detectors, ARKit-style
shape columns (``jawOpen`` ...); time is ``approx_time`` (s) when present, else ``frame`` at
``fps`` (default 30). Rows without a face (NaN cells) are dropouts. A file holding several
clips (a ``clip`` or ``input`` column) is read as one take, the clips end to end one frame
step apart; ``meta["clips"]`` lists ``(name, first row)``.
"""

from __future__ import annotations

import os
import re
from typing import Optional, Union

import numpy as np

from dnarig.errors import ClipError
from dnarig.anim.take import Take
from dnarig.exchange.takes.arkit import DEFAULT_FPS
from dnarig.exchange.takes.names import arkit_name
from dnarig.exchange.takes.table import Table, read_table

__all__ = ["read_openface", "read_pyfeat", "OPENFACE_AU", "PYFEAT_AU", "MAX_PLAUSIBLE_FPS"]

PathLike = Union[str, os.PathLike]
OPENFACE_AU = re.compile(r"^AU(\d\d)_r$")
PYFEAT_AU = re.compile(r"^AU(\d\d)$")
MAX_PLAUSIBLE_FPS = 240.0
_OPENFACE_SCALE = 5.0


def _increasing(times: np.ndarray, table: Table, column: str) -> None:
    if np.isnan(times).any():
        k = int(np.argmax(np.isnan(times)))
        raise ClipError("missing time", path=table.path, row=table.lines[k], column=column)
    steps = np.diff(times)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0)) + 1
        raise ClipError("time does not increase", path=table.path, row=table.lines[k], column=column)


def _rate(times: np.ndarray) -> float:
    return round(1.0 / float(np.median(np.diff(times))), 3) if len(times) > 1 else DEFAULT_FPS


def read_openface(path: PathLike, data: bytes, fps: Optional[float] = None) -> Take:
    """An OpenFace 2 CSV (see the module docstring)."""
    table = read_table(path, data)
    aus = [h for h in table.header if OPENFACE_AU.match(h)]
    missing = [c for c in ("frame", "success") if not table.has(c)]
    if not aus or missing:
        raise ClipError(f"not an OpenFace 2 CSV: needs AU**_r and {', '.join(missing) or 'frame'} columns",
                        path=path, row=1)
    values = table.numbers(aus) / _OPENFACE_SCALE
    success = table.numbers(["success"])[:, 0]
    frames = table.numbers(["frame"])[:, 0]
    _increasing(frames, table, "frame")
    meta = {}
    times = table.numbers(["timestamp"])[:, 0] if table.has("timestamp") and fps is None else None
    if times is not None:
        _increasing(times, table, "timestamp")
        if len(times) > 1 and _rate(times) > MAX_PLAUSIBLE_FPS:
            meta["time"] = f"timestamp steps of {np.median(np.diff(times)):g} s replaced by frame at {DEFAULT_FPS:g} fps"
            times = None
    rate = fps or DEFAULT_FPS
    if times is None:
        times = (frames - frames[0]) / rate
    else:
        rate = _rate(times)
    valid = (success > 0) & ~np.isnan(values).any(axis=1)
    if not valid.any():
        raise ClipError("no frame was tracked (success is 0 everywhere)", path=path)
    names = tuple("AU" + OPENFACE_AU.match(a).group(1) for a in aus)
    return Take(names, values.astype(np.float32), times - times[0], valid, rate, "openface", os.fspath(path), meta)


def read_pyfeat(path: PathLike, data: bytes, fps: Optional[float] = None) -> Take:
    """A py-feat CSV (see the module docstring)."""
    table = read_table(path, data)
    aus = [h for h in table.header if PYFEAT_AU.match(h)]
    if not aus:
        raise ClipError("not a py-feat CSV: no AU01 ... columns", path=path, row=1)
    shapes = [h for h in table.header if arkit_name(h)]
    values = table.numbers(aus + shapes)
    names = tuple(aus) + tuple(arkit_name(h) for h in shapes)
    rate = fps or DEFAULT_FPS
    clip_col = next((c for c in ("clip", "input") if table.has(c)), None)
    labels = [row[table.header.index(clip_col)] for row in table.rows] if clip_col else [""] * len(table.rows)
    starts = [0] + [k for k in range(1, len(labels)) if labels[k] != labels[k - 1]]
    if table.has("approx_time") and fps is None:
        local, column = table.numbers(["approx_time"])[:, 0], "approx_time"
    elif table.has("frame"):
        local, column = table.numbers(["frame"])[:, 0] / rate, "frame"
    else:
        local, column = np.arange(len(table.rows)) / rate, "frame"
    times = np.empty(len(local))
    offset, step = 0.0, 1.0 / rate
    bounds = starts + [len(local)]
    for a, b in zip(bounds[:-1], bounds[1:]):
        seg = local[a:b]
        _increasing(seg, Table(table.path, table.header, table.rows[a:b], table.lines[a:b]), column)
        if b - a > 1:
            step = float(np.median(np.diff(seg)))
        times[a:b] = offset + seg - seg[0]
        offset = times[b - 1] + step
    if column != "approx_time" and len(times) > 1:
        rate = round(1.0 / step, 3)
    valid = ~np.isnan(values).any(axis=1)
    if not valid.any():
        raise ClipError("no frame has a detected face", path=path)
    meta = {"clips": [(labels[a], a) for a in starts]} if clip_col else {}
    return Take(names, values.astype(np.float32), times, valid, rate, "pyfeat", os.fspath(path), meta)
