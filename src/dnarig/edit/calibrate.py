"""``calibrate``: a new neutral mesh, with the joints following the surface they sit on."""

from __future__ import annotations

from typing import Any

import numpy as np

from dnarig.dna.model import DNA
from dnarig.rig.skeleton import Skeleton
from dnarig.edit.setters import checked_array, mesh_of

#: vertices whose displacement a joint follows (inverse-distance weighted)
NEIGHBOURS = 8


def calibrate(dna: DNA, mesh: Any, positions: Any, neighbours: int = NEIGHBOURS) -> DNA:
    """Give ``mesh`` the neutral vertex ``positions`` ``(V, 3)`` and move every joint that
    skins it by the inverse-distance weighted displacement of its ``neighbours`` nearest
    vertices. Other joints keep their world rest position; all joints keep their world rest
    orientation, so the neutral joint translations are re-expressed in each parent's frame.
    Behaviour (joint groups, blend shape deltas, skin weights) is kept as it is (in place;
    returns ``dna``)."""
    from scipy.spatial import cKDTree
    m, g = mesh_of(dna, mesh)
    old = np.asarray(g.positions, np.float64)
    new = checked_array(positions, old.shape, f"positions of mesh {dna.definition.mesh_names[m]!r}")
    d = dna.definition
    sk = Skeleton.from_dna(dna)
    world = sk.neutral_world_matrices()  # (J, 4, 4)
    points = world[:, :3, 3].copy()
    influencing = np.unique(np.asarray(g.skin_weights.joint_indices.values, np.int64))
    if len(influencing) and len(old):
        k = min(int(neighbours), len(old))
        dist, idx = cKDTree(old).query(points[influencing], k=k)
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
