"""Runtime reactions: events at a time ``at`` that start a layer with attack, hold and release.

``light`` (a bright light in the eyes: squint, lids down, brows down), ``startle`` (eyes wide,
brows up, jaw and neck tense, then a slow release) and ``emotion`` (crossfade to a named
expression, held until the next emotion event). Poses are MetaHuman GUI controls; a rig uses the
ones it has. Every reaction is additive over the layers below it, scaled by ``intensity``.
"""

from __future__ import annotations

import math
from typing import Mapping

__all__ = ["REACTIONS", "EMOTIONS", "reaction_pose"]


def _both(pose: Mapping[str, float]) -> dict:
    """``{S}`` expanded to both sides."""
    out = {}
    for name, v in pose.items():
        for side in (("L", "R") if "{S}" in name else ("",)):
            out[name.replace("{S}", side)] = v
    return out


#: reaction → (pose, attack, hold, release) defaults
REACTIONS = {
    "light": (_both({"CTRL_{S}_eye_squintInner.ty": 0.8, "CTRL_{S}_eye_blink.ty": 0.45,
                     "CTRL_{S}_eye_cheekRaise.ty": 0.35, "CTRL_{S}_eye_faceScrunch.ty": 0.25,
                     "CTRL_{S}_brow_down.ty": 0.6, "CTRL_{S}_brow_lateral.ty": 0.4,
                     "CTRL_{S}_eye_pupil.ty": -0.8, "CTRL_{S}_nose_wrinkleUpper.ty": 0.15}), 0.12, 1.0, 0.6),
    "startle": (_both({"CTRL_{S}_eye_blink.ty": -0.5, "CTRL_{S}_eye_eyelidU.ty": -0.4,
                       "CTRL_{S}_brow_raiseIn.ty": 0.8, "CTRL_{S}_brow_raiseOut.ty": 0.8,
                       "CTRL_C_jaw.ty": 0.15, "CTRL_{S}_mouth_stretch.ty": 0.5,
                       "CTRL_{S}_neck_stretch.ty": 0.6, "CTRL_{S}_mouth_cornerDepress.ty": 0.2}), 0.06, 0.3, 0.9),
    "emotion": ({}, 0.5, math.inf, 0.5),
}

#: named expressions for ``emotion`` events
EMOTIONS = {
    "neutral": {},
    "happy": _both({"CTRL_{S}_mouth_cornerPull.ty": 0.7, "CTRL_{S}_eye_cheekRaise.ty": 0.5,
                    "CTRL_{S}_eye_squintInner.ty": 0.2, "CTRL_{S}_brow_raiseOut.ty": 0.15,
                    "CTRL_{S}_eye_blink.ty": 0.15}),
    "sad": _both({"CTRL_{S}_brow_raiseIn.ty": 0.8, "CTRL_{S}_mouth_cornerDepress.ty": 0.6,
                  "CTRL_{S}_brow_down.ty": 0.1, "CTRL_{S}_eye_blink.ty": 0.2, "CTRL_{S}_jaw_ChinRaiseD.ty": 0.3}),
    "angry": _both({"CTRL_{S}_brow_down.ty": 0.9, "CTRL_{S}_brow_lateral.ty": 0.6,
                    "CTRL_{S}_eye_squintInner.ty": 0.4, "CTRL_{S}_nose_wrinkleUpper.ty": 0.3,
                    "CTRL_{S}_mouth_pressU.ty": 0.4, "CTRL_{S}_mouth_cornerDepress.ty": 0.3}),
    "surprised": _both({"CTRL_{S}_brow_raiseIn.ty": 0.9, "CTRL_{S}_brow_raiseOut.ty": 0.9,
                        "CTRL_{S}_eye_blink.ty": -0.3, "CTRL_C_jaw.ty": 0.3}),
    "afraid": _both({"CTRL_{S}_brow_raiseIn.ty": 0.9, "CTRL_{S}_brow_lateral.ty": 0.4,
                     "CTRL_{S}_eye_blink.ty": -0.4, "CTRL_{S}_mouth_stretch.ty": 0.6, "CTRL_C_jaw.ty": 0.1}),
    "disgusted": _both({"CTRL_{S}_nose_wrinkleUpper.ty": 0.8, "CTRL_{S}_mouth_upperLipRaise.ty": 0.6,
                        "CTRL_{S}_brow_down.ty": 0.5, "CTRL_{S}_eye_squintInner.ty": 0.3,
                        "CTRL_{S}_mouth_cornerDepress.ty": 0.3}),
}


def reaction_pose(kind: str, emotion: str = "neutral") -> dict:
    """The full-intensity pose of a reaction (of an emotion for ``kind == "emotion"``)."""
    return dict(EMOTIONS[emotion]) if kind == "emotion" else dict(REACTIONS[kind][0])
