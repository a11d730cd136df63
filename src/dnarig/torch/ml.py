"""Machine-learned behaviour (``riglogic-eval.md`` 8) and ML-driven joints (7.7) in torch.

The operation graph of :class:`dnarig.rig.stages.ml.MLNetworks`, run from a fresh state (work
buffers zero, no region masked) at one LOD: MLPs gather inputs from the control vector or
their dependencies' buffers, run their layers (rows a LOD does not compute keep what that
half of the ping-pong buffer held, exactly as the numpy stage) and scatter their last layer
into the control vector; weighted sums combine buffers.

Gradients: those of the activations (``relu``: 0 for negative pre-activations, and 1 at 0;
``leakyrelu``: its slope), and 0 through rows a LOD does not compute.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from dnarig.rig.stages.ml import LEAKY_RELU, RELU, SIGMOID, TANH, WEIGHTED_SUM

from .base import assign, index_buffer, last_wins
from .rotations import (deg2rad, euler_to_quaternion, quaternion_multiply, quaternion_normalize,
                        quaternion_to_euler, rad2deg)

__all__ = ["MLNetworks", "MLJoints", "activate"]


def activate(s: torch.Tensor, function: int, alpha: float = 0.0) -> torch.Tensor:
    if function == RELU:
        return torch.where(s >= 0, s, torch.zeros_like(s))
    if function == LEAKY_RELU:
        return torch.where(s >= 0, s, s * alpha)
    if function == TANH:
        return torch.tanh(s)
    if function == SIGMOID:
        return 1.0 / (1.0 + torch.exp(-s))
    return s


class MLNetworks(nn.Module):
    """The ML stage of a :class:`dnarig.Rig` at one LOD: ``forward(v (N, C)) -> v``."""

    def __init__(self, rig, lod: int) -> None:
        super().__init__()
        stage = rig.ml_networks
        self.program = []  # ("mlp" | "sum", slot) in execution order
        self.slots = {}
        if stage is None:
            return
        for st in stage.sets:
            for i in st.active[lod].tolist():
                if i >= len(st.ops):
                    continue
                op = st.ops[i]
                self.program.append(("sum" if st.kind == WEIGHTED_SUM else "mlp", op.slot))
                self._compile(stage, op, lod)
        for slot, op in enumerate(stage._slots):  # buffers of operations a dependant reads
            self.slots.setdefault(slot, self._describe(op, lod))

    def _describe(self, op, lod: int) -> dict:
        if hasattr(op, "layers"):
            return {"size": int(op.size), "width": int(op.width), "parity": len(op.layers) % 2}
        return {"size": int(op.count)}

    def _compile(self, stage, op, lod: int) -> None:
        slot = op.slot
        info = self._describe(op, lod)
        if hasattr(op, "layers"):
            if op.gather is not None:
                self.register_buffer(f"gather{slot}", index_buffer(op.gather))
            info["deps"] = list(op.deps)
            layers = []
            for k, ly in enumerate(op.layers):
                rows = int(ly.rows[lod])
                self.register_buffer(f"w{slot}_{k}", torch.from_numpy(np.array(ly.weights[:rows])))
                self.register_buffer(f"b{slot}_{k}", torch.from_numpy(np.array(ly.biases[:rows])))
                layers.append((rows, int(ly.weights.shape[1]), int(ly.function), float(ly.alpha)))
            info["layers"] = layers
            n = min(layers[-1][0], len(op.outputs))
            outputs = np.asarray(op.outputs[:n], np.int64)
            keep = last_wins(outputs)
            self.register_buffer(f"out{slot}", index_buffer(outputs[keep]))
            self.register_buffer(f"keep{slot}", index_buffer(keep))
        else:
            info["deps"] = list(op.deps)
            info["weights"] = [float(w) for w in op.weights]
        self.slots[slot] = info

    def _buffer(self, buffers: dict, slot: int, like: torch.Tensor) -> torch.Tensor:
        """The buffer an operation exposes to its dependants ``(N, size)`` (zeros until it ran)."""
        if slot in buffers:
            return buffers[slot]
        return like.new_zeros(like.shape[:-1] + (self.slots[slot]["size"],))

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        buffers: dict = {}
        for kind, slot in self.program:
            info = self.slots[slot]
            if kind == "sum":
                if not info["deps"]:
                    continue
                acc = v.new_zeros(v.shape[:-1] + (info["size"],))
                for w, d in zip(info["weights"], info["deps"]):
                    src = self._buffer(buffers, d, v)[..., :info["size"]]
                    pad = info["size"] - src.shape[-1]
                    acc = acc + w * (torch.nn.functional.pad(src, (0, pad)) if pad else src)
                buffers[slot] = acc
                continue
            gather = getattr(self, f"gather{slot}", None)
            if gather is not None:
                x = v[..., gather]
            else:
                parts = [self._buffer(buffers, d, v) for d in info["deps"]]
                x = torch.cat(parts, -1) if parts else v.new_zeros(v.shape[:-1] + (0,))
            width = info["width"]
            halves = [torch.nn.functional.pad(x, (0, width - x.shape[-1])), v.new_zeros(v.shape[:-1] + (width,))]
            src = 0
            for k, (rows, cols, function, alpha) in enumerate(info["layers"]):
                dst = 1 - src
                if rows:
                    s = halves[src][..., :cols] @ getattr(self, f"w{slot}_{k}").T + getattr(self, f"b{slot}_{k}")
                    halves[dst] = torch.cat([activate(s, function, alpha), halves[dst][..., rows:]], -1)
                src = dst
            buffers[slot] = halves[info["parity"]][..., :info["size"]]
            out = getattr(self, f"out{slot}")
            if out.numel():
                v = assign(v, out, halves[src][..., getattr(self, f"keep{slot}")])
        return v


class MLJoints(nn.Module):
    """ML-driven joints (7.7) at one LOD, after twist/swing: additive deltas and rotations
    composed as quaternions (``reference_euler_bug`` as the numpy stage's). The ML -> DNA
    coordinate conversion is not supported here (a rig that needs it raises)."""

    def __init__(self, rig, lod: int) -> None:
        super().__init__()
        stage, layout = rig.ml_joints, rig.layout
        self.active = stage is not None
        if stage is None:
            return
        if stage.conversion is not None:
            raise NotImplementedError("ML joints with a coordinate-system conversion are not supported by dnarig.torch")
        x = stage.lods[lod]
        self.quaternion_ml, self.rot = stage.quaternion_ml, stage.rot
        self.quaternion, self.degrees = layout.quaternion, layout.degrees
        self.sequence, self.signs = layout.rotation_sequence, layout.rotation_sign
        self.bug = stage.reference_euler_bug
        self.controls = layout.controls
        self.register_buffer("add_controls", index_buffer(x.add_controls))
        self.register_buffer("add_outputs", index_buffer(x.add_outputs))
        o = x.rot_joints * layout.attributes + 3
        self.register_buffer("rot_controls", index_buffer(x.rot_controls[:, None] + np.arange(4)))
        self.register_buffer("slots3", index_buffer(o[:, None] + np.arange(3)))
        self.register_buffer("slots4", index_buffer(o[:, None] + np.arange(4)))

    def _read(self, v: torch.Tensor, count: int) -> torch.Tensor:
        idx = self.rot_controls[:, :count]
        inside = idx < v.shape[-1]
        return torch.where(inside, v[..., torch.where(inside, idx, 0)], torch.zeros((), dtype=v.dtype, device=v.device))

    def forward(self, v: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        if not self.active:
            return joints
        if self.add_controls.numel():
            joints = joints.index_add(-1, self.add_outputs, v[..., self.add_controls])
        if not self.slots3.numel():
            return joints
        if self.quaternion_ml or (not self.quaternion and self.bug):
            q = quaternion_normalize(self._read(v, 4))
            if self.quaternion or not self.quaternion_ml:
                slots = self.slots4
                value = quaternion_multiply(q, joints[..., slots])
            else:
                e = quaternion_to_euler(q, self.sequence, self.signs)
                slots = self.slots3
                value = joints[..., slots] + (rad2deg(e) if self.degrees else e)
        elif self.quaternion:
            e = self._read(v, 3)
            q = euler_to_quaternion(deg2rad(e) if self.degrees else e, self.sequence, self.signs)
            slots = self.slots4
            value = quaternion_multiply(q, joints[..., slots])
        else:
            slots = self.slots3
            value = joints[..., slots] + self._read(v, 3)
        return assign(joints, slots.reshape(-1), value.reshape(value.shape[:-2] + (-1,)))
