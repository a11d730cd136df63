"""Synthetic rigs (``dnarig.rigs.synth``): validity, determinism, dimensions, round trips,
evaluation and the ``dnarig synth`` command."""

from __future__ import annotations

import dataclasses
import json
import re
import time
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

import dnarig
from dnarig.cli import main
from dnarig.mesh.deform import DeformableMesh
from dnarig.rigs.synth import (PRESETS, BodyDimensions, Dimensions, HeadDimensions, describe, preset_dimensions,
                          synthesize)

ALL = list(PRESETS)
SMALL = ["tiny", "small"]


@lru_cache(maxsize=None)
def rig(preset: str, seed: int = 0, geometry: bool = False) -> dnarig.DNA:
    """Each rig is built once per test session (treat it as read-only)."""
    return synthesize(preset, seed, geometry=geometry)


@lru_cache(maxsize=None)
def rig_bytes(preset: str, seed: int = 0, geometry: bool = False) -> bytes:
    return dnarig.to_bytes(rig(preset, seed, geometry))


def unit_quaternion_frames(dna: dnarig.DNA, n: int, rng: np.random.Generator) -> np.ndarray:
    """Raw frames: uniform [0, 1], quaternion inputs (``<joint>.x/.y/.z/.w``) unit quaternions."""
    x = rng.random((n, dna.raw_control_count)).astype(np.float32)
    for i, name in enumerate(dna.definition.raw_control_names):
        if name.endswith(".x"):
            q = rng.standard_normal((n, 4))
            x[:, i:i + 4] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return x


# ---------------------------------------------------------------------------- validity

@pytest.mark.parametrize("preset", ALL)
def test_every_preset_validates(preset: str) -> None:
    assert dnarig.validate(rig(preset)) == []


@pytest.mark.parametrize("preset", SMALL)
def test_small_presets_with_geometry_validate(preset: str) -> None:
    assert dnarig.validate(rig(preset, geometry=True)) == []


@pytest.mark.parametrize("preset", ALL)
def test_lod_filtered_loads_stay_valid(preset: str) -> None:
    """Channels and maps are numbered by LOD importance, so the reader's LOD filter (which
    keeps their numbers) leaves a valid rig at every LOD."""
    data = rig_bytes(preset)
    for lod in range(rig(preset).lod_count):
        assert dnarig.validate(dnarig.read(data, max_lod=lod)) == [], lod
    assert dnarig.validate(dnarig.read(data, min_lod=0, max_lod=0)) == []


def test_other_seeds_validate() -> None:
    for seed in (1, 7, 12345):
        for preset in ALL:
            assert dnarig.validate(synthesize(preset, seed)) == [], (preset, seed)


# ---------------------------------------------------------------------------- determinism

@pytest.mark.parametrize("preset", ALL)
def test_same_seed_same_bytes_other_seed_different(preset: str) -> None:
    assert dnarig.to_bytes(synthesize(preset, 0)) == rig_bytes(preset)
    assert dnarig.to_bytes(synthesize(preset, 1)) != rig_bytes(preset)


@pytest.mark.parametrize("preset", SMALL)
def test_geometry_is_deterministic_and_leaves_behavior_alone(preset: str) -> None:
    with_geo = rig(preset, geometry=True)
    assert dnarig.to_bytes(synthesize(preset, 0, geometry=True)) == rig_bytes(preset, 0, True)
    plain = dnarig.read(rig_bytes(preset))
    again = dnarig.read(rig_bytes(preset, 0, True))
    again.geometry = plain.geometry
    assert dnarig.to_bytes(again) == rig_bytes(preset)  # only the geometry layer differs
    assert with_geo.geometry.meshes and not rig(preset).geometry.meshes


# ---------------------------------------------------------------------------- round trips

@pytest.mark.parametrize("preset", ALL)
def test_binary_round_trip_is_byte_identical(preset: str) -> None:
    data = rig_bytes(preset)
    assert dnarig.to_bytes(dnarig.read(data)) == data


