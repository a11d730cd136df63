"""Numba kernels behind the bulk list codecs (:mod:`dnarig.dna.bulk`, :mod:`dnarig.dna.codecs`).

Skin weights, face corner lists and blend shape targets are long runs of count-prefixed
big-endian arrays: where an element starts depends on every count before it, so the walk
cannot be one numpy expression, and a Python loop over ~100k counts dominates a head
mesh's read. These loops do it at compiled speed.

This module loads numba, so the codecs import it only when they actually meet such a list
(reading or writing files without geometry never pays for it).
"""

from __future__ import annotations

import sys

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from dnarig.dna.bulk import COUNT_CUT, ITEMS_CUT, OK, TAIL_CUT  # ``walk`` status codes

__all__ = ["walk", "walk_gather", "read_targets", "gather", "gather_separated", "scatter", "load_be_f32"]


@intrinsic
def load_be_f32(typingctx, data, at):  # pragma: no cover - compiled
    """The big-endian float32 stored at byte ``at`` of the ``uint8`` array ``data`` (one
    unaligned 32-bit load, byte-swapped on little-endian machines). Compiled code only; ``at``
    is not bounds-checked."""
    if not (isinstance(data, types.Array) and data.dtype == types.uint8 and isinstance(at, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        offset = context.cast(builder, args[1], signature.args[1], types.intp)
        word = builder.load(builder.bitcast(builder.gep(array.data, [offset]), ir.IntType(32).as_pointer()), align=1)
        if sys.byteorder == "little":
            word = builder.bswap(word)
        return builder.bitcast(word, ir.FloatType())
    return types.float32(data, at), codegen


@njit(cache=True, nogil=True)
def _u32(data: np.ndarray, p: int) -> int:
    """The big-endian ``u32`` at byte ``p``."""
    return (np.int64(data[p]) << 24) | (np.int64(data[p + 1]) << 16) | (np.int64(data[p + 2]) << 8) | data[p + 3]


@njit(cache=True, nogil=True)
def walk(data: np.ndarray, pos: int, end: int, n: int, sizes: np.ndarray, tail: int) -> tuple:
    """Walk ``n`` elements, each ``len(sizes)`` count-prefixed arrays (items of ``sizes[c]``
    bytes) followed by ``tail`` fixed bytes, never reading at or past ``end``.

    Returns ``(starts, counts, pos, status, at, count, column)``: ``starts[c, i]`` is the byte
    where element ``i``'s items of column ``c`` begin, ``pos`` where the walk stopped. On
    ``status != OK`` the data ends inside element ``i``: ``at`` is the offending count's
    offset (``COUNT_CUT``: too few bytes for the count itself; ``ITEMS_CUT``: its ``count``
    items of ``column`` run past ``end``; ``TAIL_CUT``: the tail does not fit)."""
    k = sizes.shape[0]
    starts = np.zeros((k, n), np.int64)
    counts = np.zeros((k, n), np.int64)
    for i in range(n):
        for c in range(k):
            if pos + 4 > end:
                return starts, counts, pos, COUNT_CUT, pos, 0, c
            m = _u32(data, pos)
            if pos + 4 + m * sizes[c] > end:
                return starts, counts, pos, ITEMS_CUT, pos, m, c
            starts[c, i] = pos + 4
            counts[c, i] = m
            pos += 4 + m * sizes[c]
        if pos + tail > end:
            return starts, counts, pos, TAIL_CUT, pos, 0, k
        pos += tail
    return starts, counts, pos, OK, pos, 0, 0


@njit(cache=True, nogil=True)
def walk_gather(data: np.ndarray, pos: int, end: int, n: int, sizes: np.ndarray, swap: bool) -> tuple:
    """:func:`walk` (no tail), then every column's items copied out one after another into
    one byte array, each item byte-reversed when ``swap`` (big-endian to a little-endian
    machine's order). Column ``c`` starts at byte ``at_column[c]`` (a multiple of 8).

    Returns ``(blob, at_column (k + 1,), offsets (k, n + 1), pos, status, at, count, column)``:
    element ``i``'s items of column ``c`` are items ``offsets[c, i]:offsets[c, i + 1]`` of that
    column. On ``status != OK`` as :func:`walk` (``blob`` then empty)."""
    k = sizes.shape[0]
    starts, counts, pos, status, at, m, col = walk(data, pos, end, n, sizes, 0)
    at_column = np.zeros(k + 1, np.int64)
    offsets = np.zeros((k, n + 1), np.int64)
    if status != OK:
        return np.empty(0, np.uint8), at_column, offsets, pos, status, at, m, col
    for c in range(k):
        for i in range(n):
            offsets[c, i + 1] = offsets[c, i] + counts[c, i]
        at_column[c + 1] = at_column[c] + (offsets[c, n] * sizes[c] + 7) // 8 * 8
    blob = np.empty(at_column[k], np.uint8)
    for c in range(k):
        size = sizes[c]
        j = at_column[c]
        for i in range(n):
            a = starts[c, i]
            for b in range(counts[c, i] * size):
                blob[j + b] = data[a + b - b % size + size - 1 - b % size] if swap else data[a + b]
            j += counts[c, i] * size
    return blob, at_column, offsets, pos, status, at, m, col


@njit(cache=True, nogil=True)
def read_targets(data: np.ndarray, pos: int, end: int, n: int) -> tuple:
    """``n`` blend shape targets from byte ``pos``, each ``xs, ys, zs`` (``f32[]`` of one
    length), ``vertexIndices`` (``u32[]``) and a ``u16`` channel, walked and decoded
    native-endian in one pass that never reads at or past ``end``.

    Returns ``(deltas (D, 3) float32, vertices (V,) uint32, channels (n,) uint16,
    delta_counts (n,), vertex_counts (n,), end, ok)``; ``ok`` is False (and nothing else
    valid) where a count runs past ``end`` or ``xs``, ``ys``, ``zs`` differ in length."""
    at = np.empty((4, n), np.int64)
    delta_counts = np.zeros(n, np.int64)
    vertex_counts = np.zeros(n, np.int64)
    n_deltas = n_vertices = 0
    p = pos
    for i in range(n):
        for c in range(4):
            m = _u32(data, p) if p + 4 <= end else -1
            if m < 0 or p + 4 + 4 * m > end or (0 < c < 3 and m != delta_counts[i]):
                return (np.empty((0, 3), np.float32), np.empty(0, np.uint32), np.empty(0, np.uint16),
                        delta_counts, vertex_counts, p, False)
            at[c, i] = p + 4
            p += 4 + 4 * m
            if c == 0:
                delta_counts[i] = m
            elif c == 3:
                vertex_counts[i] = m
        if p + 2 > end:
            return (np.empty((0, 3), np.float32), np.empty(0, np.uint32), np.empty(0, np.uint16),
                    delta_counts, vertex_counts, p, False)
        p += 2
        n_deltas += delta_counts[i]
        n_vertices += vertex_counts[i]
    deltas = np.empty((n_deltas, 3), np.float32)
    vertices = np.empty(n_vertices, np.uint32)
    channels = np.empty(n, np.uint16)
    d = v = 0
    for i in range(n):
        for c in range(3):
            q = at[c, i]
            for k in range(delta_counts[i]):
                deltas[d + k, c] = load_be_f32(data, q + 4 * k)
        d += delta_counts[i]
        q = at[3, i]
        for k in range(vertex_counts[i]):
            vertices[v + k] = _u32(data, q + 4 * k)
        v += vertex_counts[i]
        q += 4 * vertex_counts[i]
        channels[i] = (np.int64(data[q]) << 8) | data[q + 1]
    return deltas, vertices, channels, delta_counts, vertex_counts, p, True


@njit(cache=True, nogil=True)
def gather(data: np.ndarray, starts: np.ndarray, counts: np.ndarray, size: int, out: np.ndarray) -> None:
    """Copy every element's items, as stored, into the byte array ``out``, one after another:
    element ``i`` has ``counts[i]`` items of ``size`` bytes from byte ``starts[i]`` (positions
    already checked by :func:`walk`)."""
    j = 0
    for i in range(starts.shape[0]):
        m = counts[i] * size
        out[j:j + m] = data[starts[i]:starts[i] + m]
        j += m


@njit(cache=True, nogil=True)
def gather_separated(data: np.ndarray, starts: np.ndarray, counts: np.ndarray, out: np.ndarray) -> None:
    """Copy every element's bytes into ``out``, each followed by one zero byte: element ``i``
    is ``counts[i]`` bytes from byte ``starts[i]`` (positions already checked by :func:`walk`)."""
    j = 0
    for i in range(starts.shape[0]):
        m = counts[i]
        out[j:j + m] = data[starts[i]:starts[i] + m]
        out[j + m] = 0
        j += m + 1


@njit(cache=True, nogil=True)
def scatter(blob: np.ndarray, at: np.ndarray, counts: np.ndarray, size: int, items: np.ndarray) -> None:
    """The inverse of :func:`gather`, counts included: element ``i`` is written from byte
    ``at[i]`` as a big-endian ``u32`` count then its ``counts[i]`` items of ``size`` bytes,
    taken in order from the (already big-endian) byte array ``items``."""
    j = 0
    for i in range(at.shape[0]):
        p = at[i]
        c = counts[i]
        for b in range(4):
            blob[p + b] = (c >> (24 - 8 * b)) & 0xFF
        m = c * size
        blob[p + 4:p + 4 + m] = items[j:j + m]
        j += m
