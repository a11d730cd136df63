"""Numba kernels that build a rig's stages (run once per :class:`~dnarig.rig.rig.Rig`, never
per frame): joint-group pruning and column ordering, and the RBF kernel-matrix inverse.

They replace per-row and per-column numpy expressions whose Python cost, over the ~120 groups
and ~3,000 rows of a MetaHuman-scale rig, dominated building it. Each is a plain loop in the
order of the numpy code it replaces, in float32, so the results are bit for bit the same.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import overload

from dnarig.dna.codec_kernels import load_be_f32
from dnarig.rig import kernels
from dnarig.rig.joint_kernels import LANES

__all__ = ["split_groups", "registered_controls", "lu_inverse_f32", "psd_table"]


def matrix_value(flat, base, k):
    """Value ``k`` of the row-major matrix at ``base`` of ``flat``: ``flat[base + k]`` of a
    float32 array, or of a ``uint8`` array (a DNA's bytes) the big-endian float32 stored at
    byte ``base + 4 * k``, byte-swapped as it is loaded. Compiled code only."""
    raise NotImplementedError("matrix_value is only callable from compiled code")


@overload(matrix_value)
def _matrix_value(flat, base, k):  # pragma: no cover - compiled
    if isinstance(flat, types.Array) and flat.dtype == types.uint8:
        def load_stored(flat, base, k):
            return load_be_f32(flat, base + 4 * k)
        return load_stored

    def load(flat, base, k):
        return flat[base + k]
    return load


@njit(cache=True, nogil=True)
def _lane_slots(inputs, used_by, n_lods, first_lod):  # pragma: no cover - compiled
    """The lane layout of a linear part's columns (:mod:`dnarig.rig.joint_kernels` sums slot
    ``s`` into lane ``s % LANES``): a column reading control ``x`` goes to lane ``x % LANES``,
    the columns of a lane in ascending ``x``, one after another (slots ``l``, ``l + LANES``, ...).
    Each row's lane sums then take its non-zero terms in an order fixed by the control indices
    alone, whatever else the part holds, so any partition of a joint matrix into groups gives
    the same float32 sums. ``inputs (C,)``, ``used_by (C,)``: the used columns' controls and how
    many leading LODs use each; only columns LOD ``first_lod`` uses are placed.

    Returns ``(columns placed (K,), their slots (K,), slots used per LOD (L,))``: LOD ``l``
    reads the slots up to its last column (empty slots between are padding)."""
    n = 0
    for c in range(len(inputs)):
        if used_by[c] > first_lod:
            n += 1
    placed = np.empty(n, np.int64)
    k = 0
    for c in range(len(inputs)):
        if used_by[c] > first_lod:
            placed[k] = c
            k += 1
    top = 0  # sorted by control through a table by control (numba's argsort costs more than the rest)
    for k in range(n):
        top = max(top, inputs[placed[k]] + 1)
    column_of = np.full(top, -1, np.int64)
    twice = False
    for k in range(n):
        twice = twice or column_of[inputs[placed[k]]] >= 0
        column_of[inputs[placed[k]]] = placed[k]
    if twice:  # a control read by two columns: unique keys (control, column)
        placed = placed[np.argsort(inputs[placed] * len(inputs) + placed)]
    else:
        k = 0
        for x in range(top):
            if column_of[x] >= 0:
                placed[k] = column_of[x]
                k += 1
    count = np.zeros(LANES, np.int64)
    slot = np.empty(n, np.int64)
    cols = np.zeros(n_lods, np.int64)
    for k in range(n):
        c = placed[k]
        lane = inputs[c] % LANES
        slot[k] = count[lane] * LANES + lane
        count[lane] += 1
        for lod in range(min(used_by[c], n_lods)):
            cols[lod] = max(cols[lod], slot[k] + 1)
    return placed, slot, cols


@njit(cache=True, nogil=True)
def _lanes_keep_sums(flat, base, n_cols, thr, idx, r_keep, rows, col_idx, used_by, first_lod):  # pragma: no cover
    """Whether a linear part can take lane slots: lane slots make a LOD read every column up to
    its last, which is right unless a row holds a value ``0 < |v| <= thr`` in a column that a
    LOD of the row does not use (7.3: such a value counts only at the LODs that use its
    column). Never so with thresholds of 0; otherwise the part keeps RigLogic's LOD order."""
    for i in range(r_keep):
        r = idx[i]
        if thr[r] <= 0:
            continue
        lods = 0  # LODs that evaluate the row
        for lod in range(len(rows)):
            if rows[lod] > i:
                lods += 1
        for k in range(len(col_idx)):
            if first_lod < used_by[k] < lods and flat[base + r * n_cols + col_idx[k]] != 0:
                return False
    return True


