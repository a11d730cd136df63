"""Machine-learned behaviour (``riglogic-eval.md`` 8) and ML-driven joints (7.7).

Golden stage test: the ML stage alone, fed what the reference's ML stage saw. ML runs first
in ``calculate()``, so in frame ``f`` it reads the golden raw controls of ``f`` and the PSD,
ML and RBF values left by frame ``f - 1`` (a fresh instance's initial values for frame 0);
its ML block is compared with the golden ``ml`` of frame ``f``. The dot products are summed
in the reference's order and ``tanh``/``exp`` are glibc's, so the match is bit for bit.

No golden rig has ML-driven joints (``mlbJoints``), so those are checked on small synthetic
variants of ``ml_ext`` against the formulas of 7.7.
"""

from __future__ import annotations

import copy
import ctypes

import numpy as np
import pytest

from dnarig.dna.coordsys import change_of_basis
from dnarig.rig.rig import Rig
from dnarig.dna.rotations import (DEG2RAD, RAD2DEG, euler_to_quaternion, quaternion_multiply, quaternion_normalize,
                              quaternion_to_euler)
from dnarig.dna.libm32 import expf, expm1f, tanhf
from dnarig.rig.stages.ml import MLJoints, MLNetworks, activate, dense
from support.reference_view import corpus_dir
from support.golden import compiled, dna_of, golden, ml_joints_dna, system_glibc_236 as _system_glibc_236

F32 = np.float32
CORPUS = corpus_dir()
ML_RIGS = ["tiny", "small", "medium", "ml_ext"]
RIGS = ML_RIGS + ["metahuman_scale_behavior"]


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, F32).view(np.uint32)


def ml_stage_inputs(rig: Rig, z, key: str) -> np.ndarray:
    """Per frame: golden raw of the frame, PSD / ML / RBF of the frame before."""
    cur = np.concatenate([z[f"{key}/raw"], z[f"{key}/psd"], z[f"{key}/ml"], z[f"{key}/rbf"]], axis=1).astype(F32)
    prev = np.vstack([rig.initial_controls[None], cur[:-1]])
    prev[:, :rig.layout.raw] = cur[:, :rig.layout.raw]
    return prev


# ------------------------------------------------------------------------------ golden


@pytest.mark.parametrize("rig_name", RIGS)
@pytest.mark.parametrize("exact", [True, False], ids=["reference-order", "matmul"])
def test_ml_controls_match_golden(rig_name: str, exact: bool) -> None:
    z, _ = golden(rig_name)
    rig = compiled(rig_name)
    lay = rig.layout
    stage = MLNetworks.build(dna_of(rig_name), lay, exact=exact)
    if stage is None:
        assert rig_name == "metahuman_scale_behavior" and rig.ml_networks is None and lay.ml == 0
        return
    for mode in ("raw", "gui"):
        for lod in z["eval_lods"]:
            key = f"{mode}/lod{lod}"
            frame = rig.new_frame(len(z[f"{key}/raw"]))
            frame.controls[:] = ml_stage_inputs(rig, z, key)
            stage.run(frame, int(lod))
            ours, ref = frame.controls[:, lay.ml_offset:lay.rbf_offset], z[f"{key}/ml"]
            err = np.abs(ours - ref)
            assert (err <= 1e-6).all(), f"{key}: max err {err.max():.3g}"
            if exact:
                np.testing.assert_array_equal(bits(ours), bits(ref), err_msg=key)


@pytest.mark.parametrize("rig_name", ML_RIGS)
def test_active_operations_per_lod_match_golden(rig_name: str) -> None:
    """Sets without MLP / weighted-sum ops are dropped; the rest keep their LOD lists."""
    z, meta = golden(rig_name)
    stage = compiled(rig_name).ml_networks
    assert len(stage.sets) == meta["riglogic_euler"]["getMLOperationSetCount"][0]
    for lod in z["eval_lods"]:
        sets = stage.operation_indices(int(lod))
        for s, ops in enumerate(sets):
            np.testing.assert_array_equal(ops, z[f"lod{lod}/ml_operation_indices/type0/set{s}"])
        stats = meta["riglogic_euler"]["perLOD_stats"][int(lod)]
        assert sum(len(x) for x in sets) == stats["mlOperationCount"]