@pytest.mark.parametrize("preset", SMALL)
def test_json_round_trip(preset: str) -> None:
    data = rig_bytes(preset, 0, True)
    text = dnarig.to_bytes(rig(preset, geometry=True), format="json")
    assert dnarig.to_bytes(dnarig.read(text)) == data


# ---------------------------------------------------------------------------- dimensions

@pytest.mark.parametrize("preset", ALL)
def test_requested_dimensions(preset: str) -> None:
    dims = preset_dimensions(preset)
    dna = rig(preset)
    info = describe(dna)
    L = dims.lod_count
    assert info["lods"] == L and dna.descriptor.lod_count == L
    assert info["gui_controls"] == dims.gui and info["raw_controls"] == dims.raw
    assert info["psds"] == dims.psds
    assert info["joints"] == dims.joints and info["joints_per_lod"] == list(dims.joints_per_lod)
    assert info["joint_groups"] == dims.joint_groups
    if dims.joint_group_rows:
        assert info["joint_group_rows"] == dims.joint_group_rows
    if dims.joint_group_values:
        assert abs(info["joint_group_values"] - dims.joint_group_values) <= 0.02 * dims.joint_group_values
    assert info["quaternion_joints"] == dims.quaternion_joints
    assert info["blend_shapes"] == dims.blend_shapes
    assert info["blend_shapes_per_lod"] == list(dims.blend_shapes_per_lod or (dims.blend_shapes,) * L)
    assert info["animated_maps"] == dims.animated_maps
    if dims.animated_map_rows_per_lod:
        assert info["animated_map_rows_per_lod"] == list(dims.animated_map_rows_per_lod)
    assert info["ml_controls"] == dims.ml_controls and info["neural_networks"] == dims.neural_networks
    assert info["rbf_solvers"] == dims.rbf_solvers
    lo, hi = dims.rbf_poses
    assert all(lo <= len(s.pose_indices) <= hi for s in dna.rbf.solvers)
    assert info["rbf_poses"] == sum(len(s.pose_indices) for s in dna.rbf.solvers) == len(dna.rbf.pose_controls)
    assert info["rbf_pose_controls"] == (dims.rbf_pose_controls or info["rbf_poses"])
    assert info["twists"] == dims.twists and info["swings"] == dims.swings
    arities = np.unique(dna.behavior.psd_rows, return_counts=True)[1]
    assert len(arities) == dims.psds and (not dims.psds or (arities.min() >= 2 and arities.max() <= 6))
    assert info["meshes"] == L + len(dims.extra_meshes)


def test_head_matches_the_real_head() -> None:
    dna = rig("metahuman-head")
    info = describe(dna)
    assert (info["gui_controls"], info["raw_controls"], info["psds"]) == (174, 263, 545)
    assert info["psd_arity_histogram"] == {2: 301, 3: 166, 4: 62, 5: 14, 6: 2}
    assert info["joints"] == 870 and info["joints_per_lod"] == [713, 529, 397, 283, 84, 70, 41, 26]
    assert info["joint_groups"] == 122 and abs(info["joint_group_values"] - 2_003_332) < 20_000
    assert info["blend_shapes"] == 782 and info["animated_maps"] == 82 and info["lods"] == 8
    gui, raw = dna.definition.gui_control_names, dna.definition.raw_control_names
    for name in ("CTRL_C_jaw.ty", "CTRL_L_eye_blink.ty", "CTRL_R_mouth_cornerPull.ty", "CTRL_C_jaw.tx"):
        assert name in gui
    for name in ("CTRL_expressions.jawOpen", "CTRL_expressions.eyeBlinkL", "CTRL_expressions.eyeWidenL"):
        assert name in raw
    assert all(re.fullmatch(r"CTRL_[LRC]_\w+\.t[xy]", g) for g in gui)
    assert sum(r.startswith("CTRL_expressions.") for r in raw) == 259
    # the neck RBF: one interpolative quaternion-distance gaussian solver, 37 poses, 18 pose controls
    rbf = dna.rbf
    (solver,) = rbf.solvers
    assert len(solver.pose_indices) == 37 and len(rbf.pose_control_names) == 18 and len(rbf.pose_controls) == 37
    assert (solver.solver_type, solver.distance_method, solver.function_type) == (1, 1, 0)
    assert [raw[i] for i in solver.raw_control_indices] == ["neck_02.x", "neck_02.y", "neck_02.z", "neck_02.w"]
    assert np.allclose(np.linalg.norm(solver.targets, axis=1), 1, atol=1e-6)
    # GUI -> raw: segments of every control, two-sided ones included
    g2r = dna.behavior.gui_to_raw
    assert len(g2r.input_indices) > 400 and (g2r.from_values < 0).any() and (g2r.from_values <= g2r.to_values).all()
    assert len(np.unique(g2r.output_indices)) == 259
    # inputs of the joint groups: expressions, PSDs and RBF pose controls
    cols = np.concatenate([g.input_indices for g in dna.behavior.joint_groups]).astype(int)
    R, P = 263, 545
    assert (cols < 259).any() and ((cols >= R) & (cols < R + P)).any() and (cols >= R + P).any()


