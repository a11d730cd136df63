"""Twist and swing (``riglogic-eval.md`` 7.6) in torch: all set-ups and output joints at once.

Gradients: smooth for unit-length input quaternions away from a zero twist part; where the
twist part's squared length is exactly 0 the twist is the identity with a zero gradient;
near the identity the slerp's linear branch gives the gradient (no ``acos`` at 1).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .base import assign, index_buffer, last_wins
from .rotations import (quaternion_inverse, quaternion_multiply, quaternion_to_euler, rad2deg,
                        slerp_to_identity)

__all__ = ["TwistSwing", "twist_of"]


def twist_of(q: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
    """The twist of ``q (..., S, 4)``: the components ``keep (S, 4)`` marks (the axis and
    ``w``) kept, the others zeroed, normalised; the identity where the squared length is 0."""
    t = torch.where(keep, q, torch.zeros_like(q))
    x, y, z, w = t.unbind(-1)
    n2 = x * x + y * y + z * z + w * w  # the zeroed components add exact zeros
    zero = n2 == 0
    t = t * (1.0 / torch.sqrt(torch.where(zero, torch.ones_like(n2), n2)))[..., None]
    identity = torch.zeros_like(t)
    identity[..., 3] = 1
    return torch.where(zero[..., None], identity, t)


def _axis_mask(axes) -> np.ndarray:
    m = np.zeros((len(axes), 4), bool)
    m[np.arange(len(axes)), np.asarray(axes, np.int64)] = True
    m[:, 3] = True
    return m


class TwistSwing(nn.Module):
    """The twist/swing set-ups of a :class:`dnarig.Rig` (every LOD: the reference does not
    LOD-filter them): ``forward(v, joints) -> joints`` with the output joints' rotations set."""

    def __init__(self, rig) -> None:
        super().__init__()
        stage, layout = rig.twist_swing, rig.layout
        setups = stage.setups if stage is not None else []
        self.quaternion, self.degrees = layout.quaternion, layout.degrees
        self.sequence, self.signs = layout.rotation_sequence, layout.rotation_sign
        inputs = np.array([s.inputs for s in setups], np.int64).reshape(-1, 4)
        swing_axis = [s.swing_axis if s.swing is not None else 0 for s in setups]
        twist_axis = [s.twist_axis if s.twist_axis is not None else 0 for s in setups]
        has_swing = np.array([s.swing is not None for s in setups], bool)
        setup_of, joints, weights, is_swing = [], [], [], []
        for k, s in enumerate(setups):
            for outs, swing in ((s.swing, True), (s.twist, False)):
                if outs is None:
                    continue
                setup_of += [k] * len(outs.joints)
                joints += outs.joints.tolist()
                weights += outs.weights.tolist()
                is_swing += [swing] * len(outs.joints)
        keep = last_wins(joints)
        joints = np.asarray(joints, np.int64)[keep]
        self.register_buffer("inputs", index_buffer(inputs))
        self.register_buffer("swing_keep", torch.from_numpy(_axis_mask(swing_axis)))
        self.register_buffer("twist_keep", torch.from_numpy(_axis_mask(twist_axis)))
        self.register_buffer("has_swing", torch.from_numpy(has_swing))
        self.register_buffer("setup_of", index_buffer(np.asarray(setup_of, np.int64)[keep]))
        self.register_buffer("weights", torch.from_numpy(np.asarray(weights, np.float32)[keep]))
        self.register_buffer("is_swing", torch.from_numpy(np.asarray(is_swing, bool)[keep]))
        n = 4 if layout.quaternion else 3
        self.register_buffer("slots", index_buffer((joints * layout.attributes + 3)[:, None] + np.arange(n)))

    def forward(self, v: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        if not self.slots.numel():
            return joints
        q = v[..., self.inputs]  # (N, S, 4), not normalised
        inv_t = quaternion_inverse(twist_of(q, self.swing_keep))
        inv_s = quaternion_inverse(quaternion_multiply(q, inv_t))
        twist = torch.where(self.has_swing[:, None], inv_t, twist_of(q, self.twist_keep))
        source = torch.where(self.is_swing[:, None], inv_s[..., self.setup_of, :], twist[..., self.setup_of, :])
        blended = slerp_to_identity(source, self.weights.to(v.dtype))
        swung = quaternion_multiply(inv_t[..., self.setup_of, :], blended)
        result = torch.where(self.is_swing[:, None], swung, blended)
        if not self.quaternion:
            e = quaternion_to_euler(result, self.sequence, self.signs)
            result = rad2deg(e) if self.degrees else e
        return assign(joints, self.slots.reshape(-1), result.reshape(result.shape[:-2] + (-1,)))
