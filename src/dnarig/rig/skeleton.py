"""Joint hierarchy and forward kinematics for a DNA skeleton, batched with numpy.

Matrix convention
-----------------
Every 4x4 matrix here acts on **column vectors**: a point ``p`` maps to ``M @ [p, 1]``, the
translation sits in the last column, and transforms chain right to left, so a joint's world
matrix is ``world[parent] @ local[joint]``. That is what glTF and most renderers expect.

The DNA itself (dna-format.md 5.2 and 12) writes rotations for **row vectors**:
``v' = v . R`` with ``R = Rx . Ry . Rz`` for sequence xyz, which is what
:func:`dnarig.dna.rotations.euler_to_matrix` returns. The same rotation for column vectors is the
transpose, ``R_col = R_row.T``, and a row-vector local transform
``v_parent = (v * s) . R_row + t`` becomes the column-vector matrix ::

    [ R_row.T @ diag(s)   t ]
    [ 0  0  0             1 ]

A joint's local pose composes the neutral values with RigLogic's deltas (riglogic-eval.md
7.1): ``t = neutral_t + dt`` and ``s = 1 + ds`` in both modes; the rotation is

* Euler mode ``(..., J, 9)``: ``euler = neutral_euler + d_euler`` (in the DNA rotation unit,
  turned into radians before the matrix is built), the usual composition;
* quaternion mode ``(..., J, 10)``: ``R = R_neutral @ R(dq)``, i.e. ``q = q_neutral ⊗ dq``.
  The reference leaves this choice to the host (riglogic-eval.md 14, item 10). This order
  applies the delta in the joint's own neutral-rotated frame (as a Maya joint's rotate sits
  under its joint orient) and is the one that coincides with the Euler composition when the
  delta turns only the first axis of the rotation sequence (row-vector
  ``R_row = R_a R_b R_c``, so ``R_a(n_a + d) R_b R_c = R_a(d) R_row``). For general deltas no
  quaternion product reproduces additive Euler angles: the two modes pose a rig differently
  (RigLogic's quaternion delta of a linear joint is ``e2q(d_euler)``, riglogic-eval.md 7.4).

Forward kinematics runs level by level over the hierarchy (all joints at depth ``d`` in one
vectorised matrix product), so the Python loop is over the depth of the tree, never over joints
or frames. Matrices are float64.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Optional, Sequence

import numpy as np

from dnarig.dna.rotations import euler_to_matrix

__all__ = ["Skeleton", "hierarchy_levels", "quaternion_matrices"]

_DEG2RAD = np.pi / 180.0


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """Column-vector rotation matrices ``(..., 3, 3)`` float64 of quaternions ``(..., 4)``
    ``(x, y, z, w)``; a non-unit quaternion is normalised (scaled by ``2 / |q|^2``), so the
    result is always a rotation (NaN, with a warning, for a zero quaternion). Agrees with the skeleton's
    Euler matrices: ``quaternion_matrices(e2q(e)) == rotation_matrices(e)``."""
    q = np.asarray(q, np.float64)
    x, y, z, w = np.moveaxis(q, -1, 0)
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    m = np.stack([1 - (yy + zz), xy - wz, xz + wy,
                  xy + wz, 1 - (xx + zz), yz - wx,
                  xz - wy, yz + wx, 1 - (xx + yy)], axis=-1)
    return m.reshape(q.shape[:-1] + (3, 3))


def hierarchy_levels(parents: np.ndarray) -> list[np.ndarray]:
    """Joint indices grouped by depth (roots first). ``parents[j] == -1`` marks a root.

    Raises ValueError for a parent index out of range or a cycle."""
    parents = np.asarray(parents, np.int64)
    n = len(parents)
    if np.any((parents < -1) | (parents >= n)):
        raise ValueError("joint parent index out of range")
    depth = np.full(n, -1, np.int64)
    current = np.flatnonzero(parents < 0)
    parent_slot = np.where(parents < 0, n, parents)  # roots look at slot n, never in a level
    in_level = np.zeros(n + 1, bool)
    levels: list[np.ndarray] = []
    d = 0
    while current.size:
        depth[current] = d
        levels.append(current)
        d += 1
        in_level[:] = False
        in_level[current] = True
        current = np.flatnonzero(in_level[parent_slot] & (depth < 0))
    if np.any(depth < 0):
        raise ValueError("joint hierarchy has a cycle (or joints unreachable from a root)")
    return levels


@dataclass(frozen=True)
class Skeleton:
    """The rest pose and hierarchy of a DNA's joints.

    ``parents`` is ``(J,)`` int64 with ``-1`` for roots (the DNA stores a root as its own
    parent); ``neutral_translations``/``neutral_rotations`` are ``(J, 3)`` in the DNA's units;
    ``levels`` lists the joint indices per depth and ``order`` is their concatenation (a
    topological order: every parent comes before its children)."""

    parents: np.ndarray
    neutral_translations: np.ndarray
    neutral_rotations: np.ndarray
    rotation_sequence: int = 0
    rotation_signs: tuple = (1, 1, 1)
    rotation_in_degrees: bool = True
    levels: tuple = ()
    order: np.ndarray = None  # type: ignore[assignment]

    @classmethod
    def from_arrays(cls, parents: Sequence[int], neutral_translations, neutral_rotations,
                    rotation_sequence: int = 0, rotation_signs: Sequence[float] = (1, 1, 1),
                    rotation_in_degrees: bool = True) -> "Skeleton":
        """Build from raw arrays; a parent equal to the joint's own index (or negative) is a root."""
        p = np.asarray(parents, np.int64).copy()
        p[(p == np.arange(len(p))) | (p < 0)] = -1
        levels = tuple(hierarchy_levels(p))
        t = np.asarray(neutral_translations, np.float32).reshape(len(p), 3)
        r = np.asarray(neutral_rotations, np.float32).reshape(len(p), 3)
        order = np.concatenate(levels) if levels else np.zeros(0, np.int64)
        return cls(p, t, r, int(rotation_sequence), tuple(float(s) for s in rotation_signs),
                   bool(rotation_in_degrees), levels, order)

    @classmethod
    def from_dna(cls, dna) -> "Skeleton":
        """The skeleton of a :class:`dnarig.DNA` (definition + descriptor units/sequence/signs)."""
        d, desc = dna.definition, dna.descriptor
        return cls.from_arrays(d.joint_hierarchy, d.neutral_joint_translations, d.neutral_joint_rotations,
                               desc.rotation_sequence, desc.rotation_sign, desc.rotation_unit == 0)

    @property
    def joint_count(self) -> int:
        return len(self.parents)

    # ------------------------------------------------------------------ local transforms

    def _radians(self, euler: np.ndarray) -> np.ndarray:
        return euler * _DEG2RAD if self.rotation_in_degrees else euler

    def rotation_matrices(self, euler: np.ndarray) -> np.ndarray:
        """Euler angles ``(..., 3)`` in the DNA unit -> column-vector rotations ``(..., 3, 3)``
        (the transpose of the DNA's row-vector matrix)."""
        e = self._radians(np.asarray(euler, np.float64))
        row = euler_to_matrix(e.astype(np.float32), self.rotation_sequence, self.rotation_signs)
        return np.swapaxes(row, -1, -2).astype(np.float64)

    @cached_property
    def _neutral_rotation_matrices(self) -> np.ndarray:
        return self.rotation_matrices(self.neutral_rotations.astype(np.float64))

    def local_matrices(self, joint_deltas=None, joints=None) -> np.ndarray:
        """Local joint matrices ``(..., J, 4, 4)`` from RigLogic joint deltas (as
        :attr:`dnarig.Outputs.joints`): Euler mode ``(..., J, 9)`` ``tx ty tz rx ry rz sx sy
        sz`` or quaternion mode ``(..., J, 10)`` ``tx ty tz qx qy qz qw sx sy sz`` (composed as
        in the module docstring); ``None`` gives the neutral pose ``(J, 4, 4)``. ``joints``
        (an index array ``(K,)``) gives only those joints' matrices ``(..., K, 4, 4)``."""
        n = self.joint_count
        if joint_deltas is None:
            joint_deltas = np.zeros((n, 9), np.float64)
        d = np.asarray(joint_deltas, np.float64)
        if d.ndim < 2 or d.shape[-2] != n or d.shape[-1] not in (9, 10):
            raise ValueError(f"joint deltas must have shape (..., {n}, 9) or (..., {n}, 10), got {d.shape}")
        pick = slice(None) if joints is None else np.asarray(joints, np.intp)
        d = d[..., pick, :]
        t = self.neutral_translations[pick].astype(np.float64) + d[..., 0:3]
        if d.shape[-1] == 9:
            rot = self.rotation_matrices(self.neutral_rotations[pick].astype(np.float64) + d[..., 3:6])
        else:
            rot = self._neutral_rotation_matrices[pick] @ quaternion_matrices(d[..., 3:7])
        s = 1.0 + d[..., -3:]
        m = np.zeros(d.shape[:-1] + (4, 4), np.float64)
        m[..., :3, :3] = rot * s[..., None, :]        # R @ diag(s): scale column k by s_k
        m[..., :3, 3] = t
        m[..., 3, 3] = 1.0
        return m

    # ------------------------------------------------------------------ forward kinematics

    def world_matrices(self, local: np.ndarray) -> np.ndarray:
        """Forward kinematics: ``world[j] = world[parent[j]] @ local[j]``, batched over the
        leading axes of ``local`` ``(..., J, 4, 4)``."""
        local = np.asarray(local, np.float64)
        world = np.empty_like(local)
        for k, idx in enumerate(self.levels):
            if k == 0:
                world[..., idx, :, :] = local[..., idx, :, :]
            else:
                world[..., idx, :, :] = world[..., self.parents[idx], :, :] @ local[..., idx, :, :]
        return world

    def neutral_world_matrices(self) -> np.ndarray:
        """World matrices ``(J, 4, 4)`` of the bind (neutral) pose."""
        return self.world_matrices(self.local_matrices())

    @cached_property
    def _inverse_bind(self) -> np.ndarray:
        return np.linalg.inv(self.neutral_world_matrices())

    def inverse_bind_matrices(self) -> np.ndarray:
        """Inverses of the neutral world matrices ``(J, 4, 4)`` (glTF's inverseBindMatrices)."""
        return self._inverse_bind.copy()

    def skin_matrices(self, joint_deltas=None) -> np.ndarray:
        """``world(pose) @ inverse_bind`` ``(..., J, 4, 4)`` for Euler- or quaternion-mode
        deltas (:meth:`local_matrices`): maps bind-pose points to posed ones."""
        return self.world_matrices(self.local_matrices(joint_deltas)) @ self._inverse_bind

    def outputs_skin_matrices(self, outputs) -> Optional[np.ndarray]:
        """:meth:`skin_matrices` for ``outputs.joints`` of a rig evaluation (any batch shape,
        either rotation mode), or ``None`` for a rig evaluated without joints (the mesh then
        stays unskinned)."""
        joints = np.asarray(outputs.joints)
        return self.skin_matrices(joints) if joints.shape[-2] > 0 else None
