"""The viewer's model: one DNA's rig, skeleton and meshes, evaluated for a set of GUI values.

A :class:`Board` is built once per served DNA. :meth:`Board.evaluate` runs the same steps a
caller would (``Rig.evaluate(gui=...)``, ``Skeleton.skin_matrices``, ``deform``) and returns
the deformed vertices of every mesh of the LOD concatenated, the joint world positions and a
summary of the outputs for the inspector panels.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from dnarig.mesh.deform import DeformableMesh, deform
from dnarig.dna.model import DNA
from dnarig.rig.rig import Outputs, Rig
from dnarig.mesh.meshes import lod_meshes
from dnarig.dna.regions import control_region

__all__ = ["Board", "Control", "Evaluation", "LodMeshes"]

#: how many joints the "top joints" panel lists
TOP_JOINTS = 12
_ATTRIBUTES = ("tx", "ty", "tz", "rx", "ry", "rz", "sx", "sy", "sz")


@dataclass(frozen=True)
class Control:
    """A GUI control and its slider range (``[min from, max to]`` over its GUI->raw rows)."""

    name: str
    minimum: float
    maximum: float
    region: str


@dataclass(frozen=True)
class LodMeshes:
    """The meshes of one LOD, concatenated: ``indices (T, 3)`` uint32 into the joined vertex
    list; ``meshes`` gives each mesh's name, first vertex, vertex count, first triangle and
    triangle count."""

    meshes: tuple
    indices: np.ndarray
    vertex_count: int


@dataclass(frozen=True)
class Evaluation:
    """One evaluated pose: rig outputs, joined ``positions``/``normals (V, 3)`` float32, the
    LOD's joint world positions ``(J_lod, 3)`` float32 and the inspector summary (with the
    server's time for it all in ``evaluate_ms``)."""

    outputs: Outputs
    positions: np.ndarray
    normals: np.ndarray
    joint_positions: np.ndarray
    summary: dict


def _number(x: float) -> Optional[float]:
    """A float for JSON: ``None`` for NaN or infinity (JSON has neither)."""
    return float(x) if np.isfinite(x) else None


def _nonzero(names: list, values: np.ndarray) -> list:
    """``[[name, value], ...]`` of the non-zero values, largest magnitude first (non-finite
    values first of all, as ``None``)."""
    idx = np.flatnonzero(values)
    mags = np.abs(values[idx])
    idx = idx[np.argsort(-np.where(np.isfinite(mags), mags, np.inf), kind="stable")]
    return [[names[i], _number(values[i])] for i in idx]


def _finite(values: np.ndarray) -> np.ndarray:
    """``values`` with non-finite entries replaced by 0 (what the mesh is deformed with)."""
    return values if np.isfinite(values).all() else np.where(np.isfinite(values), values, 0).astype(values.dtype)


