"""Wavefront OBJ export of one mesh frame (neutral or posed).

Positions are written once per DNA position the mesh uses (``v``, welded as in the DNA);
texture coordinates (``vt``, OBJ's bottom-left origin, as stored) and normals (``vn``) once
per render vertex; faces are the :class:`~dnarig.meshes.RenderMesh` triangles as
``f v/vt/vn``. Coordinates stay in the DNA's units and axes.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from ..deform import DeformableMesh
from ..io import atomic_write
from ..meshes import RenderMesh
from ..model import DNA
from ..skeleton import Skeleton

__all__ = ["export_obj", "export_posed_obj"]

PathLike = Union[str, os.PathLike]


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


def export_obj(path: PathLike, mesh: RenderMesh, positions: Optional[np.ndarray] = None,
               normals: Optional[np.ndarray] = None) -> Path:
    """Write ``mesh`` as OBJ at ``path``, atomically, and return the path.

    ``positions`` and ``normals`` are per DNA position ``(P, 3)``, as
    :func:`dnarig.deform.deform` returns them; ``None`` keeps the mesh's neutral positions and
    its stored normals."""
    positions = _per_position(positions, mesh, "positions")
    normals = _per_position(normals, mesh, "normals")
    used, first, welded = np.unique(mesh.position_index, return_index=True, return_inverse=True)
    v = positions[used] if positions is not None else mesh.positions[first]
    vn = mesh.normals if normals is None else normals[mesh.position_index]
    tri = mesh.triangles.astype(np.int64)
    corners = np.stack([welded.reshape(-1)[tri], tri, tri], axis=-1).reshape(len(tri), 9) + 1

    out = io.StringIO()
    out.write(f"# dnarig OBJ export, DNA units and axes\no {mesh.name}\n")
    np.savetxt(out, v, fmt="v %.9g %.9g %.9g")
    np.savetxt(out, mesh.uvs, fmt="vt %.9g %.9g")
    np.savetxt(out, vn, fmt="vn %.9g %.9g %.9g")
    np.savetxt(out, corners, fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
    path = Path(path)
    atomic_write(path, out.getvalue().encode("utf-8"))
    return path


def export_posed_obj(path: PathLike, dna: DNA, mesh_index: int, outputs: Any = None) -> Path:
    """Pose ``dna.geometry.meshes[mesh_index]`` at one frame of rig ``outputs`` (blend shapes,
    then skinning by the Euler joint deltas, normals recomputed from the posed faces; ``None``:
    the neutral mesh with its stored normals) and write it with :func:`export_obj`."""
    render = RenderMesh.from_dna(dna, mesh_index)
    if outputs is None:
        return export_obj(path, render)
    joints = np.asarray(outputs.joints)
    if joints.ndim != 2 or np.ndim(outputs.blend_shapes) != 1:
        raise ValueError(f"expected the outputs of one frame (joints (J, 9)), got joints of shape {joints.shape}")
    if joints.shape[0] and joints.shape[1] != 9:
        raise ValueError("expected Euler-angle joint deltas (J, 9): evaluate with rotation='euler'")
    skin = Skeleton.from_dna(dna).skin_matrices(joints) if joints.shape[0] else None
    blend = outputs.blend_shapes if np.size(outputs.blend_shapes) else None
    positions, normals = DeformableMesh.from_dna(dna, mesh_index).deform(blend, skin)
    return export_obj(path, render, positions, normals)
