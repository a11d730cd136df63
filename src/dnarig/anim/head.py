"""Head rotation of a take (Live Link Face ``headYaw``, ``headPitch``, ``headRoll``) as a joint
track: the rig's ``head`` joint turned, with everything under it, about its own pivot.

The face board has no head control (in Unreal the body's neck and head bones carry it), so the
angles are not GUI controls: :func:`head_motion` makes a :class:`HeadMotion` on the same frame grid
as :func:`dnarig.anim.mapping.map_take`'s clip (resampled, calibrated, filtered the same way; the
mapping table's ``"head"`` entry names the joint and the three curves), and
:func:`apply_head_motion` composes it into evaluated :class:`dnarig.Outputs` before deformation or
export (``export_glb(..., head=motion)``).

Angles are radians in Live Link Face's convention, the one its eye angles follow on the real
takes (``leftEyeYaw`` falls as ``eyeLookOutLeft`` rises, ``leftEyePitch`` rises with
``eyeLookDownLeft``): ``yaw > 0`` turns the face towards the subject's right, ``pitch > 0``
tips it down, ``roll > 0`` tilts the top of the head towards the subject's right shoulder
(Unreal's rotator, whose yaw and pitch agree with the two measured ones). In the rig's axes
(+x the subject's left, +y up, +z where the face looks) that is the rotation
``Rz(roll) @ Rx(pitch) @ Ry(-yaw)`` applied in world axes at the head joint.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Optional, Union

import numpy as np

from dnarig.anim.calibration import calibrate
from dnarig.anim.clip import Clip
from dnarig.anim.filters import apply_filter
from dnarig.anim.mapping import Mapping, default_mapping, load_mapping
from dnarig.anim.take import Take
from dnarig.dna.rotations import matrix_to_euler

__all__ = ["HEAD_CURVES", "HEAD_JOINT", "HeadMotion", "head_motion", "head_rotation_matrices", "apply_head_motion"]

#: the angles of :attr:`HeadMotion.angles`, in order (the bundled table reads Live Link Face's
#: ``headYaw``, ``headPitch``, ``headRoll``)
HEAD_CURVES = ("headYaw", "headPitch", "headRoll")
#: the joint a head motion turns by default (MetaHuman's head bone; the demo head and the
#: synthetic heads have it); a mapping's ``"head"`` entry may name another
HEAD_JOINT = "head"


@dataclass(frozen=True, eq=False)
class HeadMotion:
    """``angles (F, 3)`` float32 radians (yaw, pitch, roll; see the module docstring) at ``fps``,
    frame ``k`` at ``k / fps``, for the joint called ``joint``."""

    fps: float
    angles: np.ndarray
    joint: str = HEAD_JOINT

    def __post_init__(self) -> None:
        a = np.asarray(self.angles, np.float32)
        if a.ndim != 2 or a.shape[1] != 3 or not len(a):
            raise ValueError(f"head angles must have shape (frames, 3), got {a.shape}")
        object.__setattr__(self, "angles", a)

    @property
    def frame_count(self) -> int:
        return len(self.angles)


def head_motion(take: Take, fps: Optional[float] = None, mapping: Any = None, *,
                neutral: Union[str, int, None] = "auto", filter: str = "one-euro",
                fill: str = "linear") -> Optional[HeadMotion]:
    """The head rotation of ``take`` on the grid ``map_take(take, ..., fps=fps)`` uses, or
    ``None`` when the take has no head angles, they never move (head tracking off) or the
    mapping (the bundled table, a :class:`~dnarig.anim.mapping.Mapping` or a JSON path) has no
    ``"head"`` entry. The entry names the joint and the yaw, pitch and roll curves.
    ``neutral`` (``"auto"``: the median pose faces forward; a frame; ``"none"``) and
    ``filter`` act as in :func:`~dnarig.anim.mapping.map_take`."""
    table = default_mapping() if mapping is None else mapping if isinstance(mapping, Mapping) else load_mapping(mapping)
    if table.head is None:
        return None
    joint, curves = table.head
    present = {n.lower(): n for n in take.names}
    if not all(c.lower() in present for c in curves):
        return None
    names = tuple(present[c.lower()] for c in curves)
    regular = take.select(names).resample(fps, fill)
    if not np.ptp(regular.values, axis=0).any():
        return None
    angles = calibrate(regular, neutral, bipolar=names).apply(regular.values)
    filtered = apply_filter(Clip(regular.fps, HEAD_CURVES, angles), filter)
    return HeadMotion(regular.fps, filtered.values, joint)


def head_rotation_matrices(angles: np.ndarray) -> np.ndarray:
    """``(F, 3)`` yaw, pitch, roll radians -> ``(F, 3, 3)`` float64 column-vector rotations in
    the rig's axes (``Rz(roll) @ Rx(pitch) @ Ry(-yaw)``)."""
    a = np.asarray(angles, np.float64)
    yaw, pitch, roll = -a[:, 0], a[:, 1], a[:, 2]
    one, zero = np.ones_like(yaw), np.zeros_like(yaw)

    def rot(c, s, axis):
        m = {0: [[one, zero, zero], [zero, c, -s], [zero, s, c]],
             1: [[c, zero, s], [zero, one, zero], [-s, zero, c]],
             2: [[c, -s, zero], [s, c, zero], [zero, zero, one]]}[axis]
        return np.moveaxis(np.array(m), (0, 1), (-2, -1))

    return rot(np.cos(roll), np.sin(roll), 2) @ rot(np.cos(pitch), np.sin(pitch), 0) @ rot(np.cos(yaw), np.sin(yaw), 1)


def apply_head_motion(outputs: Any, rig: Any, motion: HeadMotion) -> Any:
    """``outputs`` (a :class:`dnarig.Outputs` of ``F`` frames, Euler-angle joints ``(F, J, 9)``,
    from ``rig``) with the head joint's rotation turned by ``motion`` (``F`` frames; a shorter
    motion holds its last frame): the new local rotation is ``P^T R P L``, with ``P`` the
    parent's rest world rotation, ``R`` the head rotation and ``L`` the joint's evaluated local
    rotation. Returns new Outputs; the rest are shared."""
    joints = np.asarray(outputs.joints)
    if joints.ndim != 3 or joints.shape[-1] != 9:
        raise ValueError("head motion needs Euler-angle joint outputs (F, J, 9): build the rig with rotation='euler'")
    skeleton = rig.skeleton
    names = list(rig.joint_names) if hasattr(rig, "joint_names") else None
    if names is None or motion.joint not in names:
        raise ValueError(f"the rig has no joint {motion.joint!r} to turn")
    j = names.index(motion.joint)
    frames = len(joints)
    take = np.minimum(np.arange(frames), motion.frame_count - 1)
    r = head_rotation_matrices(motion.angles[take])
    parent = int(skeleton.parents[j])
    p = skeleton.neutral_world_matrices()[parent, :3, :3] if parent >= 0 else np.eye(3)
    neutral = skeleton.neutral_rotations[j].astype(np.float64)
    local = skeleton.rotation_matrices(neutral + joints[:, j, 3:6])
    turned = p.T @ r @ p @ local
    euler = matrix_to_euler(np.swapaxes(turned, -1, -2), skeleton.rotation_sequence, skeleton.rotation_signs)
    euler = euler.astype(np.float64)
    if skeleton.rotation_in_degrees:
        euler = np.degrees(euler)
    out = joints.copy()
    out[:, j, 3:6] = euler - neutral
    return replace(outputs, joints=out)
