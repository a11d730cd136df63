"""Numba kernels behind the ragged geometry codecs of :mod:`dnarig.dna.codecs`.

Skin weights, face corner lists and blend shape targets are long runs of count-prefixed
big-endian arrays: where an element starts depends on every count before it, so the walk
cannot be one numpy expression, and a Python loop over ~100k counts dominates a head
mesh's read. These loops do it at compiled speed.

This module loads numba, so the codecs import it only when they actually meet such a list
(reading or writing files without geometry never pays for it).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dnarig.dna.codecs import COUNT_CUT, ITEMS_CUT, OK, TAIL_CUT  # ``walk`` status codes

__all__ = ["walk", "gather", "scatter"]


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
