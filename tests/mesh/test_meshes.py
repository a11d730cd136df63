"""RenderMesh: DNA meshes as per-corner render arrays, and the meshes each LOD uses."""

from __future__ import annotations

import numpy as np
import pytest

import dnarig
from dnarig.dna.coordsys import transform_coordinate_system
from dnarig.mesh.meshes import RenderMesh, lod_meshes
from dnarig.rigs.synth import synthesize
from support.reference_view import corpus_dir, load_json

CORPUS_RIGS = ("tiny", "small", "medium", "ml_ext")


def _dna(name: str) -> dnarig.DNA:
    if name == "synth":
        return synthesize("small", seed=0, geometry=True)
    return dnarig.read(corpus_dir() / f"{name}.dna")


def _fan(faces, clockwise: bool) -> list[tuple[int, int, int]]:
    """Fan triangles of every face by a plain loop (the independent version)."""
    out = []
    for f in range(len(faces)):
        corners = [int(c) for c in faces[f]]
        for k in range(1, len(corners) - 1):
            tri = (corners[0], corners[k], corners[k + 1])
            out.append((tri[0], tri[2], tri[1]) if clockwise else tri)
    return out


@pytest.mark.parametrize("name", CORPUS_RIGS + ("synth",))
def test_render_mesh_gathers_layouts(name):
    dna = _dna(name)
    for i, mesh in enumerate(dna.geometry.meshes):
        r = RenderMesh.from_dna(dna, i)
        assert r.name == dna.definition.mesh_names[i]
        assert r.positions.dtype == np.float32 and r.triangles.dtype == np.uint32
        assert r.position_index.dtype == np.uint32
        v = len(mesh.layout_positions)
        assert r.positions.shape == (v, 3) and r.uvs.shape == (v, 2) and r.normals.shape == (v, 3)
        for corner in range(v):
            p = mesh.layout_positions[corner]
            t, n = mesh.layout_texture_coordinates[corner], mesh.layout_normals[corner]
            assert r.position_index[corner] == p
            np.testing.assert_array_equal(r.positions[corner], mesh.positions[p])
            np.testing.assert_array_equal(r.uvs[corner], mesh.texture_coordinates[t])
            np.testing.assert_array_equal(r.normals[corner], mesh.normals[n])
        expected = _fan(mesh.faces, dna.descriptor.face_winding_order == 1)
        assert r.triangles.tolist() == [list(t) for t in expected]
        assert r.triangle_count == sum(max(len(f) - 2, 0) for f in mesh.faces)
        # per-position data reaches the corners by indexing
        np.testing.assert_array_equal(r.expand(np.asarray(mesh.positions)), r.positions)


@pytest.mark.parametrize("winding", ["ccw", "cw"])
def test_triangles_face_along_stored_normals(winding):
    """The synthetic rig's normals agree with its geometry; a file stored with the other
    winding must triangulate to the same facing."""
    dna = synthesize("small", seed=0, geometry=True)
    if winding == "cw":
        transform_coordinate_system(dna, face_winding_order="cw")
        assert dna.descriptor.face_winding_order == 1
    for i in range(len(dna.geometry.meshes)):
        r = RenderMesh.from_dna(dna, i)
        p = r.positions[r.triangles].astype(np.float64)
        facing = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        stored = r.normals[r.triangles].sum(axis=1)
        assert np.all(np.sum(facing * stored, axis=1) > 0)


@pytest.mark.parametrize("name", CORPUS_RIGS)
def test_lod_meshes_match_reference(name):
    dna = _dna(name)
    content = load_json(str(corpus_dir() / f"{name}.content.definition.json"))
    expected = content["definition"]["getMeshIndicesForLOD"]
    assert [lod_meshes(dna, lod) for lod in range(dna.lod_count)] == expected


def test_errors():
    dna = _dna("tiny")
    with pytest.raises(ValueError, match="LOD 3 out of range"):
        lod_meshes(dna, 3)
    with pytest.raises(ValueError, match="LOD -1"):
        lod_meshes(dna, -1)
    with pytest.raises(IndexError, match="mesh index 2 out of range"):
        RenderMesh.from_dna(dna, 2)
    dna.geometry.meshes[0].faces.values[0] = 99
    with pytest.raises(dnarig.DNAFormatError, match="vertex layout 99"):
        RenderMesh.from_dna(dna, 0)
    no_geometry = dnarig.read(corpus_dir() / "tiny.dna", layers="behavior")
    with pytest.raises(ValueError, match="no geometry"):
        RenderMesh.from_dna(no_geometry, 0)
