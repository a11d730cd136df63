"""Encodings of the DNA's building blocks, binary and JSON, in one place.

Every field of the data model (:mod:`dnarig.dna.model`) names one :class:`Codec`. A codec knows
how to read its value from a big-endian byte stream, write it back byte for byte, and turn it
into (and back from) the reference's JSON structure. The layer readers and writers are then
generic: they walk the fields of a record in declaration order, which *is* the file order.

Bulk numeric data never goes through Python objects: arrays are read with one
``numpy.frombuffer`` over the (memory-mapped) file and written with one ``tobytes``.
"""

from __future__ import annotations

import dataclasses
import struct
from typing import Any, Callable, Iterable, Optional, Sequence

import numpy as np

from dnarig.dna.bulk import (MappedFields, as_stored, build_mapped, decode_columns, make_records, pack_ragged,
                             read_columns, walk_ragged)
from dnarig.errors import DNAFormatError

_U16 = struct.Struct(">H")
_U32 = struct.Struct(">I")
_I32 = struct.Struct(">i")
_F32 = struct.Struct(">f")


class ReadContext:
    """Options that change how a layer is parsed (file layout, what to skip, whether large
    arrays may stay views of the buffer)."""

    __slots__ = ("layout", "skip", "keep")

    def __init__(self, layout: int = 8, skip: Iterable[str] = (), keep: bool = False) -> None:
        self.layout = layout  # minor version whose field list applies (1..8)
        self.skip = frozenset(skip)  # names of optional field groups not to load
        self.keep = keep  # the buffer outlives the read, unchanged: see MappedFields


class Cursor:
    """A bounds-checked position in a byte buffer; errors name the offset and field."""

    __slots__ = ("buf", "pos", "end", "field", "path", "ctx")

    def __init__(self, buf: Any, *, path: Optional[str] = None, ctx: Optional[ReadContext] = None) -> None:
        self.buf = buf
        self.pos = 0
        self.end = len(buf)
        self.field = ""
        self.path = path
        self.ctx = ctx or ReadContext()

    def fail(self, message: str, offset: Optional[int] = None) -> DNAFormatError:
        return DNAFormatError(message, path=self.path, offset=self.pos if offset is None else offset,
                              field=self.field or None)

    def need(self, n: int) -> None:
        if self.pos + n > self.end:
            raise self.fail(f"expected {n} more byte(s), only {max(self.end - self.pos, 0)} left")

    def seek(self, pos: int) -> None:
        if pos < 0 or pos > self.end:
            raise self.fail(f"expected an offset within the data (<= {self.end}), got {pos}")
        self.pos = pos

    def u8(self) -> int:
        self.need(1)
        v = self.buf[self.pos]
        self.pos += 1
        return int(v)

    def _scalar(self, s: struct.Struct) -> Any:
        pos = self.pos
        if pos + s.size > self.end:
            self.need(s.size)  # raises
        (v,) = s.unpack_from(self.buf, pos)
        self.pos = pos + s.size
        return v

    def u16(self) -> int:
        return self._scalar(_U16)

    def u32(self) -> int:
        return self._scalar(_U32)

    def i32(self) -> int:
        return self._scalar(_I32)

    def f32(self) -> float:
        return self._scalar(_F32)

    def count(self, min_item_size: int) -> int:
        """Read an element count and check that the remaining bytes can hold it."""
        start = self.pos
        if start + 4 > self.end:
            self.need(4)  # raises
        (n,) = _U32.unpack_from(self.buf, start)
        self.pos = start + 4
        left = self.end - self.pos
        if n * max(min_item_size, 1) > left:
            raise self.fail(f"expected a count that fits the {left} byte(s) left "
                            f"({max(min_item_size, 1)} byte(s) per element), got {n}", start)
        return n

    def raw(self, n: int) -> bytes:
        self.need(n)
        b = bytes(self.buf[self.pos:self.pos + n])
        self.pos += n
        return b

    def array(self, dtype: np.dtype) -> np.ndarray:
        """A count-prefixed numeric array, copied out as native-endian (hot path: inlined)."""
        pos = self.pos
        if pos + 4 > self.end:
            raise self.fail("expected an element count, reached the end of the data")
        (n,) = _U32.unpack_from(self.buf, pos)
        nbytes = n * dtype.itemsize
        if pos + 4 + nbytes > self.end:
            raise self.fail(f"expected a count that fits the {self.end - pos - 4} byte(s) left "
                            f"({dtype.itemsize} byte(s) per element), got {n}")
        self.pos = pos + 4 + nbytes
        return np.frombuffer(self.buf, dtype, n, pos + 4).astype(dtype.newbyteorder("="))


