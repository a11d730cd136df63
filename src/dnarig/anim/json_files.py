"""Reading the small JSON documents that configure animation (mapping tables, remap files):
one place that turns an unreadable or malformed file into a :class:`~dnarig.errors.ClipError`
naming it."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Union

from dnarig.errors import ClipError

__all__ = ["read_json"]


def read_json(path: Union[str, os.PathLike]) -> Any:
    """The JSON document at ``path``; :class:`ClipError` naming the file when it cannot be read
    or is not JSON."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ClipError(f"cannot read: {exc.strerror or exc}", path=path) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ClipError(f"not valid JSON: {exc}", path=path) from None
