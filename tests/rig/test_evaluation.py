"""Rig evaluation against the reference's golden outputs (``<rig>.eval.npz``).

The golden protocol (conformance README, "Evaluation protocol"): one fresh instance per
(mode, LOD, rotation type), ``setLOD`` once, frames in order. GUI mode maps GUI -> raw, then
sets the quaternion raw controls explicitly; raw mode sets every raw control.
Tolerances are the issue's: joints 1e-4 + 1e-5 |ref|, everything else 1e-6 (RBF 1e-5).
"""

from __future__ import annotations


import numpy as np
import pytest

import dnarig
from dnarig.rig.rig import Rig
from support.reference_view import corpus_dir
from support.golden import compiled, golden

CORPUS = corpus_dir()
RIGS = ["tiny", "small", "medium", "ml_ext", "metahuman_scale_behavior"]
ROTATIONS = ["euler", "quaternion"]


def run_protocol(rig: Rig, z, mode: str, lod: int) -> dict:
    """Outputs of every frame, evaluated like the golden run (one instance, frames in order)."""
    inst = rig.instance()
    inst.set_lod(lod)
    quat_idx = z["quat_raw_indices"]
    rows = {k: [] for k in ("raw", "psd", "ml", "rbf", "joints", "blend_shapes", "animated_maps", "extra")}
    for f in range(len(z[f"{mode}/inputs"])):
        if mode == "gui":
            inst.set_gui(z["gui/inputs"][f])
            inst.map_gui_to_raw()
            rows["extra"].append(inst.controls[:rig.layout.raw].copy())  # raw_mapped
            inst.controls[quat_idx] = z["gui/quat_values"][f]
        else:
            inst.set_raw(z["raw/inputs"][f])
        out = inst.calculate().copy()  # views of the instance's state
        for k in ("raw", "psd", "ml", "rbf", "blend_shapes", "animated_maps"):
            rows[k].append(getattr(out, k))
        rows["joints"].append(out.joints.reshape(-1))
        if mode == "raw":
            inst.map_raw_to_gui()
            rows["extra"].append(inst.gui.copy())  # gui_from_raw
    return {k: np.array(v) for k, v in rows.items()}


CASES = [(rig, rot, mode) for rig in RIGS for rot in ROTATIONS for mode in ("raw", "gui")]