# --------------------------------------------------------------------------------------------
# Codecs


class Codec:
    """Binary and JSON encoding of one kind of value."""

    min_size = 0  # smallest binary encoding, used to bound counts before allocating

    def read(self, cur: Cursor) -> Any:
        raise NotImplementedError

    def write(self, out: bytearray, value: Any) -> None:
        raise NotImplementedError

    def to_json(self, value: Any) -> Any:
        return value

    def from_json(self, obj: Any) -> Any:
        return obj

    def default(self) -> Any:
        raise NotImplementedError


class Scalar(Codec):
    """An unsigned/signed integer or float of fixed width."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.struct = {"u16": _U16, "u32": _U32, "i32": _I32, "f32": _F32, "u8": None}[kind]
        self.min_size = 1 if kind == "u8" else self.struct.size

    def read(self, cur: Cursor) -> Any:
        return cur.u8() if self.struct is None else cur._scalar(self.struct)

    def write(self, out: bytearray, value: Any) -> None:
        if self.kind == "u8":
            out.append(int(value) & 0xFF)
        elif self.kind == "f32":
            out += self.struct.pack(float(value))
        else:
            out += self.struct.pack(int(value))

    def to_json(self, value: Any) -> Any:
        if self.kind == "i32":  # stored as its u32 bit pattern, as the reference prints it
            return int(value) & 0xFFFFFFFF
        return np.float32(value) if self.kind == "f32" else int(value)

    def from_json(self, obj: Any) -> Any:
        if self.kind == "i32":
            v = int(obj) & 0xFFFFFFFF
            return v - (1 << 32) if v >= 1 << 31 else v
        return float(np.float32(obj)) if self.kind == "f32" else int(obj)

    def default(self) -> Any:
        return 0.0 if self.kind == "f32" else 0


U8, U16, U32, I32, F32 = (Scalar(k) for k in ("u8", "u16", "u32", "i32", "f32"))


class Wrapped(Codec):
    """A value that JSON wraps in a one-member object (``{"value": x}``)."""

    def __init__(self, inner: Codec, key: str = "value") -> None:
        self.inner, self.key, self.min_size = inner, key, inner.min_size

    def read(self, cur: Cursor) -> Any:
        return self.inner.read(cur)

    def write(self, out: bytearray, value: Any) -> None:
        self.inner.write(out, value)

    def to_json(self, value: Any) -> Any:
        return {self.key: self.inner.to_json(value)}

    def from_json(self, obj: Any) -> Any:
        return self.inner.from_json(obj[self.key])

    def default(self) -> Any:
        return self.inner.default()


def _decode(b: bytes) -> str:
    # The reference treats strings as opaque bytes: keep invalid UTF-8 exactly.
    return b.decode("utf-8", "surrogateescape")


def encode_str(s: str) -> bytes:
    return s.encode("utf-8", "surrogateescape")


class Str(Codec):
    min_size = 4

    def read(self, cur: Cursor) -> str:
        n = cur.count(1)
        return _decode(cur.raw(n))

    def write(self, out: bytearray, value: str) -> None:
        b = encode_str(value)
        out += _U32.pack(len(b))
        out += b

    def default(self) -> str:
        return ""


STR = Str()


class NumArray(Codec):
    """``T[]`` of a numeric type, held as a native-endian numpy array."""

    min_size = 4

    def __init__(self, code: str) -> None:
        self.be = np.dtype(">" + code)
        self.native = self.be.newbyteorder("=")

    def read(self, cur: Cursor) -> np.ndarray:
        return cur.array(self.be)

    def write(self, out: bytearray, value: np.ndarray) -> None:
        a = np.asarray(value)
        out += _U32.pack(a.size)
        out += a.astype(self.be, copy=False).tobytes()

    def to_json(self, value: np.ndarray) -> np.ndarray:
        return np.asarray(value, self.native)

    def from_json(self, obj: Any) -> np.ndarray:
        if self.native.kind == "f":
            return np.asarray(obj, np.float64).astype(self.native).reshape(-1)
        return np.asarray(obj, np.int64).astype(self.native).reshape(-1)

    def default(self) -> np.ndarray:
        return np.zeros(0, self.native)


ARR_U16, ARR_U32, ARR_F32 = NumArray("u2"), NumArray("u4"), NumArray("f4")


#: lists at least this long are decoded in bulk (:func:`read_bulk`); shorter ones element by element
BULK_MIN = 8


class ListOf(Codec):
    """``T[]`` of non-numeric elements (strings, records, nested arrays).

    Long lists of strings, of numeric arrays, or of records made only of numeric arrays are
    decoded in bulk (:func:`read_bulk`); malformed ones are read again element by element, so
    that the error names the exact element and field."""

    min_size = 4

    def __init__(self, elem: Codec) -> None:
        self.elem = elem

    def read(self, cur: Cursor) -> list:
        start = cur.pos
        n = cur.count(self.elem.min_size)
        if n >= BULK_MIN:
            items = read_bulk(cur, self.elem, n)
            if items is not None:
                return items
            cur.pos = start + 4
        read = self.elem.read
        return [read(cur) for _ in range(n)]

    def write(self, out: bytearray, value: Sequence) -> None:
        out += _U32.pack(len(value))
        for v in value:
            self.elem.write(out, v)

    def to_json(self, value: Sequence) -> list:
        return [self.elem.to_json(v) for v in value]

    def from_json(self, obj: Any) -> list:
        return [self.elem.from_json(v) for v in obj]

    def default(self) -> list:
        return []


STR_LIST = ListOf(STR)
U16_MATRIX = ListOf(ARR_U16)


class StrPair(Codec):
    """A (key, value) pair of strings; JSON ``["key", "value"]``."""

    min_size = 8

    def read(self, cur: Cursor) -> tuple:
        return (STR.read(cur), STR.read(cur))

    def write(self, out: bytearray, value: tuple) -> None:
        STR.write(out, value[0])
        STR.write(out, value[1])

    def to_json(self, value: tuple) -> list:
        return [value[0], value[1]]

    def from_json(self, obj: Any) -> tuple:
        return (obj[0], obj[1])


class Columns(Codec):
    """Structure-of-arrays (``xs``, ``ys``, ``zs`` ...) held as one ``(n, k)`` array."""

    def __init__(self, keys: Sequence[str], code: str = "f4") -> None:
        self.keys = tuple(keys)
        self.col = NumArray(code)
        self.min_size = 4 * len(self.keys)

    def read(self, cur: Cursor) -> np.ndarray:
        start, k, buf = cur.pos, len(self.keys), cur.buf
        cur.need(4)
        (n,) = _U32.unpack_from(buf, start)
        step = 4 * (n + 1)
        end = start + k * step
        # the usual case, k equal counts: one (k, n + 1) word block with the count column dropped
        if end <= cur.end and all(_U32.unpack_from(buf, start + c * step)[0] == n for c in range(1, k)):
            cur.pos = end
            block = np.frombuffer(buf, self.col.be, k * (n + 1), start).reshape(k, n + 1)
            return block[:, 1:].T.astype(self.col.native)
        cols = [self.col.read(cur) for _ in self.keys]
        raise cur.fail(f"expected {'/'.join(self.keys)} of equal length, got {[len(c) for c in cols]}", start)

    def write(self, out: bytearray, value: np.ndarray) -> None:
        a = np.asarray(value).reshape(-1, len(self.keys))
        for k in range(len(self.keys)):
            self.col.write(out, a[:, k])

    def to_json(self, value: np.ndarray) -> dict:
        a = np.asarray(value).reshape(-1, len(self.keys))
        return {key: self.col.to_json(a[:, k]) for k, key in enumerate(self.keys)}

    def from_json(self, obj: Any) -> np.ndarray:
        cols = [self.col.from_json(obj[k]) for k in self.keys]
        if any(len(c) != len(cols[0]) for c in cols):
            raise DNAFormatError(f"expected {'/'.join(self.keys)} of equal length")
        return np.stack(cols, axis=1) if cols[0].size else np.zeros((0, len(self.keys)), self.col.native)

    def default(self) -> np.ndarray:
        return np.zeros((0, len(self.keys)), self.col.native)


class StructArray(Codec):
    """``{u16 a; u16 b; ...}[]`` held as one ``(n, k)`` array; JSON a list of objects."""

    min_size = 4

    def __init__(self, keys: Sequence[str]) -> None:
        self.keys = tuple(keys)
        self.be = np.dtype(">u2")

    def read(self, cur: Cursor) -> np.ndarray:
        k = len(self.keys)
        n = cur.count(2 * k)
        a = np.frombuffer(cur.buf, self.be, n * k, cur.pos).astype(np.uint16).reshape(n, k)
        cur.pos += 2 * k * n
        return a

    def write(self, out: bytearray, value: np.ndarray) -> None:
        a = np.asarray(value).reshape(-1, len(self.keys))
        out += _U32.pack(len(a))
        out += a.astype(self.be).tobytes()

    def to_json(self, value: np.ndarray) -> list:
        return [dict(zip(self.keys, map(int, row))) for row in np.asarray(value).reshape(-1, len(self.keys))]

    def from_json(self, obj: Any) -> np.ndarray:
        return np.array([[int(o[k]) for k in self.keys] for o in obj], np.uint16).reshape(-1, len(self.keys))

    def default(self) -> np.ndarray:
        return np.zeros((0, len(self.keys)), np.uint16)


class Tuple(Codec):
    """A fixed group of scalars held as a Python tuple; JSON an object with the given keys."""

    def __init__(self, keys: Sequence[str], elem: Scalar, default: tuple) -> None:
        self.keys, self.elem, self._default = tuple(keys), elem, default
        self.min_size = elem.min_size * len(self.keys)

    def read(self, cur: Cursor) -> tuple:
        return tuple(self.elem.read(cur) for _ in self.keys)

    def write(self, out: bytearray, value: tuple) -> None:
        for v in value:
            self.elem.write(out, v)

    def to_json(self, value: tuple) -> dict:
        return {k: self.elem.to_json(v) for k, v in zip(self.keys, value)}

    def from_json(self, obj: Any) -> tuple:
        return tuple(self.elem.from_json(obj[k]) for k in self.keys)

    def default(self) -> tuple:
        return self._default


# --------------------------------------------------------------------------------------------
# Ragged arrays (per-vertex skin weights, per-face corner lists)


@dataclasses.dataclass(eq=False)
class Ragged:
    """A list of variable-length arrays stored flat: element ``i`` is
    ``values[offsets[i]:offsets[i + 1]]``. ``offsets`` has ``len + 1`` entries (int64)."""

    values: np.ndarray
    offsets: np.ndarray

    @classmethod
    def from_arrays(cls, arrays: Sequence[Any], dtype: Any) -> "Ragged":
        counts = np.fromiter((len(a) for a in arrays), np.int64, len(arrays))
        offsets = np.zeros(len(arrays) + 1, np.int64)
        np.cumsum(counts, out=offsets[1:])
        values = (np.concatenate([np.asarray(a, dtype) for a in arrays]) if len(arrays)
                  else np.zeros(0, dtype))
        return cls(values.astype(dtype, copy=False), offsets)

    @classmethod
    def empty(cls, dtype: Any) -> "Ragged":
        return cls(np.zeros(0, dtype), np.zeros(1, np.int64))

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def __getitem__(self, i: int) -> np.ndarray:
        return self.values[self.offsets[i]:self.offsets[i + 1]]

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    def tolist(self) -> list:
        return [a.tolist() for a in self]

    def take(self, rows: np.ndarray) -> "Ragged":
        """The sub-list of the given element positions, in that order."""
        rows = np.asarray(rows, np.int64)
        counts = self.counts[rows]
        offsets = np.zeros(len(rows) + 1, np.int64)
        np.cumsum(counts, out=offsets[1:])
        return Ragged(self.values[segment_indices(self.offsets[:-1][rows], counts)], offsets)


def segment_indices(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Positions ``starts[i] + 0 .. lengths[i]-1`` for every ``i``, concatenated."""
    offsets = np.zeros(len(lengths) + 1, np.int64)
    np.cumsum(lengths, out=offsets[1:])
    return np.repeat(starts - offsets[:-1], lengths) + np.arange(offsets[-1])


