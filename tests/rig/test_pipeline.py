"""The one-call pipeline (rig/pipeline.py) and compact joint-matrix storage (Rig(dna, storage=)).

Golden values are the reference's (tests/data/conformance); the staged path's own golden tests
are tests/rig/test_evaluation.py, which run through the program for every rig that has one.
"""

from __future__ import annotations

import numpy as np
import pytest

from dnarig.rig import joint_kernels
from dnarig.rig.rig import Rig
from support.golden import compiled, dna_of, golden

MH = "metahuman_scale_behavior"

#: max |joint - reference| the compact storages may add, in joint units (cm, degrees): the
#: documented corpus figures (float16 0.028, bfloat16 0.21), rounded up
STORAGE_TOLERANCE = {"float16": 0.03, "bfloat16": 0.25}


def test_the_metahuman_scale_rig_is_one_compiled_call() -> None:
    rig = compiled(MH, "euler")
    assert rig.program is not None
    assert rig.program.width == rig.layout.controls + rig.layout.joints * 9 + rig.layout.blend_shapes \
        + rig.layout.animated_maps


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(((a.view(np.uint32) == b.view(np.uint32)) | (np.isnan(a) & np.isnan(b))).all())


@pytest.mark.parametrize("rotation", ["euler", "quaternion"])
@pytest.mark.parametrize("rig_name", ["tiny", "medium", "ml_ext"])
def test_every_stage_runs_in_the_compiled_call(rig_name: str, rotation: str) -> None:
    """ML networks, twist/swing, quaternion joint groups and quaternion output are in the
    program too: it gives the stage-by-stage path's bits (whose values the golden tests of
    test_evaluation.py check) at every LOD, for a batch and for an instance whose ML state
    carries across calls and LOD switches, with NaN and zero controls among the frames."""
    rig = Rig(dna_of(rig_name), rotation=rotation)
    staged = Rig(dna_of(rig_name), rotation=rotation)
    object.__setattr__(staged, "program", None)
    assert rig.program is not None and rig.program.ml_work_width > 0
    x = np.random.default_rng(5).uniform(-1.5, 1.5, (9, rig.layout.raw)).astype(np.float32)
    x[3] = 0
    x[4, :5] = np.nan
    names = ("raw", "psd", "ml", "rbf", "joints", "blend_shapes", "animated_maps")
    for lod in range(rig.layout.lod_count):
        a, b = rig.evaluate(raw=x, lod=lod), staged.evaluate(raw=x, lod=lod)
        for name in names:
            assert _same_bits(getattr(a, name), getattr(b, name)), (lod, name)
    one, two = rig.instance(), staged.instance()
    for step, lod in enumerate([0, 2, 2, 1, 0, 3]):
        for inst in (one, two):
            inst.set_lod(lod)
            inst.set_raw(x[step])
        a, b = one.calculate(), two.calculate()
        for name in names:
            assert _same_bits(getattr(a, name), getattr(b, name)), (step, name)