class Board:
    """Everything the viewer serves for one DNA (immutable after construction, except the
    per-mesh cache, which is filled under a lock)."""

    def __init__(self, dna: DNA) -> None:
        self.dna = dna
        self.rig = Rig(dna)
        self.name = dna.descriptor.name if dna.descriptor is not None else ""
        lo, hi = self.rig.gui_ranges()
        self.controls: list[Control] = [Control(name, a, b, control_region(name))
                                        for name, a, b in zip(self.rig.gui_names, lo.tolist(), hi.tolist())]
        self.control_index = {c.name: i for i, c in enumerate(self.controls)}
        self.lod_count = max(self.rig.layout.lod_count, 1)
        joints = self.rig.layout.joints
        self.skeleton = self.rig.skeleton if joints > 0 and self.rig.load_joints else None
        self._meshes: dict[int, DeformableMesh] = {}
        self._lods: dict[int, LodMeshes] = {}
        self._lock = threading.Lock()
        self.psd_names = [f"psd {i}" for i in range(self.rig.layout.psd)]

    # ------------------------------------------------------------------ geometry

    def mesh_indices(self, lod: int) -> list[int]:
        """Indices of the meshes the DNA lists for ``lod`` (none without a geometry layer)."""
        geo = self.dna.geometry
        if geo is None or not geo.meshes:
            return []
        return [m for m in lod_meshes(self.dna, lod) if m < len(geo.meshes)]

    def mesh(self, index: int) -> DeformableMesh:
        """The deformable arrays of one mesh (built on first use)."""
        with self._lock:
            if index not in self._meshes:
                self._meshes[index] = DeformableMesh.from_dna(self.dna, index)
            return self._meshes[index]

    def lod_meshes(self, lod: int) -> LodMeshes:
        """The LOD's meshes joined into one vertex list and one triangle list."""
        with self._lock:
            cached = self._lods.get(lod)
        if cached is not None:
            return cached
        names = list(self.dna.definition.mesh_names)
        meshes, tris = [], []
        vertex, triangle = 0, 0
        for i in self.mesh_indices(lod):
            m = self.mesh(i)
            v, t = len(m.positions), len(m.triangles)
            meshes.append({"name": names[i] if i < len(names) else f"mesh {i}", "first_vertex": vertex,
                           "vertex_count": v, "first_triangle": triangle, "triangle_count": t})
            tris.append(np.asarray(m.triangles, np.int64) + vertex)
            vertex, triangle = vertex + v, triangle + t
        indices = np.concatenate(tris).astype(np.uint32) if tris else np.zeros((0, 3), np.uint32)
        result = LodMeshes(tuple(meshes), indices, vertex)
        with self._lock:
            self._lods[lod] = result
        return result

    def joint_parents(self, lod: int) -> list[int]:
        """For each joint of ``lod`` (in ``rig.joint_indices(lod)`` order), the position of its
        nearest ancestor in that list, or -1."""
        if self.skeleton is None:
            return []
        joints = self.rig.joint_indices(lod).tolist()
        where = {j: k for k, j in enumerate(joints)}
        out = []
        for j in joints:
            p = int(self.skeleton.parents[j])
            while p >= 0 and p not in where:
                p = int(self.skeleton.parents[p])
            out.append(where.get(p, -1))
        return out

    # ------------------------------------------------------------------ evaluation

    def evaluate(self, controls: dict, lod: int) -> Evaluation:
        """Evaluate GUI values ``{name: value}`` at ``lod`` and deform that LOD's meshes."""
        start = time.perf_counter()
        out = self.rig.evaluate(gui=controls, raw=self.rig.rest_raw, lod=lod)
        skin = None
        world = None
        if self.skeleton is not None and out.joints.shape[0] == self.skeleton.joint_count:
            local = self.skeleton.local_matrices(_finite(out.joints))
            world = self.skeleton.world_matrices(local)
            skin = world @ self.skeleton.inverse_bind_matrices()
        weights = _finite(out.blend_shapes) if out.blend_shapes.size else None
        positions, normals = [], []
        for i in self.mesh_indices(lod):
            p, n = deform(self.mesh(i), weights, skin)
            positions.append(p)
            normals.append(n)
        pos = np.concatenate(positions) if positions else np.zeros((0, 3), np.float32)
        nrm = np.concatenate(normals) if normals else np.zeros((0, 3), np.float32)
        if world is not None:
            joint_pos = world[self.rig.joint_indices(lod), :3, 3].astype(np.float32)
        else:
            joint_pos = np.zeros((0, 3), np.float32)
        summary = self.summary(out, lod, len(pos))
        summary["evaluate_ms"] = (time.perf_counter() - start) * 1e3
        return Evaluation(out, pos.astype(np.float32), nrm.astype(np.float32), joint_pos, summary)

    def summary(self, out: Outputs, lod: int, vertex_count: int) -> dict:
        """The inspector panels: non-zero raw controls, PSDs, blend shapes and animated maps
        (largest first) and the joints that moved most. A joint's score is
        ``|dt| + |dr| + |ds|`` of its local deltas (DNA units: cm, degrees, scale). Non-finite
        outputs are listed under ``warnings`` (the meshes are deformed with 0 in their place)."""
        d = out.joints
        joints = []
        warnings = []
        bad_joints = [f"{self.rig.joint_names[j]}.{_ATTRIBUTES[k]}" for j, k in np.argwhere(~np.isfinite(d)).tolist()]
        for label, names in (("joint", bad_joints),
                             ("blend shape", [self.rig.blend_shape_names[i]
                                              for i in np.flatnonzero(~np.isfinite(out.blend_shapes))]),
                             ("animated map", [self.rig.animated_map_names[i]
                                               for i in np.flatnonzero(~np.isfinite(out.animated_maps))])):
            if names:
                more = f" and {len(names) - 8} more" if len(names) > 8 else ""
                warnings.append(f"the rig gives non-finite {label} values ({', '.join(names[:8])}{more}); drawn as 0")
        if d.size:
            mags = np.stack([np.linalg.norm(d[:, 0:3], axis=1), np.linalg.norm(d[:, 3:6], axis=1),
                             np.linalg.norm(d[:, 6:9], axis=1)], axis=1).astype(np.float32)
            score = mags.sum(axis=1)
            moved = np.flatnonzero(score > 0)
            top = moved[np.argsort(-score[moved], kind="stable")][:TOP_JOINTS]
            joints = [{"name": self.rig.joint_names[j], "translation": float(mags[j, 0]),
                       "rotation": float(mags[j, 1]), "scale": float(mags[j, 2]),
                       "score": float(score[j])} for j in top]  # score > 0 leaves out NaN
        return {
            "lod": lod,
            "vertex_count": vertex_count,
            "raw": _nonzero(self.rig.raw_names, out.raw),
            "psd": _nonzero(self.psd_names, out.psd),
            "joints": joints,
            "blend_shapes": _nonzero(self.rig.blend_shape_names, out.blend_shapes),
            "animated_maps": _nonzero(self.rig.animated_map_names, out.animated_maps),
            "warnings": warnings,
        }

    def describe(self) -> dict:
        """The rig description the page starts from."""
        return {
            "name": self.name,
            "lod_count": self.lod_count,
            "controls": [{"name": c.name, "min": c.minimum, "max": c.maximum, "region": c.region}
                         for c in self.controls],
            "lods": [{"vertex_count": self.lod_meshes(l).vertex_count,
                      "triangle_count": int(len(self.lod_meshes(l).indices)),
                      "joint_count": int(len(self.rig.joint_indices(l))) if self.skeleton is not None else 0}
                     for l in range(self.lod_count)],
        }
