"""The codec's per-value loops (numba): float32 bits <-> ordered integers, curve ranges and the
bounded-error lattice choice, the per-chunk prediction plan (own history or weighted
reference curves), its exact integer residuals, and their layouts (pair bytes and escapes,
or byte planes).

All integer arithmetic is modulo 2**32 (``uint32``), so every residual is exactly invertible
whatever the input bits (NaN payloads, infinities, -0.0, subnormals); the weights 1/2 and
-1/2 halve by an arithmetic shift (rounding down), the same in the encoder and decoder. A
chunk's residuals are curve-major, in decoding order.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: prediction orders: 0 = the value itself, 1 = previous value, 2 = linear extrapolation, 3 = half
#: of it (the previous value plus half the last step, rounded down)
ORDERS = (0, 1, 2, 3)
#: what a reference curve's residual is multiplied by (index in ``orders >> 2``)
WEIGHTS = (1.0, -1.0, 2.0, -2.0, 0.5, -0.5)
#: bits a second reference must save over a chunk (what its entry in the plan costs, about)
SECOND_BITS = 64
#: ``refs`` entry of a curve predicted from its own history only
NO_REF = 0xFFFF
#: a curve's reference is one of this many curves either side of it (all of a 61-channel take)
REF_WINDOW = 64


@njit(cache=True, nogil=True)
def _ordered(b: np.uint32) -> np.uint32:
    """float32 bits -> a uint32 whose unsigned order is the float order: ``+x`` keeps its bits
    with the top bit set, ``-x`` has all bits flipped (so -0.0 sits just below +0.0 and every
    bit pattern, NaNs included, maps to a distinct integer)."""
    return b ^ np.uint32(0xFFFFFFFF) if b & np.uint32(0x80000000) else b | np.uint32(0x80000000)


@njit(cache=True, nogil=True)
def _float_bits(o: np.uint32) -> np.uint32:
    return o & np.uint32(0x7FFFFFFF) if o & np.uint32(0x80000000) else o ^ np.uint32(0xFFFFFFFF)


@njit(cache=True, nogil=True)
def _zigzag(r: np.uint32) -> np.uint32:
    s = np.int32(r)
    return np.uint32((s << 1) ^ (s >> 31))


@njit(cache=True, nogil=True)
def _unzigzag(z: np.uint32) -> np.uint32:
    return (z >> np.uint32(1)) ^ (np.uint32(0) - (z & np.uint32(1)))


@njit(cache=True, nogil=True)
def _own_residual(x: np.ndarray, t: int, order: int) -> np.uint32:
    """``x[t]`` less its prediction of ``order`` (:data:`ORDERS`) from ``x[t-1]``, ``x[t-2]`` (0
    before the chunk)."""
    v = x[t]
    if order == 0:
        return v
    p1 = x[t - 1] if t >= 1 else np.uint32(0)
    if order == 1:
        return np.uint32(v - p1)
    p2 = x[t - 2] if t >= 2 else np.uint32(0)
    if order == 2:
        return np.uint32(v - np.uint32(2) * p1 + p2)
    return np.uint32(v - p1 - _half(p1 - p2))


@njit(cache=True, nogil=True)
def _half(d: np.uint32) -> np.uint32:
    """Half of ``d`` as int32, rounded down (an arithmetic shift), as uint32."""
    return np.uint32(np.int32(d) >> 1)


@njit(cache=True, nogil=True)
def _weighted(r: np.uint32, w: int) -> np.uint32:
    """A reference's residual ``r`` times weight :data:`WEIGHTS` ``[w]`` (halves round down)."""
    if w == 0:
        return r
    if w == 1:
        return np.uint32(0) - r
    if w == 2:
        return r << np.uint32(1)
    if w == 3:
        return np.uint32(0) - (r << np.uint32(1))
    h = np.uint32(np.int32(r) >> 1)
    return h if w == 4 else np.uint32(0) - h