def test_head_gui_mapping_of_two_sided_controls() -> None:
    dna = rig("metahuman-head")
    r = dnarig.Rig(dna)
    raw_index = {n: i for i, n in enumerate(dna.definition.raw_control_names)}
    for value, left, right in ((1.0, 1.0, 0.0), (-1.0, 0.0, 1.0), (0.0, 0.0, 0.0)):
        raw = r.gui_to_raw({"CTRL_C_jaw.tx": value})
        assert raw[raw_index["CTRL_expressions.jawLeft"]] == pytest.approx(left)
        assert raw[raw_index["CTRL_expressions.jawRight"]] == pytest.approx(right)
    raw = r.gui_to_raw({"CTRL_L_eye_blink.ty": -1.0})
    assert raw[raw_index["CTRL_expressions.eyeWidenL"]] == pytest.approx(1.0)
    assert raw[raw_index["CTRL_expressions.eyeBlinkL"]] == 0


def test_body_dimensions_and_structure() -> None:
    dna = rig("metahuman-body")
    info = describe(dna)
    raw = dna.definition.raw_control_names
    assert info["raw_controls"] == 176 and info["joints"] == 342 and info["lods"] == 4
    assert all(re.fullmatch(r"\w+\.[xyzw]", n) for n in raw)
    assert [n[-1] for n in raw] == list("xyzw") * 44
    assert len({n[:-2] for n in raw}) == 44 and all(n[:-2] in dna.definition.joint_names for n in raw)
    rbf = dna.rbf
    assert len(rbf.solvers) == 72
    assert all(6 <= len(s.pose_indices) <= 40 and len(s.raw_control_indices) == 4 for s in rbf.solvers)
    assert {int(s.distance_method) for s in rbf.solvers} == {0, 1, 2, 3}
    assert {int(s.solver_type) for s in rbf.solvers} == {0, 1}
    assert len({int(s.function_type) for s in rbf.solvers}) > 1
    ts = dna.twist_swing
    assert len(ts.twists) == 8 and len(ts.swings) == 4
    for setup in ts.twists + ts.swings:
        assert len(setup.input_control_indices) == 4
        assert [raw[i][-1] for i in setup.input_control_indices] == list("xyzw")
    twist_names = {dna.definition.joint_names[j] for t in ts.twists for j in t.output_joint_indices}
    assert "upperarm_twist_01_l" in twist_names and "calf_twist_02_r" in twist_names
    reps = dna.joint_behavior_metadata.representations
    assert reps.shape == (342, 3) and (reps[:, 1] == 1).sum() == 24
    # joint groups read only RBF pose controls
    cols = np.concatenate([g.input_indices for g in dna.behavior.joint_groups]).astype(int)
    assert cols.min() >= dna.raw_control_count