def _bulk_columns(elem: Codec, layout: int) -> Optional[list]:
    """The count-prefixed columns of ``elem`` as ``(name, big-endian dtype)`` (name ``None`` for
    a string or a bare array), or None when it is not made of them alone."""
    if isinstance(elem, Str):
        return [(None, np.dtype("u1"))]
    if type(elem) is NumArray:
        return [(None, elem.be)]
    if type(elem) is Record and not elem.sized:
        specs = [f for f in elem.specs if f.since <= layout]
        if specs and all(type(f.codec) is NumArray and f.skip is None for f in specs):
            return [(f.name, f.codec.be) for f in specs]
    return None


def _strings(data: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> list:
    """The strings at ``data[starts[i]:starts[i] + counts[i]]``: ASCII ones (the usual case)
    decoded in one go and sliced, others one by one as :class:`Str` does."""
    from dnarig.dna.codec_kernels import gather_separated
    blob = np.empty(int(counts.sum()) + len(counts), np.uint8)
    gather_separated(data, starts, counts, blob)
    if not (blob >= 0x80).any():  # ASCII, each string followed by a NUL: split where none holds one
        strings = blob[:-1].tobytes().decode("ascii").split("\0")
        if len(strings) == len(counts):
            return strings
    return [_decode(data[a:a + m].tobytes()) for a, m in zip(starts.tolist(), counts.tolist())]


def read_bulk(cur: Cursor, elem: Codec, n: int) -> Optional[list]:
    """``n`` elements of ``elem`` from the cursor, decoded at once, or None (cursor unmoved past
    the count) when ``elem`` is not made of count-prefixed arrays alone or the data is malformed.

    One compiled walk finds (and bounds-checks) every array; each column is then copied out,
    native-endian, at once (:func:`dnarig.dna.bulk.decode_columns`)."""
    columns = _bulk_columns(elem, cur.ctx.layout)
    if columns is None:
        return None
    try:
        data, starts, counts, end = walk_ragged(cur, n, [d.itemsize for _, d in columns])
    except DNAFormatError:
        return None
    if isinstance(elem, Str):
        cur.pos = end
        return _strings(data, starts[0], counts[0])
    cur.pos = end
    if columns[0][0] is None:
        return decode_columns(data, starts, counts, columns)[1][0]
    cls = elem.cls
    # records built straight from the columns (no __init__) when they hold every field
    mapped = cur.ctx.keep and issubclass(cls, MappedFields) and \
        [name for name, _ in columns] == [f.name for f in dataclasses.fields(cls)]
    keys, split = decode_columns(data, starts, counts, columns, cls._mapped_fields if mapped else ())
    return build_mapped(cls, keys, split) if mapped else make_records(cls, keys, split)


class RaggedList(Codec):
    """A list of records that each hold only ``T[]`` columns (``{weights f32[], joints u16[]}``
    per vertex, ``{layoutIndices u32[]}`` per face), held as one :class:`Ragged` per column.

    Reading walks the element counts and decodes every column in one compiled call
    (:func:`~dnarig.dna.bulk.read_columns`); writing encodes the counts and values straight
    into one preallocated buffer.
    """

    min_size = 4

    def __init__(self, columns: Sequence[tuple[str, str]], build: Callable[..., Any],
                 split: Callable[[Any], Sequence[Ragged]]) -> None:
        self.keys = [k for k, _ in columns]
        self.dtypes = [np.dtype(">" + c) for _, c in columns]
        self.sizes = np.array([d.itemsize for d in self.dtypes], np.int64)
        self.build, self.split = build, split

    def read(self, cur: Cursor) -> Any:
        n = cur.count(4 * len(self.dtypes))
        values, offsets, cur.pos = read_columns(cur, n, self.sizes, self.dtypes)
        return self.build(*[Ragged(v, o) for v, o in zip(values, offsets)])

    def write(self, out: bytearray, value: Any) -> None:
        cols = self.split(value)
        items = [as_stored(col.values[col.offsets[0]:col.offsets[-1]], d) for col, d in zip(cols, self.dtypes)]
        blob, _ = pack_ragged([col.counts for col in cols], items)
        out += _U32.pack(len(cols[0]))
        out += memoryview(blob)

    def to_json(self, value: Any) -> list:
        cols = self.split(value)
        return [{key: col[i] for key, col in zip(self.keys, cols)} for i in range(len(cols[0]))]

    def from_json(self, obj: Any) -> Any:
        return self.build(*[Ragged.from_arrays([np.asarray(o[key], np.float64 if d.kind == "f" else np.int64)
                                                for o in obj], d.newbyteorder("="))
                            for key, d in zip(self.keys, self.dtypes)])

    def default(self) -> Any:
        return self.build(*[Ragged.empty(d.newbyteorder("=")) for d in self.dtypes])


# --------------------------------------------------------------------------------------------
# Records


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """Where a model attribute lives: its JSON name, codec, JSON object group, binary layer."""

    name: str
    json: str
    codec: Codec
    group: tuple = ()
    layer: Optional[str] = None
    since: int = 0  # first layout version (minor) that stores the field
    skip: Optional[str] = None  # ReadContext.skip name that leaves this field (and the rest) unread


def spec(json: str, codec: Codec, *, group: tuple = (), layer: Optional[str] = None, since: int = 0,
         skip: Optional[str] = None, default: Any = dataclasses.MISSING) -> Any:
    """A dataclass field carrying its :class:`FieldSpec` (the name is filled in later)."""
    meta = {"dna": (json, codec, tuple(group), layer, since, skip)}
    if default is not dataclasses.MISSING:
        return dataclasses.field(default=default, metadata=meta)
    return dataclasses.field(default_factory=codec.default, metadata=meta)


def field_specs(cls: type) -> list[FieldSpec]:
    """The ordered :class:`FieldSpec` list of a model dataclass (cached on the class)."""
    cached = cls.__dict__.get("_dna_fields")
    if cached is None:
        cached = [FieldSpec(f.name, *f.metadata["dna"]) for f in dataclasses.fields(cls) if "dna" in f.metadata]
        cls._dna_fields = cached
    return cached


def read_fields(cur: Cursor, obj: Any, specs: Sequence[FieldSpec]) -> None:
    layout, skip = cur.ctx.layout, cur.ctx.skip
    for f in specs:
        if f.since > layout:
            continue
        if f.skip is not None and f.skip in skip:
            break
        cur.field = f.name
        setattr(obj, f.name, f.codec.read(cur))


def write_fields(out: bytearray, obj: Any, specs: Sequence[FieldSpec], layout: int) -> None:
    for f in specs:
        if f.since <= layout:
            f.codec.write(out, getattr(obj, f.name))


def fields_to_json(obj: Any, specs: Sequence[FieldSpec], layout: int) -> dict:
    """The reference's JSON object of these fields, nested by each field's group path."""
    root: dict = {}
    for f in specs:
        if f.since > layout:
            continue
        node = root
        for g in f.group:
            node = node.setdefault(g, {})
        node[f.json] = f.codec.to_json(getattr(obj, f.name))
    return root


def fields_from_json(obj: Any, target: Any, specs: Sequence[FieldSpec], layout: int, where: str) -> None:
    for f in specs:
        if f.since > layout:
            continue
        node = obj
        path = where
        try:
            for g in f.group:
                path += "/" + g
                node = node[g]
            path += "/" + f.json
            value = node[f.json]
        except (KeyError, TypeError):
            raise DNAFormatError(f"expected a member {f.json!r}", field=path) from None
        try:
            setattr(target, f.name, f.codec.from_json(value))
        except DNAFormatError as e:
            raise DNAFormatError(e.reason, field=e.field or path) from None
        except (KeyError, TypeError, ValueError, IndexError, OverflowError) as e:
            raise DNAFormatError(f"expected a value of the right shape and type ({e})", field=path) from None


class Out(bytearray):
    """The output buffer of a binary write; ``layout`` is the target's field-list version."""

    layout = 8


class Record(Codec):
    """A model dataclass encoded as its fields in order; optionally *sized* (``u32`` byte
    length first, or in layout 2.1 an absolute end offset) so that readers can skip it."""

    def __init__(self, cls: type, *, sized: bool = False, end_offset_in_v21: bool = False,
                 rename: Optional[dict] = None) -> None:
        self.cls, self.sized, self.end_offset_in_v21 = cls, sized, end_offset_in_v21
        rename = rename or {}
        self.specs = [dataclasses.replace(f, json=rename.get(f.json, f.json)) for f in field_specs(cls)]
        self.min_size = (4 if sized else 0) + sum(f.codec.min_size for f in self.specs)
        self._unread_cache: dict = {}

    def _unread(self, ctx: ReadContext) -> list:
        """``(name, default, factory)`` of the fields a read under ``ctx`` leaves unset (newer
        than its layout, skipped, or not stored), cached per layout and skip set."""
        key = (ctx.layout, ctx.skip)
        cached = self._unread_cache.get(key)
        if cached is None:
            read: set = set()
            for f in self.specs:
                if f.since > ctx.layout:
                    continue
                if f.skip is not None and f.skip in ctx.skip:
                    break
                read.add(f.name)
            cached = [(f.name, f.default, f.default_factory) for f in dataclasses.fields(self.cls)
                      if f.name not in read]
            self._unread_cache[key] = cached
        return cached

    def read(self, cur: Cursor) -> Any:
        # built without __init__: every field is read or set to its default here
        obj = object.__new__(self.cls)
        for name, default, factory in self._unread(cur.ctx):
            setattr(obj, name, factory() if default is dataclasses.MISSING else default)
        if not self.sized:
            read_fields(cur, obj, self.specs)
            return obj
        field, start = cur.field, cur.pos
        size = cur.u32()
        end = size if (self.end_offset_in_v21 and cur.ctx.layout == 1) else cur.pos + size
        if end > cur.end or end < cur.pos:
            raise cur.fail(f"expected a record size within the data (end <= {cur.end}), got end {end}", start)
        outer_end, cur.end = cur.end, end
        try:
            read_fields(cur, obj, self.specs)
        finally:
            cur.end = outer_end
        cur.field = field
        cur.pos = end
        return obj

    def write(self, out: bytearray, value: Any) -> None:
        layout = getattr(out, "layout", 8)
        if not self.sized:
            write_fields(out, value, self.specs, layout)
            return
        at = len(out)
        out += b"\0\0\0\0"
        write_fields(out, value, self.specs, layout)
        v21 = self.end_offset_in_v21 and layout == 1
        struct.pack_into(">I", out, at, len(out) if v21 else len(out) - at - 4)

    def to_json(self, value: Any) -> dict:
        d = fields_to_json(value, self.specs, 8)
        if self.sized:
            buf = Out()
            self.write(buf, value)
            d = {"size": len(buf) - 4, **d}
        return d

    def from_json(self, obj: Any) -> Any:
        target = self.cls()
        fields_from_json(obj, target, self.specs, 8, "")
        return target

    def default(self) -> Any:
        return self.cls()
