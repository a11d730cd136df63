"""apply_commands: sequencing, arguments from files or memory, errors naming the command."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import dnarig
from dnarig.edit import EditError, apply_commands
from dnarig.rig.skeleton import Skeleton
from support.edits import VERSIONED, new_problems, raw_frames, rig_file, round_trip, same_evaluation, untouched


def test_commands_run_in_order_on_a_copy():
    dna = rig_file("small")
    before = dnarig.to_bytes(dna)
    j = dna.definition.joint_names[3]
    out = apply_commands(dna, [{"op": "rename", "kind": "joint", "from": j, "to": "jaw_x"},
                               {"op": "set_neutral_joint", "name": "jaw_x", "translation": [1, 2, 3]}])
    assert dnarig.to_bytes(dna) == before  # the input is not changed
    assert out.definition.joint_names[3] == "jaw_x"
    assert out.definition.neutral_joint_translations[3].tolist() == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("name", VERSIONED)
def test_set_vertex_positions_from_file_and_memory(name, tmp_path):
    dna = rig_file(name)
    mesh = dna.geometry.meshes[1]
    p = np.asarray(mesh.positions, np.float64) * 1.5 + 0.25
    np.save(tmp_path / "p.npy", p)
    a = apply_commands(dna, [{"op": "set_vertex_positions", "mesh": dna.definition.mesh_names[1],
                              "positions_file": "p.npy"}], base_dir=tmp_path)
    b = apply_commands(dna, [{"op": "set_vertex_positions", "mesh": 1, "positions": p}])
    assert np.array_equal(a.geometry.meshes[1].positions, p.astype(np.float32))
    assert dnarig.to_bytes(a) == dnarig.to_bytes(b)
    assert untouched(dna, a, {"geom"}) == []
    assert new_problems(dna, a) == []
    same_evaluation(dna, a, raw_frames(dna))
    round_trip(a)


@pytest.mark.parametrize("name", VERSIONED)
def test_set_neutral_joint(name):
    dna = rig_file(name)
    j = dna.definition.joint_names[2]
    out = apply_commands(dna, [{"op": "set_neutral_joint", "name": j, "rotation": [10, -20, 30]},
                               {"op": "set_neutral_joint", "name": j, "translation": [0.5, 1, -2]}])
    d = out.definition
    assert d.neutral_joint_rotations[2].tolist() == [10.0, -20.0, 30.0]
    assert d.neutral_joint_translations[2].tolist() == [0.5, 1.0, -2.0]
    others = np.arange(len(d.joint_names)) != 2
    assert np.array_equal(d.neutral_joint_translations[others], dna.definition.neutral_joint_translations[others])
    assert untouched(dna, out, {"defn"}) == []
    same_evaluation(dna, out, raw_frames(dna))
    round_trip(out)


def _sitting(dna, m, world):
    """The calibrate rule, by brute force: joints skinning mesh ``m``, plus joints skinning no
    mesh that are no farther from its nearest vertex than its farthest skinning joint."""
    skin = [set(np.asarray(g.skin_weights.joint_indices.values).tolist()) for g in dna.geometry.meshes]
    p = np.asarray(dna.geometry.meshes[m].positions, np.float64)
    nearest = np.sqrt(((world[:, None, :] - p[None, :, :]) ** 2).sum(-1)).min(axis=1)
    own = sorted(skin[m])
    reach = nearest[own].max()
    free = [j for j in range(len(world)) if not any(j in s for s in skin)]
    return np.array(sorted(set(own) | {j for j in free if nearest[j] <= reach}), np.int64), len(own)


@pytest.mark.parametrize("name", ["tiny.v21", "small.v25", "ml_ext", "medium"])
def test_calibrate_rigid_shift_moves_the_joints_on_the_mesh_with_it(name):
    dna = rig_file(name)
    m = int(np.argmax([len(g.positions) for g in dna.geometry.meshes]))
    mesh = dna.geometry.meshes[m]
    offset = np.array([0.5, -1.25, 2.0])
    out = apply_commands(dna, [{"op": "calibrate", "mesh": m, "positions": np.asarray(mesh.positions) + offset}])
    w0 = Skeleton.from_dna(dna).neutral_world_matrices()[:, :3, 3]
    w1 = Skeleton.from_dna(out).neutral_world_matrices()[:, :3, 3]
    sitting, skinning = _sitting(dna, m, w0)
    still = np.setdiff1d(np.arange(len(w0)), sitting)
    assert skinning > 0 and (len(still) > 0 or name.startswith("tiny"))  # on tiny every joint sits on it
    np.testing.assert_allclose(w1[sitting] - w0[sitting], np.broadcast_to(offset, (len(sitting), 3)), atol=1e-4)
    np.testing.assert_allclose(w1[still], w0[still], atol=1e-4)
    np.testing.assert_array_equal(np.asarray(out.geometry.meshes[m].positions),
                                  (np.asarray(mesh.positions, np.float64) + offset).astype(np.float32))
    # world rest orientations are kept, and the behaviour is untouched
    r0 = Skeleton.from_dna(dna).neutral_world_matrices()[:, :3, :3]
    r1 = Skeleton.from_dna(out).neutral_world_matrices()[:, :3, :3]
    np.testing.assert_allclose(r1, r0, atol=1e-6)
    assert untouched(dna, out, {"defn", "geom"}) == []
    same_evaluation(dna, out, raw_frames(dna))
    assert new_problems(dna, out) == []
    round_trip(out)


def test_calibrate_local_bump_moves_only_nearby_joints():
    dna = rig_file("medium")
    m = int(np.argmax([len(g.positions) for g in dna.geometry.meshes]))
    p = np.asarray(dna.geometry.meshes[m].positions, np.float64)
    centre = p[0]
    near = np.linalg.norm(p - centre, axis=1) < np.linalg.norm(p - centre, axis=1).max() * 0.2
    q = p.copy()
    q[near] += [0.0, 0.0, 0.3]
    out = apply_commands(dna, [{"op": "calibrate", "mesh": m, "positions": q}])
    w0 = Skeleton.from_dna(dna).neutral_world_matrices()[:, :3, 3]
    w1 = Skeleton.from_dna(out).neutral_world_matrices()[:, :3, 3]
    moved = np.linalg.norm(w1 - w0, axis=1) > 1e-6
    assert 0 < moved.sum() < len(w0)
    assert np.abs(w1 - w0)[:, 2].max() <= 0.3 + 1e-5  # never further than the surface moved
    assert np.abs(w1 - w0)[:, :2].max() < 1e-4


@pytest.mark.parametrize("command, message", [
    ({"op": "explode"}, "command 1 (explode): unknown op 'explode'"),
    ({"op": "remove_joint", "name": "nope"}, "command 1 (remove_joint): the rig has no joint named 'nope'"),
    ({"op": "remove_joint"}, "command 1 (remove_joint): missing argument(s): name"),
    ({"op": "scale", "factor": 2, "pivot": [0, 0, 0]}, "command 1 (scale): unknown argument 'pivot'"),
    ({"op": "scale", "factor": -1}, "command 1 (scale): factor must be a positive number"),
    ({"op": "set_vertex_positions", "mesh": 0, "positions": np.zeros((2, 3))},
     "command 1 (set_vertex_positions): positions of mesh"),
    ({"op": "set_vertex_positions", "mesh": 0, "positions_file": "missing.npy"},
     "command 1 (set_vertex_positions): cannot read array file"),
    ({"op": "set_lods", "keep": [2, 0]}, "command 1 (set_lods): keep must be a non-empty ascending list"),
    ("translate", "command 1 (None): expected an object with an 'op'"),
])
def test_bad_commands_name_index_op_and_problem(command, message, tmp_path):
    dna = rig_file("tiny")
    with pytest.raises(EditError) as e:
        apply_commands(dna, [{"op": "translate", "offset": [0, 1, 0]}, command], base_dir=tmp_path)
    assert str(e.value).startswith(message), str(e.value)
    assert e.value.index == 1
    assert isinstance(e.value, dnarig.DNAError)


def test_a_step_that_breaks_validation_is_refused():
    dna = rig_file("small")
    v = len(dna.geometry.meshes[0].positions)
    w = sp.random(v, len(dna.definition.joint_names) + 0, density=0.2, random_state=1, format="csr") + sp.eye(
        v, len(dna.definition.joint_names), format="csr")
    ok = apply_commands(dna, [{"op": "set_skin_weights", "mesh": 0, "weights": w}])
    sums = np.add.reduceat(ok.geometry.meshes[0].skin_weights.weights.values,
                           ok.geometry.meshes[0].skin_weights.weights.offsets[:-1])
    np.testing.assert_allclose(sums, 1, atol=1e-6)
    with pytest.raises(EditError, match=r"command 0 \(rename\): the rig already has a joint named"):
        apply_commands(dna, [{"op": "rename", "kind": "joint", "from": dna.definition.joint_names[1],
                              "to": dna.definition.joint_names[2]}])