@pytest.mark.parametrize("preset", ALL)
def test_hierarchy_lods_and_row_order(preset: str) -> None:
    dna = rig(preset)
    dfn = dna.definition
    parents = dfn.joint_hierarchy.astype(int)
    assert parents[0] == 0 and (parents[1:] < np.arange(1, len(parents))).all()
    previous = None
    for lod in range(dna.lod_count):
        joints = set(dfn.lod_joint_mapping.for_lod(lod).tolist())
        assert 0 in joints and all(int(parents[j]) in joints for j in joints)
        assert previous is None or joints <= previous
        previous = joints
        for g in dna.behavior.joint_groups:
            assert set((g.output_indices[:g.lods[lod]] // 9).tolist()) <= joints
    for g in dna.behavior.joint_groups:
        out = g.output_indices.astype(int)
        joint, attr = out // 9, out % 9
        same = joint[1:] == joint[:-1]
        assert (attr[1:][same] > attr[:-1][same]).all()  # attributes ascending within a joint
        assert len(np.unique(joint[np.r_[True, ~same]])) == len(joint[np.r_[True, ~same]])  # contiguous
        assert g.lods[0] == len(out)


# ---------------------------------------------------------------------------- evaluation

@pytest.mark.parametrize("preset", ALL)
def test_evaluates_without_nan_at_every_lod(preset: str) -> None:
    dna = rig(preset)
    rng = np.random.default_rng(5)
    frames = unit_quaternion_frames(dna, 8, rng)
    rotations = ("euler", "quaternion") if preset in SMALL else ("euler",)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. an ill-conditioned RBF solver
        for rotation in rotations:
            r = dnarig.Rig(dna, rotation=rotation)
            for lod in range(dna.lod_count):
                out = r.evaluate(raw=frames, lod=lod)
                for name in ("raw", "psd", "ml", "rbf", "joints", "blend_shapes", "animated_maps"):
                    assert np.isfinite(getattr(out, name)).all(), (rotation, lod, name)
                if dna.behavior.joint_groups:
                    assert np.abs(out.joints).max() > 0


def test_rbf_targets_activate_their_poses() -> None:
    """At a target quaternion the head's interpolative solver gives that pose weight ~1 (the
    first target, the rest pose, writes no control: the rig is neutral there)."""
    dna = rig("metahuman-head")
    solver = dna.rbf.solvers[0]
    r = dnarig.Rig(dna)
    frames = np.zeros((len(solver.pose_indices), dna.raw_control_count), np.float32)
    frames[:, solver.raw_control_indices] = solver.targets
    out = r.evaluate(raw=frames, lod=0).rbf
    base = dna.raw_control_count + dna.psd_count + dna.ml_control_count
    for k, p in enumerate(solver.pose_indices):
        pc = dna.rbf.pose_controls[p]
        if k == 0:
            assert len(pc.output_control_indices) == 0
            continue
        primary = int(pc.output_control_indices[0]) - base
        assert out[k, primary] >= 0.99 * dna.rbf.poses[p].scale * pc.output_control_weights[0] - 1e-3


# ---------------------------------------------------------------------------- geometry

@pytest.fixture(scope="module")
def head_with_geometry() -> dnarig.DNA:
    return synthesize("metahuman-head", 0, geometry=True)


def test_head_geometry(head_with_geometry: dnarig.DNA) -> None:
    dna = head_with_geometry
    assert dnarig.validate(dna) == []
    data = dnarig.to_bytes(dna)
    assert dnarig.to_bytes(dnarig.read(data)) == data
    meshes, dims = dna.geometry.meshes, HeadDimensions()
    assert [len(m.positions) for m in meshes[:8]] == list(dims.vertices_per_lod)
    assert len(meshes[0].positions) == 24049 and len(meshes) == 11
    channels = dna.definition.lod_blend_shape_mapping
    for lod, mesh in enumerate(meshes):
        assert np.isfinite(mesh.positions).all() and np.isfinite(mesh.normals).all()
        assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1, atol=1e-5)
        sizes = np.bincount(mesh.faces.counts)
        assert sizes[3] > 0 and sizes[4] > 0 and sizes.sum() == sizes[3] + sizes[4]  # triangles and quads
        w = mesh.skin_weights.weights
        assert len(w) == len(mesh.positions) and w.counts.min() >= 1 and w.counts.max() <= 8
        assert np.allclose(np.add.reduceat(w.values, w.offsets[:-1]), 1, atol=1e-5)
        uv = mesh.texture_coordinates
        assert uv.min() >= 0 and uv.max() <= 1
        if lod < 8:
            targets = mesh.blend_shape_targets
            assert [t.blend_shape_channel_index for t in targets] == channels.for_lod(lod).tolist()
            assert all(0 < len(t.vertex_indices) < len(mesh.positions) // 2 for t in targets)
    # the definition lists the same (mesh, channel) pairs as the targets
    pairs = [(m, t.blend_shape_channel_index) for m, mesh in enumerate(meshes) for t in mesh.blend_shape_targets]
    dfn = dna.definition
    assert pairs == list(zip(dfn.mesh_blend_shape_mesh_indices.tolist(), dfn.mesh_blend_shape_channel_indices.tolist()))


def test_face_winding_matches_normals(head_with_geometry: dnarig.DNA) -> None:
    mesh = head_with_geometry.geometry.meshes[0]
    first = mesh.faces.offsets[:-1]
    corner = [mesh.faces.values[first + k] for k in range(3)]
    p = [mesh.positions[mesh.layout_positions[c]] for c in corner]
    n = mesh.normals[mesh.layout_normals[corner[0]]]
    assert (np.einsum("ij,ij->i", np.cross(p[1] - p[0], p[2] - p[0]), n) > 0).all()  # ccw


def test_head_builds_quickly() -> None:
    start = time.perf_counter()
    synthesize("metahuman-head", 3)
    assert time.perf_counter() - start < 10  # typically ~0.1 s


# ---------------------------------------------------------------------------- custom dimensions

def test_scaled_down_head() -> None:
    dims = dataclasses.replace(HeadDimensions(), gui=40, raw=64, psds=60, joints=120,
                               joints_per_lod=(100, 80, 60, 40, 20, 16, 12, 10), joint_groups=12,
                               joint_group_rows=400, joint_group_values=40_000, blend_shapes=100,
                               blend_shapes_per_lod=(100, 80, 60, 40, 30, 20, 10, 5), animated_maps=10,
                               animated_maps_per_lod=(10, 10, 8, 8, 6, 6, 4, 4),
                               animated_map_rows_per_lod=(30, 30, 24, 24, 18, 18, 12, 12),
                               vertices_per_lod=(600, 400, 300, 200, 150, 100, 60, 40),
                               extra_meshes=(("eyeLeft_lod0_mesh", 50, 8),))
    dna = synthesize(dims, 9, geometry=True)
    assert dnarig.validate(dna) == []
    info = describe(dna)
    assert info["joints_per_lod"] == [100, 80, 60, 40, 20, 16, 12, 10] and info["joint_group_rows"] == 400
    assert abs(info["joint_group_values"] - 40_000) < 800
    assert info["vertices_per_mesh"] == [600, 400, 300, 200, 150, 100, 60, 40, 50]


def test_custom_body_variant() -> None:
    dims = dataclasses.replace(BodyDimensions(), joints=160, joints_per_lod=(160, 140, 110, 90), rbf_solvers=20,
                               rbf_solvers_per_lod=(20, 20, 10, 5), rbf_poses=(4, 9), quaternion_inputs=20, raw=84,
                               joint_groups=10, quaternion_joints=5, blend_shapes=6, animated_maps=2)
    dna = synthesize(dims, 2)
    assert dnarig.validate(dna) == []
    assert describe(dna)["raw_controls"] == 84
    out = dnarig.Rig(dna).evaluate(raw=unit_quaternion_frames(dna, 4, np.random.default_rng(0)), lod=3)
    assert np.isfinite(out.joints).all()


@pytest.mark.parametrize("change", [dict(raw=3), dict(joints_per_lod=(5, 6, 3)), dict(lod_count=2),
                                    dict(style="tail"), dict(quaternion_inputs=0, twists=1)])
def test_impossible_dimensions_are_refused(change: dict) -> None:
    with pytest.raises(ValueError):
        synthesize(dataclasses.replace(Dimensions(), **change))


def test_unknown_preset() -> None:
    with pytest.raises(ValueError, match="unknown preset"):
        synthesize("metahuman-tail")
    assert preset_dimensions("head") == HeadDimensions()


# ---------------------------------------------------------------------------- command line

def test_cli_synth(capsys, tmp_path: Path) -> None:
    out = tmp_path / "tiny.dna"
    assert main(["synth", "--preset", "tiny", "--seed", "3", "-o", str(out)]) == 0
    line = capsys.readouterr().out
    assert line.startswith(f"wrote {out}") and "8 joints" in line and line.count("\n") == 1
    assert out.read_bytes() == dnarig.to_bytes(synthesize("tiny", 3))


def test_cli_synth_json_output_and_summary(capsys, tmp_path: Path) -> None:
    out = tmp_path / "small.json"
    assert main(["synth", "--preset", "small", "--geometry", "-o", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["file"] == str(out) and info["preset"] == "small" and info["geometry"] is True
    assert info["joints_per_lod"] == [27, 20, 12] and info["bytes"] == out.stat().st_size
    dna = dnarig.read(out)
    assert dnarig.validate(dna) == [] and dnarig.to_bytes(dna) == rig_bytes("small", 0, True)


def test_cli_synth_help_and_bad_preset(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["synth", "--help"])
    assert e.value.code == 0 and "--preset" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main(["synth", "--preset", "huge", "-o", "x.dna"])
    assert e.value.code == 2


def test_body_geometry() -> None:
    dna = synthesize("metahuman-body", 0, geometry=True)
    assert dnarig.validate(dna) == []
    assert [len(m.positions) for m in dna.geometry.meshes] == list(BodyDimensions().vertices_per_lod)
    data = dnarig.to_bytes(dna)
    assert dnarig.to_bytes(dnarig.read(data)) == data


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_small_exercises_every_rbf_variant(seed: int) -> None:
    solvers = synthesize("small", seed).rbf.solvers
    assert {int(s.distance_method) for s in solvers} == {0, 1, 2, 3}
    assert {int(s.function_type) for s in solvers} == {0, 1, 2, 3, 4}
    for attr in ("solver_type", "automatic_radius", "normalize_method"):
        assert {int(getattr(s, attr)) for s in solvers} == {0, 1}, attr


@pytest.mark.parametrize("preset", list(PRESETS))
def test_rest_controls_give_the_neutral_mesh(preset):
    """Zero controls with unit quaternions (``rig.rest_raw``) leave every joint, blend shape and
    vertex where the neutral pose puts them, as in a real MetaHuman: no RBF pose, ML network or
    additive solver fires at rest."""
    dna = synthesize(preset, seed=1, geometry=True)
    rig = dnarig.Rig(dna)
    out = rig.evaluate(raw=rig.rest_raw)
    assert np.abs(out.joints).max(initial=0) < 1e-5
    assert np.abs(out.blend_shapes).max(initial=0) == 0
    for i in range(len(dna.geometry.meshes)):
        mesh = DeformableMesh.from_dna(dna, i)
        neutral = np.asarray(mesh.positions)
        if not len(neutral):
            continue
        posed, _ = rig.deform(out, mesh, normals=False)
        # skinning by identity-valued matrices rounds each coordinate by a few float32 ulps
        ulps = np.abs(posed - neutral) / np.spacing(np.maximum(np.abs(neutral), 1).astype(np.float32))
        assert ulps.max() <= 4, dna.definition.mesh_names[i]
