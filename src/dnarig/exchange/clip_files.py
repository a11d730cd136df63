"""Clip files: CSV and JSON in, :class:`~dnarig.anim.clip.Clip` out, and back.

File formats
------------
**CSV** (``.csv``)::

    # fps=30
    # kind=gui
    frame,CTRL_C_jaw.ty,CTRL_L_mouth_corner.tx
    0,0,0
    1,0.25,-0.1

* Lines starting with ``#`` are comments. A comment ``# fps=<number>`` sets the frame rate and
  ``# kind=gui`` / ``# kind=raw`` the control space; other comments are ignored.
* The first non-comment line is the header: one control name per column. An optional first
  column named ``frame`` or ``time`` is an annotation, not a control; it is not read
  (frames are taken in row order, ``fps`` apart).
* Every following non-empty line is one frame with one number per column.

**JSON** (``.json``): ``{"fps": 30, "kind": "gui", "controls": {"CTRL_C_jaw.ty": [...], ...}}``
with one list per control, all of the same length (the frame count).

Frame rate and kind: an ``fps=`` / ``kind=`` argument of :func:`read_clip` wins over the file;
without either the defaults are 30 fps and ``"gui"``.

Bad input raises :class:`ClipError` naming the file, the row (1-based line number for CSV,
0-based frame index for JSON) and the column (control name).
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Optional, Union

import numpy as np

from dnarig.anim.clip import DEFAULT_FPS, Clip, is_float32
from dnarig.dna.io import atomic_write
from dnarig.exchange.clip_npz import read_npz_clip, write_npz_clip
from dnarig.exchange.dnaclip import read_dnaclip, write_dnaclip
from dnarig.errors import ClipError

__all__ = ["read_clip", "write_clip"]

PathLike = Union[str, os.PathLike]

#: binary clip formats: suffix -> (reader, writer)
_BINARY = {".npz": (read_npz_clip, write_npz_clip),
           ".dnaclip": (lambda path: read_dnaclip(path).to_clip(), write_dnaclip)}
_FORMATS = ".csv, .json, .npz or .dnaclip"
#: header names of an optional first CSV column that is not a control
_INDEX_COLUMNS = ("frame", "time")


# ---------------------------------------------------------------------------------- reading


def _number(text: str, path: PathLike, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ClipError(f"{text.strip()!r} is not a number", path=path, row=row, column=column) from None
    if not is_float32(value):
        raise ClipError(f"{text.strip()!r} is not a finite float32 number", path=path, row=row, column=column)
    return value


def _csv_settings(comment: str, path: PathLike, row: int, settings: dict) -> None:
    """Pick ``fps=`` and ``kind=`` out of one comment line (without its ``#``)."""
    key, sep, value = comment.strip().partition("=")
    key, value = key.strip().lower(), value.strip()
    if not sep or key not in ("fps", "kind"):
        return
    if key == "fps":
        settings["fps"] = _number(value, path, row, "fps")
    else:
        settings["kind"] = value


def _read_csv(path: PathLike, text: str) -> tuple[dict, tuple, np.ndarray]:
    settings: dict = {}
    header: Optional[list] = None
    rows: list = []
    for line_no, line in enumerate(io.StringIO(text), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            _csv_settings(stripped[1:], path, line_no, settings)
            continue
        cells = next(csv.reader([stripped]))
        if header is None:
            header = [c.strip() for c in cells]
            skip = 1 if header and header[0].lower() in _INDEX_COLUMNS else 0
            if any(not c for c in header):
                raise ClipError("empty control name in the header", path=path, row=line_no)
            continue
        if len(cells) != len(header):
            raise ClipError(f"expected {len(header)} values like the header, got {len(cells)}",
                            path=path, row=line_no)
        rows.append([_number(c, path, line_no, header[k]) for k, c in enumerate(cells) if k >= skip])
    if header is None:
        raise ClipError("no header row of control names", path=path)
    if not rows:
        raise ClipError("no frames after the header", path=path)
    names = tuple(header[skip:])
    return settings, names, np.asarray(rows, np.float32).reshape(len(rows), len(names))


def _read_json(path: PathLike, text: str) -> tuple[dict, tuple, np.ndarray]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ClipError(f"not valid JSON: {exc.msg}", path=path, row=exc.lineno) from None
    except RecursionError:
        raise ClipError("not a clip: JSON nested too deeply", path=path) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("controls"), dict):
        raise ClipError('expected an object with a "controls" object of name -> list of values', path=path)
    settings = {k: doc[k] for k in ("fps", "kind") if k in doc}
    if "fps" in settings and (isinstance(settings["fps"], bool) or not isinstance(settings["fps"], (int, float))):
        raise ClipError(f"fps must be a number, got {settings['fps']!r}", path=path, column="fps")
    controls = doc["controls"]
    names = tuple(controls)
    for name, series in controls.items():
        if not isinstance(series, list):
            raise ClipError("expected a list of values, one per frame", path=path, column=name)
    frames = max((len(v) for v in controls.values()), default=0)
    if frames == 0:
        raise ClipError("no frames: every control needs a list of at least one value", path=path)
    columns = []
    for name, series in controls.items():
        if len(series) != frames:
            raise ClipError(f"has {len(series)} frames, another control has {frames}", path=path, column=name)
        for frame, v in enumerate(series):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ClipError(f"{v!r} is not a number", path=path, row=frame, column=name)
            if not is_float32(v):
                raise ClipError(f"{v!r} is not a finite float32 number", path=path, row=frame, column=name)
        columns.append(series)
    return settings, names, np.asarray(columns, np.float32).reshape(len(names), frames).T


def read_clip(path: PathLike, *, fps: Optional[float] = None, kind: Optional[str] = None) -> Clip:
    """Read a clip from ``.csv`` or ``.json`` (see the module docstring for both formats),
    ``.npz`` (:mod:`dnarig.exchange.clip_npz`) or ``.dnaclip`` (:mod:`dnarig.exchange.dnaclip`).

    ``fps`` and ``kind`` override what the file says; without either, 30 fps and ``"gui"``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in _BINARY:
        clip = _BINARY[suffix][0](path)
        return Clip(clip.fps if fps is None else fps, clip.names, clip.values, clip.kind if kind is None else kind)
    if suffix not in (".csv", ".json"):
        raise ClipError(f"unknown clip format {suffix!r}: expected {_FORMATS}", path=path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ClipError(f"cannot read: {exc}", path=path) from None
    settings, names, values = (_read_csv if suffix == ".csv" else _read_json)(path, text)
    chosen_fps = fps if fps is not None else settings.get("fps", DEFAULT_FPS)
    chosen_kind = kind if kind is not None else settings.get("kind", "gui")
    try:
        return Clip(chosen_fps, names, values, chosen_kind)
    except ClipError as exc:
        raise ClipError(exc.reason, path=path, row=exc.row, column=exc.column) from None


# ---------------------------------------------------------------------------------- writing

def write_clip(clip: Clip, path: PathLike) -> Path:
    """Write ``clip`` as ``.csv`` (with ``# fps=`` / ``# kind=`` comments and a ``frame``
    column), ``.json``, ``.npz`` or ``.dnaclip`` (lossless), atomically; float32 values
    round-trip exactly. Returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in _BINARY:
        return _BINARY[suffix][1](clip, path)
    if suffix == ".csv":
        buf = io.StringIO()
        buf.write(f"# fps={clip.fps!r}\n# kind={clip.kind}\n")
        csv.writer(buf, lineterminator="\n").writerow(("frame",) + clip.names)
        table = np.column_stack([np.arange(clip.frame_count), clip.values.astype(np.float64)])
        np.savetxt(buf, table, fmt=["%d"] + ["%.9g"] * len(clip.names), delimiter=",")
        data = buf.getvalue()
    elif suffix == ".json":
        # str() of a float32 is its shortest round-tripping decimal
        doc = {"fps": clip.fps, "kind": clip.kind,
               "controls": {name: [float(str(v)) for v in col] for name, col in zip(clip.names, clip.values.T)}}
        data = json.dumps(doc, indent=1) + "\n"
    else:
        raise ClipError(f"unknown clip format {suffix!r}: expected {_FORMATS}", path=path)
    atomic_write(path, data.encode("utf-8"))
    return path


