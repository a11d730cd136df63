"""Compiled kernels of the ML stages: the ML operation graph (``riglogic-eval.md`` 8) and the
ML-driven joints (7.7), over all N frames of a batch, in place.

Each stage packs what its kernel needs for every LOD into two flat read-only arrays
``(ints int64, floats float32)`` once, in its constructor (``stage.packed``); the kernels take
2-D float32 arrays that may be non-contiguous column views of one bigger state array.

:func:`ml_networks` ``(controls (N, C), work (N, W), lod, ints, floats)``. ``work`` holds ALL
the operations' buffers of a frame in one row (an MLP: its two ping-pong halves of ``width``
values; a weighted sum: ``count`` values), at the offsets of the slot table. Network ints::

    [N_SLOTS, N_LODS, N_REGIONS, WIDTH (W), SCRATCH, SLOTS_AT, LAYERS_AT, EXEC_AT, ...pools]
    slot table at SLOTS_AT, SLOT_FIELDS ints per work slot (S_* below); positions (S_GATHER,
        S_DEPS, S_OUT) index ``ints``, offsets (S_DEFAULTS, S_SUMW) index ``floats``
    layer table at LAYERS_AT, L_ROWS + N_LODS ints per layer (L_* below; the last N_LODS are
        the rows each LOD computes)
    EXEC_AT: N_LODS + 1 positions into ``ints``: LOD l executes the slots listed in
        ``ints[ints[EXEC_AT + l]:ints[EXEC_AT + l + 1]]``, in order
    floats: layer weights (row-major, rows x cols), biases, activation alphas, masked-off
        defaults, weighted-sum weights

An MLP exposes half ``layers % 2`` of its buffer (its ``size`` first values) to its
dependants. Dot products are summed in the reference's block order (4 partial sums for the
rows in whole 8-row blocks, 8 for the rest; a remainder joining partial 0; a pairwise
reduction) and ``tanh`` / ``exp`` are glibc's, so a frame's result is the reference's bit
for bit, whatever the batch. Gather indices past the control vector read 0.

:func:`ml_joints` ``(controls (N, C), joints (N, J * A), lod, ints, floats)``. Joint ints::

    [J_A, J_ROT (3 Euler | 4 quaternion ML), J_QOUT, J_DEG, J_SEQ, J_BUG, J_CONV, J_SRC_SEQ,
     J_DST_SEQ, J_SCRATCH, J_LODS_AT, ...pools]
    at J_LODS_AT, LOD_FIELDS ints per LOD: (position, count) of its additive pairs
        (control, output), rotations (joint, first control), translation triples and scale
        triples (three controls each)
    floats: [output signs (3), conversion source signs (3), target signs (3), Cm (3x3)]
"""

from __future__ import annotations

import numba
import numpy as np

from dnarig.dna.rotation_kernels import (scalar_asinf, scalar_atan2f, scalar_euler_to_quaternion, scalar_expf,
                                         scalar_quaternion_multiply, scalar_quaternion_normalize,
                                         scalar_quaternion_to_euler, scalar_sincosf, scalar_tanhf)
from dnarig.dna.rotations import DEG2RAD, RAD2DEG

F32 = np.float32

# MLOperationType of a slot (dna-format.md 6.18) and ActivationFunction (6.11)
MLP, WEIGHTED_SUM = 3, 4
RELU, LEAKY_RELU, TANH, SIGMOID = 1, 2, 3, 4

# ------------------------------------------------------------------ network layout
N_SLOTS, N_LODS, N_REGIONS, WIDTH, SCRATCH, SLOTS_AT, LAYERS_AT, EXEC_AT = range(8)
NET_HEAD = 8
(S_KIND, S_WORK, S_WIDTH, S_SIZE, S_LAYERS, S_LAYER0, S_GATHER, S_NGATHER, S_DEPS, S_NDEPS, S_OUT, S_NOUT, S_MASK,
 S_DEFAULTS, S_SUMW) = range(15)
SLOT_FIELDS = 15  # S_NGATHER -1: the inputs are the dependencies' buffers; S_MASK -1: never masked
L_COLS, L_TOTAL, L_FUNCTION, L_W, L_B, L_ALPHA, L_ROWS = range(7)

