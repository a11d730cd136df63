"""``torch.autograd.gradcheck`` in float64 on every stage of TorchRig, on small inputs away
from the kinks listed in :mod:`dnarig.torch.rig` (clamps, thresholds, breakpoints)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from torch.autograd import gradcheck

from dnarig.mesh.deform import DeformableMesh
from dnarig.rig.rig import Rig
from dnarig.torch import TorchRig
from dnarig.torch.rotations import euler_to_quaternion, quaternion_to_euler
from support.golden import compiled, dna_of, golden

F64 = torch.float64


def _model(name: str, rotation: str = "euler") -> TorchRig:
    return TorchRig(compiled(name, rotation), 0, dtype=F64)


def _controls(model: TorchRig, name: str, frames: int = 1) -> torch.Tensor:
    """Control vectors from the corpus' raw inputs (unit quaternions where RigLogic reads
    quaternions), the computed part filled with values inside (0.1, 0.9)."""
    generator = torch.Generator().manual_seed(0)
    raw = torch.tensor(golden(name)[0]["raw/inputs"][:frames], dtype=F64)
    raw = raw + 0.02 * torch.randn(raw.shape, dtype=F64, generator=generator)  # off the RBF targets (kinks)
    rest = torch.rand((frames, model.layout.controls - model.raw_count), dtype=F64, generator=generator) * 0.8 + 0.1
    return torch.cat([raw, rest], -1).requires_grad_(True)


@pytest.mark.parametrize("name", ["small", "medium", "ml_ext"])
def test_control_stages(name: str) -> None:
    model = _model(name)
    v = _controls(model, name)
    assert gradcheck(model.ml, (v,), fast_mode=True)
    assert gradcheck(model.rbf, (v,), fast_mode=True)
    assert gradcheck(model.psd, (v,), fast_mode=True)


@pytest.mark.parametrize("rotation", ["euler", "quaternion"])
@pytest.mark.parametrize("name", ["small", "medium"])
def test_joint_stages(name: str, rotation: str) -> None:
    """Linear groups, quaternion joints, twist/swing, each on its own and together."""
    model = _model(name, rotation)
    v = _controls(model, name)
    start = torch.zeros((1, model.joint_count * model.layout.attributes), dtype=F64)
    for stage in (model.linear_groups, model.quaternion_groups, model.twist_swing):
        assert gradcheck(lambda x, s=stage: s(x, start), (v,), fast_mode=True)
    assert gradcheck(model.joints, (v,), fast_mode=True)


def test_gui_to_raw_outputs_and_whole_rig() -> None:
    model = _model("small")
    rig = compiled("small")
    from dnarig.torch.fit import control_bounds
    lo, hi = (torch.tensor(b, dtype=F64) for b in control_bounds(rig, "gui"))
    gui = (lo + (hi - lo) * torch.rand((2, len(lo)), dtype=F64, generator=torch.Generator().manual_seed(1)))
    gui.requires_grad_(True)
    assert gradcheck(model.gui_to_raw, (gui,))
    v = _controls(model, "small")
    assert gradcheck(model.blend_shapes, (v,))
    assert gradcheck(model.animated_maps, (v,))
    rest = torch.tensor(rig.rest_raw, dtype=F64)
    assert gradcheck(lambda g: model(gui=g, raw=rest).joints, (gui,), fast_mode=True)


def test_ml_joints() -> None:
    """No golden rig has ML-driven joints: ml_ext with four of its ML controls driving one
    joint's rotation (quaternion) and translation; values against numpy, then gradcheck."""
    dna = copy.deepcopy(dna_of("ml_ext"))
    ml, m0, joint = dna.ml, 34, 3
    ml.joint_parameter_keys, ml.joint_parameter_values = np.array([1], np.uint16), np.array([1], np.uint16)
    ml.joint_input_indices = np.array([m0 + 1, m0 + 2, m0 + 3, m0 + 4, m0 + 6], np.uint16)
    ml.joint_output_indices = np.array([joint * 10 + a for a in (3, 4, 5, 6, 0)], np.uint16)
    for rotation in ("euler", "quaternion"):
        rig = Rig(dna, rotation=rotation)
        assert rig.ml_joints is not None
        x = golden("ml_ext")[0]["raw/inputs"]
        np.testing.assert_allclose(TorchRig(rig, 0)(raw=x).joints.numpy(), rig.evaluate(raw=x).joints,
                                   rtol=1e-5, atol=1e-4)
        model = TorchRig(rig, 0, dtype=F64)
        v = _controls(model, "ml_ext")
        j = torch.rand((1, model.joint_count * model.layout.attributes), dtype=F64)
        assert gradcheck(model.ml_joints, (v, j), fast_mode=True)


@pytest.mark.parametrize("rotation", ["euler", "quaternion"])
def test_skeleton_and_deformation(rotation: str) -> None:
    model = _model("small", rotation)
    out = model(raw=torch.tensor(golden("small")[0]["raw/inputs"][:1], dtype=F64))
    joints = out.joints.detach().clone().requires_grad_(True)
    assert gradcheck(model.skeleton.skin_matrices, (joints,), fast_mode=True)
    arrays = DeformableMesh.from_dna(dna_of("small"), 0)
    mesh = model.mesh(arrays)
    weights = (out.blend_shapes.detach() + 0.1).requires_grad_(True)
    skin = model.skeleton.skin_matrices(out.joints).detach().requires_grad_(True)
    # the full Jacobian over the skin matrices of the joints that influence the mesh (the
    # others, and every matrix's bottom row, get exactly zero gradient: asserted once)
    mesh(weights, skin)[0].sum().backward()
    used = torch.from_numpy(np.unique(arrays.skin_joints[arrays.skin_weights != 0]).astype(np.int64))
    unused = torch.ones(skin.shape[-3], dtype=torch.bool)
    unused[used] = False
    assert not skin.grad[:, unused].any() and not skin.grad[..., 3, :].any() and skin.grad[:, used].any()
    top = skin.detach()[:, used, :3].clone().requires_grad_(True)

    def posed(w, t, k):
        return mesh(w, skin.detach().index_copy(-3, used, torch.cat([t, skin.detach()[:, used, 3:]], -2)))[k]

    assert gradcheck(lambda w, t: posed(w, t, 0), (weights, top))
    assert gradcheck(lambda w, t: posed(w, t, 1), (weights, top), fast_mode=True)


@pytest.mark.parametrize("sequence", range(6))
def test_rotations(sequence: int) -> None:
    e = torch.tensor([[0.3, -0.2, 0.5], [0.0, 0.0, 0.0]], dtype=F64, requires_grad=True)
    assert gradcheck(lambda x: euler_to_quaternion(x, sequence, (1, -1, 1)), (e,))
    assert gradcheck(lambda x: quaternion_to_euler(euler_to_quaternion(x, sequence), sequence), (e,))
