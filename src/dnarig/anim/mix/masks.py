"""Masks: which controls a layer writes, by face region and side or by explicit names.

Regions and sides come from the MetaHuman naming (:func:`dnarig.dna.regions.control_region`):
``CTRL_<side>_<part>...`` with side ``L``, ``R`` or ``C``; a name without a side
(``CTRL_neck_throatUpDown.ty``) counts as ``C``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from dnarig.dna.regions import control_region

__all__ = ["MASK_REGIONS", "SIDES", "Mask", "control_side", "mask_region"]

#: the region names a mask accepts
MASK_REGIONS = ("brow", "eye", "nose", "cheek", "mouth", "jaw", "tongue", "neck", "head")
SIDES = ("L", "R", "C")

_SIDE = re.compile(r"^CTRL_([LRC])_")


def control_side(name: str) -> str:
    """``"L"``, ``"R"`` or ``"C"`` of a control name (``"C"`` when it names no side)."""
    m = _SIDE.match(name)
    return m.group(1) if m else "C"


def mask_region(name: str) -> Optional[str]:
    """The mask region (one of :data:`MASK_REGIONS`) of a control name, or ``None``."""
    region = control_region(name)
    singular = region[:-1] if region.endswith("s") else region
    return singular if singular in MASK_REGIONS else None


@dataclass(frozen=True)
class Mask:
    """``regions`` × ``sides`` (``None``: every one) plus explicit ``controls``. A mask with
    neither regions nor sides selects only its ``controls``; :data:`EVERYTHING` selects all."""

    regions: Optional[tuple] = None
    sides: Optional[tuple] = None
    controls: tuple = ()
    everything: bool = False

    def select(self, names: Sequence[str]) -> np.ndarray:
        """Boolean ``(len(names),)``: which of ``names`` the mask keeps."""
        if self.everything:
            return np.ones(len(names), bool)
        by_region = self.regions is not None or self.sides is not None
        regions = set(MASK_REGIONS if self.regions is None else self.regions)
        sides = set(SIDES if self.sides is None else self.sides)
        explicit = set(self.controls)
        return np.array([n in explicit or (by_region and mask_region(n) in regions and control_side(n) in sides)
                         for n in names], bool)


Mask.EVERYTHING = Mask(everything=True)  # type: ignore[attr-defined]