@pytest.mark.parametrize("rig_name", ML_RIGS)
def test_load_ml_off_matches_golden(rig_name: str) -> None:
    """``flags/loadMachineLearnedBehavior_off``: ML controls keep their initial values (1 for
    ``*.qw``), everything they drive follows."""
    z, meta = golden(rig_name)
    rig = compiled(rig_name, load_ml=False)
    assert rig.ml_networks is None
    flags = meta["flag_frames"]
    inst = rig.instance()
    inst.set_lod(int(flags["lod"]))
    prefix = "flags/loadMachineLearnedBehavior_off"
    for row, f in enumerate(z["flags/raw_frame_indices"]):
        inst.set_raw(z["raw/inputs"][f])
        out = inst.calculate()
        np.testing.assert_array_equal(out.ml, rig.initial_controls[rig.layout.ml_offset:rig.layout.rbf_offset])
        for name, tol in (("raw", 1e-6), ("psd", 1e-6), ("ml", 0), ("rbf", 1e-5), ("blend_shapes", 1e-6),
                          ("animated_maps", 1e-6)):
            np.testing.assert_allclose(getattr(out, name), z[f"{prefix}/{name}"][row], rtol=0, atol=tol,
                                       err_msg=name)
        ref = z[f"{prefix}/joints_euler"][row]
        assert (np.abs(out.joints.reshape(-1) - ref) <= 1e-4 + 1e-5 * np.abs(ref)).all()


def test_ml_reads_psd_values_of_the_previous_calculate() -> None:
    """ML runs before PSD: an ML input that is a PSD control sees last call's value (0 first)."""
    dna = copy.deepcopy(dna_of("tiny"))
    rig0 = Rig(dna)
    psd = rig0.layout.psd_offset + int(rig0.psd_indices(0)[0])
    dna.ml.neural_networks[0].input_indices = np.array([0, 1, 2, psd], np.uint16)
    rig = Rig(dna)
    raw = golden("tiny")[0]["raw/inputs"][3]
    inst = rig.instance()
    inst.set_raw(raw)
    first = inst.calculate().copy()
    second = inst.calculate()
    assert first.psd[psd - rig.layout.psd_offset] != 0

    def ml_with(psd_value: float) -> np.ndarray:
        frame = rig.new_frame(1)
        frame.controls[0, :rig.layout.raw] = raw
        frame.controls[0, psd] = psd_value
        rig.ml_networks.run(frame, 0)
        return frame.controls[0, rig.layout.ml_offset:rig.layout.rbf_offset]

    np.testing.assert_array_equal(first.ml, ml_with(0))
    np.testing.assert_array_equal(second.ml, ml_with(first.psd[psd - rig.layout.psd_offset]))
    assert not np.array_equal(first.ml, second.ml)


# ------------------------------------------------------------------------------ maths

# (argument, C library result) bit patterns from glibc 2.36 x86-64, at arguments where the
# correctly rounded float64 result rounds the other way
LIBM_VECTORS = {
    "tanhf": [(0x3DA5587C, 0x3DA4FCC2), (0xBF5E435D, 0xBF3351C3), (0xBE4A1ED2, 0xBE47892A),
              (0x3F38183D, 0x3F1DCA04), (0xBF0C3D72, 0xBEFF6D10), (0x3FAEBF40, 0x3F60AA27)],
    "expf": [(0x4126946C, 0x4701CEEA), (0x411257FA, 0x46129564), (0x41017AB8, 0x454C5B93),
             (0xC105E207, 0x397388FE), (0x41188649, 0x4657B3E9), (0xC125360F, 0x38097D0D)],
    "expm1f": [(0xBFCA0766, 0xBF4B2EF0), (0x3F94E3DD, 0x400CCF94), (0x40DA65D7, 0x4465E0DC),
               (0x40D40684, 0x443C5374), (0xBEEBA7B6, 0xBEBCDE3A), (0x41027A2A, 0x45597218)],
}
FUNCTIONS = {"tanhf": tanhf, "expf": expf, "expm1f": expm1f}


