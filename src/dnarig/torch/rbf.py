"""RBF pose controls (``riglogic-eval.md`` 9) in torch, solver by solver in LOD order.

Each solver follows the numpy stage's operation order (sums left to right, the target the
left operand), because parts of it are ill-conditioned: ``acos(2 d^2 - 1)`` next to a target
(``d^2 -> 1``) and the inverse kernel matrix of close targets amplify last-bit differences.

Gradients: zero where a weight is cut by the threshold or clamped to [0, 1], zero for the
polynomial kernels beyond the radius, and zero at distance exactly 0 (the input on a target,
e.g. at rest), where the distance has a kink; the normalisation's switch at a weight sum of 1
takes the branch the value takes.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from dnarig.rig.stages.rbf import (CUBIC, EUCLIDEAN, EXPONENTIAL, GAUSSIAN, LINEAR, SWING, TWIST)

from .base import assign, index_buffer, safe_divide, safe_sqrt

__all__ = ["RBF", "RBFSolver", "convert", "distances", "kernel"]


def convert(q: torch.Tensor, method: int, axis: int) -> torch.Tensor:
    """9.3: the swing or twist part of each quaternion of ``q (..., 4g)``; others unchanged."""
    if method not in (SWING, TWIST):
        return q
    g = q.reshape(q.shape[:-1] + (-1, 4))
    x, y, z, w = g.unbind(-1)
    zero = torch.zeros_like(x)
    if method == TWIST:
        a = g[..., axis]
        m = torch.sqrt(a * a + w * w)
        parts = [zero, zero, zero, w / m]
        parts[axis] = a / m
    elif axis == 0:
        wn = -torch.sqrt(x * x + w * w)
        parts = [zero, (w * y - x * z) / wn, (w * z + x * y) / wn, wn]
    elif axis == 1:
        wn = -torch.sqrt(y * y + w * w)
        parts = [(w * x + y * z) / wn, zero, (w * z - y * x) / wn, wn]
    else:
        wn = -torch.sqrt(z * z + w * w)
        parts = [(w * x - z * y) / wn, (w * y + z * x) / wn, zero, wn]
    return torch.stack(parts, -1).reshape(q.shape)


def distances(targets: torch.Tensor, x: torch.Tensor, method: int) -> torch.Tensor:
    """9.4: ``(N, K)`` distances of ``x (N, n)`` to ``targets (K, n)``, summed in order."""
    t, xs = targets, x[..., None, :]
    acc = torch.zeros(x.shape[:-1] + (t.shape[0],), dtype=x.dtype, device=x.device)
    if method == EUCLIDEAN:
        for i in range(t.shape[1]):
            diff = t[:, i] - xs[..., i]
            acc = acc + diff * diff
        return safe_sqrt(acc)
    for c in range(0, t.shape[1] - 3, 4):
        dot = t[:, c] * xs[..., c]
        for i in range(1, 4):
            dot = dot + t[:, c + i] * xs[..., c + i]
        dsq = dot * dot
        inside = dsq < 1  # where dsq >= 1 the arc is 0 (and acos would have an infinite slope)
        arc = torch.where(inside, torch.acos(torch.where(inside, 2.0 * dsq - 1.0, torch.zeros_like(dsq))),
                          torch.zeros_like(dsq))
        acc = acc + arc * arc
    return safe_sqrt(acc)


def kernel(d: torch.Tensor, radius: float, function: int) -> torch.Tensor:
    """9.5 (NaN gives 0 for the polynomial kernels, as ``max(u, 0)`` does)."""
    r = torch.tensor(radius, dtype=d.dtype, device=d.device)
    if function == GAUSSIAN:
        return torch.exp(-d / (r * r))
    if function == EXPONENTIAL:
        return torch.exp((-2.0 * d) / r)
    b = d / r
    if function == LINEAR:
        u = 1.0 - b
    elif function == CUBIC:
        u = 1.0 - b * (b * b)
    else:
        u = 1.0 - b * (b * (b * (b * b)))
    return torch.where(u > 0, u, torch.zeros_like(u))


class RBFSolver(nn.Module):
    """One compiled solver (:class:`dnarig.rig.stages.rbf.CompiledSolver`): ``forward(v) -> v``."""

    def __init__(self, solver) -> None:
        super().__init__()
        self.name = solver.name
        self.distance, self.function, self.axis = solver.distance, solver.function, solver.twist_axis
        self.radius, self.threshold = float(solver.radius), float(solver.threshold)
        self.always = bool(solver.always_normalize)
        self.register_buffer("inputs", index_buffer(solver.inputs))
        self.register_buffer("targets", torch.from_numpy(np.array(solver.targets)))
        self.register_buffer("scales", torch.from_numpy(np.array(solver.scales)))
        self.register_buffer("outputs", index_buffer(solver.outputs))
        self.interpolative = solver.coefficients is not None
        if self.interpolative:
            self.register_buffer("coefficients", torch.from_numpy(np.array(solver.coefficients)))
        # pose entries: (pose, output control, weight), and each pose's input controls
        pose = [np.full(len(o), k, np.int64) for k, (_, o, _) in enumerate(solver.pose_lists)]
        self.register_buffer("entry_pose", index_buffer(np.concatenate(pose) if pose else []))
        self.register_buffer("entry_output", index_buffer(np.concatenate([o for _, o, _ in solver.pose_lists])
                                                          if pose else []))
        self.register_buffer("entry_weight", torch.from_numpy(np.concatenate(
            [np.asarray(w, np.float32) for _, _, w in solver.pose_lists] or [np.zeros(0, np.float32)])))
        width = max((len(i) for i, _, _ in solver.pose_lists), default=0)
        pin = np.zeros((len(solver.pose_lists), width), np.int64)
        used = np.zeros(pin.shape, bool)
        for k, (i, _, _) in enumerate(solver.pose_lists):
            pin[k, :len(i)], used[k, :len(i)] = i, True
        self.register_buffer("pose_inputs", index_buffer(pin))
        self.register_buffer("pose_input_used", torch.from_numpy(used))
        # a pose reading a control that this solver writes sees the live value: pose by pose
        read = set(pin[used].tolist())
        self.sequential = bool(read & set(np.asarray(solver.outputs).tolist()))

    def weights(self, x: torch.Tensor) -> torch.Tensor:
        """Final pose weights ``(N, K)`` of raw inputs ``x (N, n)`` (9.2 up to the cut-off)."""
        xc = convert(x, self.distance, self.axis)
        phi = kernel(distances(self.targets, xc, self.distance), self.radius, self.function)
        if self.interpolative:
            c = self.coefficients
            w = torch.zeros_like(phi)
            for j in range(c.shape[0]):  # w_i = sum_j C[i][j] phi_j, j ascending
                w = w + c[:, j] * phi[..., j:j + 1]
            phi = torch.clamp(w, 0.0, 1.0)
        total = phi[..., 0]
        for k in range(1, phi.shape[-1]):
            total = total + phi[..., k]
        if self.always:
            ratio = safe_divide(torch.ones_like(total), total)
        else:
            ratio = torch.where(total > 1, 1.0 / torch.where(total > 1, total, torch.ones_like(total)),
                                torch.ones_like(total))
        w = (phi * ratio[..., None]) * self.scales
        return torch.where(w > self.threshold, w, torch.zeros_like(w))

    def _input_products(self, v: torch.Tensor, poses=slice(None)) -> torch.Tensor:
        x = v[..., self.pose_inputs[poses]]
        iw = torch.ones(x.shape[:-1], dtype=v.dtype, device=v.device)
        for k in range(x.shape[-1]):
            iw = iw * torch.where(self.pose_input_used[poses, k], x[..., k], torch.ones_like(x[..., k]))
        return iw

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        v = assign(v, self.outputs, v.new_zeros(v.shape[:-1] + (self.outputs.numel(),)))
        if not self.targets.shape[0]:
            return v
        w = self.weights(v[..., self.inputs])
        if not self.sequential:
            iw = self._input_products(v)
            contribution = (self.entry_weight * w[..., self.entry_pose]) * iw[..., self.entry_pose]
            return v.index_add(-1, self.entry_output, contribution)
        for k in range(self.targets.shape[0]):
            entries = (self.entry_pose == k).nonzero().reshape(-1)
            iw = self._input_products(v, slice(k, k + 1))[..., 0]
            contribution = (self.entry_weight[entries] * w[..., k:k + 1]) * iw[..., None]
            v = v.index_add(-1, self.entry_output[entries], contribution)
        return v


class RBF(nn.Module):
    """The RBF stage of a :class:`dnarig.Rig` at one LOD: its solvers in list order."""

    def __init__(self, rig, lod: int) -> None:
        super().__init__()
        stage = rig.rbf
        order = stage.solver_indices(lod).tolist() if stage is not None else []
        self.solvers = nn.ModuleList(RBFSolver(stage.solvers[i]) for i in order)

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        for solver in self.solvers:
            v = solver(v)
        return v