@pytest.mark.parametrize("lod", [0, 7])
def test_program_matches_golden_raw_frames(lod: int) -> None:
    z, _ = golden(MH)
    rig = compiled(MH, "euler")
    out = rig.evaluate(raw=z["raw/inputs"], lod=lod)
    ref = z[f"raw/lod{lod}/joints_euler"]
    assert (np.abs(out.joints.reshape(len(ref), -1) - ref) <= 1e-4 + 1e-5 * np.abs(ref)).all()
    np.testing.assert_allclose(out.blend_shapes, z[f"raw/lod{lod}/blend_shapes"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(out.animated_maps, z[f"raw/lod{lod}/animated_maps"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(out.psd, z[f"raw/lod{lod}/psd"], rtol=0, atol=1e-6)


@pytest.mark.parametrize("storage", ["float32", "bfloat16"])
def test_batches_equal_single_frames_bit_for_bit(storage: str) -> None:
    """One tile plus frames left over (both kernel paths), against one call per frame."""
    rig = Rig(dna_of(MH), storage=storage)
    n = joint_kernels.TILE_FRAMES + 3
    x = np.random.default_rng(7).random((n, rig.layout.raw)).astype(np.float32)
    for lod in (0, 7):
        batch = rig.evaluate(raw=x, lod=lod)
        for f in (0, 1, n - 4, n - 1):
            one = rig.evaluate(raw=x[f], lod=lod)
            for name in ("joints", "psd", "rbf", "blend_shapes", "animated_maps"):
                assert np.array_equal(getattr(batch, name)[f], getattr(one, name), equal_nan=True), (lod, f, name)


def test_gui_frames_map_inside_the_compiled_call() -> None:
    """``evaluate(gui=g)`` maps GUI -> raw in the program: one frame at a time and as a batch,
    the raw controls are the reference's ``mapGUIToRawControls`` and every output agrees bit for
    bit with evaluating the mapped raw controls."""
    z, _ = golden(MH)
    rig = compiled(MH, "euler")
    g = np.ascontiguousarray(z["gui/inputs"], np.float32)
    batch = rig.evaluate(gui=g, lod=3)
    np.testing.assert_allclose(batch.raw, z["gui/lod0/raw_mapped"], atol=1e-6, rtol=0)
    via_raw = rig.evaluate(raw=rig.gui_to_raw(g), lod=3)
    for f in range(len(g)):
        one = rig.evaluate(gui=g[f], lod=3)
        for name in ("raw", "joints", "psd", "blend_shapes", "animated_maps"):
            assert np.array_equal(getattr(one, name), getattr(batch, name)[f]), (f, name)
            assert np.array_equal(getattr(one, name), getattr(via_raw, name)[f]), (f, name)


def test_instance_outputs_are_views_of_its_state() -> None:
    z, _ = golden(MH)
    rig = compiled(MH, "euler")
    inst = rig.instance()
    inst.set_raw(z["raw/inputs"][2])
    out = inst.calculate()
    assert out is inst.outputs
    assert np.shares_memory(out.raw, inst.controls)
    ref = z["raw/lod0/joints_euler"][2]
    assert (np.abs(out.joints.reshape(-1) - ref) <= 1e-4 + 1e-5 * np.abs(ref)).all()
    kept = out.copy()
    inst.set_raw(z["raw/inputs"][3])
    inst.calculate()
    assert not np.array_equal(kept.joints, out.joints)  # the views moved on, the copy did not


def test_instance_lod_switch_runs_the_new_lod() -> None:
    """The instance's precomputed call follows set_lod: its frames at LOD 7 and back at LOD 0
    are the golden ones, and equal a fresh one-frame evaluate bit for bit."""
    z, _ = golden(MH)
    rig = compiled(MH, "euler")
    inst = rig.instance()
    x = z["raw/inputs"][1]
    for lod in (7, 0):
        inst.set_lod(lod)
        inst.set_raw(x)
        out = inst.calculate()
        ref = z[f"raw/lod{lod}/joints_euler"][1]
        assert (np.abs(out.joints.reshape(-1) - ref) <= 1e-4 + 1e-5 * np.abs(ref)).all(), lod
        one = rig.evaluate(raw=x, lod=lod)
        for name in ("joints", "psd", "rbf", "blend_shapes", "animated_maps"):
            assert np.array_equal(getattr(out, name), getattr(one, name), equal_nan=True), (lod, name)


@pytest.mark.parametrize("storage", ["float16", "bfloat16"])
@pytest.mark.parametrize("rig_name", ["small", MH])
def test_compact_storage_stays_within_its_documented_error(rig_name: str, storage: str) -> None:
    z, meta = golden(rig_name)
    rig = Rig(dna_of(rig_name), storage=storage)
    assert rig.linear_groups.values.itemsize == 2
    for lod in z["eval_lods"]:
        out = rig.evaluate(raw=z["raw/inputs"], lod=int(lod)).joints
        ref = z[f"raw/lod{lod}/joints_euler"]
        err = np.abs(out.reshape(len(ref), -1) - ref)
        assert err.max() <= STORAGE_TOLERANCE[storage] + 1e-4, (lod, err.max())


def test_storage_values_widen_exactly() -> None:
    v = np.array([0.0, 1.0, -2.5, 0.1, 26.137695, 1e-3], np.float32)
    half = joint_kernels.decode_values(joint_kernels.encode_values(v, "float16"))
    np.testing.assert_array_equal(half, v.astype(np.float16).astype(np.float32))
    bf = joint_kernels.decode_values(joint_kernels.encode_values(v, "bfloat16"))
    assert np.all(np.abs(bf - v) <= np.abs(v) * 2.0 ** -8)  # round to nearest: half an ulp of 8 bits
    np.testing.assert_array_equal(bf[:3], v[:3])  # exactly representable
    with pytest.raises(ValueError, match="storage"):
        Rig(dna_of("tiny"), storage="int8")
    with pytest.raises(ValueError, match="float16"):
        joint_kernels.encode_values(np.array([1e6], np.float32), "float16")
