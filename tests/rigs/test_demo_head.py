"""The bundled demo head (``dnarig.rigs.demo_head``): a valid rig whose controls move the face
parts they name.

Regions are found from the geometry itself, not from the builder: the head mesh's boundary
edges form its openings (two eyes, a mouth); lid rims, lip corners, chin and brows are picked
relative to those openings.
"""

from __future__ import annotations

import numpy as np
import pytest

import dnarig
from dnarig.mesh.deform import DeformableMesh
from dnarig.rigs.demo_head import DEMO_EXPRESSIONS, GUI_RANGES, LOD_COUNT, demo_head
from dnarig.rig.skeleton import Skeleton

DNA = demo_head()
RIG = dnarig.Rig(DNA)
SKELETON = Skeleton.from_dna(DNA)


def _mesh_index(name: str) -> int:
    return DNA.definition.mesh_names.index(name)


def _meshes(lod: int) -> dict:
    return {DNA.definition.mesh_names[m]: DeformableMesh.from_dna(DNA, int(m))
            for m in DNA.definition.lod_mesh_mapping.for_lod(lod)}


MESHES = [_meshes(lod) for lod in range(LOD_COUNT)]


def posed(gui: dict, lod: int = 0) -> dict:
    """Posed positions of every mesh of ``lod`` (by name) for GUI values."""
    out = RIG.evaluate(gui=gui, lod=lod)
    skin = SKELETON.skin_matrices(out.joints)
    return {name: m.deform(out.blend_shapes, skin)[0] for name, m in MESHES[lod].items()}


def _head(lod: int) -> str:
    return f"head_lod{lod}_mesh"


def openings(lod: int) -> dict:
    """The head's holes as vertex cycles (in boundary order), named by where they are:
    ``eye_L`` (+x side), ``eye_R`` and ``mouth`` (the lowest)."""
    mesh = DNA.geometry.meshes[_mesh_index(_head(lod))]
    corners = np.asarray(mesh.layout_positions, np.int64)[np.asarray(mesh.faces.values, np.int64)]
    offsets = np.asarray(mesh.faces.offsets, np.int64)
    edges = []
    for a, b in zip(offsets[:-1], offsets[1:]):
        face = corners[a:b]
        edges += [tuple(sorted((int(face[k]), int(face[(k + 1) % len(face)])))) for k in range(len(face))]
    unique, counts = np.unique(np.array(edges), axis=0, return_counts=True)
    neighbours: dict = {}
    for a, b in unique[counts == 1].tolist():
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    assert all(len(n) == 2 for n in neighbours.values()), "openings are simple loops"
    cycles, seen = [], set()
    for start in neighbours:
        if start in seen:
            continue
        cycle, prev, v = [start], None, start
        while True:
            nxt = [n for n in neighbours[v] if n != prev][0]
            if nxt == start:
                break
            cycle.append(nxt)
            prev, v = v, nxt
        seen.update(cycle)
        cycles.append(np.array(cycle))
    rest = np.asarray(mesh.positions)
    assert len(cycles) == 3, "the head should have exactly three openings"
    cycles.sort(key=lambda c: rest[c, 1].mean())
    mouth, eyes = cycles[0], sorted(cycles[1:], key=lambda c: rest[c, 0].mean())
    return {"mouth": mouth, "eye_R": eyes[0], "eye_L": eyes[1]}


def rims(cycle: np.ndarray, rest: np.ndarray) -> tuple:
    """Split an opening at its two horizontal extremes (lowest x, highest x: the corners)
    into the upper and the lower rim; returns ``(upper, lower, low-x corner, high-x corner)``."""
    i, j = sorted((int(np.argmin(rest[cycle, 0])), int(np.argmax(rest[cycle, 0]))))
    one, two = cycle[i + 1:j], np.concatenate([cycle[j + 1:], cycle[:i]])
    upper, lower = (one, two) if rest[one, 1].mean() > rest[two, 1].mean() else (two, one)
    return upper, lower, cycle[np.argmin(rest[cycle, 0])], cycle[np.argmax(rest[cycle, 0])]


def gap(upper: np.ndarray, lower: np.ndarray, pos: np.ndarray) -> float:
    """Largest distance from an upper rim vertex to the nearest lower rim vertex."""
    d = np.linalg.norm(pos[upper][:, None] - pos[lower][None], axis=-1)
    return float(d.min(axis=1).max())


