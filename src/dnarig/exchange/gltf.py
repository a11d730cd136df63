"""glTF 2.0 binary (.glb) export of a DNA's meshes, skeleton, blend shapes and animation.

What the file holds
-------------------
* **Meshes** of one LOD (:func:`dnarig.mesh.meshes.lod_meshes`; any without faces left out), each a
  :class:`~dnarig.mesh.meshes.RenderMesh` primitive: ``POSITION``, ``NORMAL`` (unit length),
  ``TEXCOORD_0`` (``v`` flipped to glTF's top-left origin), ``indices`` and the DNA skin weights
  as ``JOINTS_n``/``WEIGHTS_n`` sets of four influences, heaviest first, duplicates merged, each
  vertex's weights normalised to sum 1. A vertex without influences is bound to the skeleton
  root at weight 1 (the same rule :mod:`dnarig.dna.lods` applies when LOD filtering leaves a vertex
  with nothing).
* **Skeleton**: the joints the LOD uses, the joints its meshes are skinned to and all their
  ancestors (every DNA joint with ``all_joints=True``), in DNA order, one node each (glTF node
  ``k`` = the ``k``-th kept joint), with its neutral translation, rotation (quaternion of the
  DNA Euler angles, sequence and signs honoured) and scale 1; one skin over those joints with
  inverse bind matrices ``inv(neutral world)`` from :class:`dnarig.rig.skeleton.Skeleton`.
* **Blend shapes**: each blend shape channel with DNA targets on a mesh becomes a morph target
  of ``POSITION`` deltas per render vertex, named after the channel in
  ``mesh.extras.targetNames``. Targets are sparse accessors (zero base, only the render vertices
  the target moves; one zero delta at vertex 0 for a target that moves nothing, since glTF needs
  at least one), all of a mesh's targets sharing one indices and one values buffer view: a
  MetaHuman head's hundreds of targets each move a small part of its vertices.
* **Animation** (with a clip): the clip evaluated on the rig at the export LOD, baked per frame
  at the clip's fps with LINEAR interpolation: the local translation/rotation/scale of every
  joint the LOD uses or the clip moves (``t = neutral + dt``, rotation from the neutral plus
  delta Euler angles, ``s = 1 + ds``, as :meth:`Skeleton.local_matrices` composes them) and
  each mesh's morph target weights (the channels' values). The clip's frame rate is in the
  animation's and the scene's ``extras`` as ``fps``.
* **Names** over 63 UTF-8 bytes (Blender's limit for bones, objects and shape keys) get a
  unique shortened form (:func:`dnarig.exchange.names.short_names`) and a
  :class:`~dnarig.errors.DNAWarning`; the full name stays in the node's or mesh's ``extras``
  (``dnaName``; ``dnaTargetNames`` beside ``targetNames``).

Units and axes
--------------
Vertex and joint data stay in the DNA's own units and axes; one root node, ``DNA_to_glTF``,
parents the skeleton and carries the change of basis: the rotation from the descriptor's
coordinate system to glTF's (x right, y up, z front in DNA direction words, i.e. +Y up and the
face looking down +Z) and the scale from the translation unit to metres (cm: 0.01). A mirroring
basis is expressed as a proper rotation with scale ``-unit``. Skinned mesh nodes sit at the
scene root with identity transforms (glTF ignores a skinned node's own transform); their
vertices reach glTF space through the joints, which all live under the root node, so the
inverse bind matrices remain those of the DNA skeleton.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
from pygltflib import (ANIM_LINEAR, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOAT, GLTF2, MAT4, SCALAR, TRIANGLES,
                       UNSIGNED_INT, UNSIGNED_SHORT, VEC2, VEC3, VEC4, Accessor, AccessorSparseIndices,
                       AccessorSparseValues, Animation, AnimationChannel, AnimationChannelTarget, AnimationSampler,
                       Asset, Attributes, Buffer, BufferView, Node, Primitive, Scene, Skin, Sparse)
from pygltflib import Mesh as GLMesh

from dnarig.anim.clip import Clip, evaluate_clip
from dnarig.anim.head import HeadMotion, apply_head_motion
from dnarig.errors import ClipError, DNAWarning
from dnarig.exchange.names import BLENDER_NAME_BYTES, short_names
from dnarig.dna.coordsys import change_of_basis
from dnarig.mesh.deform import vertex_normals
from dnarig.dna.io import atomic_write
from dnarig.mesh.meshes import RenderMesh, lod_meshes
from dnarig.dna.model import DNA, Mesh
from dnarig.rig.skeleton import Skeleton

__all__ = ["export_glb", "matrix_to_quaternion", "basis_transform", "kept_joints"]

PathLike = Union[str, os.PathLike]

_COMPONENT_TYPES = {np.dtype(np.float32): FLOAT, np.dtype(np.uint16): UNSIGNED_SHORT, np.dtype(np.uint32): UNSIGNED_INT}
_ACCESSOR_TYPES = {1: SCALAR, 2: VEC2, 3: VEC3, 4: VEC4, 16: MAT4}
#: glTF's axes in DNA direction words (``dna-format.md`` 6.5)
_GLTF_AXES = ("right", "up", "front")
#: metres per DNA translation unit (``dna-format.md`` 6.3: 0 cm, 1 m)
_METRES_PER_UNIT = {0: 0.01, 1: 1.0}
_INFLUENCES_PER_SET = 4


# ---------------------------------------------------------------------------------- maths

def matrix_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Column-vector rotation matrices ``(..., 3, 3)`` -> unit quaternions ``(..., 4)`` in glTF
    order ``x y z w`` with ``w >= 0`` (float64). Shepperd's method: each matrix uses whichever
    of the four component formulas has the largest, best-conditioned divisor."""
    m = np.asarray(rotation, np.float64)
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    # 4 * (x^2, y^2, z^2, w^2)
    squares = np.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22, 1 + m00 + m11 + m22])
    # candidate quaternions scaled by 4 * (x, y, z, w) respectively: row k is 4 q * q[k]
    candidates = np.stack([
        np.stack([squares[0], m01 + m10, m02 + m20, m21 - m12], -1),
        np.stack([m01 + m10, squares[1], m12 + m21, m02 - m20], -1),
        np.stack([m02 + m20, m12 + m21, squares[2], m10 - m01], -1),
        np.stack([m21 - m12, m02 - m20, m10 - m01, squares[3]], -1),
    ])
    best = np.argmax(squares, axis=0)
    q = candidates[(best,) + tuple(np.indices(best.shape))]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def _continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions ``(F, ..., 4)`` with signs flipped so consecutive frames lie in the same
    hemisphere (LINEAR glTF rotation is a slerp between neighbours: this keeps it short)."""
    if len(q) < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([np.ones_like(dots[:1]), np.where(dots < 0, -1.0, 1.0)])
    return q * np.cumprod(flips, axis=0)[..., None]


def basis_transform(dna: DNA) -> tuple[np.ndarray, float]:
    """The change of basis DNA -> glTF: a proper rotation ``(3, 3)`` (column vectors) and a
    uniform scale (metres per DNA unit, negated when the DNA's axes are mirrored relative to
    glTF's), so ``rotation * scale`` maps a DNA point to glTF metres."""
    desc = dna.descriptor
    if desc is None:
        raise ValueError("the DNA has no descriptor: its units and axes are unknown")
    unit = _METRES_PER_UNIT.get(int(desc.translation_unit))
    if unit is None:
        raise ValueError(f"unknown translation unit {desc.translation_unit} (expected 0 cm or 1 m)")
    basis = change_of_basis(desc.coordinate_system, _GLTF_AXES).astype(np.float64).T
    det = np.linalg.det(basis)
    if not np.isclose(abs(det), 1.0):
        raise ValueError(f"the coordinate system {tuple(desc.coordinate_system)} is not a set of three "
                         f"distinct axes")
    return (basis, unit) if det > 0 else (-basis, -unit)


# ---------------------------------------------------------------------------------- vertex data

def _unit_normals(render: RenderMesh) -> np.ndarray:
    """The stored normals normalised; a zero or non-finite one is replaced by the geometric
    normal of its faces (and ``+Y`` where even that is undefined), as glTF needs unit normals."""
    n = render.normals.astype(np.float64)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    bad = ~(np.isfinite(length[:, 0]) & (length[:, 0] > 0))
    if bad.any():
        geometric = vertex_normals(render.positions, render.triangles.astype(np.int64)).astype(np.float64)
        geometric[np.linalg.norm(geometric, axis=1) == 0] = (0.0, 1.0, 0.0)
        n[bad] = geometric[bad]
        length = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / length).astype(np.float32)


