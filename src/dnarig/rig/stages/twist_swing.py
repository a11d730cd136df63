"""Twist and swing (``riglogic-eval.md`` 7.6): output joints whose rotation is a blended twist
or swing part of one input quaternion read from four controls.

Every swing is a set-up; a twist joins the first set-up whose swing reads exactly its four
input controls (replacing a twist merged there before), otherwise it is a set-up of its own.
Per evaluation, for every set-up in order and for all frames at once:

* swing: ``T = twistOf(q, swing axis)``, ``S = q T^-1``; each swing output gets
  ``T^-1 slerp(S^-1, 1, w)``;
* twist: ``slerp(X, 1, w)`` with ``X = T^-1`` of the swing when merged, but ``X = twistOf(q,
  twist axis)`` itself when stand-alone (the reference's asymmetry, reproduced).

The results *overwrite* the rotation slots of the output joints (Euler angles in the DNA
unit, or the quaternion), at every LOD; a later write to the same joint wins.

Degenerate inputs follow the reference's float32 arithmetic: a twist part with squared
length exactly 0 becomes the identity, but a zero input quaternion makes ``S^-1`` a 0/0, so
the swing outputs are NaN (in Euler mode ``q2e`` then takes its gimbal-lock branch, so one of
the outer angles is 0 and the others NaN); NaN inputs propagate as NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from dnarig.dna.model import DNA, TwistSwingSetup
from dnarig.dna.rotations import RAD2DEG, quaternion_multiply, quaternion_to_euler, slerp
from dnarig.rig.stages.base import F32, Frame, Layout

_IDENTITY = np.array([0, 0, 0, 1], F32)


def twist_of(q: np.ndarray, axis: int) -> np.ndarray:
    """The twist of ``q`` (..., 4) about ``axis`` (0 x, 1 y, 2 z): the axis component and
    ``w`` kept, the other two zeroed, normalised; identity where the squared length is 0."""
    q = np.asarray(q, F32)
    t = np.zeros_like(q)
    t[..., axis] = q[..., axis]
    t[..., 3] = q[..., 3]
    norm2 = t[..., axis] * t[..., axis] + t[..., 3] * t[..., 3]
    zero = norm2 == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = t * (F32(1) / np.sqrt(norm2))[..., None]
    if zero.any():
        t[zero] = _IDENTITY
    return t


def inverse(q: np.ndarray) -> np.ndarray:
    """``conjugate(q) * (1 / |q|^2)``: the reciprocal is taken once and multiplied in, which is
    what reproduces the reference's bits (dividing each component differs in the last ulp)."""
    q = np.asarray(q, F32)
    norm2 = q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return (q * np.array([-1, -1, -1, 1], F32)) * (F32(1) / norm2)[..., None]


@dataclass(frozen=True)
class _Outputs:
    """The output joints of one twist or swing with their blend weights."""

    joints: np.ndarray  # (K,) joint indices
    weights: np.ndarray  # (K,) float32

    @classmethod
    def of(cls, setup: TwistSwingSetup, joint_count: int) -> "_Outputs":
        j = np.asarray(setup.output_joint_indices, np.intp)
        w = np.asarray(setup.blend_weights, F32)
        k = min(len(j), len(w))
        j, w = j[:k], w[:k]
        keep = j < joint_count  # the reference would write past its buffer
        return cls(j[keep], w[keep])


@dataclass(frozen=True)
class _Setup:
    inputs: np.ndarray  # (4,) control indices x, y, z, w
    swing_axis: Optional[int]  # None: no swing
    swing: Optional[_Outputs]
    twist_axis: Optional[int]  # the twist's own axis (used only when stand-alone)
    twist: Optional[_Outputs]