REST = [np.asarray(DNA.geometry.meshes[_mesh_index(_head(lod))].positions, np.float64) for lod in range(LOD_COUNT)]
HOLES = [openings(lod) for lod in range(LOD_COUNT)]


# ---------------------------------------------------------------------------- the file


def test_validates_clean() -> None:
    assert dnarig.validate(DNA) == []


def test_binary_and_json_round_trips_are_unchanged() -> None:
    data = dnarig.to_bytes(DNA)
    assert dnarig.to_bytes(dnarig.read(data)) == data
    assert dnarig.to_bytes(dnarig.read(dnarig.to_bytes(DNA, format="json"))) == data


def test_deterministic_and_each_call_a_fresh_copy() -> None:
    a, b = demo_head(), demo_head()
    assert a is not b and dnarig.to_bytes(a) == dnarig.to_bytes(b)
    a.geometry.meshes[0].positions[:] = 0
    a.definition.joint_names[0] = "changed"
    assert dnarig.to_bytes(demo_head()) == dnarig.to_bytes(b)


def test_descriptor_and_lods() -> None:
    d = DNA.descriptor
    assert d.name == "dnarig demo head"
    assert (d.translation_unit, d.rotation_unit) == (0, 0)  # cm, degrees
    assert tuple(d.coordinate_system) == (1, 2, 4)  # x right, y up, z front
    assert d.lod_count == LOD_COUNT == 3
    counts = []
    for lod in range(LOD_COUNT):
        names = set(MESHES[lod])
        assert names == {f"head_lod{lod}_mesh", f"eyeLeft_lod{lod}_mesh", f"eyeRight_lod{lod}_mesh"}
        counts.append(len(REST[lod]))
    assert 2000 <= counts[0] <= 10000 and counts[0] > counts[1] > counts[2]
    joints = [set(DNA.definition.lod_joint_mapping.for_lod(lod).tolist()) for lod in range(LOD_COUNT)]
    assert joints[0] >= joints[1] >= joints[2] and len(joints[0]) > len(joints[2])
    channels = [len(DNA.definition.lod_blend_shape_mapping.for_lod(lod)) for lod in range(LOD_COUNT)]
    assert channels[0] > channels[1] > channels[2] > 0


def test_face_is_where_mesh_normals_point() -> None:
    """Stored normals point out of the head: the front of the face (+z) looks forward."""
    mesh = DNA.geometry.meshes[_mesh_index(_head(0))]
    n, p = np.asarray(mesh.normals), REST[0]
    centre = p.mean(axis=0)
    outward = np.einsum("ij,ij->i", n, p - centre) > 0
    assert outward.mean() > 0.95
    assert n[np.argmax(p[:, 2]), 2] > 0.5


# ---------------------------------------------------------------------------- controls


def test_gui_ranges_as_declared() -> None:
    table = DNA.behavior.gui_to_raw
    names = DNA.definition.gui_control_names
    assert set(GUI_RANGES) == set(names)
    for g, name in enumerate(names):
        rows = np.flatnonzero(table.input_indices == g)
        lo, hi = GUI_RANGES[name]
        assert np.isclose(table.from_values[rows].min(), lo) and np.isclose(table.to_values[rows].max(), hi)
        assert name.startswith(("CTRL_C_", "CTRL_L_", "CTRL_R_"))
        for value in (lo, hi):
            if value:
                raw = RIG.gui_to_raw({name: value})
                assert raw.max() == pytest.approx(1.0)  # a full slider drives its raw control fully
    assert all(r.startswith("CTRL_expressions.") for r in DNA.definition.raw_control_names)
    for name in ("CTRL_C_jaw.ty", "CTRL_L_eye_blink.ty", "CTRL_R_eye_blink.ty", "CTRL_L_mouth_cornerPull.ty"):
        assert GUI_RANGES[name] == (0.0, 1.0)
    for name in ("CTRL_C_jaw.tx", "CTRL_L_eye.tx", "CTRL_L_eye.ty", "CTRL_R_eye.tx", "CTRL_R_eye.ty"):
        assert GUI_RANGES[name] == (-1.0, 1.0)


