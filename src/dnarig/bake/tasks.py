"""What runs on a Dask worker: each rig compiled once per worker process and cached by the DNA's
SHA-256 (the DNA bytes arrive once, scattered to every worker), the layout of a DNA's outputs,
and the bake of one chunk of frames into the store."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from dnarig.anim.bake import OUTPUTS
from dnarig.anim.clip import Clip, evaluate_clip
from dnarig.bake.store import ArraySpec, write_chunk

__all__ = ["Chunk", "compiled", "describe", "bake_chunk", "EVALUATION_LAYERS", "VERTICES"]

#: what evaluation needs (vertices need the geometry too)
EVALUATION_LAYERS = ["behavior", "ml", "rbf", "twist_swing", "joint_behavior_metadata"]
VERTICES = "vertices"

_CACHE: dict[tuple[str, bool], tuple[Any, Any, dict]] = {}
_LOCK = threading.Lock()


def compiled(sha: str, dna_bytes: bytes, geometry: bool) -> tuple[Any, Any, dict]:
    """``(rig, dna, meshes)`` of the DNA ``dna_bytes`` (SHA-256 ``sha``), compiled on the first
    call in this process and cached; ``meshes`` (index -> DeformableMesh) fills on demand."""
    key = (sha, geometry)
    with _LOCK:
        if key not in _CACHE:
            from dnarig.dna.io import read
            from dnarig.rig.rig import Rig
            dna = read(dna_bytes, layers="all" if geometry else EVALUATION_LAYERS)
            _CACHE[key] = (Rig(dna), dna, {})
        return _CACHE[key]


def _mesh(dna: Any, meshes: dict, index: int) -> Any:
    with _LOCK:
        if index not in meshes:
            from dnarig.mesh.deform import DeformableMesh
            meshes[index] = DeformableMesh.from_dna(dna, index)
        return meshes[index]


def _lod_meshes(dna: Any, lod: int) -> list[int]:
    return [int(m) for m in dna.definition.lod_mesh_mapping.for_lod(lod)]


def describe(sha: str, dna_bytes: bytes, lod: int, outputs: tuple[str, ...]) -> list[ArraySpec]:
    """The arrays a bake of this DNA at ``lod`` holds, in ``outputs`` order (vertices: one array
    per mesh of the LOD, ``vertices/<mesh>``)."""
    rig, dna, _ = compiled(sha, dna_bytes, VERTICES in outputs)
    specs = []
    for name in outputs:
        if name == VERTICES:
            for m in _lod_meshes(dna, lod):
                mesh = dna.geometry.meshes[m]
                count = len(np.asarray(mesh.positions).reshape(-1, 3))
                label = dna.definition.mesh_names[m]
                specs.append(ArraySpec(f"{VERTICES}/{label}", (count, 3), (label,)))
        else:
            names = tuple(str(n) for n in getattr(rig, OUTPUTS[name]))
            tail = (len(rig.joint_names), 9) if name == "joints" else (len(names),)
            specs.append(ArraySpec(name, tail, names))
    return specs


@dataclass(frozen=True)
class Chunk:
    """One task: frames ``start:start+len(values)`` of a clip (``values (n, C)`` float32 for
    ``names``) baked onto a DNA at ``lod`` into group ``path`` of the store at ``url``."""

    url: str
    path: str
    chunk: int
    start: int
    fps: float
    kind: str
    names: tuple[str, ...]
    values: np.ndarray
    lod: int
    outputs: tuple[str, ...]
    sha: str


def bake_chunk(task: Chunk, dna_bytes: bytes) -> dict:
    """Evaluate and write one chunk; returns ``{"frames", "bytes"}``. The arrays equal
    :func:`dnarig.anim.bake.bake_clip` (and ``rig.deform`` for vertices) of the same frames."""
    geometry = VERTICES in task.outputs
    rig, dna, meshes = compiled(task.sha, dna_bytes, geometry)
    evaluated = evaluate_clip(rig, Clip(task.fps, task.names, task.values, task.kind), lod=task.lod)
    arrays: dict[str, np.ndarray] = {}
    for name in task.outputs:
        if name == VERTICES:
            for m in _lod_meshes(dna, task.lod):
                positions, _ = rig.deform(evaluated, _mesh(dna, meshes, m), normals=False)
                arrays[f"{VERTICES}/{dna.definition.mesh_names[m]}"] = np.ascontiguousarray(positions, np.float32)
        else:
            arrays[name] = np.ascontiguousarray(getattr(evaluated, name), np.float32)
    nbytes = write_chunk(task.url, task.path, task.chunk, task.start, arrays)
    return {"frames": len(task.values), "bytes": nbytes}
