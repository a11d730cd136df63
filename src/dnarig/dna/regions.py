"""Face regions of GUI controls, from the MetaHuman naming convention.

MetaHuman GUI controls are named ``CTRL_<side>_<part>[_<detail>].<axis>`` (``side`` is
``L``, ``R`` or ``C``), e.g. ``CTRL_L_brow_raiseIn.ty`` or ``CTRL_C_jaw.ty``; a few have no
side (``CTRL_eyesAimFollowHead.ty``). The region comes from ``part``, except that a detail
starting with ``cheek`` (``CTRL_L_eye_cheekRaise.ty``) belongs to the cheeks.
"""

from __future__ import annotations

import re

__all__ = ["REGIONS", "control_region"]

#: regions in board order
REGIONS = ("brows", "eyes", "nose", "cheeks", "mouth", "jaw", "tongue", "neck", "head", "other")

# name-part prefixes (lower case) per region, checked in this order
_PREFIXES = (
    ("eye", "eyes"), ("brow", "brows"), ("forehead", "brows"),
    ("nose", "nose"), ("nasolabial", "nose"), ("cheek", "cheeks"),
    ("mouth", "mouth"), ("lip", "mouth"), ("teeth", "mouth"), ("tooth", "mouth"),
    ("jaw", "jaw"), ("chin", "jaw"), ("tongue", "tongue"), ("neck", "neck"), ("throat", "neck"),
    ("head", "head"), ("scalp", "head"),
)

_NAME = re.compile(r"^CTRL_(?:[LRC]_)?(?P<part>[A-Za-z0-9]+)(?:_(?P<detail>[A-Za-z0-9_]+))?(?:\.\w+)?$")


def _region_of(token: str) -> str:
    low = token.lower()
    for prefix, region in _PREFIXES:
        if low.startswith(prefix):
            return region
    return "other"


def control_region(name: str) -> str:
    """The face region (one of :data:`REGIONS`) of a GUI control name; ``"other"`` for a
    name outside the convention."""
    m = _NAME.match(name)
    if m is None:
        return "other"
    detail = m.group("detail") or ""
    if detail.lower().startswith("cheek"):
        return "cheeks"
    return _region_of(m.group("part"))
