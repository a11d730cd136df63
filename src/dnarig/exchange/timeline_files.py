"""Timeline files: JSON documents of layers (see :mod:`dnarig.anim.mix.spec` for the shape).

Clip layers name their clip by path, relative to the timeline file; the clips are read with
:func:`dnarig.exchange.clip_files.read_clip` (CSV or JSON), each once.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Union

from dnarig.anim.clip import Clip
from dnarig.anim.mix.spec import TimelineSpec, parse_timeline
from dnarig.errors import ClipError, TimelineError
from dnarig.exchange.clip_files import read_clip

__all__ = ["read_timeline"]


def read_timeline(path: Union[str, os.PathLike]) -> TimelineSpec:
    """Read and check the timeline at ``path`` and the clips it names; a problem raises
    :class:`TimelineError` naming the file and the JSON path."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise TimelineError(f"cannot read: {exc}", path=path) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TimelineError(f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}",
                            path=path, where="$") from None
    except RecursionError:
        raise TimelineError("not a timeline: JSON nested too deeply", path=path, where="$") from None
    clips: dict[Path, Clip] = {}

    def load_clip(ref: str, where: str) -> Clip:
        clip_path = (path.parent / ref).resolve()
        if clip_path not in clips:
            try:
                clips[clip_path] = read_clip(clip_path)
            except ClipError as exc:
                raise TimelineError(f"clip {ref!r}: {exc}", path=path, where=where) from None
        return clips[clip_path]

    return parse_timeline(doc, path=os.fspath(path), load_clip=load_clip)