class TwistSwing:
    """The compiled twist/swing set-ups of a rig."""

    def __init__(self, setups: list[_Setup], layout: Layout) -> None:
        self.setups = setups
        self.layout = layout

    @classmethod
    def build(cls, dna: DNA, layout: Layout) -> Optional["TwistSwing"]:
        """The stage, or ``None`` when the DNA has no twist or swing."""
        ts = dna.twist_swing
        if ts is None or not (len(ts.twists) or len(ts.swings)):
            return None
        joints = layout.joints
        swings: list[dict] = []
        for s in ts.swings:
            swings.append(dict(inputs=np.asarray(s.input_control_indices, np.intp), swing_axis=int(s.twist_axis),
                               swing=_Outputs.of(s, joints), twist_axis=None, twist=None))
        alone: list[dict] = []
        for t in ts.twists:
            inputs = np.asarray(t.input_control_indices, np.intp)
            host = next((s for s in swings if np.array_equal(s["inputs"], inputs)), None)
            if host is None:
                alone.append(dict(inputs=inputs, swing_axis=None, swing=None, twist_axis=int(t.twist_axis),
                                  twist=_Outputs.of(t, joints)))
            else:
                host["twist_axis"], host["twist"] = int(t.twist_axis), _Outputs.of(t, joints)
        setups = [_Setup(**d) for d in swings + alone if len(d["inputs"]) == 4]
        return cls(setups, layout) if setups else None

    def output_joints(self) -> np.ndarray:
        """Every joint a set-up writes (sorted, distinct)."""
        parts = [o.joints for s in self.setups for o in (s.swing, s.twist) if o is not None]
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.intp)

    def run(self, frame: Frame, lod: int) -> None:
        """Overwrite the rotation of every output joint (``lod`` is ignored, as in the reference).

        The per-set-up decompositions are cheap; the slerps, products and Euler conversions of
        all output joints then run as one batch, in set-up order (a later write wins)."""
        v = frame.controls
        sources, lefts, joints, weights, swing = [], [], [], [], []
        for s in self.setups:
            q = v[:, s.inputs]  # (N, 4), not normalised
            if s.swing is not None:
                inv_t = inverse(twist_of(q, s.swing_axis))
                with np.errstate(divide="ignore", invalid="ignore"):
                    inv_s = inverse(quaternion_multiply(q, inv_t))
                k = len(s.swing.joints)
                sources.append(np.repeat(inv_s[:, None, :], k, axis=1))
                lefts.append(np.repeat(inv_t[:, None, :], k, axis=1))
                joints.append(s.swing.joints)
                weights.append(s.swing.weights)
                swing.append(np.ones(k, bool))
                twist = inv_t
            else:
                twist = twist_of(q, s.twist_axis)
            if s.twist is not None:
                k = len(s.twist.joints)
                sources.append(np.repeat(twist[:, None, :], k, axis=1))
                lefts.append(np.broadcast_to(_IDENTITY, (len(v), k, 4)))
                joints.append(s.twist.joints)
                weights.append(s.twist.weights)
                swing.append(np.zeros(k, bool))
        if not joints:
            return
        w = np.concatenate(weights)
        with np.errstate(divide="ignore", invalid="ignore"):
            blended = slerp(np.concatenate(sources, axis=1), _IDENTITY, w[None, :])
            swung = quaternion_multiply(np.concatenate(lefts, axis=1), blended)
        result = np.where(np.concatenate(swing)[None, :, None], swung, blended)
        self._write(frame, np.concatenate(joints), result)

    def _write(self, frame: Frame, joints: np.ndarray, q: np.ndarray) -> None:
        """Assign rotations ``q`` (N, K, 4) to ``joints`` (K,); the last of duplicates wins."""
        if not len(joints):
            return
        lay = self.layout
        _, last = np.unique(joints[::-1], return_index=True)
        keep = np.sort(len(joints) - 1 - last)
        joints, q = joints[keep], q[:, keep]
        base = joints * lay.attributes + 3
        if lay.quaternion:
            frame.joints[:, base[:, None] + np.arange(4)] = q
        else:
            e = quaternion_to_euler(q, lay.rotation_sequence, lay.rotation_sign)
            frame.joints[:, base[:, None] + np.arange(3)] = e * RAD2DEG if lay.degrees else e
