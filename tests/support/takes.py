"""The Live Link Face take the codec tests read (``tests/data/anim``), as a float32 array."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

ANIM = Path(__file__).resolve().parent.parent / "data" / "anim"


def llf_take(name: str = "llv_dao_decoded.csv") -> tuple[list[str], np.ndarray]:
    """Channel names (61) and values ``(frames, 61)`` float32 of a Live Link Face CSV
    (the ``Timecode`` and ``BlendShapeCount`` columns dropped)."""
    with open(ANIM / name, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0][2:], np.asarray([[float(x) for x in r[2:]] for r in rows[1:]], np.float32)