def _skin_sets(mesh: Mesh, render: RenderMesh, root_joint: int,
               joint_map: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The mesh's skin weights per render vertex as ``[(joints (V, 4) uint16, weights (V, 4)
    float32), ...]`` with DNA joint ``j`` as skin joint ``joint_map[j]``: zero weights dropped,
    repeated joints merged, heaviest first, padded with joint 0 at weight 0, each vertex
    normalised to sum 1 (float32 rounding put on the heaviest)."""
    positions = len(mesh.positions)
    sw = mesh.skin_weights
    counts = np.diff(np.asarray(sw.weights.offsets, np.int64))
    vertex = np.repeat(np.arange(len(counts)), counts)
    weight = np.asarray(sw.weights.values, np.float64)[:len(vertex)]
    joint = joint_map[np.asarray(sw.joint_indices.values, np.int64)[:len(vertex)]]
    keep = (vertex < positions) & (weight != 0)
    vertex, weight, joint = vertex[keep], weight[keep], joint[keep]
    # a vertex with nothing follows the root joint
    bare = np.setdiff1d(np.arange(positions), vertex)
    vertex = np.concatenate([vertex, bare])
    joint = np.concatenate([joint, np.full(len(bare), joint_map[root_joint], np.int64)])
    weight = np.concatenate([weight, np.ones(len(bare))])
    # merge repeats of a joint within a vertex
    span = int(joint.max(initial=0)) + 1
    keys, inverse = np.unique(vertex * span + joint, return_inverse=True)
    weight = np.bincount(inverse, weights=weight, minlength=len(keys))
    vertex, joint = keys // span, keys % span
    order = np.lexsort((-weight, vertex))
    vertex, joint, weight = vertex[order], joint[order], weight[order]
    per_vertex = np.bincount(vertex, minlength=positions)
    rank = np.arange(len(vertex)) - (np.cumsum(per_vertex) - per_vertex)[vertex]
    width = _INFLUENCES_PER_SET * -(-int(per_vertex.max()) // _INFLUENCES_PER_SET)
    joints = np.zeros((positions, width), np.uint16)
    weights = np.zeros((positions, width), np.float64)
    joints[vertex, rank] = joint
    weights[vertex, rank] = weight
    weights32 = (weights / weights.sum(axis=1, keepdims=True)).astype(np.float32)
    weights32[:, 0] += (1.0 - weights32.astype(np.float64).sum(axis=1)).astype(np.float32)
    joints, weights32 = joints[render.position_index], weights32[render.position_index]
    return [(joints[:, k:k + _INFLUENCES_PER_SET], weights32[:, k:k + _INFLUENCES_PER_SET])
            for k in range(0, width, _INFLUENCES_PER_SET)]


def _morph_targets(mesh: Mesh, render: RenderMesh) -> tuple[list[int], np.ndarray, np.ndarray, np.ndarray]:
    """The channels the mesh has blend shape targets for (in order of first appearance) and
    their ``POSITION`` deltas per render vertex in sparse form ``(offsets, vertices, deltas)``:
    target ``k`` moves render vertices ``vertices[offsets[k]:offsets[k + 1]]`` (uint32, strictly
    increasing) by ``deltas[offsets[k]:offsets[k + 1]]`` (float32 ``(N, 3)``, none zero). Targets
    of one channel and repeated positions are summed; a target moving nothing keeps one zero
    delta at vertex 0, as a glTF sparse accessor holds at least one element."""
    targets = mesh.blend_shape_targets
    target_channel = np.array([int(t.blend_shape_channel_index) for t in targets], np.int64)
    unique, first, slot_of_unique = np.unique(target_channel, return_index=True, return_inverse=True)
    appearance = np.argsort(first)
    rank = np.empty_like(appearance)
    rank[appearance] = np.arange(len(appearance))
    slots = len(unique)
    sizes = np.array([len(t.vertex_indices) for t in targets], np.int64)
    slot = np.repeat(rank[slot_of_unique], sizes)
    position = np.concatenate([np.asarray(t.vertex_indices, np.int64) for t in targets])
    delta = np.concatenate([np.asarray(t.deltas, np.float32).reshape(-1, 3) for t in targets])
    # every (target, position) entry goes to each render vertex of that position
    index = render.position_index.astype(np.int64)
    by_position = np.argsort(index, kind="stable")
    per_position = np.bincount(index, minlength=len(mesh.positions))
    first_vertex = np.cumsum(per_position) - per_position
    copies = per_position[position]
    entry = np.repeat(np.arange(len(position)), copies)
    within = np.arange(len(entry)) - np.repeat(np.cumsum(copies) - copies, copies)
    vertex = by_position[first_vertex[position][entry] + within]
    # one candidate zero row per target at vertex 0; unique keys sort by target, then vertex
    vertices = render.vertex_count
    keys, inverse = np.unique(np.concatenate([slot[entry] * vertices + vertex, np.arange(slots) * vertices]),
                              return_inverse=True)
    rows = np.concatenate([delta[entry], np.zeros((slots, 3), np.float32)])
    summed = np.stack([np.bincount(inverse, weights=rows[:, k], minlength=len(keys))
                       for k in range(3)], axis=1).astype(np.float32)
    slot, vertex = np.divmod(keys, vertices)
    nonzero = np.any(summed != 0, axis=1)
    keep = nonzero | ((vertex == 0) & (np.bincount(slot[nonzero], minlength=slots) == 0)[slot])
    offsets = np.concatenate([[0], np.cumsum(np.bincount(slot[keep], minlength=slots))])
    return unique[appearance].tolist(), offsets, vertex[keep].astype(np.uint32), summed[keep]


# ---------------------------------------------------------------------------------- GLB assembly

def _finite(values: np.ndarray, what: str) -> np.ndarray:
    """``values``, checked before they reach the document: glTF's JSON has no NaN or infinity,
    and pygltflib would refuse them only while serialising, without saying where they came from."""
    if not np.isfinite(values).all():
        raise ValueError(f"{what} are not all finite: glTF cannot hold NaN or infinite numbers")
    return values


class _Binary:
    """The GLB binary chunk under construction: buffer views and accessors are appended to the
    pygltflib document as arrays arrive; :meth:`blob` copies the arrays once, 4-byte aligned."""

    def __init__(self, gltf: GLTF2) -> None:
        self.views: list[BufferView] = gltf.bufferViews
        self.accessors: list[Accessor] = gltf.accessors
        self.arrays: list[np.ndarray] = []
        self.size = 0

    def view(self, array: np.ndarray, target: Optional[int] = None) -> int:
        """Append ``array``'s bytes as a buffer view; its index."""
        array = np.ascontiguousarray(array)
        self.views.append(BufferView(buffer=0, byteOffset=self.size, byteLength=array.nbytes, target=target))
        self.arrays.append(array)
        self.size += array.nbytes + (-array.nbytes % 4)
        return len(self.views) - 1

    def accessor(self, dtype: np.dtype, count: int, width: int, *, view: Optional[int] = None,
                 sparse: Optional[Sparse] = None, low: Optional[list[float]] = None,
                 high: Optional[list[float]] = None) -> int:
        """Append an accessor of ``count`` elements of ``width`` components (no byte offset of its
        own, not normalised: pygltflib drops the ``None`` fields); its index."""
        self.accessors.append(Accessor(bufferView=view, byteOffset=None,
                                       componentType=_COMPONENT_TYPES[np.dtype(dtype)], normalized=None,
                                       count=count, type=_ACCESSOR_TYPES[width], sparse=sparse, min=low, max=high))
        return len(self.accessors) - 1

    def add(self, array: np.ndarray, *, target: Optional[int] = None, bounds: Optional[str] = None,
            width: Optional[int] = None) -> int:
        """Append ``array`` (first axis = elements; ``width`` components each, default the
        product of the other axes) as a buffer view with one accessor, with ``min``/``max`` when
        ``bounds`` names the data (for the error should it not be finite); the accessor's index."""
        count = array.shape[0]
        width = width or int(np.prod(array.shape[1:], dtype=np.int64))
        low = high = None
        if bounds is not None:
            flat = _finite(array.reshape(count, width), bounds)
            low, high = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        return self.accessor(array.dtype, count, width, view=self.view(array, target), low=low, high=high)

    def sparse(self, count: int, offsets: np.ndarray, indices: np.ndarray, values: np.ndarray, what: str) -> list[int]:
        """Append ``len(offsets) - 1`` float accessors of ``count`` rows, each zero but for rows
        ``indices[offsets[k]:offsets[k + 1]]`` (strictly increasing, at least one) set to the same
        rows of ``values (N, width)`` (``what``, for the error should they not be finite): glTF
        sparse accessors without a base view, sharing one indices and one values buffer view.
        ``min``/``max`` cover the implicit zeros too. Returns the accessors' indices."""
        values = _finite(np.asarray(values, np.float32), what)
        index_type = np.dtype(np.uint16 if count <= 1 << 16 else np.uint32)
        index_view = self.view(indices.astype(index_type))
        value_view = self.view(values)
        starts, sizes = offsets[:-1], np.diff(offsets)
        partial = (sizes < count)[:, None]  # some rows left at the base's zero
        low = np.minimum.reduceat(values, starts, axis=0)
        high = np.maximum.reduceat(values, starts, axis=0)
        low, high = np.where(partial, np.minimum(low, 0), low), np.where(partial, np.maximum(high, 0), high)
        index_size, row_size = index_type.itemsize, values.itemsize * values.shape[1]
        return [self.accessor(values.dtype, count, values.shape[1], low=lo, high=hi, sparse=Sparse(
                    count=size,
                    indices=AccessorSparseIndices(bufferView=index_view, byteOffset=start * index_size,
                                                  componentType=_COMPONENT_TYPES[index_type]),
                    values=AccessorSparseValues(bufferView=value_view, byteOffset=start * row_size)))
                for start, size, lo, hi in zip(starts.tolist(), sizes.tolist(), low.tolist(), high.tolist())]

    def blob(self) -> bytearray:
        """Every view's bytes at its offset in one zero-padded buffer of ``size`` bytes."""
        out = bytearray(self.size)
        chunk = np.frombuffer(out, np.uint8)
        for view, array in zip(self.views, self.arrays):
            chunk[view.byteOffset:view.byteOffset + view.byteLength] = array.reshape(-1).view(np.uint8)
        return out


