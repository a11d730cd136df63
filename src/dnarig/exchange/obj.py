"""Wavefront OBJ export of one frame (neutral or posed) of one or several meshes.

Positions are written once per DNA position the mesh uses (``v``, welded as in the DNA);
texture coordinates (``vt``, OBJ's bottom-left origin, as stored) and normals (``vn``) once
per render vertex; faces are the :class:`~dnarig.mesh.meshes.RenderMesh` triangles as
``f v/vt/vn``.

Units and axes: :func:`export_posed_obj` writes metres (``units="m"``, the default) or
centimetres, in glTF's axes (+Y up, the face looking down +Z), through the same change of basis
as :func:`dnarig.exchange.gltf.export_glb`, so an OBJ and a glTF of one rig land at the same
size and place in Blender or any other importer. :func:`export_obj` writes the coordinates it
is given, optionally through an explicit basis.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from dnarig.dna.io import atomic_write
from dnarig.exchange.gltf import basis_transform
from dnarig.mesh.deform import DeformableMesh, pose
from dnarig.mesh.meshes import RenderMesh
from dnarig.dna.model import DNA
from dnarig.rig.skeleton import Skeleton

__all__ = ["export_obj", "export_posed_obj"]

PathLike = Union[str, os.PathLike]
#: a change of basis: a proper rotation (3, 3) for column vectors and a uniform scale (negative
#: for a mirroring basis), ``p -> scale * rotation @ p``
Basis = tuple[np.ndarray, float]
#: output units of :func:`export_posed_obj`: metres or centimetres per unit of the file
UNITS = {"m": 1.0, "cm": 100.0}


def _per_position(values: Optional[np.ndarray], mesh: RenderMesh, what: str) -> Optional[np.ndarray]:
    """``values (P, 3)`` checked to cover every DNA position the mesh uses."""
    if values is None:
        return None
    values = np.asarray(values, np.float32)
    needed = int(mesh.position_index.max(initial=0)) + 1
    if values.ndim != 2 or values.shape[1] != 3 or values.shape[0] < needed:
        raise ValueError(f"{what} must have shape (P, 3) with P >= {needed} (one per DNA position), "
                         f"got {values.shape}")
    return values


def _obj_block(out: io.StringIO, mesh: RenderMesh, positions: Optional[np.ndarray],
               normals: Optional[np.ndarray], base: np.ndarray, basis: Optional[Basis]) -> np.ndarray:
    """Append one mesh as an OBJ object whose indices start after ``base`` (v, vt, vn
    counts so far), through ``basis`` when given; returns the new counts."""
    positions = _per_position(positions, mesh, "positions")
    normals = _per_position(normals, mesh, "normals")
    used, first, welded = np.unique(mesh.position_index, return_index=True, return_inverse=True)
    v = positions[used] if positions is not None else mesh.positions[first]
    vn = mesh.normals if normals is None else normals[mesh.position_index]
    tri = mesh.triangles.astype(np.int64)
    if basis is not None:
        rotation, scale = np.asarray(basis[0], np.float64), float(basis[1])
        v = (np.asarray(v, np.float64) @ rotation.T) * scale
        vn = (np.asarray(vn, np.float64) @ rotation.T) * np.sign(scale)
        if scale < 0:
            tri = tri[:, ::-1]  # a mirror turns the winding around
    corners = np.stack([welded.reshape(-1)[tri] + base[0], tri + base[1], tri + base[2]], axis=-1)
    out.write(f"o {mesh.name}\n")
    np.savetxt(out, v, fmt="v %.9g %.9g %.9g")
    np.savetxt(out, mesh.uvs, fmt="vt %.9g %.9g")
    np.savetxt(out, vn, fmt="vn %.9g %.9g %.9g")
    np.savetxt(out, corners.reshape(len(tri), 9) + 1, fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
    return base + np.array([len(v), len(mesh.uvs), len(vn)])


def export_obj(path: PathLike, meshes: Union[RenderMesh, Sequence[RenderMesh]],
               positions: Union[None, np.ndarray, Sequence[Optional[np.ndarray]]] = None,
               normals: Union[None, np.ndarray, Sequence[Optional[np.ndarray]]] = None, *,
               basis: Optional[Basis] = None, header: str = "DNA units and axes") -> Path:
    """Write one mesh, or several as OBJ objects of one file, at ``path``, atomically.

    ``positions`` and ``normals`` are per DNA position ``(P, 3)``, as
    :func:`dnarig.mesh.deform.deform` returns them (a list of them, one per mesh, for several
    meshes); ``None`` keeps a mesh's neutral positions and its stored normals. ``basis`` maps
    them on writing (:data:`Basis`); ``header`` says in the file's first comment what the
    coordinates are."""
    single = isinstance(meshes, RenderMesh)
    meshes = [meshes] if single else list(meshes)
    if single:
        positions, normals = [positions], [normals]
    positions = [None] * len(meshes) if positions is None else list(positions)
    normals = [None] * len(meshes) if normals is None else list(normals)
    if not len(meshes) == len(positions) == len(normals):
        raise ValueError(f"{len(meshes)} meshes but {len(positions)} positions and {len(normals)} normals")
    out = io.StringIO()
    out.write(f"# dnarig OBJ export, {header}\n")
    base = np.zeros(3, np.int64)
    for mesh, p, n in zip(meshes, positions, normals):
        base = _obj_block(out, mesh, p, n, base, basis)
    path = Path(path)
    atomic_write(path, out.getvalue().encode("utf-8"))
    return path


def export_posed_obj(path: PathLike, dna: DNA, mesh_index: Union[int, Sequence[int]], outputs: Any = None, *,
                     units: str = "m") -> Path:
    """Pose the DNA mesh ``mesh_index`` (or several, e.g. :func:`dnarig.mesh.meshes.lod_meshes`)
    at one frame of rig ``outputs`` (either rotation mode: blend shapes, then skinning,
    normals recomputed from the posed faces; ``None``: the neutral meshes with their stored
    normals) and write them with :func:`export_obj` in ``units`` (``"m"`` or ``"cm"``, see
    :data:`UNITS`) and glTF's axes."""
    if units not in UNITS:
        raise ValueError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    rotation, metres = basis_transform(dna)
    options = dict(basis=(rotation, metres * UNITS[units]), header=f"{units}, +Y up, face towards +Z (as glTF)")
    indices = [mesh_index] if isinstance(mesh_index, (int, np.integer)) else list(mesh_index)
    renders = [RenderMesh.from_dna(dna, i) for i in indices]
    if outputs is None:
        return export_obj(path, renders, **options)
    joints = np.asarray(outputs.joints)
    if joints.ndim != 2 or np.ndim(outputs.blend_shapes) != 1:
        raise ValueError(f"expected the outputs of one frame (joints (J, 9 or 10)), got joints of shape {joints.shape}")
    skeleton = Skeleton.from_dna(dna)
    posed = [pose(DeformableMesh.from_dna(dna, i), skeleton, outputs) for i in indices]
    return export_obj(path, renders, [p for p, _ in posed], [n for _, n in posed], **options)
