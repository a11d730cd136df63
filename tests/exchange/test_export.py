"""glTF 2.0 and OBJ export, checked with the Khronos validator and independent readers
(a minimal GLB chunk parser written here, trimesh, a plain OBJ line parser)."""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh

import dnarig
from dnarig.anim.clip import Clip
from dnarig.errors import ClipError
from dnarig.dna.coordsys import transform_coordinate_system
from dnarig.mesh.deform import DeformableMesh
from dnarig.exchange.gltf import export_glb
from dnarig.exchange.obj import export_obj, export_posed_obj
from dnarig.mesh.meshes import RenderMesh, lod_meshes
from dnarig.dna.model import BlendShapeTarget
from dnarig.rig.rig import Rig
from dnarig.rig.skeleton import Skeleton
from dnarig.rigs.synth import synthesize
from support.reference_view import corpus_dir

ROOT = Path(__file__).resolve().parents[2]
VALIDATOR = ROOT / "tools" / "validate_gltf.mjs"
RIGS = ("tiny", "small", "medium", "ml_ext", "synth")


def _dna(name: str) -> dnarig.DNA:
    if name == "synth":
        return synthesize("small", seed=0, geometry=True)
    return dnarig.read(corpus_dir() / f"{name}.dna")


def _raw_clip(name: str, rig: Rig) -> Clip:
    """Realistic frames: the golden raw inputs (corpus) or seeded values in [0, 1] (synth)."""
    if name == "synth":
        values = np.random.default_rng(5).uniform(0, 1, (6, len(rig.raw_names)))
    else:
        values = np.load(corpus_dir() / f"{name}.eval.npz")["raw/inputs"]
    return Clip(24.0, tuple(rig.raw_names), values, "raw")


# ------------------------------------------------------------------------ independent readers

def validate(path: Path) -> dict:
    """The Khronos validator's report; no errors and no warnings allowed."""
    node = shutil.which("node") or "/usr/bin/node"
    run = subprocess.run([node, str(VALIDATOR), str(path)], capture_output=True, text=True, timeout=300)
    assert run.returncode in (0, 1), run.stderr
    report = json.loads(run.stdout)
    issues = report["issues"]
    assert issues["numErrors"] == 0, [m for m in issues["messages"] if m["severity"] == 0][:10]
    assert issues["numWarnings"] == 0, [m for m in issues["messages"] if m["severity"] == 1][:10]
    assert run.returncode == 0
    return report


_COMPONENTS = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class GLB:
    """The JSON and BIN chunks of a .glb, and accessors read straight from the bytes."""

    def __init__(self, path: Path) -> None:
        data = path.read_bytes()
        magic, version, length = struct.unpack_from("<4sII", data, 0)
        assert (magic, version, length) == (b"glTF", 2, len(data))
        json_length, json_type = struct.unpack_from("<I4s", data, 12)
        assert json_type == b"JSON"
        self.doc = json.loads(data[20:20 + json_length])
        at = 20 + json_length
        bin_length, bin_type = struct.unpack_from("<I4s", data, at)
        assert bin_type == b"BIN\0" and at + 8 + bin_length == len(data)
        self.blob = data[at + 8:]
        (buffer,) = self.doc["buffers"]
        assert "uri" not in buffer and buffer["byteLength"] <= len(self.blob) < buffer["byteLength"] + 4

    def _read(self, view_index: int, byte_offset: int, component: int, count: int) -> np.ndarray:
        view = self.doc["bufferViews"][view_index]
        assert "byteStride" not in view
        dtype = np.dtype(_COMPONENTS[component])
        assert (view.get("byteOffset", 0) + byte_offset) % dtype.itemsize == 0  # aligned
        assert byte_offset + count * dtype.itemsize <= view["byteLength"]
        return np.frombuffer(self.blob, dtype, count, view.get("byteOffset", 0) + byte_offset)

    def accessor(self, index: int) -> np.ndarray:
        """The accessor's elements ``(count, width)``: its buffer view (zeros without one) with
        a sparse accessor's values scattered over it."""
        a = self.doc["accessors"][index]
        width = _WIDTHS[a["type"]]
        if "bufferView" in a:
            data = self._read(a["bufferView"], a.get("byteOffset", 0), a["componentType"], a["count"] * width)
        else:
            data = np.zeros(a["count"] * width, _COMPONENTS[a["componentType"]])
        data = data.reshape(a["count"], width)
        if "sparse" in a:
            sparse, count = a["sparse"], a["sparse"]["count"]
            indices = self.sparse_indices(index)
            assert count >= 1 and np.all(np.diff(indices.astype(np.int64)) > 0) and indices[-1] < a["count"]
            values = self._read(sparse["values"]["bufferView"], sparse["values"].get("byteOffset", 0),
                                a["componentType"], count * width)
            data = data.copy()
            data[indices] = values.reshape(count, width)
        return data

    def sparse_indices(self, index: int) -> np.ndarray:
        """The element indices a sparse accessor overrides, as stored."""
        sparse = self.doc["accessors"][index]["sparse"]
        view = sparse["indices"]
        for part in ("indices", "values"):
            assert "target" not in self.doc["bufferViews"][sparse[part]["bufferView"]]
        return self._read(view["bufferView"], view.get("byteOffset", 0), view["componentType"], sparse["count"])

    def node_matrix(self, index: int) -> np.ndarray:
        """A node's local matrix ``T @ R @ S`` (column vectors)."""
        n = self.doc["nodes"][index]
        m = np.eye(4)
        m[:3, :3] = quaternion_matrix(n.get("rotation", [0, 0, 0, 1])) * np.asarray(n.get("scale", [1, 1, 1]))
        m[:3, 3] = n.get("translation", [0, 0, 0])
        return m

    def world_matrices(self) -> dict:
        parent = {c: i for i, n in enumerate(self.doc["nodes"]) for c in n.get("children", [])}
        cache: dict = {}

        def world(i: int) -> np.ndarray:
            if i not in cache:
                local = self.node_matrix(i)
                cache[i] = world(parent[i]) @ local if i in parent else local
            return cache[i]
        return {i: world(i) for i in range(len(self.doc["nodes"]))}


