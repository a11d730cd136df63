"""The differentiable rig (optional extra ``dnarig[torch]``): every stage of a
:class:`dnarig.Rig` and the mesh deformation as batched PyTorch operations, on CPU or CUDA, in
float32 or float64, with autograd; and the inverse rig (:mod:`dnarig.torch.fit`).

``TorchRig(rig, lod=0)`` is a :class:`torch.nn.Module`; ``forward(raw=None, gui=None)`` gives
:class:`TorchOutputs` (the fields of :class:`dnarig.Outputs` as tensors). One module per stage:
:mod:`.gui_to_raw`, :mod:`.psd`, :mod:`.ml`, :mod:`.rbf`, :mod:`.joint_groups`,
:mod:`.twist_swing`, :mod:`.outputs`, :mod:`.skeleton` (forward kinematics), :mod:`.deform`;
:mod:`.rotations` holds the shared quaternion/Euler maths and :mod:`.base` the numpy<->torch
crossings (zero-copy) and safe functions. May import :mod:`dnarig.rig` and :mod:`dnarig.dna`.
"""

from .deform import TorchMesh
from .rig import TorchOutputs, TorchRig

__all__ = ["TorchRig", "TorchOutputs", "TorchMesh"]
