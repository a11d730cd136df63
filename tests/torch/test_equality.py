"""TorchRig gives the numpy backend's numbers on the conformance corpus, at every LOD, in both
rotation modes, from raw and from GUI controls; so does the torch mesh deformation.

Tolerances (issue 20): joints ``1e-4 + 1e-5 |v|``, everything else ``1e-6 + 1e-6 |v|``; an
element of an ill-conditioned computation may instead differ by up to 10x how far numpy's own
value moves when its inputs move by a few float32 ulps, measured here for that element.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from dnarig.mesh.deform import DeformableMesh, pose
from dnarig.rig.skeleton import Skeleton
from dnarig.torch import TorchOutputs, TorchRig
from support.golden import compiled, dna_of, golden
from support.ulps import check_close, spread

RIGS = ["tiny", "small", "medium", "ml_ext", "metahuman_scale_behavior"]
FIELDS = ("raw", "psd", "ml", "rbf", "joints", "blend_shapes", "animated_maps")


def _tolerance(field: str) -> tuple[float, float]:
    return (1e-4, 1e-5) if field == "joints" else (1e-6, 1e-6)


@pytest.mark.parametrize("rotation", ["euler", "quaternion"])
@pytest.mark.parametrize("name", RIGS)
def test_outputs_equal_numpy_at_every_lod(name: str, rotation: str) -> None:
    rig = compiled(name, rotation)
    npz, _ = golden(name)
    ill = 0
    for lod in range(rig.layout.lod_count):
        model = TorchRig(rig, lod)
        for mode in ("raw", "gui"):
            x = np.array(npz[f"{mode}/inputs"], np.float32)
            if mode == "raw":
                def numpy_eval(inputs):
                    return rig.evaluate(raw=inputs, lod=lod)
                got = model(raw=x)
            else:
                def numpy_eval(inputs):
                    return rig.evaluate(gui=inputs, raw=rig.rest_raw, lod=lod)
                got = model(gui=x, raw=rig.rest_raw)
            ref = numpy_eval(x)
            moved: dict = {}

            def moves(field: str) -> np.ndarray:
                if not moved:
                    values = spread(lambda i: [getattr(numpy_eval(i), f) for f in FIELDS], [x])
                    moved.update(zip(FIELDS, values))
                return moved[field]

            for field in FIELDS:
                actual = getattr(got, field).detach().numpy()
                ill += check_close(f"{name} {rotation} LOD {lod} {mode} {field}", getattr(ref, field), actual,
                                   *_tolerance(field), lambda f=field: moves(f))
    # the second rule is for a handful of ill-conditioned elements, not a blanket allowance
    assert ill <= 8 * rig.layout.lod_count


@pytest.mark.parametrize("rotation", ["euler", "quaternion"])
@pytest.mark.parametrize("name", RIGS)
def test_deformation_equals_numpy(name: str, rotation: str) -> None:
    """Blend shapes, skinning and normals of every mesh, from the same rig outputs. Measured
    here: positions within 1e-6 of the mesh's extent (not of each coordinate: up to ~40 float32
    ulps of a coordinate near 0 that cancels terms of the mesh's size), normals within 1e-5."""
    rig = compiled(name, rotation)
    dna = dna_of(name)
    npz, _ = golden(name)
    out = rig.evaluate(raw=npz["raw/inputs"])
    model = TorchRig(rig, 0)
    given = TorchOutputs(**{f: torch.from_numpy(np.array(getattr(out, f))) for f in FIELDS})
    sk = rig.skeleton
    for index in range(len(dna.geometry.meshes)):
        mesh = DeformableMesh.from_dna(dna, index)
        positions, normals = rig.deform(out, mesh)
        got_p, got_n = (t.numpy() for t in model.deform(given, model.mesh(mesh)))

        def numpy_pose(joints, weights, points, deltas, translations, rotations):
            skeleton = Skeleton.from_arrays(sk.parents, translations, rotations, sk.rotation_sequence,
                                            sk.rotation_signs, sk.rotation_in_degrees)
            return pose(dataclasses.replace(mesh, positions=points, delta_values=deltas), skeleton,
                        dataclasses.replace(out, joints=joints, blend_shapes=weights))

        inputs = [out.joints, out.blend_shapes, mesh.positions, mesh.delta_values, sk.neutral_translations,
                  sk.neutral_rotations]
        moved = []

        def moves(k: int) -> np.ndarray:
            if not moved:
                moved.extend(spread(numpy_pose, inputs))
            return moved[k]

        # positions: float32 rounding at the mesh's size (a coordinate near 0 is a difference
        # of terms that size); the blend sums in another order than numpy's kernel
        extent = float(np.abs(mesh.positions).max())
        check_close(f"{name} {rotation} mesh {index} positions", positions, got_p, 1e-6 * extent, 1e-6,
                    lambda: moves(0))
        check_close(f"{name} {rotation} mesh {index} normals", normals, got_n, 1e-5, 1e-6, lambda: moves(1))


def test_float64_and_batch_shapes() -> None:
    """float64 works end to end (within float32 rounding of numpy on a well-conditioned rig);
    one frame ``(R,)`` evaluates as ``N = 1``."""
    rig = compiled("tiny")
    x = golden("tiny")[0]["raw/inputs"]
    single = TorchRig(rig, 0)(raw=x[0]).joints
    assert single.shape == (1, rig.layout.joints, 9)
    wide = TorchRig(rig, 0, dtype=torch.float64)(raw=x)
    assert wide.joints.dtype == torch.float64
    ref = rig.evaluate(raw=x)
    for field in ("raw", "psd", "ml", "animated_maps"):  # float32 rounding only
        np.testing.assert_allclose(getattr(wide, field).numpy(), getattr(ref, field), rtol=1e-5, atol=1e-6)
    # the RBF solver amplifies float32 rounding (its kernel-matrix inverse): float64 is ~3e-4 away
    np.testing.assert_allclose(wide.rbf.numpy(), ref.rbf, atol=1e-3)


def test_zero_copy_crossings() -> None:
    """numpy in and out without copies: a float32 input shares memory with the raw output's
    source, and :meth:`TorchOutputs.numpy` views the tensors' memory."""
    rig = compiled("tiny")
    model = TorchRig(rig, 0)
    x = np.array(golden("tiny")[0]["raw/inputs"], np.float32)
    t = model.tensor(x)
    assert t.data_ptr() == x.ctypes.data
    out = model(raw=t)
    arrays = out.numpy()
    assert arrays.joints.ctypes.data == out.joints.data_ptr()
    np.testing.assert_array_equal(arrays.raw, x)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_cuda_equals_cpu() -> None:
    rig = compiled("medium")
    x = golden("medium")[0]["raw/inputs"]
    cpu = TorchRig(rig, 0)(raw=x)
    gpu = TorchRig(rig, 0, device=torch.device("cuda"))(raw=x)
    for field in FIELDS:
        np.testing.assert_allclose(getattr(gpu, field).cpu().numpy(), getattr(cpu, field).numpy(), rtol=1e-5,
                                   atol=1e-5)
