"""What runs on a Dask worker: each rig compiled once per worker process and cached by the DNA's
SHA-256 (the DNA bytes arrive once, scattered to every worker), the layout of a DNA's outputs,
takes read and mapped onto a DNA (their frames stay on the workers), and the bake of one chunk of
frames into the store."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

from dnarig.anim.bake import OUTPUTS
from dnarig.anim.clip import Clip, evaluate_batches
from dnarig.bake.store import ArraySpec, ChunkBuffer, write_chunk

__all__ = ["Chunk", "ClipInfo", "compiled", "describe", "prepare_clip", "clip_info", "bake_chunk",
           "EVALUATION_LAYERS", "VERTICES"]

#: what evaluation needs (vertices need the geometry too)
EVALUATION_LAYERS = ["behavior", "ml", "rbf", "twist_swing", "joint_behavior_metadata"]
VERTICES = "vertices"

_CACHE: dict[tuple[str, bool], tuple[Any, Any, dict]] = {}
_LOCK = threading.Lock()
_HELD = threading.local()                                    # each thread's last chunk buffers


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


def prepare_clip(source: Any, sha: str, dna_bytes: bytes) -> tuple[Clip, list[str]]:
    """The clip of a take (a :func:`dnarig.bake.inputs.load_take` result) for the DNA ``sha``,
    and the control names it ignores (:func:`dnarig.bake.inputs.clip_for`)."""
    from dnarig.bake.inputs import clip_for
    _, dna, _ = compiled(sha, dna_bytes, False)
    return clip_for(source, dna)


@dataclass(frozen=True)
class ClipInfo:
    """What the client needs of a prepared clip to plan its chunks: frames, fps, kind and the
    ignored control names."""

    frames: int
    fps: float
    kind: str
    ignored: list


def clip_info(prepared: tuple[Clip, list[str]]) -> ClipInfo:
    clip, ignored = prepared
    return ClipInfo(clip.frame_count, clip.fps, clip.kind, ignored)


@dataclass(frozen=True)
class Chunk:
    """One task: frames ``start:start+frames`` of a clip baked onto the DNA ``sha`` at ``lod``
    into chunk ``chunk`` (of ``chunk_frames`` frames; the last may hold fewer) of group ``path``
    of the store at ``url``."""

    url: str
    path: str
    chunk: int
    start: int
    frames: int
    lod: int
    outputs: tuple[str, ...]
    sha: str
    chunk_frames: int


def bake_chunk(task: Chunk, prepared: tuple[Clip, list[str]], dna_bytes: bytes) -> dict:
    """Evaluate and write one chunk of the clip of ``prepared`` (a :func:`prepare_clip` result);
    returns ``{"frames", "bytes"}``. The arrays equal :func:`dnarig.anim.bake.bake_clip` (and
    ``rig.deform`` for vertices) of the same frames. Each batch of frames goes straight into the
    chunk's buffers, in their stored layout (:class:`dnarig.bake.store.ChunkBuffer`)."""
    geometry = VERTICES in task.outputs
    rig, dna, meshes = compiled(task.sha, dna_bytes, geometry)
    clip = prepared[0]
    part = Clip(clip.fps, clip.names, clip.values[task.start:task.start + task.frames], clip.kind)
    buffers = _buffers(task)
    for start, evaluated in evaluate_batches(rig, part, lod=task.lod):
        for name, values in _arrays(rig, dna, meshes, evaluated, task):
            if name not in buffers:
                buffers[name] = ChunkBuffer(values.shape[1:], task.chunk_frames)
            buffers[name].put(start, values)
    nbytes = write_chunk(task.url, task.path, task.chunk, task.start, buffers)
    return {"frames": task.frames, "bytes": nbytes}


def _buffers(task: Chunk) -> dict[str, ChunkBuffer]:
    """This thread's chunk buffers for ``task``, cleared: those of its last task when it baked the
    same DNA, LOD, outputs and chunk size (their memory is reused: a fresh 1,024-frame joints
    buffer of the MetaHuman-scale head is 32 MB of new pages per chunk), else new ones."""
    key = (task.sha, task.lod, task.outputs, task.chunk_frames)
    held = getattr(_HELD, "buffers", None)
    if held is None or held[0] != key:
        held = _HELD.buffers = (key, {})
    for buffer in held[1].values():
        buffer.clear()
    return held[1]


def _arrays(rig: Any, dna: Any, meshes: dict, evaluated: Any, task: Chunk) -> Iterator[tuple[str, np.ndarray]]:
    """``(array name, (n, ...) values)`` of a batch of evaluated frames, in ``task.outputs`` order."""
    for name in task.outputs:
        if name == VERTICES:
            for m in _lod_meshes(dna, task.lod):
                positions, _ = rig.deform(evaluated, _mesh(dna, meshes, m), normals=False)
                yield f"{VERTICES}/{dna.definition.mesh_names[m]}", positions
        else:
            yield name, getattr(evaluated, name)