@njit(cache=True, nogil=True)
def _bits(f: np.ndarray, u: np.ndarray) -> np.uint64:
    """Sum of the bit lengths of the integers held (rounded) in float32 ``f``, read through its
    uint32 view ``u``: the exponent field less its bias (a loop the compiler vectorises; a
    zigzag value from 2**31 up, held as a negative int32, counts 32 bits)."""
    total = np.uint64(0)
    for j in range(f.size):
        total += np.uint64(max((u[j] >> np.uint32(23)) & np.uint32(0xFF), np.uint32(126)) - np.uint32(126))
    return total


@njit(cache=True, nogil=True, fastmath=True)
def plan_chunk(ints: np.ndarray, stride: int, weighted: bool, perm: np.ndarray, orders: np.ndarray,
               refs: np.ndarray, seconds: np.ndarray) -> None:
    """Choose how each curve of a chunk ``ints`` ``(C, n)`` uint32 is predicted: its own
    prediction of an order of :data:`ORDERS` alone, or its order-1 residual less a weighted one of a
    reference curve decoded before it (curves of a face move together: left and right, jaw and
    mouth), among the :data:`REF_WINDOW` curves either side of it (which keeps the plan linear
    in the curves). The cost of each choice is the zigzag bit count of its residuals over every
    ``stride``-th frame; Prim's minimum spanning tree over the curves (the root standing for "no
    reference") picks the references, and its visiting order is the decoding order. With
    ``weighted`` (lattice curves), the weight is 1 or the one of :data:`WEIGHTS` nearest the
    least-squares slope, whichever costs less, and :func:`_plan_seconds` adds second
    references (else every weight is 1 and there are none). Outputs ``perm`` ``(C,)`` uint16
    (the decoding order), ``orders`` ``(C,)`` uint8 (bits 0-1 the order, 2-4 and 5-7 the
    weight indices), ``refs`` and ``seconds`` ``(C,)`` uint16 (:data:`NO_REF` or the curve),
    all but ``perm`` indexed by curve."""
    C, n = ints.shape
    m = (n + stride - 1) // stride
    e1 = np.empty((C, m), np.uint32)
    g = np.empty((C, m), np.float64)
    norm = np.zeros(C, np.float64)
    key = np.empty(C, np.uint64)
    f = np.empty(m, np.float32)
    u = f.view(np.uint32)
    h = np.empty(m, np.uint32)
    for c in range(C):
        best, best_cost = 0, np.uint64(0)
        for k in range(len(ORDERS)):
            for j in range(m):
                f[j] = np.float32(np.int32(_zigzag(_own_residual(ints[c], j * stride, k))))
            cost = _bits(f, u)
            if k == 0 or cost < best_cost:
                best, best_cost = k, cost
        for j in range(m):
            e1[c, j] = _own_residual(ints[c], j * stride, 1)
            g[c, j] = float(np.int32(e1[c, j]))
            norm[c] += g[c, j] * g[c, j]
        orders[c], key[c], refs[c] = best, best_cost, NO_REF
    done = np.zeros(C, np.bool_)
    for i in range(C):
        c = -1
        for k in range(C):
            if not done[k] and (c < 0 or key[k] < key[c]):
                c = k
        done[c] = True
        perm[i] = c
        for k in range(max(0, c - REF_WINDOW), min(C, c + REF_WINDOW + 1)):
            if done[k]:
                continue
            dot = 0.0
            if weighted:
                for j in range(m):
                    dot += g[k, j] * g[c, j]
            w = 0
            if weighted:
                slope = dot / norm[c] if norm[c] > 0 else 0.0
                for v in range(1, len(WEIGHTS)):
                    if abs(slope - WEIGHTS[v]) < abs(slope - WEIGHTS[w]):
                        w = v
            for v in range(0, w + 1, max(w, 1)):     # weight 1, and the slope's nearest
                for j in range(m):
                    h[j] = _weighted(e1[c, j], v)
                for j in range(m):
                    f[j] = np.float32(np.int32(_zigzag(np.uint32(e1[k, j] - h[j]))))
                cost = _bits(f, u)
                if cost < key[k]:
                    key[k], refs[k], orders[k] = cost, c, 1 | (v << 2)
    seconds[:] = NO_REF
    if weighted:
        _plan_seconds(e1, g, norm, key, perm, orders, refs, seconds, stride)


