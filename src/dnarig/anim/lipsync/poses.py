"""Viseme poses on MetaHuman's face-board (GUI) controls, and how strongly each viseme holds
each articulator.

Three channels move separately, as in JALI (Edwards et al., 2016): the **jaw** (its opening
scaled by loudness), the **lips** (closure, rounding, spreading, lip-teeth contact) and the
**tongue**. Every viseme has a target on each channel's controls and a dominance per channel
for the coarticulation of :mod:`dnarig.anim.lipsync.coarticulation`: bilabials (``PP``) and
labiodentals (``FF``) hold the lips hard and briefly; alveolars and velars hold the tongue but
leave the lips to their neighbours; rounded vowels reach back in time (anticipatory rounding).

Names are MetaHuman's GUI controls; ``{S}`` stands for both sides (``L``, ``R``). A rig
without some of them simply does not get those curves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

__all__ = ["CHANNELS", "Dominance", "VISEME_POSES", "VISEME_DOMINANCE", "LIP_CLOSING_CONTROLS",
           "JAW_OPEN_CONTROL", "channel_of", "expand_sides"]

CHANNELS = ("jaw", "lips", "tongue")
JAW_OPEN_CONTROL = "CTRL_C_jaw.ty"
#: the controls that press the lips together (the ``PP`` closure)
LIP_CLOSING_CONTROLS = ("CTRL_{S}_mouth_lipsTogetherU.ty", "CTRL_{S}_mouth_lipsTogetherD.ty")

_CLOSE = {"CTRL_{S}_mouth_lipsTogetherU.ty": 1.0, "CTRL_{S}_mouth_lipsTogetherD.ty": 1.0,
          "CTRL_{S}_mouth_pressU.ty": 0.25, "CTRL_{S}_mouth_pressD.ty": 0.25}
_ROUND = {"CTRL_{S}_mouth_purseU.ty": 1.0, "CTRL_{S}_mouth_purseD.ty": 1.0,
          "CTRL_{S}_mouth_funnelU.ty": 1.0, "CTRL_{S}_mouth_funnelD.ty": 1.0}
_SPREAD = {"CTRL_{S}_mouth_stretch.ty": 1.0, "CTRL_{S}_mouth_cornerPull.ty": 0.5}


def _scaled(pose: Mapping[str, float], k: float) -> dict:
    return {name: value * k for name, value in pose.items()}


#: viseme -> {GUI control: target}; controls a viseme does not name have target 0
VISEME_POSES: dict[str, dict[str, float]] = {
    "sil": {},
    "PP": {JAW_OPEN_CONTROL: 0.02, **_CLOSE},
    "FF": {JAW_OPEN_CONTROL: 0.08, "CTRL_{S}_mouth_lipBiteD.ty": 0.7, "CTRL_{S}_mouth_upperLipRaise.ty": 0.25},
    "TH": {JAW_OPEN_CONTROL: 0.15, "CTRL_C_tongue_inOut.ty": 0.45, "CTRL_C_tongue_tip.ty": 0.3},
    "DD": {JAW_OPEN_CONTROL: 0.15, "CTRL_C_tongue_tip.ty": 0.8, "CTRL_C_tongue.ty": 0.2},
    "kk": {JAW_OPEN_CONTROL: 0.2, "CTRL_C_tongue.ty": 0.7, "CTRL_C_tongue_tip.ty": -0.3},
    "CH": {JAW_OPEN_CONTROL: 0.1, **_scaled(_ROUND, 0.45), "CTRL_C_tongue.ty": 0.5, "CTRL_C_tongue_tip.ty": 0.4},
    "SS": {JAW_OPEN_CONTROL: 0.05, **_scaled(_SPREAD, 0.35), "CTRL_C_tongue_tip.ty": 0.45},
    "nn": {JAW_OPEN_CONTROL: 0.15, "CTRL_C_tongue_tip.ty": 0.9, "CTRL_C_tongue.ty": 0.2},
    "RR": {JAW_OPEN_CONTROL: 0.15, **_scaled(_ROUND, 0.35), "CTRL_C_tongue_roll.ty": 0.5, "CTRL_C_tongue.ty": 0.3},
    "aa": {JAW_OPEN_CONTROL: 0.6, "CTRL_{S}_mouth_lowerLipDepress.ty": 0.25},
    "E": {JAW_OPEN_CONTROL: 0.4, **_scaled(_SPREAD, 0.45)},
    "ih": {JAW_OPEN_CONTROL: 0.2, **_scaled(_SPREAD, 0.6), "CTRL_C_tongue.ty": 0.25},
    "oh": {JAW_OPEN_CONTROL: 0.4, **_scaled(_ROUND, 0.6)},
    "ou": {JAW_OPEN_CONTROL: 0.15, **_scaled(_ROUND, 0.9)},
}


@dataclass(frozen=True)
class Dominance:
    """How strongly (``alpha``) a viseme holds a channel, and how fast that hold fades before
    (``rate_before``, 1/s: anticipation) and after (``rate_after``: carry-over) its span."""

    alpha: float
    rate_before: float
    rate_after: float


def _d(jaw: float, lips: float, tongue: float, before: float = 18.0, after: float = 25.0,
       lips_before: float | None = None) -> dict[str, Dominance]:
    return {"jaw": Dominance(jaw, before, after),
            "lips": Dominance(lips, before if lips_before is None else lips_before, after),
            "tongue": Dominance(tongue, before, after)}


#: viseme -> channel -> dominance
VISEME_DOMINANCE: dict[str, dict[str, Dominance]] = {
    "sil": _d(1.0, 1.0, 1.0, 25.0, 25.0),
    "PP": _d(6.0, 20.0, 0.5, 40.0, 60.0),
    "FF": _d(4.0, 15.0, 0.5, 40.0, 50.0),
    "TH": _d(3.0, 1.5, 15.0, 30.0, 40.0),
    "DD": _d(2.0, 0.8, 12.0, 30.0, 40.0),
    "kk": _d(2.0, 0.5, 10.0, 30.0, 40.0),
    "CH": _d(3.0, 8.0, 8.0, 30.0, 40.0),
    "SS": _d(5.0, 4.0, 10.0, 30.0, 40.0),
    "nn": _d(2.0, 0.8, 12.0, 30.0, 40.0),
    "RR": _d(2.0, 5.0, 6.0, 25.0, 35.0),
    "aa": _d(4.0, 2.0, 1.0),
    "E": _d(4.0, 3.0, 1.0),
    "ih": _d(3.0, 3.0, 1.0),
    "oh": _d(4.0, 6.0, 1.0, lips_before=10.0),
    "ou": _d(3.0, 8.0, 1.0, lips_before=8.0),
}


def expand_sides(name: str) -> tuple[str, ...]:
    """``CTRL_{S}_x`` -> ``(CTRL_L_x, CTRL_R_x)``; other names as they are."""
    return tuple(name.replace("{S}", s) for s in "LR") if "{S}" in name else (name,)


def channel_of(name: str) -> str:
    """The channel (``jaw``, ``lips`` or ``tongue``) a GUI control belongs to."""
    if "tongue" in name:
        return "tongue"
    if "_jaw" in name:
        return "jaw"
    return "lips"