def test_expressions_name_real_controls() -> None:
    assert {"neutral", "smile", "jaw open", "blink", "brow raise", "pucker", "look left", "surprise"} <= set(
        DEMO_EXPRESSIONS)
    for values in DEMO_EXPRESSIONS.values():
        for name, v in values.items():
            lo, hi = GUI_RANGES[name]
            assert lo <= v <= hi


@pytest.mark.parametrize("lod", range(LOD_COUNT))
def test_no_nan_at_every_lod_including_extremes(lod: int) -> None:
    names = DNA.definition.gui_control_names
    lo = np.array([GUI_RANGES[n][0] for n in names], np.float32)
    hi = np.array([GUI_RANGES[n][1] for n in names], np.float32)
    rng = np.random.default_rng(lod)
    gui = np.concatenate([lo[None], hi[None], rng.uniform(lo, hi, (6, len(names))), 10 * hi[None], -10 * hi[None]])
    out = RIG.evaluate(gui=gui.astype(np.float32), lod=lod)
    for a in (out.raw, out.psd, out.joints, out.blend_shapes, out.animated_maps):
        assert np.all(np.isfinite(a))
    skin = SKELETON.skin_matrices(out.joints)
    for mesh in MESHES[lod].values():
        pos, normals = mesh.deform(out.blend_shapes, skin)
        assert np.all(np.isfinite(pos)) and np.all(np.isfinite(normals))


# ---------------------------------------------------------------------------- regions move


def _moved(gui: dict, lod: int = 0, mesh: str = "") -> np.ndarray:
    name = mesh or _head(lod)
    return posed(gui, lod)[name] - posed({}, lod)[name]


def test_the_neutral_pose_is_the_rest_mesh() -> None:
    for name, pos in posed({}).items():
        np.testing.assert_allclose(pos, MESHES[0][name].positions, atol=1e-4)


@pytest.mark.parametrize("lod", range(LOD_COUNT))
def test_jaw_open_lowers_the_chin_and_opens_the_mouth(lod: int) -> None:
    rest, mouth = REST[lod], HOLES[lod]["mouth"]
    mouth_y = rest[mouth, 1].mean()
    midline = (np.abs(rest[:, 0]) < 1.0) & (rest[:, 2] > 4.0)
    front = rest[:, 2] > rest[mouth, 2].mean() - 2.0  # the chin's face, not its underside
    chin = midline & front & (rest[:, 1] < mouth_y - 2.0) & (rest[:, 1] > mouth_y - 5.0)
    forehead = midline & (rest[:, 1] > rest[HOLES[lod]["eye_L"], 1].mean() + 4.0)
    assert chin.sum() >= 2 and forehead.sum() >= 2
    d = _moved({"CTRL_C_jaw.ty": 1.0}, lod)
    assert d[chin, 1].max() < -1.5
    assert np.abs(d[forehead]).max() < 1e-3
    upper, lower, _, _ = rims(mouth, rest)
    pos = posed({"CTRL_C_jaw.ty": 1.0}, lod)[_head(lod)]
    assert gap(upper, lower, rest) < 0.3 < 1.5 < gap(upper, lower, pos)


@pytest.mark.parametrize("side", ["L", "R"])
def test_blink_closes_its_own_lid(side: str) -> None:
    other = "R" if side == "L" else "L"
    rest = REST[0]
    pos = posed({f"CTRL_{side}_eye_blink.ty": 1.0})[_head(0)]
    up, low, _, _ = rims(HOLES[0][f"eye_{side}"], rest)
    assert gap(up, low, rest) > 0.6  # open at rest
    assert gap(up, low, pos) < 0.1  # the upper lid reaches the lower lid
    assert pos[up, 1].mean() < rest[up, 1].mean() - 0.4  # by coming down
    up_o, low_o, _, _ = rims(HOLES[0][f"eye_{other}"], rest)
    assert gap(up_o, low_o, pos) == pytest.approx(gap(up_o, low_o, rest), abs=1e-3)
    # the closed lid passes in front of the eyeball, not through it
    eye = MESHES[0][f"eye{'Left' if side == 'L' else 'Right'}_lod0_mesh"].positions
    centre, radius = eye.mean(axis=0), np.linalg.norm(eye - eye.mean(axis=0), axis=1).max()
    for t in (0.25, 0.5, 0.75, 1.0):
        p = posed({f"CTRL_{side}_eye_blink.ty": t})[_head(0)]
        moved = np.linalg.norm(p - rest, axis=1) > 1e-3
        assert np.linalg.norm(p[moved] - centre, axis=1).min() > radius