@njit(cache=True, nogil=True)
def _split_part(flat, base, n_rows, n_cols, thr, is_quat, want, lods, first_lod, inputs, outputs, out,
                at):  # pragma: no cover - compiled
    """One part of a joint group (7.2, 7.3): the rows of the row-major ``(n_rows, n_cols)``
    float32 matrix at ``base`` of ``flat`` (:func:`matrix_value`) whose
    ``is_quat`` equals ``want``, pruned where no ``|value| > thr[row]``, and the columns they use.
    ``lods (L,)``: rows per LOD. Only what LODs ``>= first_lod`` use is kept.

    Quaternion columns are reordered so that every LOD uses a prefix
    (:func:`dnarig.rig.kernels.lod_column_order`: RigLogic's order, which the rotations are
    multiplied in). Linear columns go to lane slots (:func:`_lane_slots`; a LOD uses a prefix
    of the slots, padding included) where :func:`_lanes_keep_sums` allows, else RigLogic's order.

    Appends to the flat arrays of ``out`` (linear and quaternion values, input controls (-1: a
    padding slot), output slots, per column the number of leading LODs that use it (0:
    padding)) at positions ``at`` (advanced in place) and returns ``(R, C, rows (L,), cols (L,))``."""
    n_lods = len(lods)
    idx = np.empty(n_rows, np.int64)
    position = np.full(n_rows, -1, np.int64)  # among the kept rows
    kept = 0
    for r in range(n_rows):  # a row is kept when it has a value: stop at the first
        if is_quat[r] != want:
            continue
        t = thr[r]
        row = r * n_cols
        for c in range(n_cols):
            if abs(matrix_value(flat, base, row + c)) > t:
                idx[kept] = r
                position[r] = kept
                kept += 1
                break
    first = np.full(n_cols, -1, np.int64)  # position of each column's first row with a value
    for c in range(n_cols):
        for k in range(kept):
            r = idx[k]
            if abs(matrix_value(flat, base, r * n_cols + c)) > thr[r]:
                first[c] = k
                break
    rows = np.zeros(n_lods, np.int64)
    for lod in range(n_lods):
        n = 0
        while n < kept and idx[n] < lods[lod]:
            n += 1
        rows[lod] = n
    n_used = 0
    for c in range(n_cols):
        if first[c] >= 0:
            n_used += 1
    col_idx = np.empty(n_used, np.int64)
    used_by = np.zeros(n_used, np.int64)
    k = 0
    for c in range(n_cols):
        if first[c] >= 0:
            col_idx[k] = c
            for lod in range(n_lods):
                if rows[lod] > first[c]:
                    used_by[k] += 1
            k += 1
    r_keep = rows[first_lod]
    if want or not _lanes_keep_sums(flat, base, n_cols, thr, idx, r_keep, rows, col_idx, used_by, first_lod):
        order, cols = kernels.lod_column_order(used_by, n_lods)
        c_keep = cols[first_lod]
        slot = np.arange(c_keep)
    else:
        order, slot, cols = _lane_slots(inputs[col_idx], used_by, n_lods, first_lod)
        c_keep = cols[0] if n_lods else 0
    for lod in range(n_lods):
        rows[lod] = min(rows[lod], r_keep)
        cols[lod] = min(cols[lod], c_keep)
    values = out[1] if want else out[0]
    ins, outs, used = out[2], out[3], out[4]
    v0, i0, o0 = at[1 if want else 0], at[2], at[3]
    ordered = np.full(c_keep, -1, np.int64)  # the source column of each slot (-1: padding)
    for j in range(c_keep):
        ins[i0 + j] = -1
        used[i0 + j] = 0
    for j in range(len(slot)):
        ordered[slot[j]] = col_idx[order[j]]
        ins[i0 + slot[j]] = inputs[ordered[slot[j]]]
        used[i0 + slot[j]] = used_by[order[j]]
    for i in range(r_keep):
        outs[o0 + i] = outputs[idx[i]]
        src = idx[i] * n_cols
        dst = v0 + i * c_keep
        for j in range(c_keep):
            k = ordered[j]
            values[dst + j] = matrix_value(flat, base, src + k) if k >= 0 else np.float32(0)
    at[1 if want else 0] += r_keep * c_keep
    at[2] += c_keep
    at[3] += r_keep
    return r_keep, c_keep, rows, cols


