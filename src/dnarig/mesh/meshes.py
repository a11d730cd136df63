"""DNA meshes rebuilt as the flat arrays a renderer takes directly.

A DNA mesh is OBJ-like: each polygon corner points at a *vertex layout*, and a layout points
at separate position, UV and normal entries (``dna-format.md`` 5.4). GPUs want one index per
vertex instead, so :class:`RenderMesh` makes every layout one render vertex and gathers its
position, UV and normal. ``position_index`` remembers which DNA position each render vertex
came from, so anything stored per DNA position (deformed positions, blend shape deltas, skin
weights) reaches the render vertices by plain indexing: ``per_position[mesh.position_index]``.

Polygons are fan-triangulated; the winding follows the descriptor's face winding order so
that every triangle's ``(p1 - p0) x (p2 - p0)`` points along the stored normals (the "ccw"
meaning of ``dna-format.md`` 6.8), which is what glTF and OBJ expect of a front face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dnarig.mesh.deform import fan_triangles
from dnarig.errors import DNAFormatError
from dnarig.dna.model import DNA

__all__ = ["RenderMesh", "lod_meshes"]

#: FaceWindingOrder "cw" (``dna-format.md`` 6.8)
_CLOCKWISE = 1


def _gather(table: np.ndarray, index: np.ndarray, width: int, what: str, name: str) -> np.ndarray:
    """``table[index]`` as float32 ``(len(index), width)``; an index out of range is a format error."""
    table = np.asarray(table, np.float32).reshape(-1, width)
    index = np.asarray(index, np.int64)
    if index.size and (index.min() < 0 or index.max() >= len(table)):
        raise DNAFormatError(f"mesh {name!r}: a vertex layout refers to {what} {int(index.max())}, "
                             f"but the mesh has {len(table)}", field=f"layouts.{what}")
    return table[index]


@dataclass(frozen=True, eq=False)
class RenderMesh:
    """One DNA mesh as render arrays, one vertex per vertex layout (corner).

    ``positions (V, 3)``, ``uvs (V, 2)`` (as stored: OBJ convention, v up) and ``normals (V, 3)``
    are float32; ``triangles (T, 3)`` uint32 index render vertices, front faces along the
    stored normals; ``position_index (V,)`` uint32 is each render vertex's DNA position."""

    name: str
    positions: np.ndarray
    uvs: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    position_index: np.ndarray

    @classmethod
    def from_dna(cls, dna: DNA, mesh_index: int) -> "RenderMesh":
        """The render arrays of ``dna.geometry.meshes[mesh_index]``.

        Raises ``ValueError`` when the DNA has no geometry, ``IndexError`` for a mesh index out
        of range and :class:`~dnarig.errors.DNAFormatError` for inconsistent layouts or faces."""
        if dna.geometry is None:
            raise ValueError("the DNA has no geometry layer (read it with layers='all' or 'geometry')")
        meshes = dna.geometry.meshes
        if not 0 <= mesh_index < len(meshes):
            raise IndexError(f"mesh index {mesh_index} out of range: the DNA has {len(meshes)} meshes")
        mesh = meshes[mesh_index]
        names = dna.definition.mesh_names if dna.definition is not None else []
        name = names[mesh_index] if mesh_index < len(names) else f"mesh_{mesh_index}"

        layout_positions = np.asarray(mesh.layout_positions, np.int64)
        count = len(layout_positions)
        if len(mesh.layout_texture_coordinates) != count or len(mesh.layout_normals) != count:
            raise DNAFormatError(f"mesh {name!r}: the vertex layouts have {count} positions, "
                                 f"{len(mesh.layout_texture_coordinates)} texture coordinates and "
                                 f"{len(mesh.layout_normals)} normals", field="layouts")
        corners = np.asarray(mesh.faces.values, np.int64)
        if corners.size and corners.max() >= count:
            raise DNAFormatError(f"mesh {name!r}: a face refers to vertex layout {int(corners.max())}, "
                                 f"but the mesh has {count}", field="faces")
        triangles = fan_triangles(mesh.faces.offsets, corners)
        if dna.descriptor is not None and dna.descriptor.face_winding_order == _CLOCKWISE:
            triangles = triangles[:, [0, 2, 1]]
        return cls(name=name,
                   positions=_gather(mesh.positions, layout_positions, 3, "positions", name),
                   uvs=_gather(mesh.texture_coordinates, mesh.layout_texture_coordinates, 2,
                               "textureCoordinates", name),
                   normals=_gather(mesh.normals, mesh.layout_normals, 3, "normals", name),
                   triangles=triangles.astype(np.uint32),
                   position_index=layout_positions.astype(np.uint32))

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def triangle_count(self) -> int:
        return len(self.triangles)

    def expand(self, per_position: np.ndarray) -> np.ndarray:
        """Per-DNA-position data ``(..., P, k)`` -> per render vertex ``(..., V, k)``."""
        return np.asarray(per_position)[..., self.position_index, :]


def lod_meshes(dna: DNA, lod: int) -> list[int]:
    """Indices of the meshes LOD ``lod`` uses, from the definition's LOD mesh mapping.

    Raises ``ValueError`` without a definition or for a LOD outside ``0 .. lod_count - 1``."""
    if dna.definition is None:
        raise ValueError("the DNA has no definition layer: its LOD mesh mapping is unknown")
    mapping = dna.definition.lod_mesh_mapping
    lod_count = len(mapping.lods)
    if not 0 <= lod < lod_count:
        raise ValueError(f"LOD {lod} out of range: the DNA maps meshes for {lod_count} LODs")
    return [int(i) for i in mapping.for_lod(lod)]
