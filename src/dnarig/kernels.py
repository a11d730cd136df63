"""Compiled per-frame kernels (numba) for the stages whose cost is a large matrix.

Each kernel loops over frames on the outside and runs exactly the same arithmetic for every
frame, so a batch of N frames gives bit for bit the numbers of N single-frame calls.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=True, boundscheck=False, nogil=True)
def linear_joint_groups(controls, out, lod, part_begin, part_end, values, value_offsets, n_cols, inputs,
                        input_offsets, targets, target_offsets, rows, cols, max_cols):  # pragma: no cover - compiled
    """``out[f, target[r]] = values[r, :c] . controls[f, inputs[:c]]`` for the first ``rows``
    rows and ``cols`` columns of each part at ``lod``; four rows share one pass over x."""
    x = np.empty(max_cols, np.float32)  # per call: the kernel is safe to run from many threads
    for f in range(controls.shape[0]):
        for p in range(part_begin, part_end):
            r = rows[p, lod]
            c = cols[p, lod]
            if r == 0:
                continue
            ib = input_offsets[p]
            for j in range(c):
                x[j] = controls[f, inputs[ib + j]]
            xs = x[:c]
            nc = n_cols[p]
            o = value_offsets[p]
            t = target_offsets[p]
            i = 0
            while i + 4 <= r:
                a = values[o:o + c]
                b = values[o + nc:o + nc + c]
                d = values[o + 2 * nc:o + 2 * nc + c]
                e = values[o + 3 * nc:o + 3 * nc + c]
                s0 = np.float32(0)
                s1 = np.float32(0)
                s2 = np.float32(0)
                s3 = np.float32(0)
                for j in range(c):
                    xj = xs[j]
                    s0 += a[j] * xj
                    s1 += b[j] * xj
                    s2 += d[j] * xj
                    s3 += e[j] * xj
                out[f, targets[t + i]] = s0
                out[f, targets[t + i + 1]] = s1
                out[f, targets[t + i + 2]] = s2
                out[f, targets[t + i + 3]] = s3
                i += 4
                o += 4 * nc
            while i < r:
                a = values[o:o + c]
                s0 = np.float32(0)
                for j in range(c):
                    s0 += a[j] * xs[j]
                out[f, targets[t + i]] = s0
                i += 1
                o += nc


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