@pytest.mark.parametrize("rig_name,rotation,mode", CASES, ids=[f"{r}-{o}-{m}" for r, o, m in CASES])
def test_matches_golden_at_every_lod(rig_name: str, rotation: str, mode: str) -> None:
    z, meta = golden(rig_name)
    rig = compiled(rig_name, rotation)
    failures = []
    for lod in z["eval_lods"]:
        key = f"{mode}/lod{lod}"
        ours = run_protocol(rig, z, mode, int(lod))
        checks = {
            "raw": (ours["raw"], z[f"{key}/raw"], 1e-6),
            "psd": (ours["psd"], z[f"{key}/psd"], 1e-6),
            "ml": (ours["ml"], z[f"{key}/ml"], 1e-6),
            "rbf": (ours["rbf"], z[f"{key}/rbf"], 1e-5),
            "blend_shapes": (ours["blend_shapes"], z[f"{key}/blend_shapes"], 1e-6),
            "animated_maps": (ours["animated_maps"], z[f"{key}/animated_maps"], 1e-6),
            "raw_mapped" if mode == "gui" else "gui_from_raw":
                (ours["extra"], z[f"{key}/raw_mapped"] if mode == "gui" else z[f"raw/lod{lod}/gui_from_raw"], 1e-6),
        }
        for name, (a, b, tol) in checks.items():
            err = np.abs(a - b)
            if a.shape != b.shape or not (err <= tol).all():
                failures.append(f"lod {lod} {name}: max err {err.max() if a.shape == b.shape else a.shape}")
        ref = z[f"{key}/joints_{rotation}"]
        err = np.abs(ours["joints"] - ref)
        bad = err > 1e-4 + 1e-5 * np.abs(ref)
        if bad.any():
            attrs = rig.layout.attributes
            joints = sorted({int(i) // attrs for i in np.nonzero(bad)[1]})
            failures.append(f"lod {lod} joints: {bad.sum()} values, max err {err.max():.3g}, joints {joints[:10]}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("rig_name", RIGS)
def test_neutral_joints(rig_name: str) -> None:
    z, _ = golden(rig_name)
    for rotation in ROTATIONS:
        np.testing.assert_array_equal(compiled(rig_name, rotation).neutral_joints.reshape(-1),
                                      z[f"neutral/joints_{rotation}"])


@pytest.mark.parametrize("rig_name", RIGS)
def test_lod_index_sets(rig_name: str) -> None:
    z, _ = golden(rig_name)
    rig = compiled(rig_name, "euler")
    for lod in z["eval_lods"]:
        np.testing.assert_array_equal(rig.joint_indices(lod), z[f"lod{lod}/joint_indices"])
        np.testing.assert_array_equal(rig.blend_shape_channel_indices(lod), z[f"lod{lod}/blend_shape_channel_indices"])
        np.testing.assert_array_equal(rig.animated_map_indices(lod), z[f"lod{lod}/animated_map_indices"])
        np.testing.assert_array_equal(rig.psd_indices(lod), z[f"lod{lod}/psd_computed_indices"])


@pytest.mark.parametrize("rig_name", ["tiny", "medium", "metahuman_scale_behavior"])
def test_batch_equals_single_frames(rig_name: str) -> None:
    """N frames in one functional call give exactly the numbers of N single calls."""
    z, _ = golden(rig_name)
    for rotation in ROTATIONS:
        rig = compiled(rig_name, rotation)
        x = z["raw/inputs"]
        for lod in z["eval_lods"]:
            batch = rig.evaluate(raw=x, lod=int(lod))
            for f in range(len(x)):
                single = rig.evaluate(raw=x[f], lod=int(lod))
                for name in ("psd", "ml", "rbf", "joints", "blend_shapes", "animated_maps"):
                    np.testing.assert_array_equal(getattr(batch, name)[f], getattr(single, name))


@pytest.mark.parametrize("rig_name", RIGS)
def test_joint_variable_attribute_indices(rig_name: str) -> None:
    z, _ = golden(rig_name)
    for rotation in ROTATIONS:
        rig = compiled(rig_name, rotation)
        for lod in z["eval_lods"]:
            np.testing.assert_array_equal(rig.joint_variable_attribute_indices(int(lod)),
                                          z[f"lod{lod}/joint_variable_attribute_indices_{rotation}"])


FLAGS = {"loadJoints": "load_joints", "loadBlendShapes": "load_blend_shapes", "loadAnimatedMaps": "load_animated_maps",
         "loadRBFBehavior": "load_rbf", "loadTwistSwingBehavior": "load_twist_swing",
         "loadMachineLearnedBehavior": "load_ml"}


def _sequence(rig: Rig, frames: np.ndarray, lod: int) -> dict:
    inst = rig.instance()
    inst.set_lod(lod)
    rows: dict = {k: [] for k in ("raw", "psd", "ml", "rbf", "joints", "blend_shapes", "animated_maps")}
    for x in frames:
        inst.set_raw(x)
        out = inst.calculate().copy()
        for k in rows:
            rows[k].append(getattr(out, k).reshape(-1))
    return {k: np.array(v).reshape(len(frames), -1) for k, v in rows.items()}


@pytest.mark.parametrize("rig_name", RIGS)
@pytest.mark.parametrize("flag", sorted(FLAGS))
def test_load_flags(rig_name: str, flag: str) -> None:
    """Each Configuration load flag off: the stage is a no-op, its outputs empty or initial."""
    z, meta = golden(rig_name)
    dna = dnarig.read(CORPUS / f"{rig_name}.dna")
    rig = Rig(dna, **{FLAGS[flag]: False})
    frames = z["raw/inputs"][z["flags/raw_frame_indices"]]
    ours = _sequence(rig, frames, int(meta["flag_frames"]["lod"]))
    for name in ("raw", "psd", "ml", "rbf", "blend_shapes", "animated_maps", "joints"):
        ref = z[f"flags/{flag}_off/{'joints_euler' if name == 'joints' else name}"]
        assert ours[name].shape == ref.shape, name
        np.testing.assert_allclose(ours[name], ref, rtol=1e-5, atol=1e-4 if name == "joints" else 1e-6, err_msg=name)


@pytest.mark.parametrize("rig_name", RIGS)
def test_pruning_thresholds(rig_name: str) -> None:
    z, meta = golden(rig_name)
    dna = dnarig.read(CORPUS / f"{rig_name}.dna")
    thresholds = {k.replace("PruningThreshold", "_pruning_threshold"): v for k, v in meta["pruning"]["thresholds"].items()}
    for rotation in ROTATIONS:
        rig = Rig(dna, rotation=rotation, **thresholds)
        for lod in meta["pruning"]["lods"]:
            ours = _sequence(rig, z["raw/inputs"], lod)["joints"]
            ref = z[f"pruning/raw/lod{lod}/joints_{rotation}"]
            assert (np.abs(ours - ref) <= 1e-4 + 1e-5 * np.abs(ref)).all(), (rotation, lod)


@pytest.mark.parametrize("rig_name", RIGS)
def test_lod_switch_resets_state(rig_name: str) -> None:
    """fresh; frame k at LOD 0; setLOD(last); calculate; setLOD(lodCount + 5); calculate."""
    z, _ = golden(rig_name)
    rig = compiled(rig_name, "euler")
    last = rig.layout.lod_count - 1
    inst = rig.instance()
    steps = []

    def record() -> None:
        out = inst.outputs.copy()
        steps.append({"raw": out.raw, "psd": out.psd, "ml": out.ml, "rbf": out.rbf, "joints_euler": out.joints.reshape(-1),
                      "blend_shapes": out.blend_shapes, "animated_maps": out.animated_maps, "lod": [inst.lod]})

    record()
    inst.set_raw(z["raw/inputs"][int(z["lod_switch/raw_frame_index"][0])])
    inst.calculate()
    record()
    inst.set_lod(last)
    record()
    inst.calculate()
    record()
    inst.set_lod(rig.layout.lod_count + 5)
    record()
    inst.calculate()
    record()
    for key in steps[0]:
        ours = np.array([np.asarray(s[key], np.float32) for s in steps])
        np.testing.assert_allclose(ours, z[f"lod_switch/{key}"].reshape(ours.shape), rtol=1e-5, atol=1e-4, err_msg=key)


def test_names_and_shapes() -> None:
    rig = compiled("tiny", "euler")
    name = rig.gui_names[2]
    by_name = rig.evaluate(gui={name: 0.7})
    g = np.zeros(len(rig.gui_names), np.float32)
    g[rig.gui_index(name)] = 0.7
    np.testing.assert_array_equal(by_name.raw, rig.evaluate(gui=g).raw)
    x = golden("tiny")[0]["raw/inputs"][:6].reshape(2, 3, -1)
    out = rig.evaluate(raw=x)
    assert out.joints.shape == (2, 3, rig.layout.joints, 9) and out.blend_shapes.shape == (2, 3, 4)
    assert out.joints.dtype == np.float32 and out.raw.dtype == np.float32
    with pytest.raises(KeyError, match="unknown GUI control"):
        rig.evaluate(gui={"CTRL_nope": 1.0})


def test_parallel_joint_groups_give_the_same_numbers() -> None:
    """Spreading the joint groups over threads changes no bit (same kernel source per row)."""
    z, _ = golden("metahuman_scale_behavior")
    dna = dnarig.read(CORPUS / "metahuman_scale_behavior.dna")
    serial, spread = Rig(dna, parallel=False), Rig(dna, parallel=True)
    assert not serial.linear_groups.parallel_lods.any()
    x = z["raw/inputs"][:6]
    for lod in (0, 3):
        for frames in (x[:1], x):
            a, b = serial.evaluate(raw=frames, lod=lod), spread.evaluate(raw=frames, lod=lod)
            np.testing.assert_array_equal(a.joints.view(np.uint32), b.joints.view(np.uint32))


@pytest.mark.parametrize("rig_name", RIGS)
def test_functional_gui_mapping_is_the_reference_s(rig_name: str) -> None:
    """``evaluate(gui=g)`` maps exactly as ``mapGUIToRawControls``: its ``raw`` is the golden
    ``raw_mapped`` (quaternion ``w`` inputs 0 included), for all frames in one call."""
    z, _ = golden(rig_name)
    rig = compiled(rig_name, "euler")
    out = rig.evaluate(gui=z["gui/inputs"])
    np.testing.assert_allclose(out.raw, z["gui/lod0/raw_mapped"], atol=1e-6, rtol=0)


@pytest.mark.parametrize("rig_name", RIGS)
def test_functional_gui_with_the_quaternion_inputs_matches_golden(rig_name: str) -> None:
    """``evaluate(gui=g, raw=r)`` is the golden GUI protocol in one call: ``r`` supplies the raw
    controls the GUI does not drive (here the frames' quaternion inputs)."""
    z, _ = golden(rig_name)
    rig = compiled(rig_name, "euler")
    frames = len(z["gui/inputs"])
    quats = np.zeros((frames, rig.layout.raw), np.float32)
    quats[:, z["quat_raw_indices"]] = z["gui/quat_values"]
    for lod in z["eval_lods"]:
        out = rig.evaluate(gui=z["gui/inputs"], raw=quats, lod=int(lod))
        key = f"gui/lod{lod}"
        np.testing.assert_allclose(out.raw, z[f"{key}/raw"], atol=1e-6, rtol=0)
        for name in ("psd", "blend_shapes", "animated_maps"):
            np.testing.assert_allclose(getattr(out, name), z[f"{key}/{name}"], atol=1e-6, rtol=0, err_msg=name)
        ref = z[f"{key}/joints_euler"]
        err = np.abs(out.joints.reshape(frames, -1) - ref)
        assert (err <= 1e-4 + 1e-5 * np.abs(ref)).all(), f"LOD {lod}: max joint error {err.max()}"


def test_gui_with_rest_raw_gives_finite_poses() -> None:
    """Without quaternion values the reference semantics give NaN twist/swing rotations;
    ``raw=rig.rest_raw`` keeps those inputs at identity instead."""
    z, _ = golden("medium")
    rig = compiled("medium", "euler")
    assert np.isnan(rig.evaluate(gui=z["gui/inputs"][6]).joints).any()
    rest = rig.evaluate(gui=z["gui/inputs"][6], raw=rig.rest_raw)
    assert np.isfinite(rest.joints).all()
    w = [i for i, n in enumerate(rig.raw_names) if n.endswith((".w", ".qw"))]
    assert w and (rest.raw[w] == 1).all()
    named = rig.evaluate(gui=z["gui/inputs"][6], raw={rig.raw_names[w[0]]: 0.5})  # a dict: others at rest
    assert named.raw[w[0]] == 0.5 and (named.raw[w[1:]] == 1).all()