@njit(cache=True, nogil=True, fastmath=True)
def _plan_seconds(e1: np.ndarray, g: np.ndarray, norm: np.ndarray, key: np.ndarray, perm: np.ndarray,
                  orders: np.ndarray, refs: np.ndarray, seconds: np.ndarray, stride: int) -> None:
    """Second references: for each curve with a reference, the curve decoded before it (within
    :data:`REF_WINDOW` of it, as the first) whose order-1 residual, weighted (the slope's nearest
    of :data:`WEIGHTS`), takes most off what the first leaves, if that saves more than
    :data:`SECOND_BITS` over the chunk (from :func:`plan_chunk`'s sampled costs ``key`` and
    residuals ``e1``, ``g`` their float64 copy, ``norm`` their sums of squares)."""
    C, m = e1.shape
    left = np.empty(m, np.uint32)
    lf = np.empty(m, np.float64)
    h = np.empty(m, np.uint32)
    f = np.empty(m, np.float32)
    u = f.view(np.uint32)
    margin = np.uint64(max(1, SECOND_BITS // stride))
    position = np.empty(C, np.int64)
    for i in range(C):
        position[perm[i]] = i
    for i in range(C):
        c = perm[i]
        d = refs[c]
        if d == NO_REF:
            continue
        w1 = (orders[c] >> 2) & 7
        for j in range(m):
            left[j] = e1[c, j] - _weighted(e1[d, j], w1)
            lf[j] = float(np.int32(left[j]))
        best, best_cost, best_w = -1, key[c], 0
        for d2 in range(max(0, c - REF_WINDOW), min(C, c + REF_WINDOW + 1)):
            if position[d2] >= i or d2 == d or norm[d2] == 0:
                continue
            dot = 0.0
            for j in range(m):
                dot += lf[j] * g[d2, j]
            slope = dot / norm[d2]
            w = 0
            for v in range(1, len(WEIGHTS)):
                if abs(slope - WEIGHTS[v]) < abs(slope - WEIGHTS[w]):
                    w = v
            if abs(slope) < 0.25:      # too weak to pay
                continue
            for j in range(m):
                h[j] = _weighted(e1[d2, j], w)
            for j in range(m):
                f[j] = np.float32(np.int32(_zigzag(np.uint32(left[j] - h[j]))))
            cost = _bits(f, u)
            if cost + margin < best_cost:
                best, best_cost, best_w = d2, cost, w
        if best >= 0:
            seconds[c] = best
            orders[c] = (orders[c] & 0x1F) | (best_w << 5)


@njit(cache=True, nogil=True)
def encode_chunk(ints: np.ndarray, perm: np.ndarray, orders: np.ndarray, refs: np.ndarray, seconds: np.ndarray,
                 z: np.ndarray) -> None:
    """Residuals of one chunk ``ints`` ``(C, n)`` uint32 as planned by :func:`plan_chunk`, into
    ``z`` ``(C * n,)`` uint32: curves in decoding order, each value's zigzag residual."""
    C, n = ints.shape
    own, other = np.empty(n, np.uint32), np.empty(n, np.uint32)
    for i in range(C):
        c = perm[i]
        k = orders[c] & 3
        _own_residuals(ints[c], k, own)
        for which in range(2):
            d, w = (refs[c], (orders[c] >> 2) & 7) if which == 0 else (seconds[c], orders[c] >> 5)
            if d != NO_REF:
                _own_residuals(ints[d], k, other)
                _weigh(other, w)
                for t in range(n):
                    own[t] -= other[t]
        for t in range(n):
            z[i * n + t] = _zigzag(own[t])


#: zigzag residuals below this share a pair byte (``PAIR_SMALL**2`` codes); larger ones escape
PAIR_SMALL = 15
#: pair byte codes: ``a * 15 + b`` (both small), ``225 + a`` (``b`` escapes), ``240 + b`` (``a``
#: escapes), 255 (both escape)
ONE_SMALL, OTHER_SMALL, BOTH_ESCAPE = PAIR_SMALL * PAIR_SMALL, PAIR_SMALL * PAIR_SMALL + PAIR_SMALL, 255


@njit(cache=True, nogil=True)
def pack_pairs(z: np.ndarray, codes: np.ndarray, escapes: np.ndarray) -> int:
    """The zigzag residuals ``z`` ``(T,)`` uint32 as pair bytes ``codes`` ``(ceil(T / 2),)``
    uint8 (values ``2 j`` and ``2 j + 1``; a missing last value is 0) and, in order, the
    escaping values less :data:`PAIR_SMALL` into ``escapes`` ``(T,)`` uint32. Returns how many
    escaped. Small residuals are most of a lattice curve's: one byte for two of them lets
    zstd's Huffman stage spend less than a bit per residual."""
    T = z.size
    e = 0
    L = np.uint32(PAIR_SMALL)
    for j in range(codes.size):
        a = z[2 * j]
        b = z[2 * j + 1] if 2 * j + 1 < T else np.uint32(0)
        if a < L and b < L:
            codes[j] = a * L + b
        elif a < L:
            codes[j] = ONE_SMALL + a
            escapes[e] = b - L
            e += 1
        elif b < L:
            codes[j] = OTHER_SMALL + b
            escapes[e] = a - L
            e += 1
        else:
            codes[j] = BOTH_ESCAPE
            escapes[e] = a - L
            escapes[e + 1] = b - L
            e += 2
    return e


#: what :func:`plan_problem` finds wrong with a chunk's plan (index 0: nothing)
PLAN_PROBLEMS = ("", "the decoding order is not a permutation of its curves",
                 "a reference's weight is not one of the 6",
                 "a reference curve is not decoded before the curve it predicts")


@njit(cache=True, nogil=True)
def plan_problem(perm: np.ndarray, orders: np.ndarray, refs: np.ndarray, seconds: np.ndarray) -> int:
    """Index into :data:`PLAN_PROBLEMS` of what is wrong with a chunk's plan (``perm``,
    ``orders``, ``refs``, each ``(C,)``, as :func:`plan_chunk` writes them), 0 when it decodes."""
    C = perm.size
    position = np.full(C, -1, np.int64)
    for i in range(C):
        if perm[i] >= C or position[perm[i]] >= 0:
            return 1
        position[perm[i]] = i
    for c in range(C):
        if (orders[c] >> 2) & 7 >= len(WEIGHTS) or orders[c] >> 5 >= len(WEIGHTS):
            return 2
        for which in range(2):
            d = refs[c] if which == 0 else seconds[c]
            if d != NO_REF and (d >= C or position[d] >= position[c]):
                return 3
    return 0


@njit(cache=True, nogil=True)
def _escape(escapes: np.ndarray, e: int) -> np.uint32:
    """Escaped value ``e`` of the four byte planes ``escapes`` ``(4, count)`` uint8, plus :data:`PAIR_SMALL`."""
    return (np.uint32(escapes[0, e]) | (np.uint32(escapes[1, e]) << np.uint32(8))
            | (np.uint32(escapes[2, e]) << np.uint32(16)) | (np.uint32(escapes[3, e]) << np.uint32(24))) \
        + np.uint32(PAIR_SMALL)


@njit(cache=True, nogil=True)
def unpack_pairs(codes: np.ndarray, escapes: np.ndarray, z: np.ndarray) -> int:
    """Inverse of :func:`pack_pairs`: pair bytes ``codes`` ``(m,)`` uint8 and the escapes as
    four byte planes ``escapes`` ``(4, count)`` uint8 -> the residuals, unzigzagged, into ``z``
    ``(2 m,)`` uint32. Returns how many escapes the pair bytes called for, -1 if more than
    ``count``."""
    L = np.uint32(PAIR_SMALL)
    count = escapes.shape[1]
    e = 0
    for j in range(codes.size):
        code = np.uint32(codes[j])
        if code < ONE_SMALL:
            a, b = code // L, code % L
        else:
            if e + 1 + (code == BOTH_ESCAPE) > count:
                return -1
            if code < OTHER_SMALL:
                a, b = code - np.uint32(ONE_SMALL), _escape(escapes, e)
                e += 1
            elif code < BOTH_ESCAPE:
                a, b = _escape(escapes, e), code - np.uint32(OTHER_SMALL)
                e += 1
            else:
                a, b = _escape(escapes, e), _escape(escapes, e + 1)
                e += 2
        z[2 * j] = _unzigzag(a)
        z[2 * j + 1] = _unzigzag(b)
    return e


@njit(cache=True, nogil=True)
def split_planes(z: np.ndarray, planes: np.ndarray) -> None:
    """``z`` ``(T,)`` uint32 -> its four byte planes ``planes`` ``(4, T)`` uint8, low byte first."""
    for t in range(z.size):
        planes[0, t] = z[t] & np.uint32(0xFF)
        planes[1, t] = (z[t] >> np.uint32(8)) & np.uint32(0xFF)
        planes[2, t] = (z[t] >> np.uint32(16)) & np.uint32(0xFF)
        planes[3, t] = z[t] >> np.uint32(24)


@njit(cache=True, nogil=True)
def unpack_planes(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, z: np.ndarray) -> None:
    """The four byte planes ``p0`` (low bytes) to ``p3``, each ``(T,)`` uint8, of zigzag
    residuals -> ``z[:T]`` uint32, unzigzagged."""
    for t in range(p0.size):
        z[t] = _unzigzag(np.uint32(p0[t]) | (np.uint32(p1[t]) << np.uint32(8)) | (np.uint32(p2[t]) << np.uint32(16))
                         | (np.uint32(p3[t]) << np.uint32(24)))


@njit(cache=True, nogil=True)
def decode_chunk(perm: np.ndarray, orders: np.ndarray, refs: np.ndarray, seconds: np.ndarray, steps: np.ndarray,
                 columns: np.ndarray, ints: np.ndarray, out: np.ndarray) -> None:
    """Inverse of :func:`encode_chunk`: the residuals ``ints`` ``(C, n)`` uint32 (rows in
    decoding order, unzigzagged by :func:`unpack_pairs` or :func:`unpack_planes`) and a checked
    plan (``perm`` a permutation, every reference decoded before its curve) -> in place, the
    integers of each curve, and the values of curve ``c`` in ``out[:, columns[c]]`` of ``out``
    ``(n, curves)`` float32: ordered float bits where ``steps[c]`` is 0 (lossless), else
    ``float32(int32 * steps[c])``."""
    C, n = ints.shape
    bits = out.view(np.uint32)
    position = np.empty(C, np.int64)
    for i in range(C):
        position[perm[i]] = i
    r = np.empty(n, np.uint32)
    for i in range(C):
        c = perm[i]
        k = orders[c] & 3
        x = ints[i]
        for which in range(2):
            d, w = (refs[c], (orders[c] >> 2) & 7) if which == 0 else (seconds[c], orders[c] >> 5)
            if d != NO_REF:
                _own_residuals(ints[position[d]], k, r)
                _weigh(r, w)
                for t in range(n):
                    x[t] += r[t]
        j = columns[c]
        _integrate_out(x, k, steps[c], out[:, j], bits[:, j])


@njit(cache=True, nogil=True)
def _own_residuals(y: np.ndarray, k: int, r: np.ndarray) -> None:
    """``r[t]`` = :func:`_own_residual` ``(y, t, k)`` for every ``t``, in loops that vectorise."""
    n = y.size
    if k == 0:
        r[:] = y
        return
    r[0] = y[0]
    if k == 1:
        for t in range(1, n):
            r[t] = y[t] - y[t - 1]
        return
    if k == 2:
        if n > 1:
            r[1] = y[1] - np.uint32(2) * y[0]
        for t in range(2, n):
            r[t] = y[t] - np.uint32(2) * y[t - 1] + y[t - 2]
        return
    if n > 1:
        r[1] = y[1] - y[0] - _half(y[0])
    for t in range(2, n):
        r[t] = y[t] - y[t - 1] - _half(y[t - 1] - y[t - 2])


@njit(cache=True, nogil=True)
def _weigh(r: np.ndarray, w: int) -> None:
    """In place, ``r[t] = _weighted(r[t], w)``, one loop per weight (so that each vectorises)."""
    n = r.size
    if w == 1:
        for t in range(n):
            r[t] = np.uint32(0) - r[t]
    elif w == 2:
        for t in range(n):
            r[t] = r[t] << np.uint32(1)
    elif w == 3:
        for t in range(n):
            r[t] = np.uint32(0) - (r[t] << np.uint32(1))
    elif w == 4:
        for t in range(n):
            r[t] = np.uint32(np.int32(r[t]) >> 1)
    elif w == 5:
        for t in range(n):
            r[t] = np.uint32(0) - np.uint32(np.int32(r[t]) >> 1)


@njit(cache=True, nogil=True)
def _integrate_out(x: np.ndarray, k: int, step: float, out: np.ndarray, bits: np.ndarray) -> None:
    """In place, own residuals ``x`` of order ``k`` -> the integers they predict, each written
    out as it comes: ``bits[t]`` = its float bits when ``step`` is 0 (``bits`` the uint32 view
    of ``out``), else ``out[t] = float32(int32(x[t]) * step)``."""
    n = x.size
    a, b = np.uint32(0), np.uint32(0)   # the two previous integers
    for t in range(n):
        if k == 0:
            v = x[t]
        elif k == 1:
            v = x[t] + a
        elif k == 2:
            v = x[t] + np.uint32(2) * a - b
        else:
            v = x[t] + a + _half(a - b)
        x[t] = v
        if step == 0.0:
            bits[t] = _float_bits(v)
        else:
            out[t] = np.float32(float(np.int32(v)) * step)
        a, b = v, a


@njit(cache=True, nogil=True)
def curve_ints(values: np.ndarray, steps: np.ndarray, error: float, ints: np.ndarray) -> np.ndarray:
    """The integers each curve of ``values`` ``(F, C)`` float32 is coded as, into ``ints``
    ``(C, F)`` uint32: where ``steps[c] > 0``, the nearest lattice index ``k`` (int32 bits) of
    each value, if every value of the curve is held within ``|float32(k * step) - x| <= error``
    (finite, within int32's range, float32 rounding inside the bound); else (and where the
    step is 0) the ordered float bits. Returns ``(C,)`` bool: which curves are on their lattice."""
    F, C = values.shape
    on = np.zeros(C, np.bool_)
    bits = values.view(np.uint32)
    limit = 2.0 ** 30
    for c in range(C):
        step = steps[c]
        if step > 0.0:
            inverse = 1.0 / step
            bad = 0
            for t in range(F):          # no early exit, so that the loop vectorises; NaN fails every test
                v = float(values[t, c])
                k = np.rint(v * inverse)
                bad |= not (abs(k) <= limit and abs(float(np.float32(k * step)) - v) <= error)
                ints[c, t] = np.uint32(np.int32(k)) if abs(k) <= limit else np.uint32(0)
            on[c] = bad == 0
        if not on[c]:
            for t in range(F):
                ints[c, t] = _ordered(bits[t, c])
    return on


@njit(cache=True, nogil=True)
def curve_ranges(values: np.ndarray, same: np.ndarray, finite: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """One pass over ``values`` ``(F, C)`` float32, per curve ``(C,)``: whether every value has
    the bits of the first (``same``), whether all are finite (``finite``), and the smallest and
    largest (``lo``, ``hi`` float64; meaningful where finite)."""
    F, C = values.shape
    bits = values.view(np.uint32)
    for c in range(C):
        same[c], finite[c] = True, True
        lo[c] = hi[c] = float(values[0, c])
    for t in range(F):
        for c in range(C):
            v = float(values[t, c])
            same[c] &= bits[t, c] == bits[0, c]
            finite[c] &= np.isfinite(v)
            lo[c] = min(lo[c], v)
            hi[c] = max(hi[c], v)


@njit(cache=True, nogil=True)
def within(values: np.ndarray, centre: np.ndarray, error: float, out: np.ndarray) -> None:
    """Whether every value of each curve of ``values`` ``(F, C)`` float32 is within ``error``
    of ``centre[c]`` (float32), into ``out`` ``(C,)`` bool."""
    F, C = values.shape
    out[:] = True
    for t in range(F):
        for c in range(C):
            out[c] &= abs(float(values[t, c]) - float(centre[c])) <= error

