"""``calibrate``: a new neutral mesh, with the joints following the surface they sit on."""

from __future__ import annotations

from typing import Any

import numpy as np

from dnarig.dna.model import DNA
from dnarig.rig.skeleton import Skeleton
from dnarig.edit.setters import checked_array, mesh_of

#: vertices whose displacement a joint follows (inverse-distance weighted)
NEIGHBOURS = 8


def sitting_joints(dna: DNA, mesh: int, world: np.ndarray, tree) -> np.ndarray:
    """The joints that sit on mesh ``mesh``, ascending: those that skin it, and those that skin
    no mesh and lie as near its surface as its farthest skinning joint does (``world``
    ``(J, 3)`` rest positions, ``tree`` a KD-tree of the mesh's vertices)."""
    meshes = dna.geometry.meshes
    skin = [np.unique(np.asarray(g.skin_weights.joint_indices.values, np.int64)) for g in meshes]
    own = skin[mesh]
    if not len(own):
        return own
    free = np.setdiff1d(np.arange(len(world)), np.concatenate(skin))
    reach = tree.query(world[own])[0].max()
    near = free[tree.query(world[free])[0] <= reach] if len(free) else free
    return np.union1d(own, near)


def calibrate(dna: DNA, mesh: Any, positions: Any, neighbours: int = NEIGHBOURS) -> DNA:
    """Give ``mesh`` the neutral vertex ``positions`` ``(V, 3)`` and move every joint that sits
    on it (:func:`sitting_joints`: it skins the mesh, or skins no mesh and is as near the
    surface as the mesh's skinning joints) by the inverse-distance weighted displacement of
    its ``neighbours`` nearest vertices. Other joints keep their world rest position; all
    joints keep their world rest orientation, so the neutral joint translations are
    re-expressed in each parent's frame. Behaviour (joint groups, blend shape deltas, skin
    weights) is kept as it is (in place; returns ``dna``)."""
    from scipy.spatial import cKDTree
    m, g = mesh_of(dna, mesh)
    old = np.asarray(g.positions, np.float64)
    new = checked_array(positions, old.shape, f"positions of mesh {dna.definition.mesh_names[m]!r}")
    d = dna.definition
    sk = Skeleton.from_dna(dna)
    world = sk.neutral_world_matrices()  # (J, 4, 4)
    points = world[:, :3, 3].copy()
    influencing = np.zeros(0, np.int64)
    if len(old):
        tree = cKDTree(old)
        influencing = sitting_joints(dna, m, points, tree)
    if len(influencing):
        k = min(int(neighbours), len(old))
        dist, idx = tree.query(points[influencing], k=k)
        dist, idx = dist.reshape(len(influencing), k), idx.reshape(len(influencing), k)
        w = 1.0 / np.maximum(dist, 1e-12)
        exact = dist <= 1e-12
        w = np.where(exact.any(axis=1, keepdims=True), exact.astype(np.float64), w)
        shift = np.einsum("jk,jkc->jc", w, (new - old)[idx]) / w.sum(axis=1, keepdims=True)
        points[influencing] += shift
    parents = sk.parents
    t = points.copy()
    child = parents >= 0
    rel = points[child] - points[parents[child]]
    t[child] = np.einsum("jba,jb->ja", world[parents[child], :3, :3], rel)  # R_parent^T (p - p_parent)
    moved = np.zeros(len(t), bool)
    moved[influencing] = True
    moved[child] |= moved[parents[child]]
    nt = np.asarray(d.neutral_joint_translations, np.float32).copy()
    nt[moved] = t[moved].astype(np.float32)  # joints whose point and parent stayed keep their exact values
    d.neutral_joint_translations = nt
    g.positions = new.astype(np.float32)
    return dna