@pytest.mark.parametrize("name", sorted(LIBM_VECTORS))
def test_libm_known_results(name: str) -> None:
    args = np.array([a for a, _ in LIBM_VECTORS[name]], np.uint32).view(F32)
    expected = np.array([r for _, r in LIBM_VECTORS[name]], np.uint32)
    np.testing.assert_array_equal(bits(FUNCTIONS[name](args)), expected)


@pytest.mark.skipif(_system_glibc_236() is None, reason="needs the system C library to be glibc 2.36 x86-64")
@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_libm_matches_the_system_glibc(name: str) -> None:
    fn = getattr(_system_glibc_236(), name)
    fn.restype, fn.argtypes = ctypes.c_float, [ctypes.c_float]
    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-30, 30, 6000), rng.uniform(-1.5, 1.5, 6000), rng.standard_normal(2000) * 1e-4,
                        [0.0, -0.0, np.inf, -np.inf, np.nan, 22.0, -22.0, 88.7, 89.0, -104.0, 1e-40]]).astype(F32)
    x = np.concatenate([x, rng.integers(0, 2 ** 32, 6000, dtype=np.uint64).astype(np.uint32).view(F32)])
    ref = np.array([fn(v) for v in x.tolist()], F32)
    ours = FUNCTIONS[name](x)
    same = (bits(ours) == bits(ref)) | (np.isnan(ours) & np.isnan(ref))
    assert same.all(), x[~same][:5]


def test_activation_functions() -> None:
    s = np.array([-2.0, -0.0, 0.0, 0.5, np.nan], F32)
    np.testing.assert_array_equal(activate(s, 0), s)
    np.testing.assert_array_equal(activate(s, 1), [0, -0.0, 0, 0.5, 0])  # NaN is not >= 0: 0
    np.testing.assert_array_equal(activate(s[:4], 2, F32(0.1)), [F32(-2) * F32(0.1), -0.0, 0, 0.5])
    np.testing.assert_allclose(activate(s[:4], 3), np.tanh(s[:4].astype(np.float64)), rtol=1e-6)
    np.testing.assert_allclose(activate(s[:4], 4), 1 / (1 + np.exp(-s[:4].astype(np.float64))), rtol=1e-6)
    assert activate(np.array([-200.0], F32), 4)[0] == 0 and activate(np.array([200.0], F32), 4)[0] == 1
    assert all(activate(s, f).dtype == F32 for f in range(5))


