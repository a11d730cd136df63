"""Meshes of the synthetic rigs: topology, skin weights and RBF pose targets."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from dnarig.dna.codecs import Ragged
from dnarig.dna.model import SkinWeights
from dnarig.rigs.synth.common import F32, SWING, TWIST, U16, _fibonacci_sphere, _rotvec_to_quat, _unique_names
from dnarig.rigs.synth.skeletons import _HeadShape


class _Ball(_HeadShape):
    """An ellipsoid (eyes, teeth)."""

    def __init__(self, center: Sequence[float], radii: Sequence[float]) -> None:
        self.center, self.radii = np.asarray(center, np.float64), np.asarray(radii, np.float64)

    def radial(self, d: np.ndarray) -> np.ndarray:
        return np.ones(d.shape[:-1])


def _sphere_topology(n: int, rng: np.random.Generator) -> tuple:
    """A UV sphere with exactly ``n`` vertices: poles, ``r`` rings of ``s`` vertices and
    ``k < r`` quads split into four triangles around an extra centre vertex.

    Returns unit directions (n, 3), UVs (m, 2) and polygons as ``[tris (T, 3, 2), quads
    (Q, 4, 2)]`` of (position, uv) index pairs."""
    r = max(1, int(math.sqrt((n - 2) / 2)))
    while r > 1 and (n - 2) // r < 3:
        r -= 1
    s = (n - 2) // r
    k = n - 2 - r * s
    theta = math.pi * (np.arange(r) + 1) / (r + 1)
    phi = 2 * math.pi * np.arange(s) / s
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring = np.stack([st * np.sin(phi), np.broadcast_to(ct, (r, s)), st * np.cos(phi)], -1).reshape(-1, 3)
    dirs = np.concatenate([[[0.0, 1.0, 0.0]], ring, [[0.0, -1.0, 0.0]]])
    vid = lambda i, j: 1 + i * s + (j % s)  # noqa: E731
    uid = lambda i, j: i * (s + 1) + j  # noqa: E731
    u = np.arange(s + 1) / s
    v = 1 - (np.arange(r) + 1) / (r + 1)
    uv_grid = np.stack(np.meshgrid(u, v), -1).reshape(-1, 2)
    pole_u = (np.arange(s) + 0.5) / s
    uv_poles = np.concatenate([np.stack([pole_u, np.ones(s)], 1), np.stack([pole_u, np.zeros(s)], 1)])
    uvs = np.concatenate([uv_grid, uv_poles])
    north_uv, south_uv = r * (s + 1), r * (s + 1) + s
    j = np.arange(s)
    south = n - 1 - k
    corner = lambda pos, uv: np.stack([pos, uv], 1)  # noqa: E731
    tris = [np.stack([corner(np.zeros(s, int), north_uv + j), corner(vid(0, j), uid(0, j)),
                      corner(vid(0, j + 1), uid(0, j + 1))], 1),
            np.stack([corner(np.full(s, south), south_uv + j), corner(vid(r - 1, j + 1), uid(r - 1, j + 1)),
                      corner(vid(r - 1, j), uid(r - 1, j))], 1)]
    ii, jj = np.meshgrid(np.arange(r - 1), np.arange(s), indexing="ij")
    ii, jj = ii.reshape(-1), jj.reshape(-1)
    quads = np.stack([np.stack([vid(ii, jj), uid(ii, jj)], 1), np.stack([vid(ii + 1, jj), uid(ii + 1, jj)], 1),
                      np.stack([vid(ii + 1, jj + 1), uid(ii + 1, jj + 1)], 1),
                      np.stack([vid(ii, jj + 1), uid(ii, jj + 1)], 1)], 1)
    if k:
        split = np.sort(rng.choice(len(quads), k, replace=False))
        q = quads[split]
        centers = south + 1 + np.arange(k)
        cdir = dirs[q[:, :, 0]].sum(axis=1)
        cdir /= np.linalg.norm(cdir, axis=1, keepdims=True)
        dirs = np.concatenate([dirs, cdir])
        cuv = len(uvs) + np.arange(k)
        uvs = np.concatenate([uvs, uvs[q[:, :, 1]].mean(axis=1)])
        c = np.stack([centers, cuv], 1)
        fan = [np.stack([q[:, a], q[:, (a + 1) % 4], c], 1) for a in range(4)]
        tris.append(np.concatenate(fan))
        quads = np.delete(quads, split, axis=0)
    polys = [np.ascontiguousarray(np.concatenate(tris)), np.ascontiguousarray(quads)]
    polys = [p for p in polys if len(p)]
    return dirs, uvs, polys


def _skin(pos: np.ndarray, joint_world: np.ndarray, joints: np.ndarray, max_influences: int) -> SkinWeights:
    """Up to ``max_influences`` nearest joints per vertex, weights falling with distance,
    small ones dropped, summing to 1."""
    n, k = len(pos), min(max_influences, len(joints))
    jw = joint_world[joints]
    idx = np.empty((n, k), np.int64)
    dist = np.empty((n, k))
    for a in range(0, n, 4096):
        p = pos[a:a + 4096]
        d2 = (p * p).sum(1)[:, None] + (jw * jw).sum(1)[None, :] - 2 * p @ jw.T
        part = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < len(joints) else np.tile(np.arange(k), (len(p), 1))
        dd = np.take_along_axis(d2, part, 1)
        o = np.argsort(dd, axis=1, kind="stable")
        idx[a:a + 4096] = np.take_along_axis(part, o, 1)
        dist[a:a + 4096] = np.sqrt(np.maximum(np.take_along_axis(dd, o, 1), 0))
    w = 1.0 / (dist + 0.5) ** 3
    w /= w.sum(axis=1, keepdims=True)
    keep = w >= 0.04
    keep[:, 0] = True
    w = np.where(keep, w, 0)
    w /= w.sum(axis=1, keepdims=True)
    counts = keep.sum(axis=1)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return SkinWeights(Ragged(w[keep].astype(F32), offsets), Ragged(joints[idx[keep]].astype(U16), offsets.copy()))


def _pose_targets(n: int, method: int, axis: int, rng: np.random.Generator) -> tuple:
    """``n`` well separated unit quaternions (the first the identity) and their labels.

    Swing solvers get swing-only rotations (axes perpendicular to the twist axis), twist
    solvers rotations about it, the others rotations about directions spread over the
    sphere, at 30, 60 and 90 degrees (slightly jittered)."""
    labels = ["default"]
    rv = [np.zeros(3)]
    k = n - 1
    if method == TWIST:
        mags = [25.0 * (i // 2 + 1) * (1 if i % 2 == 0 else -1) for i in range(k)]
        for a in mags:
            v = np.zeros(3)
            v[axis] = math.radians(a + rng.uniform(-2, 2))
            rv.append(v)
            labels.append(f"twist{'p' if a > 0 else 'n'}{abs(int(a))}")
    elif k:
        mags = (30.0, 60.0, 90.0)
        n_dirs = math.ceil(k / len(mags))
        if method == SWING:
            ang = 2 * math.pi * (np.arange(n_dirs) / n_dirs) + rng.uniform(0, math.pi / 4)
            others = [a for a in range(3) if a != axis]
            dirs = np.zeros((n_dirs, 3))
            dirs[:, others[0]], dirs[:, others[1]] = np.cos(ang), np.sin(ang)
        else:
            dirs = _fibonacci_sphere(n_dirs, rng.uniform(0, 2 * math.pi))
        for i in range(k):
            mag, dv = mags[i // n_dirs], dirs[i % n_dirs]
            rv.append(dv * math.radians(mag + rng.uniform(-2, 2)))
            axes = "".join(f"{'xyz'[a]}{'p' if dv[a] > 0 else 'n'}" for a in range(3) if abs(dv[a]) > 0.35)
            labels.append(f"{axes}{int(mag)}")
    q = _rotvec_to_quat(np.asarray(rv))
    return q, _unique_names(labels)
