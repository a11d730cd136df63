"""Bulk decoding and encoding of count-prefixed lists (``T[]`` elements one after another).

Where an element starts depends on every count before it, so a list is first walked in one
compiled pass (:mod:`dnarig.dna.codec_kernels`) that bounds-checks every count; its arrays
are then copied out column by column, native-endian, or for :class:`MappedFields` records
left as views of the buffer. Writing packs counts and items into one preallocated buffer.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import TYPE_CHECKING, Any, Optional, Sequence

import numpy as np

if TYPE_CHECKING:
    from dnarig.dna.codecs import Cursor

#: ``walk`` status codes (as :mod:`dnarig.dna.codec_kernels` returns them)
OK, COUNT_CUT, ITEMS_CUT, TAIL_CUT = 0, 1, 2, 3


def walk_ragged(cur: Cursor, n: int, sizes: Sequence[int], tail: int = 0) -> tuple:
    """Walk ``n`` elements from the cursor, each ``len(sizes)`` count-prefixed arrays (items
    of ``sizes[c]`` bytes) then ``tail`` fixed bytes, in one compiled pass bounds-checked
    against ``cur.end`` (so no count is trusted before the bytes behind it are there).

    Returns ``(data, starts, counts, end)``: the buffer as bytes, where each element's items
    of column ``c`` start (``starts[c]``) and how many there are, and where the list ends.
    Raises :class:`DNAFormatError` at the first count the data cannot hold."""
    from dnarig.dna.codec_kernels import walk
    data = np.frombuffer(cur.buf, np.uint8)
    starts, counts, end, status, at, m, c = walk(data, cur.pos, cur.end, n, np.asarray(sizes, np.int64), tail)
    _check_walk(cur, status, at, m, c, sizes, tail)
    return data, starts, counts, end


def read_columns(cur: Cursor, n: int, sizes: np.ndarray, dtypes: Sequence[np.dtype]) -> tuple[list, np.ndarray, int]:
    """:func:`walk_ragged` (no tail) and every column's items copied out native-endian, in one
    compiled call. Returns ``(values, offsets, end)``: per column one array of ``dtypes[c]``
    (big-endian as stored, ``sizes[c]`` bytes each) made native, and ``offsets (k, n + 1)``
    int64 (element ``i``'s items are ``values[c][offsets[c, i]:offsets[c, i + 1]]``)."""
    from dnarig.dna.codec_kernels import walk_gather
    data = np.frombuffer(cur.buf, np.uint8)
    blob, at_column, offsets, end, status, at, m, c = walk_gather(data, cur.pos, cur.end, n, sizes,
                                                                  sys.byteorder == "little")
    _check_walk(cur, status, at, m, c, sizes, 0)
    at_column, totals = at_column.tolist(), offsets[:, n].tolist()
    values = [blob[at_column[c]:at_column[c] + totals[c] * d.itemsize].view(d.newbyteorder("="))
              for c, d in enumerate(dtypes)]
    return values, offsets, end


def _check_walk(cur: Cursor, status: int, at: int, m: int, c: int, sizes: Sequence[int], tail: int) -> None:
    """Raise the :class:`DNAFormatError` of a walk that stopped with ``status``."""
    if status == COUNT_CUT:
        raise cur.fail("expected an element count, reached the end of the data", at)
    if status == ITEMS_CUT:
        raise cur.fail(f"expected {m} element(s) of {sizes[c]} byte(s), past the end of the data", at)
    if status:
        raise cur.fail(f"expected {tail} more byte(s), only {max(cur.end - at, 0)} left", at)


def gather_items(data: np.ndarray, starts: np.ndarray, counts: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """The items of walked elements (``dtype`` big-endian, as stored), copied into one array."""
    from dnarig.dna.codec_kernels import gather
    raw = np.empty(int(counts.sum()) * dtype.itemsize, np.uint8)
    gather(data, starts, counts, dtype.itemsize, raw)
    return raw.view(dtype)


def decode_columns(data: np.ndarray, starts: np.ndarray, counts: np.ndarray, columns: Sequence[tuple],
                   mapped: Sequence[str] = ()) -> tuple[list, list]:
    """``(keys, arrays)``: per column ``(name, big-endian dtype)`` of walked elements, every
    element's array, a view of one native-endian array per column (key ``name``); or, for a
    column named in ``mapped`` that holds at least :data:`MAPPED_MIN_BYTES`, a read-only view
    of its stored bytes in ``data`` (key ``_stored_<name>``, :class:`MappedFields`)."""
    n = starts.shape[1]
    keys, split = [], []
    for c, (name, dtype) in enumerate(columns):
        size = dtype.itemsize
        if name in mapped and int(counts[c].sum()) * size >= MAPPED_MIN_BYTES:
            keys.append("_stored_" + name)
            split.append([data[a:a + m * size].view(dtype) for a, m in zip(starts[c].tolist(), counts[c].tolist())])
            continue
        values = gather_items(data, starts[c], counts[c], dtype).astype(dtype.newbyteorder("="))
        at = np.zeros(n + 1, np.int64)
        counts[c].cumsum(out=at[1:])
        at = at.tolist()
        keys.append(name)
        split.append([values[at[i]:at[i + 1]] for i in range(n)])
    return keys, split


def build_mapped(cls: type, keys: Sequence[str], columns: Sequence[Sequence[Any]]) -> list:
    """Records of ``cls`` (a :class:`MappedFields` dataclass) built without ``__init__`` from
    :func:`decode_columns`, whose ``keys`` cover every field."""
    new = object.__new__
    out = []
    for fields in zip(*columns):
        obj = new(cls)
        obj.__dict__.update(zip(keys, fields))
        out.append(obj)
    return out


#: a column of :class:`MappedFields` values is left in the buffer when it holds this many bytes
MAPPED_MIN_BYTES = 1 << 20


class MappedFields:
    """A model dataclass whose fields named in ``_mapped_fields`` may be held, as read, as
    their stored arrays: read-only big-endian views of the buffer the DNA was read from
    (``ReadContext.keep``), under ``_stored_<name>``. The first read of such a field turns
    it into its native-endian array, which is then an attribute like any other; assigning
    the field drops the stored view. :func:`stored_array` gives the view without converting."""

    _mapped_fields: tuple = ()

    def __getattr__(self, name: str) -> Any:  # called only for attributes not set
        if name in type(self)._mapped_fields:
            held = self.__dict__
            stored = held.get("_stored_" + name)
            if stored is not None:  # converted before the view is dropped: another thread may be here too
                value = held[name] = stored.astype(stored.dtype.newbyteorder("="))
                held.pop("_stored_" + name, None)
                return value
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        if name in type(self)._mapped_fields:
            self.__dict__.pop("_stored_" + name, None)
        object.__setattr__(self, name, value)


def stored_array(obj: Any, name: str) -> Optional[np.ndarray]:
    """The stored (big-endian) view that field ``name`` of a :class:`MappedFields` record is
    still held as, or None when the field is an ordinary attribute."""
    return obj.__dict__.get("_stored_" + name)


def make_records(cls: type, names: Sequence[str], columns: Sequence[Sequence[Any]]) -> list:
    """``cls`` instances (model dataclasses) whose fields ``names`` take the values of
    ``columns`` (one sequence per name, element ``i`` for instance ``i``); fields not named
    keep their defaults."""
    if tuple(names) == tuple(f.name for f in dataclasses.fields(cls)):
        return [cls(*fields) for fields in zip(*columns)]
    out = []
    for fields in zip(*columns):
        obj = cls()
        for name, value in zip(names, fields):
            setattr(obj, name, value)
        out.append(obj)
    return out


def as_stored(a: Any, dtype: np.dtype) -> np.ndarray:
    """``a`` flattened and converted to the big-endian ``dtype`` it is written as."""
    return np.ascontiguousarray(np.asarray(a).reshape(-1).astype(dtype, copy=False))


def pack_ragged(counts: Sequence[Any], items: Sequence[np.ndarray], tail: int = 0) -> tuple:
    """Encode elements of count-prefixed arrays: element ``i`` is, for every column ``c``,
    ``u32 counts[c][i]`` then that many items taken in order from ``items[c]`` (contiguous,
    big-endian), then ``tail`` bytes that the caller fills in. Returns the bytes and where
    each element's tail starts."""
    from dnarig.dna.codec_kernels import scatter
    counts = [np.asarray(c, np.int64) for c in counts]
    for c, w in zip(counts, items):
        if len(c) and (c.min() < 0 or c.sum() != len(w)):
            raise ValueError(f"expected {int(c.sum())} item(s) in runs of non-negative length, got {len(w)}")
    lens = [4 + c * w.itemsize for c, w in zip(counts, items)]
    at = np.zeros(len(counts[0]) + 1, np.int64)
    np.cumsum(sum(lens) + tail, out=at[1:])
    blob = np.empty(int(at[-1]), np.uint8)
    part = at[:-1].copy()
    for c, w, n in zip(counts, items, lens):
        scatter(blob, part, c, w.itemsize, w.view(np.uint8))
        part += n
    return blob, part