@pytest.mark.parametrize("rows,cols", [(1, 1), (3, 5), (5, 6), (8, 4), (12, 9), (13, 17), (40, 33)])
def test_dense_is_batch_invariant_and_close_to_matmul(rows: int, cols: int) -> None:
    rng = np.random.default_rng(rows * 100 + cols)
    x = rng.standard_normal((9, cols)).astype(F32)
    w = rng.standard_normal((rows, cols)).astype(F32)
    full = dense(x, w, rows)
    single = np.vstack([dense(x[i:i + 1], w, rows) for i in range(len(x))])
    np.testing.assert_array_equal(full, single)
    np.testing.assert_allclose(full, x.astype(np.float64) @ w.T.astype(np.float64), rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(dense(x, w, rows // 2 + 1), full[:, :rows // 2 + 1])


# ------------------------------------------------------------------------------ masks and LOD rows


def test_masked_network_writes_zeros_and_unmasked_is_unscaled() -> None:
    dna = dna_of("small")
    rig = compiled("small")
    stage = rig.ml_networks
    raw = golden("small")[0]["raw/inputs"]
    lay = rig.layout

    def run(mask):
        frame = rig.new_frame(len(raw))
        frame.controls[:, :lay.raw] = raw
        frame.controls[:, lay.ml_offset:lay.rbf_offset] = 7  # stale values, to see what is written
        stage.run(frame, 0, mask)
        return frame.controls[:, lay.ml_offset:lay.rbf_offset]

    ones = run(None)
    np.testing.assert_array_equal(run(np.ones(stage.region_count, F32)), ones)
    np.testing.assert_array_equal(run(np.full(stage.region_count, 0.25, F32)), ones)  # a switch, not a scale
    off = run(np.zeros(stage.region_count, F32))
    outputs = np.concatenate([np.asarray(n.output_indices) for n in dna.ml.neural_networks]) - lay.ml_offset
    np.testing.assert_array_equal(off[:, outputs], 0)
    # per frame: only the masked frames change
    mask = np.ones((len(raw), stage.region_count), F32)
    mask[::2] = 0
    mixed = run(mask)
    np.testing.assert_array_equal(mixed[::2], off[::2])
    np.testing.assert_array_equal(mixed[1::2], ones[1::2])


def _ml_ext_with(params: list) -> Rig:
    """ml_ext with new parameters for the MLP of net 3 (set 1, op 2)."""
    dna = copy.deepcopy(dna_of("ml_ext"))
    dna.ml.type_data[0].operations[1][2].parameters = np.array(params, np.uint32)
    return Rig(dna)


def test_last_layer_rows_per_lod_limit_the_written_outputs() -> None:
    rig = compiled("ml_ext")
    lay = rig.layout
    raw = golden("ml_ext")[0]["raw/inputs"][5:9]
    outs = []
    for lod in range(lay.lod_count):
        frame = rig.new_frame(len(raw))
        frame.controls[:, :lay.raw] = raw
        rig.ml_networks.run(frame, lod)
        outs.append(frame.controls[:, lay.ml_offset + 9:lay.ml_offset + 12])
    # net 3 parameters [3, 5 5 5 5, 3 2 1 1]: 3, 2, 1, 1 of its 3 outputs are written
    for lod, n in enumerate([3, 2, 1, 1]):
        np.testing.assert_array_equal(outs[lod][:, :n], outs[0][:, :n])
        np.testing.assert_array_equal(outs[lod][:, n:], 0)


def test_hidden_rows_not_computed_keep_stale_buffer_values() -> None:
    """Hidden layer 0 limited to 3 of 5 rows at LOD 1: rows 3, 4 keep what the work buffer held
    (0 for a fresh frame, the values of the previous evaluation otherwise)."""
    rig = _ml_ext_with([3, 5, 3, 5, 5, 3, 3, 3, 3])
    lay = rig.layout
    net = dna_of("ml_ext").ml.neural_networks[3]
    (w0, b0), (w1, b1) = [(np.asarray(l.weights, F32).reshape(len(l.biases), -1), np.asarray(l.biases, F32))
                          for l in net.layers]
    raw = golden("ml_ext")[0]["raw/inputs"]
    a, b = raw[5:6], raw[9:10]

    def reference(x_now, hidden_rows_3_4):
        h = activate(dense(x_now[:, net.input_indices], w0, 5) + b0, 1)
        h[:, 3:] = hidden_rows_3_4
        return dense(h, w1, 3) + b1

    def outputs(frame):
        return frame.controls[:, lay.ml_offset + 9:lay.ml_offset + 12]

    fresh = rig.new_frame(1)
    fresh.controls[:, :lay.raw] = b
    rig.ml_networks.run(fresh, 1)
    np.testing.assert_array_equal(outputs(fresh), reference(b, 0))

    frame = rig.new_frame(1)
    frame.controls[:, :lay.raw] = a
    rig.ml_networks.run(frame, 0)
    stale = activate(dense(a[:, net.input_indices], w0, 5) + b0, 1)[:, 3:]
    frame.controls[:, :lay.raw] = b
    rig.ml_networks.run(frame, 1)
    np.testing.assert_array_equal(outputs(frame), reference(b, stale))
    assert not np.array_equal(outputs(frame), outputs(fresh))


# ------------------------------------------------------------------------------ ML-driven joints




def _stage_frame(rig: Rig, rng, n: int = 6):
    """A frame with random controls and random prior joint outputs (unit quaternions in the
    rotation slots in quaternion mode)."""
    frame = rig.new_frame(n)
    frame.controls[:] = rng.uniform(-1, 1, frame.controls.shape).astype(F32)
    frame.joints[:] = rng.uniform(-1, 1, frame.joints.shape).astype(F32)
    if rig.layout.quaternion:
        j = frame.joints.reshape(n, -1, 10)
        j[..., 3:7] = quaternion_normalize(j[..., 3:7])
    return frame


M0 = 34  # ml_ext: first ML control (R + P = 24 + 10)
JOINT = 3  # in every LOD of ml_ext
OTHER = 4  # in LODs 0 and 1 only


@pytest.mark.parametrize("degrees", [False, True])
def test_quaternion_ml_joints(degrees: bool) -> None:
    """ML rotation type quaternion (B = 10): qx..qw pairs, a translation and a scale pair."""
    c, ct, cs = M0 + 1, M0 + 6, M0 + 7
    outs = [JOINT * 10 + a for a in (3, 4, 5, 6, 0, 8)]
    dna = ml_joints_dna([1], [1], [c, c + 1, c + 2, c + 3, ct, cs], outs, rotation_unit=0 if degrees else 1)
    rng = np.random.default_rng(1)
    for rotation in ("quaternion", "euler"):
        rig = Rig(dna, rotation=rotation)
        assert rig.ml_joints is not None and rig.ml_joints.quaternion_ml
        a = rig.layout.attributes
        frame = _stage_frame(rig, rng)
        before = frame.joints.copy().reshape(frame.count, -1, a)
        rig.ml_joints.run(frame, 0)
        after = frame.joints.reshape(frame.count, -1, a)
        v = frame.controls
        q = quaternion_normalize(v[:, c:c + 4])
        np.testing.assert_array_equal(after[:, JOINT, 0], before[:, JOINT, 0] + v[:, ct])
        sy = 8 if rotation == "quaternion" else 7  # B = 10 attribute 8 is sy: 8 + A - B
        np.testing.assert_array_equal(after[:, JOINT, sy], before[:, JOINT, sy] + v[:, cs])
        if rotation == "quaternion":
            np.testing.assert_array_equal(after[:, JOINT, 3:7], quaternion_multiply(q, before[:, JOINT, 3:7]))
        else:
            e = quaternion_to_euler(q, rig.layout.rotation_sequence, rig.layout.rotation_sign)
            np.testing.assert_array_equal(after[:, JOINT, 3:6], before[:, JOINT, 3:6] + (e * RAD2DEG if degrees else e))
        others = np.ones(after.shape[1], bool)
        others[JOINT] = False
        np.testing.assert_array_equal(after[:, others], before[:, others])


@pytest.mark.parametrize("degrees", [False, True])
def test_euler_ml_joints_in_quaternion_output(degrees: bool) -> None:
    c = M0 + 2
    dna = ml_joints_dna([1], [0], [c, c + 1, c + 2], [JOINT * 9 + 3, JOINT * 9 + 4, JOINT * 9 + 5],
                         rotation_unit=0 if degrees else 1)
    rig = Rig(dna, rotation="quaternion")
    frame = _stage_frame(rig, np.random.default_rng(2))
    before = frame.joints.copy().reshape(frame.count, -1, 10)
    rig.ml_joints.run(frame, 0)
    e = frame.controls[:, c:c + 3]
    q = euler_to_quaternion(e * DEG2RAD if degrees else e, rig.layout.rotation_sequence, rig.layout.rotation_sign)
    np.testing.assert_array_equal(frame.joints.reshape(frame.count, -1, 10)[:, JOINT, 3:7],
                                  quaternion_multiply(q, before[:, JOINT, 3:7]))


def test_euler_ml_joints_in_euler_output_reproduce_the_reference_bug() -> None:
    """Euler ML rotation, Euler output: the reference multiplies quaternions made of
    ``v[c:c+4]`` and ``out[rx, ry, rz, sx]`` (clobbering sx); the flag restores the intent."""
    c, ct = M0 + 2, M0 + 8
    dna = ml_joints_dna([1], [0], [c, c + 1, c + 2, ct], [JOINT * 9 + 3, JOINT * 9 + 4, JOINT * 9 + 5, JOINT * 9 + 6])
    rig = Rig(dna, rotation="euler")
    rng = np.random.default_rng(4)
    frame = _stage_frame(rig, rng)
    before = frame.joints.copy().reshape(frame.count, -1, 9)
    rig.ml_joints.run(frame, 0)
    v = frame.controls
    prior = before[:, JOINT, 3:7].copy()
    prior[:, 3] += v[:, ct]  # the additive sx pair is applied first, then read as qw
    expected = quaternion_multiply(quaternion_normalize(v[:, c:c + 4]), prior)
    np.testing.assert_array_equal(frame.joints.reshape(frame.count, -1, 9)[:, JOINT, 3:7], expected)

    intended = MLJoints(dna, rig.layout, reference_euler_bug=False)
    frame = _stage_frame(rig, np.random.default_rng(4))
    before = frame.joints.copy().reshape(frame.count, -1, 9)
    intended.run(frame, 0)
    after = frame.joints.reshape(frame.count, -1, 9)
    np.testing.assert_array_equal(after[:, JOINT, 3:6], before[:, JOINT, 3:6] + frame.controls[:, c:c + 3])
    np.testing.assert_array_equal(after[:, JOINT, 6], before[:, JOINT, 6] + frame.controls[:, ct])


def test_rotation_type_defaults_to_the_configuration() -> None:
    dna = ml_joints_dna([], [], [M0], [JOINT * 10 + 0])
    assert Rig(dna, rotation="quaternion").ml_joints.quaternion_ml
    assert not Rig(ml_joints_dna([], [], [M0], [JOINT * 9 + 0]), rotation="euler").ml_joints.quaternion_ml


def test_ml_joints_follow_the_lod_joint_lists_and_register_for_psds() -> None:
    """Pairs of joints outside a LOD's list are skipped there; their controls register for PSD
    computation (PSD 2 of ml_ext is read by nothing else)."""
    psd2 = 24 + 2
    dna = ml_joints_dna([1], [1], [psd2, M0 + 3], [JOINT * 10 + 0, OTHER * 10 + 1])
    rig = Rig(dna, rotation="quaternion")
    base = compiled("ml_ext", "quaternion")
    for lod in range(rig.layout.lod_count):
        assert 2 in rig.psd_indices(lod) and 2 not in base.psd_indices(lod)
        regs = rig.ml_joints.registered_inputs(lod)
        assert psd2 in regs and ((M0 + 3) in regs) == (lod < 2)
    assert 2 not in Rig(dna, rotation="quaternion", load_joints=False).psd_indices(0)
    for lod in (0, 3):
        frame = _stage_frame(rig, np.random.default_rng(lod))
        before = frame.joints.copy().reshape(frame.count, -1, 10)
        rig.ml_joints.run(frame, lod)
        after = frame.joints.reshape(frame.count, -1, 10)
        np.testing.assert_array_equal(after[:, JOINT, 0], before[:, JOINT, 0] + frame.controls[:, psd2])
        moved = after[:, OTHER, 1] != before[:, OTHER, 1]
        assert moved.all() if lod == 0 else not moved.any()


def test_ml_joints_apply_with_ml_networks_off_and_not_without_joints() -> None:
    dna = ml_joints_dna([1], [1], [M0], [JOINT * 10 + 0])
    assert Rig(dna, load_ml=False).ml_joints is not None
    assert Rig(dna, load_joints=False).ml_joints is None
    assert compiled("ml_ext").ml_joints is None  # the golden rigs have no mlbJoints


def test_qw_outputs_default_to_one_when_masked_off() -> None:
    """An MLP output that drives an ML joint's qw is written 1 (not 0) when masked off."""
    qx = M0 + 9  # net 3 scatters to ML controls 9, 10, 11 (indices 43, 44, 45)
    dna = ml_joints_dna([1], [1], [qx, qx + 1, qx + 2], [JOINT * 10 + 4, JOINT * 10 + 5, JOINT * 10 + 6])
    rig = Rig(dna, rotation="quaternion")
    frame = rig.new_frame(1)
    frame.controls[:, :rig.layout.raw] = golden("ml_ext")[0]["raw/inputs"][7]
    rig.ml_networks.run(frame, 0, np.zeros(rig.ml_networks.region_count, F32))
    np.testing.assert_array_equal(frame.controls[0, qx:qx + 3], [0, 0, 1])


def test_coordinate_conversion_of_ml_controls() -> None:
    """All seven keys present and different from the DNA: the ML controls are converted in place
    (translation t Cm, scale |s Cm|) before they are applied."""
    c = M0
    keys = [1, 3, 4, 5, 6, 7, 8, 9]
    seq = int(dna_of("ml_ext").descriptor.rotation_sequence)
    values = [1, 0, 2, 4, 1, 1, 1, seq]  # x axis "left" where the DNA says "right"
    outs = [JOINT * 10 + a for a in (0, 1, 2, 7, 8, 9)]
    dna = ml_joints_dna(keys, values, list(range(c, c + 6)), outs)
    rig = Rig(dna, rotation="quaternion")
    cm = change_of_basis((0, 2, 4), tuple(dna.descriptor.coordinate_system))
    np.testing.assert_array_equal(cm, np.diag([-1, 1, 1]).astype(F32))
    frame = _stage_frame(rig, np.random.default_rng(9))
    v0 = frame.controls.copy()
    before = frame.joints.copy().reshape(frame.count, -1, 10)
    rig.ml_joints.run(frame, 0)
    expected_v = v0[:, c:c + 6] * np.array([-1, 1, 1, 1, 1, 1], F32)
    expected_v[:, 3:] = np.abs(expected_v[:, 3:])
    np.testing.assert_array_equal(frame.controls[:, c:c + 6], expected_v)
    after = frame.joints.reshape(frame.count, -1, 10)
    slots = [0, 1, 2, 7, 8, 9]
    np.testing.assert_array_equal(after[:, JOINT, slots], before[:, JOINT, slots] + expected_v)
    # rotations go through Euler angles (source convention) and back (the DNA's)
    rot = ml_joints_dna(keys, values, [c + 2, c + 3, c + 4, c + 5], [JOINT * 10 + a for a in (3, 4, 5, 6)])
    rig = Rig(rot, rotation="quaternion")
    frame = _stage_frame(rig, np.random.default_rng(10))
    q0 = frame.controls[:, c + 2:c + 6].copy()
    rig.ml_joints.run(frame, 0)
    np.testing.assert_array_equal(frame.controls[:, c + 2:c + 6], rig.ml_joints.conversion.quaternions(q0))
    assert not np.allclose(frame.controls[:, c + 2:c + 6], q0)
    same = ml_joints_dna(keys, [1, 1, 2, 4, 1, 1, 1, seq], list(range(c, c + 6)), outs)
    assert Rig(same).ml_joints.conversion is None  # source == destination: nothing to do


def test_zero_ml_quaternion_gives_nan_rotation() -> None:
    """normalize(0) is 0 * inf in float32, as in the reference: the joint's rotation is NaN."""
    c = M0 + 1
    dna = ml_joints_dna([1], [1], [c], [JOINT * 10 + 3])
    rig = Rig(dna, rotation="quaternion")
    frame = rig.new_frame(1)
    frame.controls[0, c:c + 4] = 0
    rig.ml_joints.run(frame, 0)
    assert np.isnan(frame.joints.reshape(1, -1, 10)[0, JOINT, 3:7]).all()