def check_morph_target(glb: GLB, accessor: int, dna: dnarig.DNA, mesh_index: int, render: RenderMesh,
                       channel: int) -> None:
    """A morph target's POSITION is sparse over exactly the render vertices the channel's DNA
    targets move (one zero delta at vertex 0 when none), with 16-bit indices where they fit,
    holds their summed deltas, and its min/max bound the whole array, implicit zeros included."""
    per_position = np.zeros((len(dna.geometry.meshes[mesh_index].positions), 3))
    for t in dna.geometry.meshes[mesh_index].blend_shape_targets:
        if t.blend_shape_channel_index == channel:
            np.add.at(per_position, np.asarray(t.vertex_indices, np.int64), np.asarray(t.deltas).reshape(-1, 3))
    expected = per_position[render.position_index]
    a = glb.doc["accessors"][accessor]
    assert "bufferView" not in a
    assert a["sparse"]["indices"]["componentType"] == (5123 if render.vertex_count <= 1 << 16 else 5125)
    moved = np.flatnonzero(np.any(expected != 0, axis=1))
    np.testing.assert_array_equal(glb.sparse_indices(accessor), moved if len(moved) else [0])
    got = glb.accessor(accessor)
    np.testing.assert_allclose(got, expected, atol=1e-6)
    assert a["min"] == got.min(axis=0).tolist() and a["max"] == got.max(axis=0).tolist()


