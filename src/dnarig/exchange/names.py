"""Names that survive importers with a length limit, Blender's above all: a bone, object,
mesh or shape-key name there holds at most 63 UTF-8 bytes and longer ones are cut, so two long
DNA names that share their first 63 bytes would collide. :func:`short_names` gives every name
that does not fit a unique shortened form; exporters keep the full name beside it."""

from __future__ import annotations

import hashlib
from typing import Sequence

__all__ = ["BLENDER_NAME_BYTES", "short_names"]

#: the most UTF-8 bytes of a Blender ID or shape-key name
BLENDER_NAME_BYTES = 63
_DIGEST = 8  # hex digits of the name's SHA-1 that make a shortened name unique


def _fit(text: str, limit: int) -> str:
    """The longest prefix of ``text`` whose UTF-8 encoding has at most ``limit`` bytes."""
    return text.encode("utf-8")[:limit].decode("utf-8", errors="ignore")


def short_names(names: Sequence[str], limit: int = BLENDER_NAME_BYTES) -> list[str]:
    """``names`` with each one longer than ``limit`` UTF-8 bytes replaced by as much of its
    start as fits, ``~`` and the first hex digits of its SHA-1: unique among the results (a
    clash, which would take a SHA-1 prefix collision, adds more digits) and stable across
    exports. Names that fit are kept as they are."""
    taken = {n for n in names if len(n.encode("utf-8")) <= limit}
    out = []
    for name in names:
        if len(name.encode("utf-8")) <= limit:
            out.append(name)
            continue
        digest = hashlib.sha1(name.encode("utf-8")).hexdigest()
        for width in range(_DIGEST, len(digest) + 1):
            short = _fit(name, limit - width - 1) + "~" + digest[:width]
            if short not in taken:
                break
        taken.add(short)
        out.append(short)
    return out