@pytest.mark.parametrize("side,sign", [("L", 1.0), ("R", -1.0)])
def test_smile_pulls_its_corner_up_and_out(side: str, sign: float) -> None:
    _, _, right_corner, left_corner = rims(HOLES[0]["mouth"], REST[0])
    mine, other = (left_corner, right_corner) if side == "L" else (right_corner, left_corner)
    d = _moved({f"CTRL_{side}_mouth_cornerPull.ty": 1.0})
    assert d[mine, 1] > 0.5 and sign * d[mine, 0] > 0.2
    assert np.linalg.norm(d[other]) < 0.05


def test_corner_depress_pulls_the_corner_down() -> None:
    _, _, _, left_corner = rims(HOLES[0]["mouth"], REST[0])
    assert _moved({"CTRL_L_mouth_cornerDepress.ty": 1.0})[left_corner, 1] < -0.4


@pytest.mark.parametrize("side,sign", [("L", 1.0), ("R", -1.0)])
def test_brow_raise_lifts_its_brow(side: str, sign: float) -> None:
    rest = REST[0]
    eye = HOLES[0][f"eye_{side}"]
    top = rest[eye, 1].max()

    def brow(s: float) -> np.ndarray:
        x = s * rest[:, 0]
        inner = rest[eye, 0].min() if side == "L" else -rest[eye, 0].max()
        return (x > inner) & (x < inner + 2.0) & (rest[:, 1] > top + 1.0) & (rest[:, 1] < top + 2.5) & (
            rest[:, 2] > 0)

    mine, mirror = brow(sign), brow(-sign)
    assert mine.sum() >= 3 and mirror.sum() >= 3
    d = _moved({f"CTRL_{side}_brow_raiseIn.ty": 1.0})
    assert d[mine, 1].mean() > 0.5
    assert np.abs(d[mirror]).max() < 0.02


def test_look_left_turns_both_eyeballs_to_the_left() -> None:
    for eye in ("eyeLeft_lod0_mesh", "eyeRight_lod0_mesh"):
        rest = MESHES[0][eye].positions
        pupil = np.argmax(rest[:, 2])
        pos = posed({"CTRL_L_eye.tx": 1.0, "CTRL_R_eye.tx": 1.0})[eye]
        assert pos[pupil, 0] - rest[pupil, 0] > 0.3  # towards the character's left, +x
        centre = rest.mean(axis=0)  # a rotation about the eyeball's centre
        np.testing.assert_allclose(np.linalg.norm(pos - centre, axis=1), np.linalg.norm(rest - centre, axis=1),
                                   atol=1e-3)


def test_eyes_look_up_and_lids_follow() -> None:
    pos = posed({"CTRL_L_eye.ty": 1.0})
    rest = MESHES[0]["eyeLeft_lod0_mesh"].positions
    pupil = np.argmax(rest[:, 2])
    assert pos["eyeLeft_lod0_mesh"][pupil, 1] - rest[pupil, 1] > 0.3
    up, _, _, _ = rims(HOLES[0]["eye_L"], REST[0])
    assert (pos[_head(0)][up, 1] - REST[0][up, 1]).mean() > 0.05
    still = pos["eyeRight_lod0_mesh"] - MESHES[0]["eyeRight_lod0_mesh"].positions
    assert np.abs(still).max() < 1e-4


def test_pucker_pushes_the_lips_forward_and_narrows_the_mouth() -> None:
    rest, mouth = REST[0], HOLES[0]["mouth"]
    _, _, a, b = rims(mouth, rest)
    pos = posed(DEMO_EXPRESSIONS["pucker"])[_head(0)]
    assert np.linalg.norm(pos[a] - pos[b]) < np.linalg.norm(rest[a] - rest[b]) - 0.8
    lips = mouth[np.abs(rest[mouth, 0]) < 1.0]
    assert (pos[lips, 2] - rest[lips, 2]).min() > 0.5


