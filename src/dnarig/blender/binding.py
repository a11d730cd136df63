"""A rig bound to the Blender objects the add-on builds: bone rest matrices, the pose-bone
channels that reproduce ``rig.deform``'s skinning, and the shape-key weights per mesh.

Blender bones point along their own +Y; the bone of joint ``j`` gets the rest matrix
``B_j = N_j @ C`` (armature space = DNA space, column vectors), ``N_j`` the joint's neutral world
matrix and ``C`` (:data:`BONE_AXES`) the fixed turn that lays the bone's +Y along the joint's
+X (the direction MetaHuman joints point to their children). Blender poses a bone as
``P_j = P_parent @ B_parent^-1 @ B_j @ basis_j`` (full scale inheritance) with
``basis_j = T(loc) @ R(quat) @ S(scale)``, and skins a vertex with ``P_j @ B_j^-1``. Choosing
``basis_j = C^T @ L0_j^-1 @ L_j @ C`` (``L``, ``L0``: the joint's posed and neutral local
matrices of :class:`dnarig.rig.skeleton.Skeleton`) makes ``P_j @ B_j^-1 = W_j @ N_j^-1``, the
skin matrix ``rig.deform`` uses; because ``C`` only permutes axes, ``basis_j`` is exactly a
translation, a rotation and a scale along the bone's axes.

The armature object carries :func:`blender_world`: DNA units and axes to Blender's metres and
Z up (the same change of basis as the glTF export, then glTF's Y up to Blender's Z up).
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from dnarig.dna.rotations import matrix_to_euler
from dnarig.exchange.gltf import basis_transform, matrix_to_quaternion

__all__ = ["BONE_AXES", "blender_world", "BlenderRig", "bone_lengths", "neutral_joints"]

#: columns: the joint-space directions of a bone's x, y and z axes (bone +Y = joint +X)
BONE_AXES = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
_C4 = np.eye(4)
_C4[:3, :3] = BONE_AXES
#: glTF (x right, y up, z front) -> Blender (x right, z up, -y front)
_GLTF_TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def blender_world(dna) -> np.ndarray:
    """``(4, 4)`` float64: DNA points to Blender world metres (column vectors)."""
    rotation, scale = basis_transform(dna)
    m = np.eye(4)
    m[:3, :3] = _GLTF_TO_BLENDER @ rotation * scale
    return m


def bone_lengths(skeleton, minimum: float = 0.5) -> np.ndarray:
    """``(J,)`` display lengths in DNA units: the distance to the farthest child, else half the
    parent's length, never below ``minimum`` (bones need a length; it does not change skinning)."""
    heads = skeleton.neutral_world_matrices()[:, :3, 3]
    lengths = np.zeros(skeleton.joint_count)
    parents = skeleton.parents
    has = parents >= 0
    d = np.linalg.norm(heads[has] - heads[parents[has]], axis=1)
    np.maximum.at(lengths, parents[has], d)
    for level in skeleton.levels[1:]:
        leaf = level[lengths[level] == 0]
        lengths[leaf] = lengths[parents[leaf]] * 0.5
    return np.maximum(lengths, minimum)


class BlenderRig:
    """``rig`` (:class:`dnarig.Rig`, Euler or quaternion mode) evaluated at ``lod`` for Blender.

    ``bone_order`` lists the joint index of each pose bone in Blender's order (default: joint
    order); ``channels`` lists, per shape-key mesh, the blend-shape channel of each shape key."""

    def __init__(self, rig, lod: int = 0, bone_order: Optional[Sequence[int]] = None) -> None:
        self.rig = rig
        self.lod = int(lod)
        skeleton = rig.skeleton
        self.skeleton = skeleton
        n = skeleton.joint_count
        self.bone_order = np.arange(n) if bone_order is None else np.asarray(bone_order, np.intp)
        neutral_world = skeleton.neutral_world_matrices()
        #: ``(J, 4, 4)`` rest matrices of the bones in armature (= DNA) space, joint order
        self.rest = neutral_world @ _C4
        self._pre = (_C4.T @ np.linalg.inv(skeleton.local_matrices()))[self.bone_order]
        attrs = np.asarray(rig.joint_variable_attribute_indices(self.lod)) if rig.load_joints else np.zeros(0, int)
        driven = np.zeros(n, bool)
        driven[np.unique(attrs // rig.layout.attributes)] = True
        #: ``(J,)`` bool in Blender's bone order: bones the rig moves at this LOD (the others,
        #: such as the neck and head of a face rig, are left to the animator)
        self.driven = driven[self.bone_order]

    def evaluate(self, gui: np.ndarray):
        """Rig outputs for GUI values ``(..., G)``: ``rig.evaluate(gui=, raw=rig.rest_raw, lod=)``."""
        return self.rig.evaluate(gui=np.asarray(gui, np.float32), raw=self.rig.rest_raw, lod=self.lod)

    def pose(self, joints: np.ndarray, bones: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose-bone channels for joint deltas ``(..., J, 9 or 10)`` (:attr:`Outputs.joints`), in
        Blender's bone order (``bones``: only those positions in it, ``(K,)``): ``location (...,
        J|K, 3)``, ``rotation_quaternion (..., J|K, 4)`` (``w x y z``) and ``scale (..., J|K, 3)``,
        float64."""
        order, pre = (self.bone_order, self._pre) if bones is None else (self.bone_order[bones], self._pre[bones])
        basis = pre @ self.skeleton.local_matrices(joints, order) @ _C4
        m = basis[..., :3, :3]
        scale = np.linalg.norm(m, axis=-2)
        q = matrix_to_quaternion(m / scale[..., None, :])
        return basis[..., :3, 3], q[..., [3, 0, 1, 2]], scale


def neutral_joints(skeleton, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The DNA neutral joints behind bone rest matrices ``rest (J, 4, 4)`` (armature space, joint
    order; :attr:`BlenderRig.rest` of an unedited rig gives the skeleton's own values back up to
    float32 rounding): translations ``(J, 3)`` relative to the parent and Euler rotations
    ``(J, 3)`` in the skeleton's unit, sequence and signs, float32."""
    world = np.asarray(rest, np.float64) @ _C4.T
    parents = skeleton.parents
    local = world.copy()
    has = parents >= 0
    local[has] = np.linalg.inv(world[parents[has]]) @ world[has]
    euler = matrix_to_euler(np.swapaxes(local[:, :3, :3], -1, -2), skeleton.rotation_sequence,
                            skeleton.rotation_signs)
    if skeleton.rotation_in_degrees:
        euler = euler.astype(np.float64) * (180.0 / np.pi)
    return local[:, :3, 3].astype(np.float32), np.asarray(euler, np.float32)
