"""Compiled per-frame kernels (numba) for the stages whose cost is a large matrix.

Every kernel computes each frame's values with the same arithmetic in the same order,
whatever the batch around it, so a batch of N frames gives bit for bit the numbers of N
single-frame calls (``tests/test_evaluation.py`` checks it).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=True, boundscheck=False, nogil=True)
def _dot4(a0, a1, a2, a3, x0, x1, x2, x3, n):  # pragma: no cover - compiled
    """Four independent dot products ``a_k[:n] . x_k[:n]``.

    Both joint-group paths below reduce through this one loop, four accumulators at a time
    (four rows of one frame, or one row of four frames), so every (row, frame) value is
    summed in the same order whichever path computed it: batches equal single frames.
    """
    s0 = np.float32(0)
    s1 = np.float32(0)
    s2 = np.float32(0)
    s3 = np.float32(0)
    for j in range(n):
        s0 += a0[j] * x0[j]
        s1 += a1[j] * x1[j]
        s2 += a2[j] * x2[j]
        s3 += a3[j] * x3[j]
    return s0, s1, s2, s3


@numba.njit(cache=True, boundscheck=False, nogil=True)
def linear_joint_groups(controls, out, lod, part_begin, part_end, values, value_offsets, n_cols, inputs,
                        input_offsets, targets, target_offsets, rows, cols, max_cols):  # pragma: no cover - compiled
    """``out[f, target[r]] = values[r, :c] . controls[f, inputs[:c]]`` for the first ``rows``
    rows and ``cols`` columns of each part at ``lod`` (row-major values per part).

    Frames come in tiles of four: a full tile shares each matrix row between its four
    frames; the frames of a last partial tile (and a single frame) share one pass over the
    gathered inputs between four rows instead.
    """
    n_frames = controls.shape[0]
    x = np.empty((4, max_cols), np.float32)  # per call: the kernel is safe to run from many threads
    for f0 in range(0, n_frames, 4):
        tile = min(4, n_frames - f0)
        for p in range(part_begin, part_end):
            r = rows[p, lod]
            c = cols[p, lod]
            if r == 0:
                continue
            ib = input_offsets[p]
            for t in range(tile):
                for j in range(c):
                    x[t, j] = controls[f0 + t, inputs[ib + j]]
            nc = n_cols[p]
            o = value_offsets[p]
            tg = target_offsets[p]
            if tile == 4:
                x0, x1, x2, x3 = x[0, :c], x[1, :c], x[2, :c], x[3, :c]
                for i in range(r):
                    a = values[o + i * nc:o + i * nc + c]
                    s0, s1, s2, s3 = _dot4(a, a, a, a, x0, x1, x2, x3, c)
                    g = targets[tg + i]
                    out[f0, g] = s0
                    out[f0 + 1, g] = s1
                    out[f0 + 2, g] = s2
                    out[f0 + 3, g] = s3
                continue
            for t in range(tile):
                xs = x[t, :c]
                i = 0
                while i < r:
                    a0 = values[o + i * nc:o + i * nc + c]
                    a1 = values[o + (i + 1) * nc:o + (i + 1) * nc + c] if i + 1 < r else a0
                    a2 = values[o + (i + 2) * nc:o + (i + 2) * nc + c] if i + 2 < r else a0
                    a3 = values[o + (i + 3) * nc:o + (i + 3) * nc + c] if i + 3 < r else a0
                    s0, s1, s2, s3 = _dot4(a0, a1, a2, a3, xs, xs, xs, xs, c)
                    out[f0 + t, targets[tg + i]] = s0
                    if i + 1 < r:
                        out[f0 + t, targets[tg + i + 1]] = s1
                    if i + 2 < r:
                        out[f0 + t, targets[tg + i + 2]] = s2
                    if i + 3 < r:
                        out[f0 + t, targets[tg + i + 3]] = s3
                    i += 4


@numba.njit(cache=True, boundscheck=False, nogil=True)
def conditional_table(inputs, out, n_rows, input_index, output_index, lo, hi, slope, cut, skip):  # pragma: no cover
    """Conditional-table rows over each frame: within a run the first matching row adds
    ``slope * x + cut``; outputs are then clamped to [0, 1] (riglogic-eval 5.2)."""
    for f in range(inputs.shape[0]):
        for o in range(out.shape[1]):
            out[f, o] = 0
        r = 0
        while r < n_rows:
            x = inputs[f, input_index[r]]
            if lo[r] <= x and x <= hi[r]:
                out[f, output_index[r]] += slope[r] * x + cut[r]
                r += skip[r]
            r += 1
        for o in range(out.shape[1]):
            v = out[f, o]
            out[f, o] = 0 if v < 0 else (1 if v > 1 else v)


@numba.njit(cache=True, boundscheck=False, nogil=True)
def psd_products(controls, computed, offset, columns, arity, weights):  # pragma: no cover - compiled
    """``v[offset + k] = min(1, w_k * prod(clamp01(v[c])))`` for each computed PSD ``k``; all
    inputs are read before any PSD of the frame is written (riglogic-eval 6.3)."""
    y = np.empty(len(computed), np.float32)
    for f in range(controls.shape[0]):
        for i in range(len(computed)):
            k = computed[i]
            acc = weights[k]
            for j in range(arity[k]):
                x = controls[f, columns[k, j]]
                acc = acc * (np.float32(0) if x < 0 else (np.float32(1) if x > 1 else x))
            y[i] = acc
        for i in range(len(computed)):
            controls[f, offset + computed[i]] = y[i] if y[i] < 1 else np.float32(1)


@numba.njit(cache=True, nogil=True)
def lod_column_order(used_by, n_lods):  # pragma: no cover - compiled
    """RigLogic's column swaps (riglogic-eval 7.3 step 4). ``used_by[c]``: how many leading
    LODs use column ``c``. Returns (permutation, columns used per LOD).

    At LOD ``l`` the last column (at or before ``start``) that LOD ``l`` does not use is
    swapped into ``start``; the columns between it and ``start`` are all used, so one
    downward scan per LOD suffices.
    """
    cols = len(used_by)
    order = np.arange(cols)
    counts = np.zeros(n_lods, np.int64)
    start = cols - 1
    lod = 0
    scan = cols - 1
    while start >= 0 and lod < n_lods:
        c = min(scan, start)
        while c >= 0 and used_by[order[c]] > lod:
            c -= 1
        if c >= 0:
            tmp = order[c]
            order[c] = order[start]
            order[start] = tmp
            start -= 1
            scan = c
        else:
            counts[lod] = start + 1
            lod += 1
            scan = start
    return order, counts