def quaternion_matrix(q) -> np.ndarray:
    """Unit quaternion ``x y z w`` -> rotation matrix (column vectors)."""
    x, y, z, w = (float(v) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


# ------------------------------------------------------------------------ glTF

def dna_target_names(gl_mesh: dict) -> list:
    """A glTF mesh's morph targets by their DNA channel names (the full names where long ones
    were shortened for Blender)."""
    extras = gl_mesh.get("extras", {})
    return extras.get("dnaTargetNames", extras.get("targetNames", []))


def kept_joints(dna: dnarig.DNA, lod: int) -> tuple[list[int], dict]:
    """What a glTF of ``lod`` should hold, worked out joint by joint: the LOD's joints, the
    twist/swing outputs, the first root and all their ancestors, plus the root above any skinned joint that reaches no
    kept joint; and for every skinned joint the kept joint it should skin with (itself or its
    nearest kept ancestor)."""
    parent = [int(p) for p in dna.definition.joint_hierarchy]
    roots = [j for j, p in enumerate(parent) if p == j]
    kept = set(int(j) for j in dna.definition.lod_joint_mapping.for_lod(lod)) | {roots[0]}
    if dna.twist_swing is not None:  # twist/swing drives its joints at every LOD
        kept |= {int(j) for s in list(dna.twist_swing.twists) + list(dna.twist_swing.swings)
                 for j in s.output_joint_indices}
    for j in list(kept):
        while parent[j] != j:
            j = parent[j]
            kept.add(j)
    target = {}
    for m in lod_meshes(dna, lod):
        sw = dna.geometry.meshes[m].skin_weights
        for j, w in zip(np.asarray(sw.joint_indices.values).tolist(), np.asarray(sw.weights.values).tolist()):
            if w == 0:
                continue
            k = j
            while k not in kept and parent[k] != k:
                k = parent[k]
            target[j] = k
    kept |= set(target.values())
    return sorted(kept), target


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """Every rig exported at LOD 0 and at its last LOD (no clip), validated once each."""
    out = {}
    folder = tmp_path_factory.mktemp("glb")
    for name in RIGS:
        dna = _dna(name)
        for lod in (0, dna.lod_count - 1):
            path = export_glb(dna, folder / f"{name}_{lod}.glb", lod=lod)
            out[name, lod] = (dna, path, validate(path))
    assert not [p for p in folder.iterdir() if p.suffix != ".glb"]  # no temporary files left
    return out


@pytest.mark.parametrize("name", RIGS)
def test_meshes_skeleton_and_morph_targets(exports, name):
    for lod in (0, _dna(name).lod_count - 1):
        dna, path, report = exports[name, lod]
        glb = GLB(path)
        doc = glb.doc
        indices = lod_meshes(dna, lod)
        assert [m["name"] for m in doc["meshes"]] == [dna.definition.mesh_names[i] for i in indices]
        assert report["info"]["drawCallCount"] == len(indices)
        for gl_mesh, index in zip(doc["meshes"], indices):
            render, mesh = RenderMesh.from_dna(dna, index), dna.geometry.meshes[index]
            (prim,) = gl_mesh["primitives"]
            attrs = prim["attributes"]
            np.testing.assert_array_equal(glb.accessor(attrs["POSITION"]), render.positions)
            np.testing.assert_array_equal(glb.accessor(prim["indices"]).reshape(-1, 3), render.triangles)
            assert glb.doc["accessors"][prim["indices"]]["count"] == 3 * render.triangle_count
            uv = glb.accessor(attrs["TEXCOORD_0"])
            np.testing.assert_allclose(uv[:, 1], 1 - render.uvs[:, 1], atol=1e-6)
            normals = glb.accessor(attrs["NORMAL"])
            np.testing.assert_allclose(normals, render.normals / np.linalg.norm(render.normals, axis=1)[:, None],
                                       atol=1e-6)
            # morph targets: one per channel with targets on this mesh, named after it
            names = dna_target_names(gl_mesh)
            channels = [dna.definition.blend_shape_channel_names.index(n) for n in names]
            assert sorted(channels) == sorted({int(t.blend_shape_channel_index) for t in mesh.blend_shape_targets})
            targets = prim.get("targets", [])
            assert len(targets) == len(names) == len(gl_mesh.get("weights", []))
            for target, channel in zip(targets, channels):
                check_morph_target(glb, target["POSITION"], dna, index, render, channel)
            # skin weights: every set sums (with the others) to 1 and reproduces the DNA's
            joints = [glb.accessor(attrs[f"JOINTS_{k}"]) for k in range(4) if f"JOINTS_{k}" in attrs]
            weights = [glb.accessor(attrs[f"WEIGHTS_{k}"]) for k in range(4) if f"WEIGHTS_{k}" in attrs]
            assert len(joints) == len(weights) == -(-int(np.diff(mesh.skin_weights.weights.offsets).max()) // 4)
            j, w = np.concatenate(joints, axis=1), np.concatenate(weights, axis=1).astype(np.float64)
            np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=2e-7)
            kept, target = kept_joints(dna, lod)
            for corner in range(0, render.vertex_count, 3):
                p = render.position_index[corner]
                dna_w = mesh.skin_weights.weights[p] / mesh.skin_weights.weights[p].sum()
                expected: dict = {}
                for joint, weight in zip(mesh.skin_weights.joint_indices[p].tolist(), dna_w.tolist()):
                    if weight:
                        node = kept.index(target[joint])
                        expected[node] = expected.get(node, 0.0) + weight
                got = {int(a): b for a, b in zip(j[corner], w[corner]) if b != 0}
                assert got.keys() == expected.keys()
                np.testing.assert_allclose([got[k] for k in expected], list(expected.values()), atol=1e-6)

        # skeleton: each joint the LOD needs is a node with its name; IBMs invert the neutral world
        kept, _ = kept_joints(dna, lod)
        (skin,) = doc["skins"]
        assert skin["joints"] == list(range(len(kept)))
        assert [doc["nodes"][j]["name"] for j in skin["joints"]] == [dna.definition.joint_names[j] for j in kept]
        ibm = glb.accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
        np.testing.assert_allclose(ibm, np.linalg.inv(Skeleton.from_dna(dna).neutral_world_matrices())[kept],
                                   rtol=1e-5, atol=1e-4)
        world = glb.world_matrices()
        basis = world[skin["skeleton"]]
        for jnt in skin["joints"]:  # bind pose: joint world x IBM = the change-of-basis node
            np.testing.assert_allclose(world[jnt] @ ibm[jnt], basis, atol=1e-5)
        unit = 0.01 if dna.descriptor.translation_unit == 0 else 1.0
        np.testing.assert_allclose(basis, np.diag([unit, unit, unit, 1.0]), atol=1e-12)


@pytest.mark.parametrize("name", ["small", "synth"])
def test_trimesh_reads_the_same_meshes(exports, name):
    dna, path, _ = exports[name, 0]
    scene = trimesh.load(path, force="scene", process=False)
    for index in lod_meshes(dna, 0):
        render = RenderMesh.from_dna(dna, index)
        geometry = scene.geometry[render.name]
        np.testing.assert_allclose(geometry.vertices, render.positions, atol=1e-6)
        np.testing.assert_array_equal(geometry.faces, render.triangles)


def _target_channels(glb: GLB, dna: dnarig.DNA, mesh: int) -> list[int]:
    names = dna.definition.blend_shape_channel_names
    return [names.index(n) for n in dna_target_names(glb.doc["meshes"][mesh])]


def test_morph_targets_sum_repeats_in_order_of_appearance(tmp_path):
    """Targets of one channel and repeated positions are summed, channels keep the order they
    first appear in, a channel whose only target is empty still gets a morph target, and more
    than 65,536 render vertices take 32-bit sparse indices."""
    dna = _dna("synth")
    mesh = dna.geometry.meshes[0]
    for name in ("layout_positions", "layout_texture_coordinates", "layout_normals"):
        setattr(mesh, name, np.tile(np.asarray(getattr(mesh, name)), 400))  # every position 400 render vertices
    targets = mesh.blend_shape_targets[::-1]
    first = targets[0]
    moved = np.asarray(first.vertex_indices)
    still = np.setdiff1d(np.arange(len(mesh.positions)), moved)[0]
    again = BlendShapeTarget(deltas=np.array([[0.5, 0, 0], [0, 0.25, 0], [0, 0, 0.125]], np.float32),
                             vertex_indices=np.array([moved[0], moved[0], still], np.uint32),
                             blend_shape_channel_index=first.blend_shape_channel_index)
    empty = BlendShapeTarget(deltas=np.zeros((0, 3), np.float32), vertex_indices=np.zeros(0, np.uint32),
                             blend_shape_channel_index=targets[2].blend_shape_channel_index)
    mesh.blend_shape_targets = [first, targets[1], again, empty] + targets[3:]
    path = export_glb(dna, tmp_path / "repeats.glb")
    validate(path)
    glb = GLB(path)
    render = RenderMesh.from_dna(dna, 0)
    assert render.vertex_count > 1 << 16
    appearance = list(dict.fromkeys(int(t.blend_shape_channel_index) for t in mesh.blend_shape_targets))
    assert _target_channels(glb, dna, 0) == appearance
    for target, channel in zip(glb.doc["meshes"][0]["primitives"][0]["targets"], appearance):
        check_morph_target(glb, target["POSITION"], dna, 0, render, channel)


def test_metahuman_head_scale(tmp_path):
    """A MetaHuman-sized head (782 channels on some 24,600 render vertices, LOD 0, no clip)
    stays valid and compact: only moved vertices are stored."""
    dna = synthesize("metahuman-head", 0, geometry=True)
    path = export_glb(dna, tmp_path / "head.glb")
    validate(path)
    glb = GLB(path)
    render = RenderMesh.from_dna(dna, 0)
    channels = _target_channels(glb, dna, 0)
    targets = glb.doc["meshes"][0]["primitives"][0]["targets"]
    assert len(targets) == len(channels) == len({int(t.blend_shape_channel_index)
                                                 for t in dna.geometry.meshes[0].blend_shape_targets})
    dense = len(targets) * render.vertex_count * 12  # bytes of the same targets as dense accessors
    assert path.stat().st_size < dense / 10
    for k in (0, 1, len(targets) // 2, len(targets) - 1):
        check_morph_target(glb, targets[k]["POSITION"], dna, 0, render, channels[k])
    scene = trimesh.load(path, force="scene", process=False)
    np.testing.assert_allclose(scene.geometry[render.name].vertices, render.positions, atol=1e-6)


def test_more_than_four_influences_use_a_second_set(exports):
    dna, path, _ = exports["synth", 0]
    attrs = GLB(path).doc["meshes"][0]["primitives"][0]["attributes"]
    assert {"JOINTS_0", "WEIGHTS_0", "JOINTS_1", "WEIGHTS_1"} <= attrs.keys()
    assert dna.geometry.meshes[0].maximum_influence_per_vertex > 4


@pytest.mark.parametrize("name", RIGS)
def test_clip_baked_as_animation(tmp_path, name):
    dna = _dna(name)
    rig = Rig(dna, rotation="euler")
    clip = _raw_clip(name, rig)
    lod = 1
    path = export_glb(dna, tmp_path / "anim.glb", lod=lod, clip=clip, rig=rig)
    report = validate(path)
    assert report["info"]["animationCount"] == 1
    glb = GLB(path)
    (animation,) = glb.doc["animations"]
    outputs = rig.evaluate(raw=clip.values, lod=lod)
    local = Skeleton.from_dna(dna).local_matrices(outputs.joints)
    frames = clip.frame_count
    trs: dict = {}
    weights: dict = {}
    for channel in animation["channels"]:
        sampler = animation["samplers"][channel["sampler"]]
        assert sampler["interpolation"] == "LINEAR"
        np.testing.assert_allclose(glb.accessor(sampler["input"])[:, 0], np.arange(frames) / clip.fps, rtol=1e-6)
        value = glb.accessor(sampler["output"]).astype(np.float64)
        target = channel["target"]
        if target["path"] == "weights":
            weights[target["node"]] = value.reshape(frames, -1)
        else:
            trs.setdefault(target["node"], {})[target["path"]] = value
    moved = np.flatnonzero(np.any(outputs.joints != 0, axis=(0, 2)))
    kept, _ = kept_joints(dna, lod)
    assert set(moved) | set(rig.joint_indices(lod).tolist()) == {kept[node] for node in trs}
    for node, paths in trs.items():
        joint = kept[node]
        for k in range(frames):
            m = np.eye(4)
            m[:3, :3] = quaternion_matrix(paths["rotation"][k]) * paths["scale"][k]
            m[:3, 3] = paths["translation"][k]
            np.testing.assert_allclose(m, local[k, joint], rtol=1e-5, atol=2e-4, err_msg=f"joint {joint} frame {k}")
    # morph weights are the channel values of the frame
    nodes = glb.doc["nodes"]
    morphed = [i for i, n in enumerate(nodes) if "mesh" in n and "targets" in
               glb.doc["meshes"][n["mesh"]]["primitives"][0]]
    assert sorted(weights) == morphed
    for node in morphed:
        names = dna_target_names(glb.doc["meshes"][nodes[node]["mesh"]])
        channels = [dna.definition.blend_shape_channel_names.index(n) for n in names]
        np.testing.assert_array_equal(weights[node], outputs.blend_shapes[:, channels])


def skinned_positions(glb: GLB, mesh: int) -> np.ndarray:
    """A mesh's render vertices as an importer poses them from the file alone: each vertex by
    its JOINTS/WEIGHTS through ``world(joint) @ inverseBind``, in glTF space."""
    doc = glb.doc
    prim = doc["meshes"][mesh]["primitives"][0]
    attrs = prim["attributes"]
    (skin,) = doc["skins"]
    world = glb.world_matrices()
    ibm = glb.accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    joint_matrix = np.stack([world[n] @ ibm[k] for k, n in enumerate(skin["joints"])])
    positions = glb.accessor(attrs["POSITION"]).astype(np.float64)
    points = np.c_[positions, np.ones(len(positions))]
    out = np.zeros_like(points)
    k = 0
    while f"JOINTS_{k}" in attrs:
        joints, weights = glb.accessor(attrs[f"JOINTS_{k}"]), glb.accessor(attrs[f"WEIGHTS_{k}"]).astype(np.float64)
        out += np.einsum("vk,vkij,vj->vi", weights, joint_matrix[joints.astype(np.int64)], points)
        k += 1
    return out[:, :3]


@pytest.mark.parametrize("lod", [0, 3, 7])
def test_lod_skeleton_as_blender_reads_it(tmp_path, lod):
    """A glTF of LOD k holds only the joints that LOD needs (LOD 7 of the MetaHuman-scale rig:
    a few dozen of 870), yet an importer posing the file from its nodes and skin alone lands
    every vertex where the rig's own deformation at that LOD puts it."""
    dna = dnarig.read(corpus_dir() / "metahuman_scale_behavior.dna")
    kept, _ = kept_joints(dna, lod)
    rig = Rig(dna)
    raw = np.load(corpus_dir() / "metahuman_scale_behavior.eval.npz")["raw/inputs"][:3]
    clip = Clip(24.0, tuple(rig.raw_names), raw, "raw")
    path = export_glb(dna, tmp_path / f"lod{lod}.glb", lod=lod, clip=clip, rig=rig)
    report = validate(path)
    glb = GLB(path)
    bones = glb.doc["skins"][0]["joints"]
    assert len(bones) == len(kept) and report["info"]["animationCount"] == 1
    if lod == 7:
        assert len(bones) < 0.2 * len(dna.definition.joint_names)
    full = GLB(export_glb(dna, tmp_path / "all.glb", lod=lod, all_joints=True))
    assert len(full.doc["skins"][0]["joints"]) == len(dna.definition.joint_names)
    # pose the last clip frame from the animation's samplers, as an importer does
    (animation,) = glb.doc["animations"]
    for channel in animation["channels"]:
        if channel["target"]["path"] != "weights":
            value = glb.accessor(animation["samplers"][channel["sampler"]]["output"])[-1]
            glb.doc["nodes"][channel["target"]["node"]][channel["target"]["path"]] = value.tolist()
    frame = rig.evaluate(raw=raw[-1], lod=lod)
    basis = glb.world_matrices()[glb.doc["skins"][0]["skeleton"]]
    skin = Skeleton.from_dna(dna).skin_matrices(frame.joints)
    meshes = [i for i in lod_meshes(dna, lod) if RenderMesh.from_dna(dna, i).triangle_count]
    for gl_index, dna_index in enumerate(meshes):
        render = RenderMesh.from_dna(dna, dna_index)
        # skinning alone (the morph weights are not applied by this reader)
        unblended, _ = DeformableMesh.from_dna(dna, dna_index).deform(None, skin, normals=False)
        expected = unblended[render.position_index] @ basis[:3, :3].T + basis[:3, 3]
        got = skinned_positions(glb, gl_index)
        diagonal = np.linalg.norm(np.ptp(expected, axis=0))
        assert np.abs(got - expected).max() <= 1e-5 * diagonal, dna.definition.mesh_names[dna_index]


def test_long_names_shortened_for_blender(tmp_path):
    """Names over 63 bytes (Blender's limit) become unique shortened names with a warning, and
    the full name stays in extras."""
    dna = _dna("small")
    long = "CTRL_expressions_" + "x" * 60
    names = dna.definition.blend_shape_channel_names
    names[0], names[1] = long + "_a", long + "_b"  # the same first 63 bytes
    dna.definition.joint_names[1] = "joint_" + "é" * 40  # 86 bytes of UTF-8
    with pytest.warns(dnarig.DNAWarning, match="longer than 63 bytes"):
        path = export_glb(dna, tmp_path / "long.glb")
    validate(path)
    doc = GLB(path).doc
    nodes = [n for n in doc["nodes"] if n.get("extras", {}).get("dnaName") == dna.definition.joint_names[1]]
    assert len(nodes) == 1 and len(nodes[0]["name"].encode("utf-8")) <= 63
    shortened = {}
    for mesh in doc["meshes"]:
        extras = mesh.get("extras", {})
        for short, full in zip(extras.get("targetNames", []), extras.get("dnaTargetNames", [])):
            assert len(short.encode("utf-8")) <= 63
            shortened.setdefault(full, set()).add(short)
    assert {long + "_a", long + "_b"} <= set(shortened)
    assert all(len(s) == 1 for s in shortened.values())  # one short name per DNA name, in every mesh
    assert shortened[long + "_a"] != shortened[long + "_b"]


def test_clip_fps_in_extras(tmp_path):
    dna = _dna("small")
    path = export_glb(dna, tmp_path / "fps.glb", clip=_raw_clip("small", Rig(dna)))
    doc = GLB(path).doc
    assert doc["animations"][0]["extras"] == {"fps": 24.0}
    assert doc["scenes"][0]["extras"] == {"fps": 24.0}


def test_gui_clip_on_a_rig_with_quaternion_inputs(tmp_path):
    """GUI clips leave the quaternion raw inputs (not GUI-driven) at rest: finite poses."""
    synth = _dna("synth")
    rig = Rig(synth)
    assert any(n.endswith(".w") or n.endswith(".qw") for n in rig.raw_names)
    clip = Clip(30, tuple(rig.gui_names), np.full((3, len(rig.gui_names)), 0.5), "gui")
    report = validate(export_glb(synth, tmp_path / "gui.glb", clip=clip, rig=rig))
    assert report["info"]["animationCount"] == 1


def test_without_blend_shapes(tmp_path):
    dna = _dna("small")
    path = export_glb(dna, tmp_path / "plain.glb", blend_shapes=False,
                      clip=_raw_clip("small", Rig(dna)))
    validate(path)
    doc = GLB(path).doc
    assert all("targets" not in m["primitives"][0] for m in doc["meshes"])
    assert all(c["target"]["path"] != "weights" for c in doc["animations"][0]["channels"])


@pytest.mark.parametrize("axes", [("left", "up", "back"), ("left", "up", "front"), ("right", "front", "down")])
def test_any_coordinate_system_lands_upright(tmp_path, axes):
    """A rig stored in other axes (rotated or mirrored) must land where the original does in
    glTF space, with front faces (glTF's determinant rule) along the normals."""
    original = _dna("synth")
    converted = _dna("synth")
    transform_coordinate_system(converted, axes=axes)
    placed = {}
    for label, dna in (("original", original), ("converted", converted)):
        path = export_glb(dna, tmp_path / f"{label}.glb")
        validate(path)
        glb = GLB(path)
        basis = glb.world_matrices()[glb.doc["skins"][0]["skeleton"]][:3, :3]
        attrs = glb.doc["meshes"][0]["primitives"][0]["attributes"]
        tris = glb.accessor(glb.doc["meshes"][0]["primitives"][0]["indices"]).reshape(-1, 3)
        p = glb.accessor(attrs["POSITION"]) @ basis.T
        n = glb.accessor(attrs["NORMAL"]) @ np.linalg.inv(basis)
        facing = np.sign(np.linalg.det(basis)) * np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])
        assert np.all(np.sum(facing * n[tris].sum(axis=1), axis=1) > 0)
        placed[label] = p
    np.testing.assert_allclose(placed["converted"], placed["original"], atol=1e-6)


