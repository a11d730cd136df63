"""The codec's per-value loops (numba): float32 bits <-> ordered integers, the per-chunk
prediction and its exact integer residuals, and the bounded-error lattice choice.

All integer arithmetic is modulo 2**32 (``uint32``), so every residual is exactly invertible
whatever the input bits (NaN payloads, infinities, -0.0, subnormals). A chunk's values are
stored curve-major as four byte planes (all low bytes, then all second bytes, ...), which is
what zstd compresses best; the decoder reads the planes directly.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: prediction orders: 0 = the value itself, 1 = previous value, 2 = linear extrapolation
ORDERS = (0, 1, 2)


@njit(cache=True, nogil=True)
def ordered_bits(values: np.ndarray) -> np.ndarray:
    """float32 ``(n,)`` -> uint32 ``(n,)`` whose unsigned order is the float order:
    ``+x`` keeps its bits with the top bit set, ``-x`` has all bits flipped (so -0.0 sits just
    below +0.0 and every bit pattern, NaNs included, maps to a distinct integer)."""
    bits = values.view(np.uint32)
    out = np.empty(bits.size, np.uint32)
    for i in range(bits.size):
        b = bits[i]
        out[i] = b ^ np.uint32(0xFFFFFFFF) if b & np.uint32(0x80000000) else b | np.uint32(0x80000000)
    return out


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
def _bit_length(z: np.uint32) -> np.uint64:
    n = np.uint64(0)
    for shift in (16, 8, 4, 2, 1):
        if z >> np.uint32(shift):
            z >>= np.uint32(shift)
            n += np.uint64(shift)
    return n + np.uint64(z)


@njit(cache=True, nogil=True)
def _predict(order: int, p1: np.uint32, p2: np.uint32) -> np.uint32:
    if order == 0:
        return np.uint32(0)
    if order == 1:
        return p1
    return np.uint32(np.uint32(2) * p1 - p2)


@njit(cache=True, nogil=True)
def encode_chunk(ints: np.ndarray, planes: np.ndarray, orders: np.ndarray) -> None:
    """Residuals of one chunk. ``ints`` ``(C, n)`` uint32 (curve-major integers), ``planes``
    ``(4 * C * n,)`` uint8 output, ``orders`` ``(C,)`` uint8 output: per curve the prediction
    order (of :data:`ORDERS`) whose zigzag residuals have the fewest bits in all (a cheap stand-in
    for their coded size). History before the chunk's
    first frame is 0, so a chunk decodes alone."""
    C, n = ints.shape
    total = C * n
    for c in range(C):
        cost0 = cost1 = cost2 = np.uint64(0)
        p1 = np.uint32(0)
        p2 = np.uint32(0)
        for t in range(n):
            v = ints[c, t]
            cost0 += _bit_length(_zigzag(v))
            cost1 += _bit_length(_zigzag(np.uint32(v - p1)))
            cost2 += _bit_length(_zigzag(np.uint32(v - np.uint32(2) * p1 + p2)))
            p2, p1 = p1, v
        best = 0 if cost0 <= min(cost1, cost2) else (1 if cost1 <= cost2 else 2)
        orders[c] = best
        p1 = np.uint32(0)
        p2 = np.uint32(0)
        for t in range(n):
            v = ints[c, t]
            z = _zigzag(np.uint32(v - _predict(best, p1, p2)))
            i = c * n + t
            planes[i] = z & np.uint32(0xFF)
            planes[total + i] = (z >> np.uint32(8)) & np.uint32(0xFF)
            planes[2 * total + i] = (z >> np.uint32(16)) & np.uint32(0xFF)
            planes[3 * total + i] = z >> np.uint32(24)
            p2, p1 = p1, v


@njit(cache=True, nogil=True)
def decode_chunk(planes: np.ndarray, orders: np.ndarray, n: int, ints: np.ndarray) -> None:
    """Inverse of :func:`encode_chunk`: ``planes`` ``(4 * C * n,)`` uint8 and ``orders``
    ``(C,)`` -> ``ints`` ``(C, n)`` uint32."""
    C = orders.size
    total = C * n
    for c in range(C):
        order = orders[c]
        p1 = np.uint32(0)
        p2 = np.uint32(0)
        for t in range(n):
            i = c * n + t
            z = (np.uint32(planes[i]) | (np.uint32(planes[total + i]) << np.uint32(8))
                 | (np.uint32(planes[2 * total + i]) << np.uint32(16))
                 | (np.uint32(planes[3 * total + i]) << np.uint32(24)))
            if order == 0:
                v = _unzigzag(z)
            elif order == 1:
                v = np.uint32(_unzigzag(z) + p1)
            else:
                v = np.uint32(_unzigzag(z) + np.uint32(2) * p1 - p2)
            ints[c, t] = v
            p2, p1 = p1, v


@njit(cache=True, nogil=True)
def curve_values(ints: np.ndarray, steps: np.ndarray, columns: np.ndarray, out: np.ndarray) -> None:
    """Integers ``(C, n)`` uint32 -> float32 ``out[:, columns[c]]`` of ``out`` ``(n, curves)``:
    ordered float bits where ``steps[c]`` is 0 (lossless), else ``float32(int32 * steps[c])``."""
    C, n = ints.shape
    bits = out.view(np.uint32)
    for c in range(C):
        s = steps[c]
        j = columns[c]
        if s == 0.0:
            for t in range(n):
                bits[t, j] = _float_bits(ints[c, t])
        else:
            for t in range(n):
                out[t, j] = np.float32(float(np.int32(ints[c, t])) * s)


@njit(cache=True, nogil=True)
def lattice_indices(x: np.ndarray, step: float, error: float, out: np.ndarray) -> bool:
    """The nearest lattice index of each value of one curve ``x`` ``(F,)`` float32, as int32
    bits in ``out`` ``(F,)`` uint32; returns False (``out`` partly written) when some value
    cannot be held within ``|float32(index * step) - x| <= error`` (non-finite, beyond int32's
    range, or float32 rounding past the bound)."""
    limit = 2.0 ** 30
    for t in range(x.size):
        v = float(x[t])
        if not np.isfinite(v) or abs(v) / step > limit:
            return False
        k = np.rint(v / step)
        if abs(float(np.float32(k * step)) - v) > error:
            return False
        out[t] = np.uint32(np.int32(k))
    return True