# ------------------------------------------------------------------ joint layout
J_A, J_ROT, J_QOUT, J_DEG, J_SEQ, J_BUG, J_CONV, J_SRC_SEQ, J_DST_SEQ, J_SCRATCH, J_LODS_AT = range(11)
JOINT_HEAD = 11
LOD_ADD, LOD_NADD, LOD_ROT, LOD_NROT, LOD_TRANS, LOD_NTRANS, LOD_SCALE, LOD_NSCALE = range(8)
LOD_FIELDS = 8
F_SIGNS, F_SRC_SIGNS, F_DST_SIGNS, F_CM = 0, 3, 6, 9
JOINT_FLOATS = 18

_HALF_PI = F32(0.5) * F32(np.pi)
_ONE = F32(1)
_ZERO = F32(0)

_INLINE = dict(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
_KERNEL = dict(cache=True, boundscheck=False, nogil=True, error_model="numpy")


class Pool:
    """Builds a packed ``ints`` array: a fixed header, then int arrays appended one after the
    other (:meth:`add` returns the position of the first)."""

    def __init__(self, head: int) -> None:
        self.parts: list = [np.zeros(head, np.int64)]
        self.size = head

    def add(self, values) -> int:
        a = np.asarray(values, np.int64).reshape(-1)
        at = self.size
        self.parts.append(a)
        self.size += len(a)
        return at

    def array(self, header: dict) -> np.ndarray:
        """The packed array with ``header`` (field -> value) written in and read-only."""
        out = np.concatenate(self.parts)
        for k, v in header.items():
            out[k] = v
        out.flags.writeable = False
        return out


# ====================================================================================== networks

@numba.njit(**_INLINE)
def _dot(wk, x, floats, w, cols, lanes):  # pragma: no cover - compiled
    """``sum_c wk[x + c] * floats[w + c]`` in ``lanes`` (4 or 8) partial sums, column
    ``lanes * g + k`` into sum ``k``; the columns past the last full group go into a remainder
    that joins sum 0 unconditionally, as the reference does (it turns a -0 partial into +0);
    then a pairwise reduction."""
    a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = _ZERO
    full = cols // lanes * lanes
    for c in range(0, full, lanes):
        a0 += wk[x + c] * floats[w + c]
        a1 += wk[x + c + 1] * floats[w + c + 1]
        a2 += wk[x + c + 2] * floats[w + c + 2]
        a3 += wk[x + c + 3] * floats[w + c + 3]
        if lanes == 8:
            a4 += wk[x + c + 4] * floats[w + c + 4]
            a5 += wk[x + c + 5] * floats[w + c + 5]
            a6 += wk[x + c + 6] * floats[w + c + 6]
            a7 += wk[x + c + 7] * floats[w + c + 7]
    rem = _ZERO
    for c in range(full, cols):
        rem += wk[x + c] * floats[w + c]
    a0 += rem
    low = (a0 + a1) + (a2 + a3)
    return low if lanes == 4 else low + ((a4 + a5) + (a6 + a7))


@numba.njit(**_INLINE)
def activate(s, function, alpha):  # pragma: no cover - compiled
    """Activation ``function`` of a float32 pre-activation (unknown ids: linear)."""
    if function == RELU:
        return s if s >= 0 else _ZERO  # NaN -> 0
    if function == LEAKY_RELU:
        return s if s >= 0 else s * alpha
    if function == TANH:
        return scalar_tanhf(s)
    if function == SIGMOID:
        return _ONE / (_ONE + scalar_expf(-s))
    return s


@numba.njit(**_INLINE)
def _row_dot(wk, x, floats, w, r, cols, total):  # pragma: no cover - compiled
    """Row ``r`` of a ``total``-row layer (weights at ``floats[w:]``) dotted with
    ``wk[x:x + cols]``: the rows in whole 8-row blocks of the row count padded to a multiple
    of 4 sum in 4 partials, the last 4 rows in 8."""
    return _dot(wk, x, floats, w + r * cols, cols, 4 if r < (total + 3) // 4 * 4 // 8 * 8 else 8)


@numba.njit(**_KERNEL)
def _layer(wk, x, y, rows, cols, total, function, alpha, w, b, floats):  # pragma: no cover - compiled
    """``wk[y + r] = activate(dot(row r) + bias r)`` for the first ``rows`` rows of a layer
    of ``total`` rows reading ``wk[x:x + cols]``."""
    for r in range(rows):
        wk[y + r] = activate(_row_dot(wk, x, floats, w, r, cols, total) + floats[b + r], function, alpha)


@numba.njit(**_INLINE)
def _exposed(ints, slots, slot):  # pragma: no cover - compiled
    """(offset in the work row, size) of the buffer ``slot`` exposes to its dependants."""
    row = slots + slot * SLOT_FIELDS
    at = ints[row + S_WORK]
    if ints[row + S_KIND] == MLP:
        at += (ints[row + S_LAYERS] % 2) * ints[row + S_WIDTH]
    return at, ints[row + S_SIZE]


@numba.njit(**_KERNEL)
def _mlp(v, wk, lod, ints, floats, row, scratch):  # pragma: no cover - compiled
    """One MLP on one frame: inputs into half 0, layers ping-pong, last layer scattered."""
    off, width = ints[row + S_WORK], ints[row + S_WIDTH]
    ng = ints[row + S_NGATHER]
    if ng >= 0:
        g = ints[row + S_GATHER]
        nc = v.shape[0]
        for k in range(ng):
            c = ints[g + k]
            wk[off + k] = v[c] if c < nc else _ZERO
    else:  # the dependencies' buffers, concatenated (through scratch: one may be this op's own)
        pos = 0
        deps = ints[row + S_DEPS]
        for j in range(ints[row + S_NDEPS]):
            at, size = _exposed(ints, ints[SLOTS_AT], ints[deps + j])
            for k in range(size):
                scratch[pos + k] = wk[at + k]
            pos += size
        for k in range(pos):
            wk[off + k] = scratch[k]
    layer = ints[LAYERS_AT] + ints[row + S_LAYER0] * (L_ROWS + ints[N_LODS])
    src = 0
    rows = 0
    for _ in range(ints[row + S_LAYERS]):
        rows = ints[layer + L_ROWS + lod]
        dst = 1 - src
        if rows > 0:
            _layer(wk, off + src * width, off + dst * width, rows, ints[layer + L_COLS], ints[layer + L_TOTAL],
                   ints[layer + L_FUNCTION], floats[ints[layer + L_ALPHA]], ints[layer + L_W], ints[layer + L_B],
                   floats)
        src = dst
        layer += L_ROWS + ints[N_LODS]
    out = ints[row + S_OUT]
    y = off + src * width
    for k in range(min(rows, ints[row + S_NOUT])):
        v[ints[out + k]] = wk[y + k]


@numba.njit(**_KERNEL)
def _masked_off(v, wk, ints, floats, row):  # pragma: no cover - compiled
    """A masked-off MLP does not run: it writes its defaults (no outputs: zeroes its buffer)."""
    nout = ints[row + S_NOUT]
    if nout > 0:
        out, d = ints[row + S_OUT], ints[row + S_DEFAULTS]
        for k in range(nout):
            v[ints[out + k]] = floats[d + k]
    else:
        y = ints[row + S_WORK] + (ints[row + S_LAYERS] % 2) * ints[row + S_WIDTH]
        for k in range(ints[row + S_SIZE]):
            wk[y + k] = _ZERO


@numba.njit(**_KERNEL)
def _weighted_sum(wk, ints, floats, row, scratch):  # pragma: no cover - compiled
    """``buf[e] = sum_d w_d * dep_d[e]`` (entries a dependency lacks contribute 0)."""
    nd = ints[row + S_NDEPS]
    if nd == 0:
        return
    count = ints[row + S_SIZE]
    for e in range(count):
        scratch[e] = _ZERO
    deps, weights = ints[row + S_DEPS], ints[row + S_SUMW]
    for j in range(nd):
        w = floats[weights + j]
        at, size = _exposed(ints, ints[SLOTS_AT], ints[deps + j])
        for e in range(min(size, count)):
            scratch[e] += w * wk[at + e]
    off = ints[row + S_WORK]
    for e in range(count):
        wk[off + e] = scratch[e]


@numba.njit(**_KERNEL)
def ml_networks_masked(controls, work, lod, ints, floats, masks):  # pragma: no cover - compiled
    """:func:`ml_networks` with mesh-region masks ``(N, regions)`` float32 (``(N, 0)``: none):
    an MLP whose region's mask is 0 writes its defaults instead of running."""
    n = controls.shape[0]
    scratch = np.empty(max(ints[SCRATCH], 1), F32)
    slots = ints[SLOTS_AT]
    start, end = ints[ints[EXEC_AT] + lod], ints[ints[EXEC_AT] + lod + 1]
    masked = masks.shape[1] > 0
    for f in range(n):
        v = controls[f]
        wk = work[f]
        for e in range(start, end):
            row = slots + ints[e] * SLOT_FIELDS
            if ints[row + S_KIND] == WEIGHTED_SUM:
                _weighted_sum(wk, ints, floats, row, scratch)
                continue
            m = ints[row + S_MASK]
            if masked and m >= 0 and masks[f, m] == 0:
                _masked_off(v, wk, ints, floats, row)
            else:
                _mlp(v, wk, lod, ints, floats, row, scratch)


@numba.njit(**_KERNEL)
def ml_networks(controls, work, lod, ints, floats):  # pragma: no cover - compiled
    """Execute the active ML operations of ``lod`` on every frame, in place: ``controls``
    (N, C) float32 (gathers read it, scatters write it), ``work`` (N, W) float32 the frames'
    operation buffers (stateful). No region is masked."""
    ml_networks_masked(controls, work, lod, ints, floats, np.empty((controls.shape[0], 0), F32))


@numba.njit(**_KERNEL)
def dense_rows(x, w, rows, total, out):  # pragma: no cover - compiled
    """``out[f, r] = dot(x[f], w row r)`` summed in the reference's order for ``r < rows`` of a
    ``total``-row layer: x (N, cols) float32, w (total * cols,) float32 row-major, out (N, >= rows)."""
    for f in range(x.shape[0]):
        xf = x[f]
        for r in range(rows):
            out[f, r] = _row_dot(xf, 0, w, 0, r, x.shape[1], total)


@numba.njit(**_KERNEL)
def activate_all(s, function, alpha, out):  # pragma: no cover - compiled
    """:func:`activate` of every value of ``s`` into ``out`` (1-D float32)."""
    for i in range(s.shape[0]):
        out[i] = activate(s[i], function, alpha)


# ====================================================================================== joints

@numba.njit(**_INLINE)
def _matmul3(a, b):  # pragma: no cover - compiled
    """3x3 float32 product of row-major 9-tuples, each entry accumulated from +0 over k."""
    return ((_ZERO + a[0] * b[0]) + a[1] * b[3]) + a[2] * b[6], ((_ZERO + a[0] * b[1]) + a[1] * b[4]) + a[2] * b[7], \
        ((_ZERO + a[0] * b[2]) + a[1] * b[5]) + a[2] * b[8], ((_ZERO + a[3] * b[0]) + a[4] * b[3]) + a[5] * b[6], \
        ((_ZERO + a[3] * b[1]) + a[4] * b[4]) + a[5] * b[7], ((_ZERO + a[3] * b[2]) + a[4] * b[5]) + a[5] * b[8], \
        ((_ZERO + a[6] * b[0]) + a[7] * b[3]) + a[8] * b[6], ((_ZERO + a[6] * b[1]) + a[7] * b[4]) + a[8] * b[7], \
        ((_ZERO + a[6] * b[2]) + a[7] * b[5]) + a[8] * b[8]


@numba.njit(**_INLINE)
def _elementary(axis, angle, sign):  # pragma: no cover - compiled
    """Row-vector rotation about one axis as a 9-tuple; the sine is ``sinf(angle) * sign``."""
    s, c = scalar_sincosf(angle)
    s = s * sign
    if axis == 0:
        return _ONE, _ZERO, _ZERO, _ZERO, c, s, _ZERO, -s, c
    if axis == 1:
        return c, _ZERO, -s, _ZERO, _ONE, _ZERO, s, _ZERO, c
    return c, s, _ZERO, -s, c, _ZERO, _ZERO, _ZERO, _ONE


@numba.njit(**_KERNEL)
def euler_to_matrix(e0, e1, e2, sequence, s0, s1, s2):  # pragma: no cover - compiled
    """:func:`dnarig.dna.rotations.euler_to_matrix` of one rotation (radians) as a 9-tuple."""
    rx, ry, rz = _elementary(0, e0, s0), _elementary(1, e1, s1), _elementary(2, e2, s2)
    if sequence == 0:
        a, b, c = rx, ry, rz
    elif sequence == 1:
        a, b, c = rx, rz, ry
    elif sequence == 2:
        a, b, c = ry, rx, rz
    elif sequence == 3:
        a, b, c = ry, rz, rx
    elif sequence == 4:
        a, b, c = rz, rx, ry
    else:
        a, b, c = rz, ry, rx
    return _matmul3(_matmul3(a, b), c)


@numba.njit(**_KERNEL)
def matrix_to_euler(m, sequence, s0, s1, s2):  # pragma: no cover - compiled
    """:func:`dnarig.dna.rotations.matrix_to_euler` of one row-major 9-tuple: radians."""
    if sequence == 0:    # xyz
        pivot = m[2]
        if pivot < _ONE:
            if pivot > -_ONE:
                a, b, c = scalar_atan2f(m[5], m[8]), scalar_asinf(-pivot), scalar_atan2f(m[1], m[0])
            else:
                a, b, c = scalar_atan2f(-m[7], m[4]), _HALF_PI, _ZERO
        else:
            a, b, c = scalar_atan2f(-m[7], m[4]), -_HALF_PI, _ZERO
    elif sequence == 1:  # xzy
        pivot = m[1]
        if pivot < _ONE:
            if pivot > -_ONE:
                a, b, c = scalar_atan2f(-m[7], m[4]), scalar_atan2f(-m[2], m[0]), scalar_asinf(pivot)
            else:
                a, b, c = -scalar_atan2f(m[6], m[8]), _ZERO, -_HALF_PI
        else:
            a, b, c = scalar_atan2f(m[6], m[8]), _ZERO, _HALF_PI
    elif sequence == 2:  # yxz
        pivot = m[5]
        if pivot < _ONE:
            if pivot > -_ONE:
                a, b, c = scalar_asinf(pivot), scalar_atan2f(-m[2], m[8]), scalar_atan2f(-m[3], m[4])
            else:
                a, b, c = -_HALF_PI, -scalar_atan2f(m[1], m[0]), _ZERO
        else:
            a, b, c = _HALF_PI, scalar_atan2f(m[1], m[0]), _ZERO
    elif sequence == 3:  # yzx
        pivot = m[3]
        if pivot < _ONE:
            if pivot > -_ONE:
                a, b, c = scalar_atan2f(m[5], m[4]), scalar_atan2f(m[6], m[0]), scalar_asinf(-pivot)
            else:
                a, b, c = _ZERO, scalar_atan2f(-m[2], m[8]), _HALF_PI
        else:
            a, b, c = _ZERO, scalar_atan2f(-m[2], m[8]), -_HALF_PI
    elif sequence == 4:  # zxy
        pivot = m[7]
        if pivot < _ONE:
            if pivot > -_ONE:
                a, b, c = scalar_asinf(-pivot), scalar_atan2f(m[6], m[8]), scalar_atan2f(m[1], m[4])
            else:
                a, b, c = _HALF_PI, _ZERO, -scalar_atan2f(-m[2], m[0])
        else:
            a, b, c = -_HALF_PI, _ZERO, scalar_atan2f(-m[2], m[0])
    else:                # zyx
        pivot = m[6]
        if pivot < _ONE:
            if pivot > -_ONE:
                a, b, c = scalar_atan2f(-m[7], m[8]), scalar_asinf(pivot), scalar_atan2f(-m[3], m[0])
            else:
                a, b, c = -scalar_atan2f(m[1], m[4]), -_HALF_PI, _ZERO
        else:
            a, b, c = scalar_atan2f(m[1], m[4]), _HALF_PI, _ZERO
    return a * s0, b * s1, c * s2


@numba.njit(**_KERNEL)
def _rotation_rad(e0, e1, e2, ints, floats):  # pragma: no cover - compiled
    """Euler angles (radians, ML convention) -> matrix, ``Cm^T R Cm``, -> Euler (the DNA's)."""
    cm = (floats[F_CM], floats[F_CM + 1], floats[F_CM + 2], floats[F_CM + 3], floats[F_CM + 4],
          floats[F_CM + 5], floats[F_CM + 6], floats[F_CM + 7], floats[F_CM + 8])
    cmt = (cm[0], cm[3], cm[6], cm[1], cm[4], cm[7], cm[2], cm[5], cm[8])
    r = euler_to_matrix(e0, e1, e2, ints[J_SRC_SEQ], floats[F_SRC_SIGNS], floats[F_SRC_SIGNS + 1],
                        floats[F_SRC_SIGNS + 2])
    r = _matmul3(_matmul3(cmt, r), cm)
    return matrix_to_euler(r, ints[J_DST_SEQ], floats[F_DST_SIGNS], floats[F_DST_SIGNS + 1], floats[F_DST_SIGNS + 2])


@numba.njit(**_KERNEL)
def _convert_triples(v, ints, floats, at, count, absolute, scratch):  # pragma: no cover - compiled
    """Control triples ``v[t] -> v[t] . Cm`` (``absolute``: ``|v[t] . Cm|``), all read first."""
    for k in range(3 * count):
        scratch[k] = v[ints[at + k]]
    for t in range(count):
        x, y, z = scratch[3 * t], scratch[3 * t + 1], scratch[3 * t + 2]
        for j in range(3):
            r = ((_ZERO + x * floats[F_CM + j]) + y * floats[F_CM + 3 + j]) + z * floats[F_CM + 6 + j]
            scratch[3 * t + j] = abs(r) if absolute else r
    for k in range(3 * count):
        v[ints[at + k]] = scratch[k]


@numba.njit(**_INLINE)
def _move_rotations(v, ints, at, count, rot, scratch, gather):  # pragma: no cover - compiled
    """Copy the ``rot`` rotation controls of each of ``count`` ML joints that lie wholly inside
    ``v`` to consecutive slots of ``scratch`` (``gather``) or back; the number of such joints.
    All are read before any is written, so joints that share controls convert from the inputs."""
    n = 0
    for j in range(count):
        first = ints[at + 2 * j + 1]
        if first + rot > v.shape[0]:
            continue
        for k in range(rot):
            if gather:
                scratch[n * rot + k] = v[first + k]
            else:
                v[first + k] = scratch[n * rot + k]
        n += 1
    return n


@numba.njit(**_KERNEL)
def _convert_rotations(v, ints, floats, at, count, scratch):  # pragma: no cover - compiled
    """The rotation controls of each ML joint (all inside the control vector) re-expressed in
    the DNA's convention: Euler angles through matrices, quaternions through Euler angles."""
    rot = ints[J_ROT]
    n = _move_rotations(v, ints, at, count, rot, scratch, True)
    for i in range(n):
        p = i * rot
        if rot == 4:
            e0, e1, e2 = scalar_quaternion_to_euler(scratch[p], scratch[p + 1], scratch[p + 2], scratch[p + 3],
                                                    ints[J_SRC_SEQ], floats[F_SRC_SIGNS], floats[F_SRC_SIGNS + 1],
                                                    floats[F_SRC_SIGNS + 2])
            e0, e1, e2 = _rotation_rad(e0, e1, e2, ints, floats)
            scratch[p], scratch[p + 1], scratch[p + 2], scratch[p + 3] = scalar_euler_to_quaternion(
                e0, e1, e2, ints[J_DST_SEQ], floats[F_DST_SIGNS], floats[F_DST_SIGNS + 1], floats[F_DST_SIGNS + 2])
        elif ints[J_DEG]:
            e0, e1, e2 = _rotation_rad(scratch[p] * DEG2RAD, scratch[p + 1] * DEG2RAD, scratch[p + 2] * DEG2RAD,
                                       ints, floats)
            scratch[p], scratch[p + 1], scratch[p + 2] = e0 * RAD2DEG, e1 * RAD2DEG, e2 * RAD2DEG
        else:
            scratch[p], scratch[p + 1], scratch[p + 2] = _rotation_rad(scratch[p], scratch[p + 1], scratch[p + 2],
                                                                       ints, floats)
    _move_rotations(v, ints, at, count, rot, scratch, False)


@numba.njit(**_INLINE)
def _read(v, at):  # pragma: no cover - compiled
    """``v[at]``, 0 past the end of the control vector."""
    return v[at] if at < v.shape[0] else _ZERO


@numba.njit(**_KERNEL)
def ml_joints(controls, joints, lod, ints, floats):  # pragma: no cover - compiled
    """Apply the ML-driven joints of ``lod`` (7.7) to every frame, in place: ``controls``
    (N, C) float32 (converted in place first when the ML convention differs from the DNA's),
    ``joints`` (N, J * A) float32 joint outputs."""
    lods = ints[J_LODS_AT] + lod * LOD_FIELDS
    add, n_add = ints[lods + LOD_ADD], ints[lods + LOD_NADD]
    rot_at, n_rot = ints[lods + LOD_ROT], ints[lods + LOD_NROT]
    a, rot, deg = ints[J_A], ints[J_ROT], ints[J_DEG]
    seq, s0, s1, s2 = ints[J_SEQ], floats[F_SIGNS], floats[F_SIGNS + 1], floats[F_SIGNS + 2]
    scratch = np.empty(max(ints[J_SCRATCH], 1), F32)
    for f in range(controls.shape[0]):
        v = controls[f]
        out = joints[f]
        if ints[J_CONV]:
            _convert_triples(v, ints, floats, ints[lods + LOD_TRANS], ints[lods + LOD_NTRANS], False, scratch)
            _convert_triples(v, ints, floats, ints[lods + LOD_SCALE], ints[lods + LOD_NSCALE], True, scratch)
            _convert_rotations(v, ints, floats, rot_at, n_rot, scratch)
        for k in range(n_add):
            out[ints[add + 2 * k + 1]] += v[ints[add + 2 * k]]
        for j in range(n_rot):
            o = ints[rot_at + 2 * j] * a + 3
            c = ints[rot_at + 2 * j + 1]
            if rot == 4 or not ints[J_QOUT] and ints[J_BUG]:  # the controls read as a quaternion
                qx, qy, qz, qw = scalar_quaternion_normalize(_read(v, c), _read(v, c + 1), _read(v, c + 2),
                                                             _read(v, c + 3))
                if rot == 4 and not ints[J_QOUT]:
                    e0, e1, e2 = scalar_quaternion_to_euler(qx, qy, qz, qw, seq, s0, s1, s2)
                    if deg:
                        e0, e1, e2 = e0 * RAD2DEG, e1 * RAD2DEG, e2 * RAD2DEG
                    out[o] += e0
                    out[o + 1] += e1
                    out[o + 2] += e2
                    continue
            elif ints[J_QOUT]:
                e0, e1, e2 = _read(v, c), _read(v, c + 1), _read(v, c + 2)
                if deg:
                    e0, e1, e2 = e0 * DEG2RAD, e1 * DEG2RAD, e2 * DEG2RAD
                qx, qy, qz, qw = scalar_euler_to_quaternion(e0, e1, e2, seq, s0, s1, s2)
            else:  # reference_euler_bug off: the evident intent
                out[o] += _read(v, c)
                out[o + 1] += _read(v, c + 1)
                out[o + 2] += _read(v, c + 2)
                continue
            out[o], out[o + 1], out[o + 2], out[o + 3] = scalar_quaternion_multiply(
                qx, qy, qz, qw, out[o], out[o + 1], out[o + 2], out[o + 3])