def test_rig_without_joints(tmp_path):
    """No joints: no skin, the meshes hang under the change-of-basis node."""
    dna = _dna("tiny")
    d = dna.definition
    d.joint_names, d.joint_hierarchy = [], np.zeros(0, np.uint16)
    d.neutral_joint_translations = d.neutral_joint_rotations = np.zeros((0, 3), np.float32)
    path = export_glb(dna, tmp_path / "static.glb")
    validate(path)
    glb = GLB(path)
    assert "skins" not in glb.doc or glb.doc["skins"] == []
    (root,) = glb.doc["scenes"][0]["nodes"]
    world = glb.world_matrices()
    for child in glb.doc["nodes"][root]["children"]:
        mesh = glb.doc["meshes"][glb.doc["nodes"][child]["mesh"]]
        assert "JOINTS_0" not in mesh["primitives"][0]["attributes"]
        np.testing.assert_allclose(world[child], np.diag([0.01, 0.01, 0.01, 1.0]))


def test_export_errors(tmp_path):
    synth = _dna("synth")
    rig = Rig(synth)
    # raw controls all 0 include the quaternion inputs' w: their twist outputs are NaN
    clip = Clip(30, tuple(rig.raw_names), np.zeros((2, len(rig.raw_names))), "raw")
    with pytest.raises(ClipError, match="non-finite joint or blend shape values at 2 frame"):
        export_glb(synth, tmp_path / "nan.glb", clip=clip, rig=rig)
    with pytest.raises(ValueError, match="Euler-angle"):
        export_glb(synth, tmp_path / "q.glb", clip=_raw_clip("synth", rig), rig=Rig(synth, rotation="quaternion"))
    with pytest.raises(ValueError, match="LOD 9 out of range"):
        export_glb(synth, tmp_path / "lod.glb", lod=9)
    with pytest.raises(ValueError, match="geometry"):
        export_glb(dnarig.read(corpus_dir() / "tiny.dna", layers="behavior"), tmp_path / "none.glb")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------ OBJ

