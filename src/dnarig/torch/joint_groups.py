"""Joint groups (``riglogic-eval.md`` 7.2-7.5) in torch: the linear parts as one matrix
product per group, the quaternion-represented joints as blended quaternion products.

Both read the compiled numpy parts of a :class:`dnarig.Rig` (already pruned and with the
LOD's rows and columns as prefixes) and write into the flat joint outputs ``(N, J * A)``.
The linear parts of all groups are one dense ``(T, C)`` matrix over the whole control vector
(each group's block in its input columns, its other columns zero): one product forward and
two backward instead of a gather and a product per group. The joint matrices of a face rig
are dense over the controls they read (the MetaHuman-scale head: 3,086 rows x 826 controls,
78% non-zero), so the padding costs little.

Gradients: the linear parts are linear (exact gradients everywhere). Quaternion joints are
smooth except where a column's lerp passes through the zero quaternion (not reachable with
weights in [0, 1]).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .base import assign, index_buffer, last_wins
from .rotations import deg2rad, euler_to_quaternion, quaternion_multiply, quaternion_to_euler, rad2deg

__all__ = ["LinearGroups", "QuaternionGroups", "rest_joints"]


def rest_joints(v: torch.Tensor, joints: int, quaternion: bool) -> torch.Tensor:
    """The joint stage's starting point ``(N, J * A)``: zero deltas, unit quaternions."""
    a = 10 if quaternion else 9
    out = v.new_zeros(v.shape[:-1] + (joints, a))
    if quaternion:
        out[..., 6] = 1
    return out.reshape(v.shape[:-1] + (joints * a,))


class LinearGroups(nn.Module):
    """The linear parts of all joint groups at one LOD: ``out[targets] = M_g . v[inputs_g]``
    group by group (a later group wins a shared output), then in quaternion output mode the
    Euler -> quaternion conversion of the groups' joints (7.4)."""

    def __init__(self, rig, lod: int) -> None:
        super().__init__()
        stage, layout = rig.linear_groups, rig.layout
        if layout.quaternion and stage.shared_joints:
            raise NotImplementedError("a joint written by two joint groups in quaternion mode "
                                      "(the reference re-converts it) is not supported by dnarig.torch")
        self.quaternion, self.degrees = layout.quaternion, layout.degrees
        self.sequence, self.signs = layout.rotation_sequence, layout.rotation_sign
        blocks, targets = [], []
        for part in stage.parts:
            rows, cols = int(part.rows[lod]), int(part.cols[lod])
            if rows == 0:
                continue
            block = np.zeros((rows, layout.controls), np.float32)
            real = np.asarray(part.inputs[:cols], np.int64) >= 0  # not the padding columns
            np.add.at(block.T, np.asarray(part.inputs[:cols], np.int64)[real], part.matrix[:rows, :cols].T[real])
            blocks.append(block)
            targets.append(layout.output_attribute(part.outputs[:rows]))
        targets = np.concatenate(targets) if targets else np.zeros(0, np.int64)
        keep = last_wins(targets)  # a later group wins a shared output
        matrix = np.concatenate(blocks)[keep] if blocks else np.zeros((0, layout.controls), np.float32)
        self.register_buffer("matrix", torch.from_numpy(np.ascontiguousarray(matrix.T)))  # (C, T)
        self.register_buffer("targets", index_buffer(targets[keep]))
        convert = stage.convert_at_lod[lod] if layout.quaternion else np.zeros(0, np.int64)
        self.register_buffer("euler_slots", index_buffer(convert[:, None] * 10 + np.arange(3, 6)))
        self.register_buffer("quaternion_slots", index_buffer(convert[:, None] * 10 + np.arange(3, 7)))

    def forward(self, v: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        if not self.targets.numel():
            return joints
        joints = assign(joints, self.targets, v @ self.matrix)
        if self.quaternion and self.euler_slots.numel():
            euler = joints[..., self.euler_slots]
            q = euler_to_quaternion(deg2rad(euler) if self.degrees else euler, self.sequence, self.signs)
            joints = assign(joints, self.quaternion_slots.reshape(-1), q.reshape(q.shape[:-2] + (-1,)))
        return joints


class QuaternionGroups(nn.Module):
    """Rotation rows of quaternion-represented joints (7.5): per joint and used column a
    quaternion, lerped from identity by the column's control (shortest arc), normalised and
    multiplied onto the accumulator from the left; written as quaternions or Euler angles."""

    def __init__(self, rig, lod: int) -> None:
        super().__init__()
        stage, layout = rig.quaternion_groups, rig.layout
        self.quaternion, self.degrees = layout.quaternion, layout.degrees
        self.sequence, self.signs = layout.rotation_sequence, layout.rotation_sign
        quats, inputs, used = [], [], []
        for p, part in enumerate(stage.parts):
            joints, cols, n_cols = int(stage.joint_counts[p, lod]), int(stage.cols[p, lod]), int(stage.n_cols[p])
            q = stage.quats[stage.quat_offsets[p]:stage.quat_offsets[p + 1]].reshape(-1, n_cols, 4)[:joints, :cols]
            quats.append(q)
            inputs.append(np.broadcast_to(stage.inputs[stage.input_offsets[p]:][:cols], (joints, cols)))
        width = max((q.shape[1] for q in quats), default=0)
        count = sum(len(q) for q in quats)
        table = np.zeros((count, width, 4), np.float32)
        table[..., 3] = 1  # padding: the identity with weight 0 leaves the accumulator unchanged
        index = np.zeros((count, width), np.int64)
        mask = np.zeros((count, width), bool)
        at = 0
        for q, i in zip(quats, inputs):
            table[at:at + len(q), :q.shape[1]] = q
            index[at:at + len(q), :q.shape[1]] = i
            mask[at:at + len(q), :q.shape[1]] = True
            at += len(q)
        slots = stage.slots[lod] if len(stage.parts) else np.zeros(0, np.int64)
        keep = last_wins(slots)
        self.width = width
        self.register_buffer("table", torch.from_numpy(table))
        self.register_buffer("index", index_buffer(index))
        self.register_buffer("mask", torch.from_numpy(mask))
        self.register_buffer("keep", index_buffer(keep))
        n = 4 if layout.quaternion else 3
        self.register_buffer("slots", index_buffer(slots[keep][:, None] + np.arange(n)))

    def forward(self, v: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        if not self.slots.numel():
            return joints
        w = torch.where(self.mask, v[..., self.index], torch.zeros((), dtype=v.dtype, device=v.device))
        acc = torch.zeros(w.shape[:-1] + (4,), dtype=v.dtype, device=v.device)
        acc[..., 3] = 1
        sign = torch.where(self.table[..., 3] >= 0, 1.0, -1.0).to(v.dtype)
        for c in range(self.width):
            q, wc = self.table[:, c], w[..., c]
            t = torch.cat([q[:, :3] * wc[..., None], (q[:, 3] * wc + sign[:, c] * (1.0 - wc))[..., None]], -1)
            tx, ty, tz, tw = t.unbind(-1)
            t = t * (1.0 / torch.sqrt(tx * tx + ty * ty + tz * tz + tw * tw))[..., None]
            acc = quaternion_multiply(t, acc)
        acc = acc[..., self.keep, :]
        if self.quaternion:
            values = acc
        else:
            e = quaternion_to_euler(acc, self.sequence, self.signs)
            values = rad2deg(e) if self.degrees else e
        return assign(joints, self.slots.reshape(-1), values.reshape(values.shape[:-2] + (-1,)))
