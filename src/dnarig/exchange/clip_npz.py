"""Clips as ``.npz``: ``names`` ``(curves,)`` str, ``values`` ``(frames, curves)`` float32,
``fps`` (a scalar) and ``kind`` (``"gui"`` or ``"raw"``), as numpy writes them (no pickles)."""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path
from typing import Union

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.dna.io import atomic_write
from dnarig.errors import ClipError

__all__ = ["read_npz_clip", "write_npz_clip"]

PathLike = Union[str, os.PathLike]
_KEYS = ("names", "values", "fps", "kind")


def read_npz_clip(path: PathLike) -> Clip:
    """Read a clip ``.npz``; a missing or ill-typed array raises :class:`ClipError` naming it."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in _KEYS if k not in npz.files]
            if missing:
                raise ClipError(f"missing array(s) {', '.join(missing)}: a clip .npz holds {', '.join(_KEYS)}",
                                path=path)
            arrays = {k: npz[k] for k in _KEYS}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ClipError(f"not a readable .npz: {exc}", path=path) from None
    names, values, fps, kind = (arrays[k] for k in _KEYS)
    if names.dtype.kind != "U" or names.ndim != 1:
        raise ClipError(f"names must be a 1-D array of strings, got {names.dtype} {names.shape}", path=path,
                        column="names")
    if values.dtype.kind != "f" or values.ndim != 2:
        raise ClipError(f"values must be a 2-D float array, got {values.dtype} {values.shape}", path=path,
                        column="values")
    if fps.shape != () or fps.dtype.kind not in "fiu" or kind.shape != () or kind.dtype.kind != "U":
        raise ClipError("fps must be a number and kind a string (0-d arrays)", path=path)
    try:
        return Clip(float(fps), tuple(names.tolist()), values.astype(np.float32), str(kind))
    except ClipError as exc:
        raise ClipError(exc.reason, path=path, row=exc.row, column=exc.column) from None


def write_npz_clip(clip: Clip, path: PathLike) -> Path:
    """Write ``clip`` as a compressed ``.npz`` atomically; returns the path."""
    buf = io.BytesIO()
    np.savez_compressed(buf, names=np.asarray(clip.names, dtype=str), values=clip.values,
                        fps=np.float64(clip.fps), kind=np.asarray(clip.kind))
    atomic_write(Path(path), buf.getvalue())
    return Path(path)
