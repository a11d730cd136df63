"""The differentiable rig: :class:`TorchRig`, every stage of a :class:`dnarig.Rig` as
batched torch operations at one LOD, on CPU or CUDA, in float32 or float64.

``TorchRig(rig, lod=0)(raw=x)`` (or ``gui=g``, or both as :meth:`dnarig.Rig.evaluate` takes
them) evaluates ``N`` frames from a fresh state and returns :class:`TorchOutputs`, the
fields of :class:`dnarig.Outputs` as tensors, with gradients through everything.
:meth:`TorchRig.deform` poses a mesh (blend shapes, skinning by the rig's skeleton, normals).

Where gradients are zero (sub-gradients at kinks), stage by stage: GUI -> raw and animated
maps outside the matching intervals and for outputs clamped at 0 or 1; PSDs through clamped
columns and above 1; ML activations as usual (relu 0 below 0); RBF weights cut by the
threshold or clamped to [0, 1], polynomial kernels beyond the radius, and the distance at
exactly 0 (input on a target: the rest pose); twist parts of length 0. Elsewhere the
gradients are the exact derivatives of the float32/float64 computation.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Optional

import numpy as np
import torch
from torch import nn

from dnarig.rig.rig import Outputs

from .base import as_tensor, index_buffer, to_numpy
from .deform import TorchMesh
from .gui_to_raw import GUIToRaw
from .joint_groups import LinearGroups, QuaternionGroups, rest_joints
from .ml import MLJoints, MLNetworks
from .outputs import AnimatedMaps, BlendShapes
from .psd import PSD
from .rbf import RBF
from .skeleton import TorchSkeleton
from .twist_swing import TwistSwing

__all__ = ["TorchRig", "TorchOutputs"]


@dataclass(frozen=True)
class TorchOutputs:
    """Results of :meth:`TorchRig.forward` with a leading frame axis ``N``."""

    raw: torch.Tensor  # (N, R)
    psd: torch.Tensor  # (N, P)
    ml: torch.Tensor  # (N, M)
    rbf: torch.Tensor  # (N, Q)
    joints: torch.Tensor  # (N, J, 9 or 10): deltas from the neutral pose
    blend_shapes: torch.Tensor  # (N, channels)
    animated_maps: torch.Tensor  # (N, maps)

    def numpy(self) -> Outputs:
        """As :class:`dnarig.Outputs` (detached; zero-copy views of CPU tensors)."""
        return Outputs(**{f.name: to_numpy(getattr(self, f.name)) for f in fields(self)})


class TorchRig(nn.Module):
    """A :class:`dnarig.Rig` at one LOD as a :class:`torch.nn.Module` (its arrays become
    buffers, so ``.to(device, dtype)`` moves and casts it)."""

    def __init__(self, rig, lod: int = 0, dtype: torch.dtype = torch.float32,
                 device: Optional[torch.device] = None) -> None:
        super().__init__()
        self.lod = rig.effective_lod(lod)
        lay = rig.layout
        self.layout = lay
        self.raw_count, self.gui_count = lay.raw, len(rig.gui_names)
        self.gui_names, self.raw_names = list(rig.gui_names), list(rig.raw_names)
        self.joint_count = lay.joints if rig.load_joints else 0
        self.gui_to_raw = GUIToRaw(rig)
        self.ml = MLNetworks(rig, self.lod)
        self.rbf = RBF(rig, self.lod)
        self.psd = PSD(rig, self.lod)
        self.load_joints = rig.load_joints
        if rig.load_joints:
            self.linear_groups = LinearGroups(rig, self.lod)
            self.quaternion_groups = QuaternionGroups(rig, self.lod)
            self.twist_swing = TwistSwing(rig)
            self.ml_joints = MLJoints(rig, self.lod)
        self.blend_shapes = BlendShapes(rig, self.lod)
        self.animated_maps = AnimatedMaps(rig, self.lod)
        self.skeleton = TorchSkeleton(rig.skeleton)
        self.register_buffer("initial_controls", torch.from_numpy(np.array(rig.initial_controls)))
        self.register_buffer("rest_raw", torch.from_numpy(np.array(rig.rest_raw)))
        self.register_buffer("undriven", index_buffer(rig.undriven_raw))
        self.to(dtype=dtype, device=device)

    @property
    def dtype(self) -> torch.dtype:
        return self.initial_controls.dtype

    @property
    def device(self) -> torch.device:
        return self.initial_controls.device

    def tensor(self, x: Any) -> torch.Tensor:
        """``x`` as a tensor of this rig's dtype and device (zero-copy where possible)."""
        return as_tensor(x, self.dtype, self.device)

    def raw_controls(self, raw: Any = None, gui: Any = None) -> torch.Tensor:
        """The raw controls ``(N, R)`` that ``raw``/``gui`` stand for (as :meth:`dnarig.Rig.evaluate`:
        GUI values mapped, and with ``raw`` too, ``raw`` supplies the controls the GUI does not drive)."""
        if raw is None and gui is None:
            raise ValueError("give raw=, gui=, or gui= with raw= for the controls the GUI does not drive")
        if gui is None:
            return _frames(self.tensor(raw), self.raw_count, "raw")
        values = self.gui_to_raw(_frames(self.tensor(gui), self.gui_count, "GUI"))
        if raw is not None and self.undriven.numel():
            given = _frames(self.tensor(raw), self.raw_count, "raw").expand(values.shape)
            values = values.index_copy(-1, self.undriven, given[..., self.undriven])
        return values

    def controls(self, raw: torch.Tensor) -> torch.Tensor:
        """The control vector ``(N, R + P + M + Q)`` after ``calculate()``'s control stages
        (ML, RBF, PSD) for raw controls ``(N, R)``, from a fresh state."""
        v = torch.cat([raw, self.initial_controls[self.raw_count:].expand(raw.shape[:-1] + (-1,))], -1)
        return self.psd(self.rbf(self.ml(v)))

    def joints(self, v: torch.Tensor) -> torch.Tensor:
        """Joint deltas ``(N, J, A)`` of a computed control vector ``v``."""
        if not self.load_joints:
            return v.new_zeros(v.shape[:-1] + (0, self.layout.attributes))
        j = rest_joints(v, self.joint_count, self.layout.quaternion)
        j = self.linear_groups(v, j)
        j = self.quaternion_groups(v, j)
        j = self.twist_swing(v, j)
        j = self.ml_joints(v, j)
        return j.reshape(v.shape[:-1] + (self.joint_count, self.layout.attributes))

    def forward(self, raw: Any = None, gui: Any = None) -> TorchOutputs:
        """Evaluate ``(N, R)`` raw and/or ``(N, G)`` GUI controls (a single ``(R,)``/``(G,)``
        frame gives ``N = 1``)."""
        values = self.raw_controls(raw, gui)
        v = self.controls(values)
        lay = self.layout
        return TorchOutputs(raw=v[..., :lay.raw], psd=v[..., lay.psd_offset:lay.ml_offset],
                            ml=v[..., lay.ml_offset:lay.rbf_offset], rbf=v[..., lay.rbf_offset:],
                            joints=self.joints(v), blend_shapes=self.blend_shapes(v),
                            animated_maps=self.animated_maps(v))

    def mesh(self, mesh) -> TorchMesh:
        """A :class:`dnarig.mesh.deform.DeformableMesh` of this rig's DNA, ready for :meth:`deform`
        (on this rig's device and dtype)."""
        return TorchMesh(mesh, self.layout.blend_shapes, self.skeleton.joint_count).to(self.device, self.dtype)

    def deform(self, outputs: TorchOutputs, mesh: TorchMesh, normals: bool = True):
        """Posed ``(positions, normals)`` ``(N, V, 3)`` of ``mesh`` for ``outputs``: blend
        shapes, skinning by the rig's skeleton (when joints are evaluated), normals."""
        skin = self.skeleton.skin_matrices(outputs.joints) if outputs.joints.shape[-2] else None
        weights = outputs.blend_shapes if outputs.blend_shapes.shape[-1] else None
        return mesh(weights, skin, normals)


def _frames(x: torch.Tensor, n: int, what: str) -> torch.Tensor:
    if x.shape[-1:] != (n,):
        raise ValueError(f"expected {what} values of shape (N, {n}), got {tuple(x.shape)}")
    return x.reshape(-1, n)
