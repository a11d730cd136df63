"""Animation clips: control values per frame, read from CSV or JSON and evaluated on a rig.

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
import math
import os
from collections import Counter
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from .errors import DNAError
from .io import atomic_write

__all__ = ["Clip", "ClipError", "read_clip", "write_clip", "evaluate_clip", "DEFAULT_FPS", "KINDS"]

PathLike = Union[str, os.PathLike]

DEFAULT_FPS = 30.0
KINDS = ("gui", "raw")
#: header names of an optional first CSV column that is not a control
_INDEX_COLUMNS = ("frame", "time")


class ClipError(DNAError):
    """A clip file or a clip's contents are unusable; ``path``, ``row`` and ``column`` say where."""

    def __init__(self, message: str, *, path: Optional[PathLike] = None, row: Optional[int] = None,
                 column: Optional[str] = None) -> None:
        self.path = None if path is None else os.fspath(path)
        self.row, self.column, self.reason = row, column, message
        where = [p for p in (self.path,
                             None if row is None else f"row {row}",
                             None if column is None else f"column {column!r}") if p]
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


@dataclass(frozen=True, eq=False)
class Clip:
    """Values of named controls over ``F`` frames: ``values (F, len(names))`` float32.

    ``kind`` says whether the names are GUI or raw controls. Construction checks the shapes,
    that names are unique, that ``fps`` is positive and that every value is finite."""

    fps: float
    names: tuple[str, ...]
    values: np.ndarray
    kind: str = "gui"

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(str(n) for n in self.names))
        object.__setattr__(self, "values", np.asarray(self.values, np.float32))
        object.__setattr__(self, "fps", float(self.fps) if _is_float32(self.fps) else math.nan)
        if self.kind not in KINDS:
            raise ClipError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise ClipError(f"fps must be a positive number, got {self.fps}")
        if self.values.ndim != 2 or self.values.shape[1] != len(self.names):
            raise ClipError(f"values must have shape (frames, {len(self.names)}), got {self.values.shape}")
        if self.values.shape[0] == 0:
            raise ClipError("a clip needs at least one frame")
        duplicates = sorted(n for n, count in Counter(self.names).items() if count > 1)
        if duplicates:
            raise ClipError(f"control names appear more than once: {', '.join(duplicates)}")
        bad = np.argwhere(~np.isfinite(self.values))
        if len(bad):
            frame, col = (int(x) for x in bad[0])
            raise ClipError(f"value {self.values[frame, col]} is not finite", row=frame, column=self.names[col])

    @property
    def frame_count(self) -> int:
        return self.values.shape[0]

    @property
    def times(self) -> np.ndarray:
        """Time of each frame in seconds, ``(F,)`` float32 (frame ``k`` at ``k / fps``)."""
        return (np.arange(self.frame_count, dtype=np.float64) / self.fps).astype(np.float32)

    def to_controls(self, rig: Any) -> np.ndarray:
        """The clip as the rig's full control vector per frame, ``(F, n)`` float32 with ``n``
        its GUI (or raw) control count; controls the clip does not name stay 0. Raises
        :class:`ClipError` listing every name the rig does not know."""
        rig_names = rig.gui_names if self.kind == "gui" else rig.raw_names
        index = {n: i for i, n in enumerate(rig_names)}
        unknown = [n for n in self.names if n not in index]
        if unknown:
            raise ClipError(f"{len(unknown)} {self.kind} control(s) the rig does not have: {', '.join(unknown)}")
        out = np.zeros((self.frame_count, len(rig_names)), np.float32)
        out[:, [index[n] for n in self.names]] = self.values
        return out


# ---------------------------------------------------------------------------------- reading

_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _is_float32(value: "int | float") -> bool:
    """Whether ``value`` is finite and within float32's range (huge ints included)."""
    try:
        return math.isfinite(value) and abs(value) <= _FLOAT32_MAX
    except OverflowError:
        return False


def _number(text: str, path: PathLike, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ClipError(f"{text.strip()!r} is not a number", path=path, row=row, column=column) from None
    if not _is_float32(value):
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
            if not _is_float32(v):
                raise ClipError(f"{v!r} is not a finite float32 number", path=path, row=frame, column=name)
        columns.append(series)
    return settings, names, np.asarray(columns, np.float32).reshape(len(names), frames).T


def read_clip(path: PathLike, *, fps: Optional[float] = None, kind: Optional[str] = None) -> Clip:
    """Read a clip from ``.csv`` or ``.json`` (see the module docstring for both formats).

    ``fps`` and ``kind`` override what the file says; without either, 30 fps and ``"gui"``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".json"):
        raise ClipError(f"unknown clip format {suffix!r}: expected .csv or .json", path=path)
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
    column) or ``.json``, atomically; float32 values round-trip exactly. Returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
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
        raise ClipError(f"unknown clip format {suffix!r}: expected .csv or .json", path=path)
    atomic_write(path, data.encode("utf-8"))
    return path


# ---------------------------------------------------------------------------------- evaluation

def evaluate_clip(rig: Any, clip: Clip, lod: int = 0, progress: bool = False, chunk_size: int = 256) -> Any:
    """Evaluate every frame of ``clip`` on ``rig`` (a :class:`dnarig.Rig`) at ``lod``.

    Frames go through ``rig.evaluate`` ``chunk_size`` at a time (bounded memory, a tqdm
    progress bar when ``progress`` is true); frames are independent, so the result equals
    one call over all frames. Returns :class:`dnarig.Outputs` with a leading frame axis."""
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be at least 1, got {chunk_size}")
    from tqdm import tqdm

    controls = clip.to_controls(rig)
    parts = []
    with tqdm(total=clip.frame_count, unit="frame", desc="evaluating clip", disable=not progress) as bar:
        for s in range(0, clip.frame_count, chunk_size):
            chunk = controls[s:s + chunk_size]
            parts.append(rig.evaluate(gui=chunk, raw=rig.rest_raw, lod=lod) if clip.kind == "gui"
                         else rig.evaluate(raw=chunk, lod=lod))
            bar.update(len(controls[s:s + chunk_size]))
    first = parts[0]
    return type(first)(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                          for f in fields(first)})