def _floats(values: np.ndarray) -> list[float]:
    """A small vector as the plain floats a glTF node takes."""
    return [float(v) for v in values]


def kept_joints(dna: DNA, skeleton: Skeleton, lod: int, mesh_indices: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The joints a glTF of ``lod`` keeps, ascending (those the LOD uses, those twist/swing
    set-ups drive at every LOD, the skeleton's root and every ancestor of them), and for every DNA joint the kept joint its skin influences go
    to: itself, or its nearest kept ancestor. A joint the LOD does not use has zero deltas at
    that LOD, so its skin matrix equals that ancestor's and the mesh deforms the same. A root
    that only such joints hang from is kept too (it may sit anywhere)."""
    parents = skeleton.parents
    need = np.zeros(skeleton.joint_count, bool)
    need[np.asarray(dna.definition.lod_joint_mapping.for_lod(lod), np.int64)] = True
    need[int(skeleton.levels[0][0])] = True
    if dna.twist_swing is not None:
        for setup in list(dna.twist_swing.twists) + list(dna.twist_swing.swings):
            need[np.asarray(setup.output_joint_indices, np.int64)] = True
    for level in reversed(skeleton.levels[1:]):  # children before parents: one pass reaches the roots
        need[parents[level[need[level]]]] = True
    skinned = np.zeros(skeleton.joint_count, bool)
    for index in mesh_indices:
        sw = dna.geometry.meshes[index].skin_weights
        joints = np.asarray(sw.joint_indices.values, np.int64)
        skinned[joints[np.asarray(sw.weights.values)[:len(joints)] != 0]] = True
    target = np.arange(skeleton.joint_count)
    for depth, level in enumerate(skeleton.levels):
        if depth == 0:
            need[level[~need[level] & skinned[level]]] = True  # a root is its own nearest ancestor
            continue
        moved = level[~need[level]]
        target[moved] = target[parents[moved]]
    below = np.zeros(skeleton.joint_count, bool)  # unkept roots that skinned joints map to
    below[target[skinned]] = True
    need |= below
    return np.flatnonzero(need), target


def _named(names: list[str], what: str) -> tuple[list[str], list[dict]]:
    """``names`` made safe for Blender (:func:`short_names`) and each one's ``extras`` (the
    full name where it was shortened); warns once when any was."""
    short = short_names(names)
    cut = [n for n, s in zip(names, short) if n != s]
    if cut:
        warnings.warn(DNAWarning(f"{len(cut)} {what} name(s) longer than {BLENDER_NAME_BYTES} bytes shortened for "
                                 f"Blender (full names in extras), e.g. {cut[0]!r}"), stacklevel=3)
    return short, [{"dnaName": n} if n != s else {} for n, s in zip(names, short)]


def _add_skeleton(gltf: GLTF2, dna: DNA, skeleton: Skeleton, kept: np.ndarray) -> list[int]:
    """Nodes ``0 .. len(kept)-1`` for the ``kept`` joints in their neutral pose, children of
    each other as in the DNA; returns the root joints' nodes (to be parented under the
    change-of-basis node)."""
    neutral = _finite(skeleton.local_matrices()[kept], "the neutral joint transforms")
    rotations = matrix_to_quaternion(neutral[:, :3, :3])
    names, extras = _named([dna.definition.joint_names[j] for j in kept], "joint")
    node_of = np.full(skeleton.joint_count, -1, np.int64)
    node_of[kept] = np.arange(len(kept))
    parents = np.where(skeleton.parents[kept] >= 0, node_of[np.maximum(skeleton.parents[kept], 0)], -1)
    gltf.nodes.extend(Node(name=names[k], translation=_floats(neutral[k, :3, 3]), rotation=_floats(rotations[k]),
                           children=np.flatnonzero(parents == k).tolist(), extras=extras[k])
                      for k in range(len(kept)))
    return np.flatnonzero(parents < 0).tolist()


def _add_animation(gltf: GLTF2, binary: _Binary, skeleton: Skeleton, kept: np.ndarray, clip: Clip, rig: Any,
                   lod: int, morph_nodes: list[tuple[int, list[int]]], progress: bool,
                   head: Optional[HeadMotion] = None) -> None:
    """Bake ``clip`` (evaluated on ``rig`` at ``lod``, the head turned by ``head``) into one glTF animation."""
    outputs = evaluate_clip(rig, clip, lod, progress=progress)
    if head is not None:
        outputs = apply_head_motion(outputs, rig, head)
    joints = np.asarray(outputs.joints, np.float64)
    if joints.shape[-1] != 9:
        raise ValueError("the rig must output Euler-angle joint deltas: build it with rotation='euler'")
    weights = np.asarray(outputs.blend_shapes, np.float32)
    bad = ~(np.isfinite(joints).all(axis=(1, 2)) & np.isfinite(weights).all(axis=1))
    if bad.any():
        frames = np.flatnonzero(bad)
        raise ClipError(f"the rig gives non-finite joint or blend shape values at {len(frames)} frame(s), first "
                        f"{frames[:5].tolist()} (are quaternion controls the clip leaves at 0 in use?)",
                        row=int(frames[0]))
    samplers: list[AnimationSampler] = []
    channels: list[AnimationChannel] = []
    times = binary.add(clip.times, bounds="the clip's frame times")

    def channel(node: int, path: str, values: np.ndarray, width: int) -> None:
        output = binary.add(np.ascontiguousarray(values, np.float32), width=width)
        samplers.append(AnimationSampler(input=times, output=output, interpolation=ANIM_LINEAR))
        channels.append(AnimationChannel(sampler=len(samplers) - 1,
                                         target=AnimationChannelTarget(node=node, path=path)))

    if joints.shape[1]:
        if joints.shape[1] != skeleton.joint_count:
            raise ValueError(f"the rig outputs {joints.shape[1]} joints, the DNA has {skeleton.joint_count}")
        moved = np.flatnonzero(np.any(joints != 0, axis=(0, 2)))
        animated = np.intersect1d(np.union1d(np.asarray(rig.joint_indices(lod), np.int64), moved), kept)
        node_of = {int(j): k for k, j in enumerate(kept)}
        unscaled = joints.copy()
        unscaled[..., 6:9] = 0  # rotation and translation from the composition, scale added below
        local = skeleton.local_matrices(unscaled)
        rotations = _continuous(matrix_to_quaternion(local[..., :3, :3]))
        for j in animated.tolist():
            channel(node_of[j], "translation", local[:, j, :3, 3], 3)
            channel(node_of[j], "rotation", rotations[:, j], 4)
            channel(node_of[j], "scale", 1.0 + joints[:, j, 6:9], 3)
    for node, mapped in morph_nodes:
        values = weights[:, mapped] if weights.shape[1] else np.zeros((clip.frame_count, len(mapped)))
        channel(node, "weights", values.reshape(-1), 1)
    if channels:
        gltf.animations.append(Animation(name=f"clip_{clip.frame_count}f_{clip.fps:g}fps", samplers=samplers,
                                         channels=channels, extras={"fps": clip.fps}))


def _add_mesh(gltf: GLTF2, binary: _Binary, dna: DNA, index: int, render: RenderMesh,
              root_joint: Optional[int], node_of: np.ndarray, blend_shapes: bool, name: str, extras: dict) -> list[int]:
    """Append DNA mesh ``index`` as a glTF mesh ``name`` (with ``extras``) of one primitive
    (skinned unless ``root_joint`` is ``None``, i.e. the DNA has no joints; ``node_of`` maps DNA
    joints to skin joints); returns the channels of its morph targets."""
    mesh = dna.geometry.meshes[index]
    uvs = render.uvs.copy()
    uvs[:, 1] = 1.0 - uvs[:, 1]
    attributes = {"POSITION": binary.add(render.positions, target=ARRAY_BUFFER,
                                         bounds=f"the vertex positions of mesh {render.name!r}"),
                  "NORMAL": binary.add(_unit_normals(render), target=ARRAY_BUFFER),
                  "TEXCOORD_0": binary.add(uvs, target=ARRAY_BUFFER)}
    if root_joint is not None:
        for k, (joints, weights) in enumerate(_skin_sets(mesh, render, root_joint, node_of)):
            attributes[f"JOINTS_{k}"] = binary.add(joints, target=ARRAY_BUFFER)
            attributes[f"WEIGHTS_{k}"] = binary.add(weights, target=ARRAY_BUFFER)
    primitive = Primitive(attributes=Attributes(**attributes), mode=TRIANGLES,
                          indices=binary.add(render.triangles.reshape(-1), target=ELEMENT_ARRAY_BUFFER))
    gl_mesh = GLMesh(name=name, primitives=[primitive], extras=dict(extras))
    channels: list[int] = []
    if blend_shapes and mesh.blend_shape_targets:
        channels, offsets, vertices, deltas = _morph_targets(mesh, render)
        primitive.targets = [Attributes(POSITION=a) for a in binary.sparse(
            render.vertex_count, offsets, vertices, deltas, f"the blend shape deltas of mesh {render.name!r}")]
        gl_mesh.weights = [0.0] * len(channels)
        full = [dna.definition.blend_shape_channel_names[c] for c in channels]
        short, _ = _named(full, "blend shape")
        gl_mesh.extras = {**extras, "targetNames": short, **({"dnaTargetNames": full} if short != full else {})}
    gltf.meshes.append(gl_mesh)
    return channels


def export_glb(dna: DNA, path: PathLike, lod: int = 0, clip: Optional[Clip] = None, rig: Any = None, *,
               blend_shapes: bool = True, all_joints: bool = False, progress: bool = False,
               head: Optional[HeadMotion] = None) -> Path:
    """Write the meshes of ``lod`` with skeleton, skin and (``blend_shapes``) morph targets as
    a glTF 2.0 binary at ``path``, atomically; with ``clip``, also the clip baked as an
    animation, evaluated on ``rig`` (built with ``rotation="euler"`` when ``None``). The
    skeleton holds the joints the LOD needs (``all_joints``: every DNA joint). See the
    module docstring for the layout and the change of units and axes. The document is built
    and serialised with pygltflib. ``progress`` shows a bar while the clip is evaluated.
    ``head`` (a :class:`dnarig.anim.head.HeadMotion`, e.g. a take's ``head_motion``) turns the
    head joint in the animation too. Returns the path."""
    if dna.geometry is None or dna.definition is None:
        raise ValueError("glTF export needs the definition and geometry layers (read with layers='all')")
    mesh_indices = lod_meshes(dna, lod)
    skeleton = Skeleton.from_dna(dna)
    rotation, scale = basis_transform(dna)

    gltf = GLTF2(asset=Asset(generator="dnarig", version="2.0"), scene=0)
    binary = _Binary(gltf)
    nodes = gltf.nodes
    kept, target = ((np.arange(skeleton.joint_count),) * 2 if all_joints or not skeleton.joint_count
                    else kept_joints(dna, skeleton, lod, mesh_indices))
    node_of = np.zeros(skeleton.joint_count, np.int64)
    node_of[kept] = np.arange(len(kept))
    node_of = node_of[target]  # a joint left out skins with its nearest kept ancestor
    joint_count = len(kept)
    root = joint_count  # node index of the change-of-basis node
    root_joints = _add_skeleton(gltf, dna, skeleton, kept)
    nodes.append(Node(name="DNA_to_glTF", rotation=_floats(matrix_to_quaternion(rotation)), scale=[scale] * 3,
                      children=root_joints))
    scene_nodes = [root]
    if joint_count:
        ibm = np.ascontiguousarray(skeleton.inverse_bind_matrices()[kept].transpose(0, 2, 1), np.float32)
        ibm[:, :3, 3] = 0.0  # column-major: the bottom row of every affine matrix is exactly 0 0 0 1
        ibm[:, 3, 3] = 1.0
        gltf.skins.append(Skin(name="skeleton", joints=list(range(joint_count)), skeleton=root,
                               inverseBindMatrices=binary.add(ibm, width=16)))
    root_joint = int(skeleton.levels[0][0]) if joint_count else None

    morph_nodes: list[tuple[int, list[int]]] = []
    names, extras = _named([dna.definition.mesh_names[i] for i in mesh_indices], "mesh")
    mesh_names, mesh_extras = dict(zip(mesh_indices, names)), dict(zip(mesh_indices, extras))
    for index in mesh_indices:
        render = RenderMesh.from_dna(dna, index)
        if render.triangle_count == 0:
            continue  # glTF has no empty accessors: a mesh without faces draws nothing anyway
        channels = _add_mesh(gltf, binary, dna, index, render, root_joint, node_of, blend_shapes,
                             mesh_names[index], mesh_extras[index])
        nodes.append(Node(name=mesh_names[index], mesh=len(gltf.meshes) - 1, skin=0 if joint_count else None,
                          extras=mesh_extras[index]))
        (scene_nodes if joint_count else nodes[root].children).append(len(nodes) - 1)
        if channels:
            morph_nodes.append((len(nodes) - 1, channels))

    if clip is not None:
        from dnarig.rig.rig import Rig  # imported here: it loads numba, which exporting alone does not need
        _add_animation(gltf, binary, skeleton, kept, clip, rig if rig is not None else Rig(dna, rotation="euler"),
                       lod, morph_nodes, progress, head)
    if not binary.size:  # pygltflib always writes a buffer, and glTF forbids an empty one
        raise ValueError(f"nothing to export: LOD {lod} has no faces and the DNA no joints")
    gltf.scenes.append(Scene(name=dna.descriptor.name or "dna", nodes=scene_nodes,
                             extras={"fps": clip.fps} if clip is not None else {}))
    gltf.buffers.append(Buffer(byteLength=binary.size))
    gltf.set_binary_blob(binary.blob())
    path = Path(path)
    atomic_write(path, b"".join(gltf.save_to_bytes()))
    return path
