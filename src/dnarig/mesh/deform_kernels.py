"""Numba kernels behind :mod:`dnarig.mesh.deform`: blend shapes, skinning and normals, float32.

``_skin_frame`` and ``_normals_frame`` do one frame and ``_blend_frames`` a block of frames
(each delta is loaded once per block); the two drivers loop over frames. Inputs that
are the same for every frame are passed with a leading axis of length 1 and read at index 0
(``frame if len(a) > 1 else 0``), so a batch never copies the shared arrays; an input with a
leading axis of length 0 means "skip this step". Frames are independent and each one runs the
same operations in the same order, so N frames in one call equal N single calls bit for bit.

The caller (:mod:`dnarig.mesh.deform`) validates shapes and index ranges; these loops do not.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["deform_frames", "normals_frames"]


@njit(cache=True, nogil=True)
def _blend_frames(out: np.ndarray, offsets: np.ndarray, vertices: np.ndarray, values: np.ndarray,
                  weights: np.ndarray) -> None:
    """``out[b] (V, 3) += sum_c weights[b, c] * deltas of channel c`` for every frame ``b``
    (``weights`` is ``(1 or B, C)``); channel ``c``'s deltas are ``offsets[c]:offsets[c + 1]``.
    Channel by channel, each delta is loaded once and added to the frames whose weight for
    that channel is non-zero (the others are not touched), so the work follows the active
    channels and a frame sees the same additions in the same order as when run alone."""
    frames = out.shape[0]
    active = np.empty(frames, np.int64)
    active_w = np.empty(frames, np.float32)
    for c in range(offsets.shape[0] - 1):
        n = 0
        for b in range(frames):
            w = weights[b if weights.shape[0] > 1 else 0, c]
            if w != 0:
                active[n] = b
                active_w[n] = w
                n += 1
        if n == 0:
            continue
        for k in range(offsets[c], offsets[c + 1]):
            v = vertices[k]
            x, y, z = values[k, 0], values[k, 1], values[k, 2]
            for a in range(n):
                b, w = active[a], active_w[a]
                out[b, v, 0] += w * x
                out[b, v, 1] += w * y
                out[b, v, 2] += w * z


@njit(cache=True, nogil=True)
def _skin_frame(src: np.ndarray, dst: np.ndarray, joints: np.ndarray, weights: np.ndarray,
                matrices: np.ndarray) -> None:
    """Linear blend skinning of ``src (V, 3)`` into ``dst`` (may be ``src``) with padded
    influences ``joints/weights (V, I)`` and ``matrices (J, 3, 4)``; zero weights are skipped
    and a vertex without any keeps its position."""
    for v in range(src.shape[0]):
        x, y, z = src[v, 0], src[v, 1], src[v, 2]
        ax = np.float32(0)
        ay = np.float32(0)
        az = np.float32(0)
        skinned = False
        for i in range(weights.shape[1]):
            w = weights[v, i]
            if w == 0:
                continue
            skinned = True
            j = joints[v, i]
            ax += w * (matrices[j, 0, 0] * x + matrices[j, 0, 1] * y + matrices[j, 0, 2] * z + matrices[j, 0, 3])
            ay += w * (matrices[j, 1, 0] * x + matrices[j, 1, 1] * y + matrices[j, 1, 2] * z + matrices[j, 1, 3])
            az += w * (matrices[j, 2, 0] * x + matrices[j, 2, 1] * y + matrices[j, 2, 2] * z + matrices[j, 2, 3])
        if skinned:
            dst[v, 0], dst[v, 1], dst[v, 2] = ax, ay, az
        else:
            dst[v, 0], dst[v, 1], dst[v, 2] = x, y, z


@njit(cache=True, nogil=True)
def _normals_frame(pos: np.ndarray, triangles: np.ndarray, out: np.ndarray) -> None:
    """Area-weighted vertex normals of ``pos (V, 3)`` into ``out (V, 3)``: each triangle's
    unnormalised cross product is added to its corners, then every sum is normalised (a zero
    sum stays zero)."""
    out[:] = 0
    for t in range(triangles.shape[0]):
        i0, i1, i2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        ux, uy, uz = pos[i1, 0] - pos[i0, 0], pos[i1, 1] - pos[i0, 1], pos[i1, 2] - pos[i0, 2]
        vx, vy, vz = pos[i2, 0] - pos[i0, 0], pos[i2, 1] - pos[i0, 1], pos[i2, 2] - pos[i0, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        for i in (i0, i1, i2):
            out[i, 0] += nx
            out[i, 1] += ny
            out[i, 2] += nz
    for v in range(out.shape[0]):
        length = np.sqrt(out[v, 0] * out[v, 0] + out[v, 1] * out[v, 1] + out[v, 2] * out[v, 2])
        if length > 0:
            inv = np.float32(1) / length
            out[v, 0] *= inv
            out[v, 1] *= inv
            out[v, 2] *= inv


@njit(cache=True, nogil=True)
def deform_frames(base: np.ndarray, offsets: np.ndarray, vertices: np.ndarray, values: np.ndarray,
                  channel_weights: np.ndarray, joints: np.ndarray, weights: np.ndarray,
                  matrices: np.ndarray, triangles: np.ndarray, positions: np.ndarray,
                  normals: np.ndarray) -> None:
    """Per frame ``b`` of ``positions (B, V, 3)``: start from ``base (1 or B, V, 3)``, add the
    blend shapes of ``channel_weights (0, 1 or B, C)``, skin with ``matrices (0, 1 or B, J, 3,
    4)``, and when ``normals`` is ``(B, V, 3)`` (not ``(0, V, 3)``) compute the normals."""
    frames = positions.shape[0]
    for b in range(frames):
        positions[b] = base[b if base.shape[0] > 1 else 0]
    if channel_weights.shape[0] > 0:
        # one shared weight vector on a shared base gives the same blend for every frame
        distinct = 1 if channel_weights.shape[0] == 1 and base.shape[0] == 1 else frames
        _blend_frames(positions[:distinct], offsets, vertices, values, channel_weights)
        for b in range(distinct, frames):
            positions[b] = positions[0]
    for b in range(frames):
        if matrices.shape[0] > 0:
            _skin_frame(positions[b], positions[b], joints, weights, matrices[b if matrices.shape[0] > 1 else 0])
        if normals.shape[0] > 0:
            _normals_frame(positions[b], triangles, normals[b])


@njit(cache=True, nogil=True)
def normals_frames(positions: np.ndarray, triangles: np.ndarray, normals: np.ndarray) -> None:
    """:func:`_normals_frame` for every frame of ``positions (B, V, 3)``."""
    for b in range(positions.shape[0]):
        _normals_frame(positions[b], triangles, normals[b])
