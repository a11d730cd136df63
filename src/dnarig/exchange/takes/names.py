"""Canonical source-curve names: ARKit's 52 shapes in lowerCamel (``eyeBlinkLeft``), the head
and eye angles (``headYaw`` ... ``rightEyeRoll``) and FACS action units (``AU01``)."""

from __future__ import annotations

import re

__all__ = ["ARKIT_SHAPES", "ROTATIONS", "canonical", "arkit_name"]

ARKIT_SHAPES = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft",
    "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight", "jawForward", "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel",
    "mouthPucker", "mouthLeft", "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft",
    "mouthFrownRight", "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft", "mouthPressRight",
    "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight", "browDownLeft",
    "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight", "cheekPuff", "cheekSquintLeft",
    "cheekSquintRight", "noseSneerLeft", "noseSneerRight", "tongueOut",
)
#: head and eye angles of Live Link Face (radians)
ROTATIONS = ("headYaw", "headPitch", "headRoll", "leftEyeYaw", "leftEyePitch", "leftEyeRoll",
             "rightEyeYaw", "rightEyePitch", "rightEyeRoll")
_KNOWN = {n.lower(): n for n in ARKIT_SHAPES + ROTATIONS}
_SIDE = re.compile(r"_([LR])$")


def arkit_name(name: str):
    """The canonical ARKit / Live Link Face name ``name`` spells (any case; Apple's
    ``eyeBlink_L`` form too), or ``None``."""
    key = _SIDE.sub(lambda m: "Left" if m.group(1) == "L" else "Right", name.strip())
    return _KNOWN.get(key.lower())


def canonical(name: str) -> str:
    """``name`` in canonical form when it is a known ARKit or rotation name, else unchanged."""
    return arkit_name(name) or name.strip()