def parse_obj(path: Path) -> dict:
    """``v``/``vt``/``vn`` rows and ``f`` corners ``(T, 3, 3)`` (1-based) of an OBJ file."""
    rows: dict = {"v": [], "vt": [], "vn": [], "f": []}
    for line in path.read_text().splitlines():
        head, *rest = line.split() or [""]
        if head == "f":
            rows["f"].append([[int(i) for i in corner.split("/")] for corner in rest])
        elif head in rows:
            rows[head].append([float(x) for x in rest])
    return {k: np.asarray(v) for k, v in rows.items()}


@pytest.mark.parametrize("name", ["small", "synth"])
def test_obj_neutral(tmp_path, name):
    dna = _dna(name)
    render = RenderMesh.from_dna(dna, 0)
    path = export_obj(tmp_path / "neutral.obj", render)
    obj = parse_obj(path)
    assert len(obj["v"]) == len(np.unique(render.position_index)) == len(dna.geometry.meshes[0].positions)
    assert obj["f"].shape == (render.triangle_count, 3, 3)
    corners = obj["f"] - 1
    np.testing.assert_allclose(obj["v"][corners[..., 0]], render.positions[render.triangles], rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(obj["vt"][corners[..., 1]], render.uvs[render.triangles], rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(obj["vn"][corners[..., 2]], render.normals[render.triangles], rtol=1e-7, atol=1e-7)
    loaded = trimesh.load(path, process=False)
    assert len(loaded.faces) == render.triangle_count
    assert list(tmp_path.iterdir()) == [path]


def test_obj_posed(tmp_path):
    dna = _dna("small")
    rig = Rig(dna)
    frame = rig.evaluate(raw=np.load(corpus_dir() / "small.eval.npz")["raw/inputs"][5])
    path = export_posed_obj(tmp_path / "posed.obj", dna, 0, frame, units="cm")  # the DNA's: cm, glTF axes
    obj = parse_obj(path)
    skin = Skeleton.from_dna(dna).skin_matrices(frame.joints)
    positions, normals = DeformableMesh.from_dna(dna, 0).deform(frame.blend_shapes, skin)
    render = RenderMesh.from_dna(dna, 0)
    corners = obj["f"] - 1
    np.testing.assert_allclose(obj["v"][corners[..., 0]], positions[render.position_index][render.triangles],
                               rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(obj["vn"][corners[..., 2]], normals[render.position_index][render.triangles],
                               rtol=1e-7, atol=1e-7)
    assert np.abs(obj["v"] - np.asarray(dna.geometry.meshes[0].positions)).max() > 1e-3  # really posed
    with pytest.raises(ValueError, match="one frame"):
        export_posed_obj(tmp_path / "batch.obj", dna, 0, rig.evaluate(raw=np.zeros((2, len(rig.raw_names)))))
    with pytest.raises(ValueError, match=r"positions must have shape \(P, 3\)"):
        export_obj(tmp_path / "bad.obj", render, positions=np.zeros((2, 3)))


def test_obj_several_meshes_as_objects(tmp_path):
    """A LOD's meshes go into one file as OBJ objects, each indexing its own vertices."""
    dna = _dna("medium")
    rig = Rig(dna)
    frame = rig.evaluate(raw=np.load(corpus_dir() / "medium.eval.npz")["raw/inputs"][3], lod=1)
    indices = lod_meshes(dna, 1)
    path = export_posed_obj(tmp_path / "lod1.obj", dna, indices, frame, units="cm")
    text = path.read_text()
    names = [line[2:] for line in text.splitlines() if line.startswith("o ")]
    assert names == [dna.definition.mesh_names[i] for i in indices]
    obj = parse_obj(path)
    skin = Skeleton.from_dna(dna).skin_matrices(frame.joints)
    expected = []
    for i in indices:
        positions, _ = DeformableMesh.from_dna(dna, i).deform(frame.blend_shapes, skin)
        render = RenderMesh.from_dna(dna, i)
        expected.append(positions[render.position_index][render.triangles])
    corners = obj["f"] - 1
    np.testing.assert_allclose(obj["v"][corners[..., 0]], np.concatenate(expected), rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("axes", [None, ("left", "up", "back"), ("right", "front", "down"), ("left", "up", "front")])
def test_obj_lands_where_the_gltf_does(tmp_path, axes):
    """``units="m"`` (the default) puts an OBJ at the size and place of the glTF of the same
    rig, whatever the DNA's axes; ``"cm"`` is 100 times larger. A mirroring basis, which glTF
    expresses as a negative scale, turns the OBJ's triangles around instead."""
    dna = _dna("synth")
    if axes:
        transform_coordinate_system(dna, axes=axes)
    glb = GLB(export_glb(dna, tmp_path / "head.glb"))
    basis = glb.world_matrices()[glb.doc["skins"][0]["skeleton"]]
    prim = glb.doc["meshes"][0]["primitives"][0]
    in_gltf = glb.accessor(prim["attributes"]["POSITION"]).astype(np.float64) @ basis[:3, :3].T + basis[:3, 3]
    triangles = glb.accessor(prim["indices"]).reshape(-1, 3)
    if np.linalg.det(basis[:3, :3]) < 0:
        triangles = triangles[:, ::-1]
    for units, factor in (("m", 1.0), ("cm", 100.0)):
        obj = parse_obj(export_posed_obj(tmp_path / f"head_{units}.obj", dna, 0, units=units))
        corners = obj["f"] - 1
        np.testing.assert_allclose(obj["v"][corners[..., 0]], factor * in_gltf[triangles], rtol=1e-6, atol=1e-6 * factor)
    assert (tmp_path / "head_m.obj").read_text().startswith("# dnarig OBJ export, m, +Y up")
    with pytest.raises(ValueError, match="units"):
        export_posed_obj(tmp_path / "bad.obj", dna, 0, units="mm")


def test_take_head_rotation_turns_the_head_node(tmp_path):
    """A take's head rotation is baked on the head joint's node: its glTF rotation is the head
    turn (yaw about -y, then pitch about x, then roll about z, in the demo head's axes, which are
    glTF's) composed with the joint's own, frame by frame; the file validates."""
    from scipy.spatial.transform import Rotation
    from dnarig.anim.head import head_motion
    from dnarig.anim.mapping import map_take
    from dnarig.exchange import read_take
    from dnarig.rigs.demo_head import demo_head
    dna = demo_head()
    take = read_take(ROOT / "tests" / "data" / "anim" / "llv_dao.gesichter")
    clip, head = map_take(take, dna), head_motion(take)
    path = export_glb(dna, tmp_path / "dao.glb", clip=clip, head=head)
    validate(path)
    glb = GLB(path)
    (animation,) = glb.doc["animations"]
    node = [i for i, n in enumerate(glb.doc["nodes"]) if n.get("name") == "head"][0]
    (channel,) = [c for c in animation["channels"] if c["target"] == {"node": node, "path": "rotation"}]
    q = glb.accessor(animation["samplers"][channel["sampler"]]["output"]).astype(np.float64)
    yaw, pitch, roll = head.angles.astype(np.float64).T
    expected = Rotation.from_euler("ZXY", np.stack([roll, pitch, -yaw], 1))  # intrinsic: Rz @ Rx @ Ry
    # the head joint's own rest rotation is identity in the demo head, so the node's is the turn
    assert np.allclose(dna.definition.neutral_joint_rotations[dna.definition.joint_names.index("head")], 0)
    angle = (Rotation.from_quat(q) * expected.inv()).magnitude()
    assert angle.max() < 1e-3 and np.degrees(np.ptp(yaw)) > 20  # the capture turns the head 28 degrees