@njit(cache=True, nogil=True)
def split_groups(values, value_at, n_out, inputs, input_at, outputs, output_at, lods, quaternion_joint, thresholds,
                 first_lod, padding):  # pragma: no cover - compiled
    """Split every joint group into its linear and quaternion parts (``_split_part``), in one call.

    Group ``g``: the row-major ``(n_out[g], inputs)`` matrix at ``value_at[g]`` of ``values``
    (float32 from that element, or a DNA's stored bytes from that byte: :func:`matrix_value`), its
    input controls ``inputs[input_at[g]:...]``, output slots (``joint * 9 + attribute``)
    ``outputs[output_at[g]:...]``, rows per LOD ``lods[g]``. A row's rotation is a quaternion
    part row when ``quaternion_joint[joint]``; ``thresholds`` (translation, rotation, scale).

    Returns the parts' flat values (float32: the linear parts', then ``padding`` zeros, and the
    quaternion parts'), ``inputs``, ``outputs`` and the columns' LOD counts (``used``, beside
    ``inputs``), and per group and
    part (linear 0, quaternion 1) ``shape (G, 2, 2)``, ``rows``/``cols (G, 2, L)`` and
    ``present (G, 2)`` (the group has rows of that kind); ``bad >= 0``: a group whose output
    joint is past ``quaternion_joint`` (nothing else is valid then)."""
    n_groups, n_lods = lods.shape
    n_values = 0  # from the shapes: ``values`` may be the file's bytes
    linear_size, slot_size = padding, len(inputs)  # bounds: a group's lane slots are at most
    for g in range(n_groups):  # LANES x the most of its inputs in one lane
        n_values += n_out[g] * (input_at[g + 1] - input_at[g])
        count = np.zeros(LANES, np.int64)
        for c in range(input_at[g], input_at[g + 1]):
            count[inputs[c] % LANES] += 1
        linear_size += n_out[g] * LANES * count.max()
        slot_size += LANES * count.max()
    out = (np.empty(linear_size, np.float32), np.empty(n_values, np.float32),
           np.empty(slot_size, np.int64), np.empty(len(outputs), np.int64), np.empty(slot_size, np.int64))
    at = np.zeros(4, np.int64)
    shape = np.zeros((n_groups, 2, 2), np.int64)
    rows = np.zeros((n_groups, 2, n_lods), np.int64)
    cols = np.zeros((n_groups, 2, n_lods), np.int64)
    present = np.zeros((n_groups, 2), np.bool_)
    for g in range(n_groups):
        n_cols = input_at[g + 1] - input_at[g]
        n_rows = min(lods[g, 0], n_out[g]) if n_lods else 0
        outs = outputs[output_at[g]:output_at[g] + n_rows]
        is_quat = np.empty(n_rows, np.bool_)
        thr = np.empty(n_rows, np.float32)
        for r in range(n_rows):
            joint, attribute = outs[r] // 9, outs[r] % 9
            if joint >= len(quaternion_joint):
                return out, shape, rows, cols, present, g
            is_quat[r] = quaternion_joint[joint] and 3 <= attribute < 6
            thr[r] = thresholds[attribute // 3]
            present[g, 1 if is_quat[r] else 0] = True
        for part in range(2):
            if present[g, part]:
                r_keep, c_keep, part_rows, part_cols = _split_part(
                    values, value_at[g], n_rows, n_cols, thr, is_quat, part == 1, lods[g], first_lod,
                    inputs[input_at[g]:input_at[g + 1]], outs, out, at)
                shape[g, part, 0] = r_keep
                shape[g, part, 1] = c_keep
                rows[g, part] = part_rows
                cols[g, part] = part_cols
    out[0][at[0]:at[0] + padding] = 0
    return ((out[0][:at[0] + padding], out[1][:at[1]], out[2][:at[2]], out[3][:at[3]], out[4][:at[2]]), shape, rows,
            cols, present, -1)


@njit(cache=True, nogil=True)
def registered_controls(inputs, used, n_lods):  # pragma: no cover - compiled
    """Which controls the joint-group parts read at each LOD (they count for the PSDs, 6.2):
    column ``e`` reads control ``inputs[e]`` at the first ``used[e]`` LODs (0 for a padding
    slot, whose input is -1). Returns ``(L, max(inputs) + 1)`` bool."""
    n = 0
    for c in inputs:
        n = max(n, c + 1)
    read = np.zeros((n_lods, n), np.bool_)
    for e in range(len(inputs)):
        for lod in range(min(used[e], n_lods)):
            read[lod, inputs[e]] = True
    return read


@njit(cache=True, nogil=True)
def lu_inverse_f32(matrix):  # pragma: no cover - compiled
    """The reference's float32 inverse (``riglogic-eval.md`` 9.6; :func:`dnarig.rig.stages.rbf.lu_inverse`
    documents it). ``matrix (k, k)`` float32, ``k >= 1``. Returns ``(inverse, singular)``."""
    a = matrix.copy()
    k = a.shape[0]
    one = np.float32(1)
    scale = np.empty(k, np.float32)
    for i in range(k):
        big = np.float32(0)
        for j in range(k):
            v = abs(a[i, j])
            if v > big:  # NaN never wins
                big = v
        if big == 0:
            return matrix.copy(), True
        scale[i] = one / big
    perm = np.zeros(k, np.int64)
    singular = False
    for j in range(k):
        for m in range(j):
            amj = a[m, j]
            for i in range(m + 1, k):
                a[i, j] = a[i, j] - a[i, m] * amj
        imax = -1
        best = np.float32(0)
        for i in range(j, k):
            dum = scale[i] * abs(a[i, j])
            if dum == dum and (imax < 0 or dum >= best):  # the last maximum of the finite ones
                best = dum
                imax = i
        if imax < 0:
            imax = 0
        if imax != j:
            for c in range(k):
                tmp = a[imax, c]
                a[imax, c] = a[j, c]
                a[j, c] = tmp
            scale[imax] = scale[j]
        perm[j] = imax
        if a[j, j] == 0:
            a[j, j] = np.float32(1e-20)
            singular = True
        if j != k - 1:
            inv = one / a[j, j]
            for i in range(j + 1, k):
                a[i, j] = a[i, j] * inv
    b = np.eye(k, dtype=np.float32)
    first = np.zeros(k, np.int64)  # the reference's 'ii', per right-hand side (column)
    s = np.empty(k, np.float32)
    for i in range(k):
        p = perm[i]
        for c in range(k):
            s[c] = b[p, c]
        for c in range(k):
            b[p, c] = b[i, c]
        for c in range(k):
            v = s[c]
            if first[c] != 0:
                for jj in range(first[c] - 1, i):
                    v = v - a[i, jj] * b[jj, c]
            elif v != 0:
                first[c] = i + 1
            b[i, c] = v
    for i in range(k - 1, -1, -1):
        for c in range(k):
            v = b[i, c]
            for jj in range(i + 1, k):
                v = v - a[i, jj] * b[jj, c]
            b[i, c] = v / a[i, i]
    return b, singular


@njit(cache=True, nogil=True)
def psd_table(rows, cols, values, n_psd):  # pragma: no cover - compiled
    """The PSD matrix (6.1) by PSD: entry ``e`` puts column ``cols[e]`` into PSD ``rows[e]``
    (0-based in the PSD block; others ignored) and multiplies its weight (from 1.0, in entry
    order) by ``values[e]``. Returns ``(columns (P, width) int64, arity (P,), weights (P,) float32)``."""
    arity = np.zeros(n_psd, np.int64)
    for e in range(len(rows)):
        if 0 <= rows[e] < n_psd:
            arity[rows[e]] += 1
    width = 0
    for k in range(n_psd):
        width = max(width, arity[k])
    columns = np.zeros((n_psd, width), np.int64)
    weights = np.zeros(n_psd, np.float32)
    filled = np.zeros(n_psd, np.int64)
    for e in range(len(rows)):
        k = rows[e]
        if 0 <= k < n_psd:
            weights[k] = (weights[k] if filled[k] else np.float32(1)) * values[e]
            columns[k, filled[k]] = cols[e]
            filled[k] += 1
    return columns, arity, weights