def test_every_demo_expression_changes_the_face() -> None:
    neutral = posed({})
    for name, gui in DEMO_EXPRESSIONS.items():
        if name == "neutral":
            continue
        pos = posed(gui)
        assert max(np.abs(pos[m] - neutral[m]).max() for m in pos) > 0.3, name
    surprise = _moved(DEMO_EXPRESSIONS["surprise"])
    assert np.abs(surprise - _moved(DEMO_EXPRESSIONS["jaw open"])).max() > 0.3  # the brows too


# ---------------------------------------------------------------------------- correctives, maps


def _channel(out, name: str) -> np.ndarray:
    return out.blend_shapes[..., RIG.blend_shape_names.index(name)]


@pytest.mark.parametrize("name,a,b", [
    ("jawOpen_mouthCornerPullL", "CTRL_C_jaw.ty", "CTRL_L_mouth_cornerPull.ty"),
    ("jawOpen_mouthCornerPullR", "CTRL_C_jaw.ty", "CTRL_R_mouth_cornerPull.ty"),
    ("eyeBlinkL_browRaiseInL", "CTRL_L_eye_blink.ty", "CTRL_L_brow_raiseIn.ty"),
    ("eyeBlinkR_browRaiseInR", "CTRL_R_eye_blink.ty", "CTRL_R_brow_raiseIn.ty"),
])
def test_psd_corrective_only_when_both_inputs_are_on(name: str, a: str, b: str) -> None:
    names = RIG.gui_names
    gui = np.zeros((4, len(names)), np.float32)
    gui[1, names.index(a)] = 1
    gui[2, names.index(b)] = 1
    gui[3, [names.index(a), names.index(b)]] = 1
    out = RIG.evaluate(gui=gui)
    np.testing.assert_allclose(_channel(out, name), [0, 0, 0, 1])
    # its target changes the mesh beyond what the two shapes do alone
    both = {a: 1.0, b: 1.0}
    sum_alone = _moved({a: 1.0}) + _moved({b: 1.0})
    assert np.abs(_moved(both) - sum_alone).max() > 0.1
    # lower LODs skip the correctives
    assert _channel(RIG.evaluate(gui=gui, lod=1), name).max() == 0


def test_wrinkle_map_rises_with_brow_raise() -> None:
    names = RIG.gui_names
    t = np.linspace(0, 1, 11, dtype=np.float32)
    gui = np.zeros((len(t), len(names)), np.float32)
    gui[:, names.index("CTRL_L_brow_raiseIn.ty")] = t
    maps = RIG.evaluate(gui=gui).animated_maps
    left = maps[:, RIG.animated_map_names.index("head_wm1_browsRaiseIn_L")]
    right = maps[:, RIG.animated_map_names.index("head_wm1_browsRaiseIn_R")]
    assert left[0] == 0 and left[-1] == pytest.approx(1) and np.all(np.diff(left) > 0)
    assert np.all(right == 0)


# ---------------------------------------------------------------------------- geometry data


@pytest.mark.parametrize("lod", range(LOD_COUNT))
def test_skin_weights_are_normalised_smooth_and_in_lod(lod: int) -> None:
    allowed = set(DNA.definition.lod_joint_mapping.for_lod(lod).tolist())
    for name, mesh in MESHES[lod].items():
        dna_mesh = DNA.geometry.meshes[_mesh_index(name)]
        np.testing.assert_allclose(mesh.skin_weights.sum(axis=1), 1.0, atol=1e-5)
        influences = (mesh.skin_weights > 0).sum(axis=1)
        assert influences.max() <= dna_mesh.maximum_influence_per_vertex
        assert set(np.unique(mesh.skin_joints[mesh.skin_weights > 0]).tolist()) <= allowed
        if name.startswith("head"):
            assert (influences >= 3).sum() > 50  # blended, not rigid, around the features


def test_blend_shape_targets_are_sparse_and_real() -> None:
    for lod in range(LOD_COUNT):
        mesh = DNA.geometry.meshes[_mesh_index(_head(lod))]
        channels = set(DNA.definition.lod_blend_shape_mapping.for_lod(lod).tolist())
        assert {t.blend_shape_channel_index for t in mesh.blend_shape_targets} == channels
        for t in mesh.blend_shape_targets:
            assert 0 < len(t.vertex_indices) < 0.3 * len(mesh.positions)
            assert np.abs(t.deltas).max() > 0.1  # centimetres
