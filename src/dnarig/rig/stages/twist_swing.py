"""Twist and swing (``riglogic-eval.md`` 7.6): output joints whose rotation is a blended twist
or swing part of one input quaternion read from four controls.

Every swing is a set-up; a twist joins the first set-up whose swing reads exactly its four
input controls (replacing a twist merged there before), otherwise it is a set-up of its own.
Per frame, for every set-up in order (compiled: :mod:`dnarig.rig.twist_swing_kernels`):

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
from dnarig.rig import twist_swing_kernels
from dnarig.rig.stages.base import F32, Frame, Layout, pack


def _inputs(setup: TwistSwingSetup, name: str, layout: Layout) -> np.ndarray:
    """The set-up's input control indices; a ValueError when a set-up of four reads past the
    control vector (the compiled kernel reads them unchecked)."""
    inputs = np.asarray(setup.input_control_indices, np.intp)
    if len(inputs) == 4 and int(inputs.max()) >= layout.controls:
        raise ValueError(f"{name}: input control {int(inputs.max())} is beyond the rig's {layout.controls} controls")
    return inputs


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
    """The compiled twist/swing set-ups of a rig; :attr:`packed` is their
    :func:`~dnarig.rig.twist_swing_kernels.twist_swing` form."""

    def __init__(self, setups: list[_Setup], layout: Layout) -> None:
        self.setups = setups
        self.layout = layout
        records, outputs, weights = [], [], []
        at = 0
        for s in setups:
            ends = [at]
            for part in (s.swing, s.twist):
                if part is not None:
                    outputs.append(part.joints)
                    weights.append(part.weights)
                    at += len(part.joints)
                ends.append(at)
            records.append([*s.inputs.tolist(), -1 if s.swing is None else s.swing_axis,
                            -1 if s.twist is None else s.twist_axis, *ends])
        #: ``(ints, floats)``: the set-ups packed for the kernel (layout: :mod:`dnarig.rig.twist_swing_kernels`)
        self.packed = pack([len(records), layout.attributes, layout.quaternion, layout.degrees,
                            layout.rotation_sequence], [records] + outputs,
                           [layout.rotation_sign] + weights)

    @classmethod
    def build(cls, dna: DNA, layout: Layout) -> Optional["TwistSwing"]:
        """The stage, or ``None`` when the DNA has no twist or swing."""
        ts = dna.twist_swing
        if ts is None or not (len(ts.twists) or len(ts.swings)):
            return None
        joints = layout.joints
        swings: list[dict] = []
        for k, s in enumerate(ts.swings):
            swings.append(dict(inputs=_inputs(s, f"swing {k}", layout), swing_axis=int(s.twist_axis),
                               swing=_Outputs.of(s, joints), twist_axis=None, twist=None))
        alone: list[dict] = []
        for k, t in enumerate(ts.twists):
            inputs = _inputs(t, f"twist {k}", layout)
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
        """Overwrite the rotation of every output joint of each frame, set-up by set-up (a later
        write wins; ``lod`` is ignored, as in the reference)."""
        twist_swing_kernels.twist_swing(frame.controls, frame.joints, *self.packed)
