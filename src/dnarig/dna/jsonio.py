"""JSON DNA (``dna-format.md`` 14): the reference ``JSONStreamWriter`` document, lossless.

The writer lays the document out like the reference text (same members, same order, objects
one member per line, arrays inline) with three corrections: the result is always valid JSON,
strings are escaped, and floats are printed as the shortest decimal that reads back to the
identical float32 instead of C's lossy ``%g``. Index offsets and record sizes are the real
values of the binary file the same call would write.

The reader matches members by name, so it takes both the reference's output (6-digit floats,
unescaped strings) and ours, and maps every layer through the same codecs as the binary
reader. Version 2.1, which the reference renders as invalid JSON, is written here as a valid
document of its own (``sections``, ``descriptor``, ``definition``, ``behavior``,
``geometry``, ``footer``); the reference's unlabelled-footer form is accepted on input.
"""

from __future__ import annotations

import base64
import binascii
import json
import re
import struct
from typing import Any, Iterable, Optional

import numpy as np

from dnarig.dna.binary import BY_TAG, KNOWN, resolve_layers, synthesize_pose_controls, write_binary
from dnarig.dna.codecs import (Codec, Columns, ListOf, NumArray, RaggedList, Record, Scalar, Str,
                     StrPair, StructArray, Tuple, Wrapped, fields_from_json, fields_to_json)
from dnarig.errors import DNAFormatError, DNASignatureError, DNAVersionError
from dnarig.dna.model import DNA, Descriptor, FileVersion, LayerEntry

__all__ = ["write_json", "read_json", "format_floats"]

INDENT = "  "
#: the 2.1 section table, in file order (``dna-format.md`` 3.2)
V21_SECTIONS = ("descriptor", "definition", "behavior", "controls", "joints", "blendShapeChannels",
                "animatedMaps", "geometry")
#: JSON members of a 2.1 document that hold layers, with the binary layer each one renders
V21_MEMBERS = (("descriptor", "desc"), ("definition", "defn"), ("behavior", "bhvr"), ("geometry", "geom"))

_SIGNATURE = {"data": {"value": ["D", "N", "A"]}}
_FOOTER = {"data": {"value": ["A", "N", "D"]}}

# --------------------------------------------------------------------------------------------
# Floats

_POW10 = 10.0 ** np.arange(23)  # every power here is exact in float64
_FMT = {p: f"%.{p}g" for p in range(1, 18)}
_NAN, _POS_INF, _NEG_INF = '"NaN"', '"Infinity"', '"-Infinity"'


def _rounded(x: np.ndarray, e: np.ndarray, p: int) -> np.ndarray:
    """``x`` rounded to ``p`` significant digits, as float64, for ``-14 <= e <= 27``
    (``e`` = decimal exponent of ``x``).

    With an exact power of ten on both steps the result is the float64 that parsing the
    rounded decimal gives; only ties closer than float64 resolution can come out differently,
    and :func:`format_floats` verifies every string it keeps anyway.
    """
    k = p - 1 - e
    up = k >= 0
    y = np.empty_like(x)
    s = _POW10[k[up]]
    y[up] = np.rint(x[up] * s) / s
    s = _POW10[-k[~up]]
    y[~up] = np.rint(x[~up] / s) * s
    return y


def format_floats(values: Any, digits: Optional[int] = None) -> list:
    """JSON number text of every float32 in ``values``.

    ``digits=None``: the shortest ``%.6g`` .. ``%.9g`` form that parses (as float64, then cast
    to float32) back to the identical float32; ``-0.0`` is written ``-0.0`` so that it stays
    a float. ``digits=d``: C's ``%.{d}g`` (``6`` is the reference writer's lossy output).
    Non-finite values become the JSON strings ``"NaN"``, ``"Infinity"``, ``"-Infinity"``.
    """
    a = np.ascontiguousarray(values, np.float32).reshape(-1)
    out = np.empty(a.size, object)
    finite = np.isfinite(a)
    if not finite.all():
        out[np.isnan(a)] = _NAN
        out[a == np.inf] = _POS_INF
        out[a == -np.inf] = _NEG_INF
    if digits is not None:
        fmt = _FMT[int(digits)].__mod__
        idx = np.flatnonzero(finite)
        out[idx] = list(map(fmt, a[idx].astype(np.float64).tolist()))
        return out.tolist()
    zero = a == 0
    out[zero & ~np.signbit(a)] = "0"
    out[zero & np.signbit(a)] = "-0.0"
    idx = np.flatnonzero(finite & ~zero)
    if idx.size == 0:
        return out.tolist()
    ar = a[idx]
    x = ar.astype(np.float64)
    with np.errstate(all="ignore"):
        e = np.floor(np.log10(np.abs(x))).astype(np.int64)
    prec = np.full(idx.size, 9, np.int64)
    # Pick the precision numerically over the whole array (exact powers of ten keep this
    # faithful); the rare values of extreme magnitude fall back to trying the strings.
    todo = np.flatnonzero((e >= -14) & (e <= 27))
    for p in (6, 7, 8):
        if todo.size == 0:
            break
        ok = _rounded(x[todo], e[todo], p).astype(np.float32) == ar[todo]
        prec[todo[ok]] = p
        todo = todo[~ok]
    extreme = np.flatnonzero((e < -14) | (e > 27))
    for i in extreme.tolist():
        v = float(x[i])
        for p in (6, 7, 8):
            if np.float32(float(_FMT[p] % v)) == ar[i]:
                prec[i] = p
                break
    strs = np.empty(idx.size, object)
    for p in (6, 7, 8, 9):
        g = np.flatnonzero(prec == p)
        if g.size:
            strs[g] = list(map(_FMT[p].__mod__, x[g].tolist()))
    # Verify every kept string by parsing it; bump the few that fail (9 digits always work).
    while True:
        back = np.fromiter(map(float, strs.tolist()), np.float64, idx.size).astype(np.float32)
        bad = np.flatnonzero(back.view(np.uint32) != ar.view(np.uint32))
        if bad.size == 0:
            break
        prec[bad] += 1
        strs[bad] = [_FMT[int(p)] % v for p, v in zip(prec[bad].tolist(), x[bad].tolist())]
    out[idx] = strs
    return out.tolist()


# --------------------------------------------------------------------------------------------
# Text layout


class _Members(list):
    """An object given as ``(name, value)`` pairs (keeps repeated names, e.g. two layers
    with one key)."""


_KEYS: dict = {}


def _key(name: str) -> str:
    text = _KEYS.get(name)
    if text is None:
        text = _string(name) + ": "
        if len(_KEYS) < 4096:
            _KEYS[name] = text
    return text


def _string(s: str) -> str:
    text = json.dumps(s, ensure_ascii=False)
    if not s.isascii():
        try:
            text.encode("utf-8", "surrogateescape")
        except UnicodeEncodeError:  # a lone surrogate that stands for no byte: escape it
            text = json.dumps(s)
    return text


class _Renderer:
    """Builds the document text; float arrays are formatted together at the end."""

    def __init__(self, indent: str, digits: Optional[int]) -> None:
        self.indent, self.digits = indent, digits
        self.parts: list = []
        self.floats: list = []  # (part index, float32 array, is_scalar)

    def render(self, value: Any) -> str:
        self.value(value, 0)
        if self.floats:
            arrays = [a for _, a, _ in self.floats]
            strs = format_floats(np.concatenate(arrays) if len(arrays) > 1 else arrays[0], self.digits)
            pos, parts = 0, self.parts
            for i, a, scalar in self.floats:
                n = a.size
                parts[i] = strs[pos] if scalar else "[" + ", ".join(strs[pos:pos + n]) + "]"
                pos += n
        return "".join(self.parts)

    def value(self, v: Any, depth: int) -> None:
        parts = self.parts
        if isinstance(v, np.ndarray):
            if v.ndim > 1:
                self.value(list(v), depth)
            elif v.dtype.kind == "f":
                parts.append(None)
                self.floats.append((len(parts) - 1, v.astype(np.float32, copy=False), False))
            elif v.size == 0:
                parts.append("[]")
            else:
                parts.append("[" + ", ".join(map(str, v.tolist())) + "]")
        elif isinstance(v, (dict, _Members)):
            items = v if isinstance(v, _Members) else v.items()
            if not items:
                parts.append("{}")
                return
            pad = "\n" + self.indent * (depth + 1)
            sep = "{" + pad
            for key, x in items:
                parts.append(sep + _key(key))
                self.value(x, depth + 1)
                sep = "," + pad
            parts.append("\n" + self.indent * depth + "}")
        elif isinstance(v, (list, tuple)):
            if len(v) > 8 and type(v[0]) is dict and self.array_records(v, depth):
                return
            parts.append("[")
            for i, x in enumerate(v):
                if i:
                    parts.append(", ")
                self.value(x, depth)
            parts.append("]")
        elif isinstance(v, str):
            parts.append(_string(v))
        elif v is None:
            parts.append("null")
        elif isinstance(v, (bool, np.bool_)):
            parts.append("true" if v else "false")
        elif isinstance(v, (int, np.integer)):
            parts.append(str(int(v)))
        elif isinstance(v, (float, np.floating)):
            parts.append(None)
            self.floats.append((len(parts) - 1, np.array([v], np.float32), True))
        else:
            raise TypeError(f"cannot render {type(v).__name__} as JSON")


    def array_records(self, items: list, depth: int) -> bool:
        """Fast path for long lists of objects whose members are all 1-D arrays (per-vertex
        skin weights, per-face layouts); False (nothing written) for any other list."""
        keys = list(items[0])
        if not keys:
            return False
        for x in items:
            if type(x) is not dict or list(x) != keys or \
                    not all(type(a) is np.ndarray and a.ndim == 1 for a in x.values()):
                return False
        parts, floats = self.parts, self.floats
        pad = "\n" + self.indent * (depth + 1)
        heads = ["{" + pad + _key(keys[0])] + ["," + pad + _key(k) for k in keys[1:]]
        close = "\n" + self.indent * depth + "}"
        first = ["[" + heads[0], ", " + heads[0]]
        for i, x in enumerate(items):
            for j, key in enumerate(keys):
                parts.append(heads[j] if j else first[i > 0])
                a = x[key]
                if a.dtype.kind == "f":
                    parts.append(None)
                    floats.append((len(parts) - 1, a.astype(np.float32, copy=False), False))
                elif a.size:
                    parts.append("[" + ", ".join(map(str, a.tolist())) + "]")
                else:
                    parts.append("[]")
            parts.append(close)
        parts.append("]")
        return True


# --------------------------------------------------------------------------------------------
# Writing


def _index_table(binary: bytes) -> list:
    """``(id, layer_version, offset, size)`` of every entry of a 2.2+ file's layer index."""
    (n,) = struct.unpack_from(">I", binary, 7)
    return [struct.unpack_from(">4I", binary, 11 + 16 * i) for i in range(n)]


def _layer_json(dna: DNA, tag: str, layout: int) -> dict:
    layer = BY_TAG[tag]
    obj = getattr(dna, layer.attr)
    return fields_to_json(obj if obj is not None else layer.cls(), layer.fields, layout)


def _v21_members(dna: DNA, binary: bytes) -> list:
    sections = struct.unpack_from(">8I", binary, 7)
    members = [("sections", dict(zip(V21_SECTIONS, sections)))]
    members += [(name, _layer_json(dna, tag, 1)) for name, tag in V21_MEMBERS]
    # 2.1 meshes start with their absolute end offset instead of their size
    geometry = members[-1][1]
    pos = sections[7] + 4
    meshes = []
    for mesh in geometry["meshes"]:
        pos += 4 + mesh["size"]
        meshes.append({"offset": pos, **{k: v for k, v in mesh.items() if k != "size"}})
    geometry["meshes"] = meshes
    members.append(("footer", _FOOTER))
    return members


def write_json(dna: DNA, version: "FileVersion | str | None" = None, *, digits: Optional[int] = None) -> bytes:
    """The JSON DNA of ``dna`` at ``version`` (default: the DNA's own), UTF-8 encoded.

    The member structure and order are the reference writer's; the index and every sized
    record carry the offsets and sizes of the binary file written at the same version. Floats
    are the shortest exact decimals (``digits=6`` reproduces the reference's lossy ``%g``).
    Layers the version cannot hold are dropped with a :class:`~dnarig.errors.DNAWarning`
    exactly as by the binary writer.
    """
    if digits is not None and not 1 <= digits <= 17:
        raise ValueError(f"digits must be 1..17 (or None for shortest exact), got {digits!r}")
    version = dna.version if version is None else FileVersion.parse(version)
    binary = write_binary(dna, version)  # also validates the version and warns about dropped data
    layout = version.layout
    doc = _Members([("signature", _SIGNATURE),
                    ("version", {"generation": version.generation, "version": version.version})])
    if layout == 1:
        doc += _v21_members(dna, binary)
    else:
        table = _index_table(binary)
        doc.append(("index", {"entries": [{"id": i, "version": v, "offset": o, "size": s}
                                          for i, v, o, s in table]}))
        for ident, lver, offset, size in table:
            key = LayerEntry(ident, lver).key
            layer = KNOWN.get((ident, lver))
            if layer is None:
                doc.append((key, base64.b64encode(binary[offset:offset + size]).decode("ascii")))
            else:
                doc.append((key, _layer_json(dna, layer.tag, layout)))
    text = _Renderer(INDENT, digits).render(doc)
    return text.encode("utf-8", "surrogateescape")


# --------------------------------------------------------------------------------------------
# Parsing the text


class _PairsDict(dict):
    """A parsed object whose names repeat; ``pairs`` keeps every member in order."""

    pairs: list


def _object_pairs(pairs: list) -> dict:
    d = dict(pairs)
    if len(d) != len(pairs):
        d = _PairsDict(pairs)
        d.pairs = pairs
    return d


_FOOTER_RE = re.compile(r'\{\s*"data"\s*:\s*\{\s*"value"\s*:\s*\[\s*"A"\s*,\s*"N"\s*,\s*"D"\s*\]\s*\}\s*\}')
_NONFINITE_RE = re.compile(r'(?<=[\[,:\s])(-?)(nan|inf)(?=[\s,\]\}])')
_TOKEN_RE = re.compile(r'"(?:[^"\\]|\\.)*"\s*:?|[\[\]{},]')


def _repairs(text: str) -> Iterable[str]:
    """Readings of the reference's invalid forms: the unlabelled 2.1 footer, bare nan/inf."""
    fixed = text
    if _NONFINITE_RE.search(fixed):
        fixed = _NONFINITE_RE.sub(lambda m: "NaN" if m.group(2) == "nan" else m.group(1) + "Infinity", fixed)
        yield fixed
    tail_at = max(len(fixed) - 4096, 0)
    found = [m for m in _FOOTER_RE.finditer(fixed, tail_at)]
    if found:
        m = found[-1]
        before = fixed[:m.start()].rstrip()
        if not before.endswith(":"):
            sep = " " if before.endswith((",", "{")) else ", "
            yield before + sep + '"footer": ' + fixed[m.start():]
            yield before + fixed[m.end():]


def _error_location(text: str, pos: int) -> str:
    """The member path (``/defn1.1/jointNames/3``) open at character ``pos``."""
    stack: list = []  # [kind, key or index]
    for m in _TOKEN_RE.finditer(text, 0, pos):
        tok = m.group()
        c = tok[0]
        if c == '"':
            if tok.endswith(":") and stack and stack[-1][0] == "{":
                try:
                    stack[-1][1] = json.loads(tok[:-1].rstrip())
                except ValueError:
                    stack[-1][1] = tok[1:-1]
        elif c in "{[":
            stack.append([c, None if c == "{" else 0])
        elif c in "}]":
            if stack:
                stack.pop()
        elif c == "," and stack:
            frame = stack[-1]
            frame[1] = None if frame[0] == "{" else frame[1] + 1
    return "".join(f"/{k}" for _, k in stack if k is not None) or "/"


def _parse(data: Any, path: Optional[str]) -> tuple:
    """The parsed document and the text it was parsed from (repaired where needed)."""
    if isinstance(data, str):
        text = data[1:] if data.startswith("\ufeff") else data
    else:
        raw = bytes(data)
        if raw.startswith(b"\xef\xbb\xbf"):
            raw = raw[3:]
        text = raw.decode("utf-8", "surrogateescape")
    try:
        return json.loads(text, strict=False), text
    except json.JSONDecodeError as error:
        first = error
    except RecursionError:
        raise DNAFormatError("expected JSON nested less deeply", path=path) from None
    for candidate in _repairs(text):
        try:
            return json.loads(candidate, strict=False), candidate
        except (json.JSONDecodeError, RecursionError):
            continue
    offset = len(text[:first.pos].encode("utf-8", "surrogateescape"))
    raise DNAFormatError(f"expected valid JSON: {first.msg} (line {first.lineno}, column {first.colno})",
                         path=path, offset=offset, field=_error_location(text, first.pos)) from None


# --------------------------------------------------------------------------------------------
# Checking the parsed document against the codecs


def _fail(message: str, path: str) -> DNAFormatError:
    return DNAFormatError(message, field=path or "/")


def _describe(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if v is None:
        return "null"
    if isinstance(v, (int, float)):
        return f"the number {v!r}"
    if isinstance(v, str):
        return f"the string {v[:40]!r}"
    if isinstance(v, dict):
        return "an object"
    if isinstance(v, list):
        return "an array"
    return type(v).__name__


_INT_RANGE = {"u8": (0, 0xFF), "u16": (0, 0xFFFF), "u32": (0, 0xFFFFFFFF), "i32": (-(1 << 31), 0xFFFFFFFF)}
_NONFINITE = {"NaN": float("nan"), "nan": float("nan"), "-nan": float("nan"), "-NaN": float("nan"),
              "Infinity": float("inf"), "inf": float("inf"), "-Infinity": float("-inf"), "-inf": float("-inf")}
_ARRAY_KIND = {"u2": "u16", "u4": "u32"}
_F32_OVERFLOW = float.fromhex("0x1.ffffffp127")  # halfway past the largest float32: rounds to inf


def _float(v: Any, path: str) -> float:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        try:
            with np.errstate(over="ignore"):  # beyond the float32 range reads as infinity, like a cast
                return float(np.float32(float(v)))
        except OverflowError:  # an integer too large even for float64
            return float("inf") if v > 0 else float("-inf")
    if isinstance(v, str) and v in _NONFINITE:
        return _NONFINITE[v]
    raise _fail(f"expected a number, got {_describe(v)}", path)


def _int(v: Any, kind: str, path: str) -> int:
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if not isinstance(v, int) or isinstance(v, bool):
        raise _fail(f"expected an integer, got {_describe(v)}", path)
    lo, hi = _INT_RANGE[kind]
    if not lo <= v <= hi:
        raise _fail(f"expected an integer in {lo}..{hi} ({kind}), got {v}", path)
    return v


def _scalar(v: Any, kind: str, path: str) -> Any:
    return _float(v, path) if kind == "f32" else _int(v, kind, path)


def _numbers(v: Any, dtype: np.dtype, path: str) -> np.ndarray:
    """A JSON array of numbers as a checked numpy array of ``dtype``'s kind."""
    if isinstance(v, np.ndarray):
        return v
    if not isinstance(v, list):
        raise _fail(f"expected an array of numbers, got {_describe(v)}", path)
    if not v:
        return np.zeros(0, dtype)
    try:
        a = np.asarray(v)
    except (ValueError, TypeError, OverflowError):
        a = None
    is_float = dtype.kind == "f"
    if a is None or a.ndim != 1 or a.dtype.kind not in "iuf":
        for i, x in enumerate(v):  # find (and name) the offending element
            if is_float:
                _float(x, f"{path}/{i}")
            else:
                _int(x, _ARRAY_KIND.get(dtype.str[1:], "u32"), f"{path}/{i}")
        return np.array([_float(x, path) for x in v], np.float32)  # non-finite floats given as strings
    if is_float:
        with np.errstate(over="ignore"):
            return a.astype(np.float32)
    kind = _ARRAY_KIND.get(dtype.str[1:], "u32")
    if a.dtype.kind == "f":
        bad = np.flatnonzero(a != np.floor(a))
        if bad.size:
            raise _fail(f"expected an integer, got the number {float(a[bad[0]])!r}", f"{path}/{int(bad[0])}")
    lo, hi = _INT_RANGE[kind]
    bad = np.flatnonzero((a < lo) | (a > hi))
    if bad.size:
        raise _fail(f"expected an integer in {lo}..{hi} ({kind}), got {a[bad[0]]}", f"{path}/{int(bad[0])}")
    return a.astype(dtype)


def _ragged_column_ok(items: list, key: str, dtype: np.dtype) -> bool:
    """Whether member ``key`` of every element is a flat array of valid numbers (one
    vectorised check over all elements; per-vertex data has too many for one at a time)."""
    flat: list = []
    extend = flat.extend
    for x in items:
        if type(x) is not dict:
            return False
        val = x.get(key)
        if type(val) is not list:
            return False
        extend(val)
    if not flat:
        return True
    try:
        a = np.asarray(flat)
    except (ValueError, TypeError, OverflowError):
        return False
    if a.ndim != 1 or a.dtype.kind not in "iuf":
        return False
    if dtype.kind == "f":  # beyond float32 range: the element-wise path casts those quietly
        return a.dtype.kind != "f" or not bool((np.abs(a) >= _F32_OVERFLOW).any())
    if a.dtype.kind == "f" and bool((a != np.floor(a)).any()):
        return False
    lo, hi = _INT_RANGE[_ARRAY_KIND.get(dtype.str[1:], "u32")]
    return not bool(((a < lo) | (a > hi)).any())


def _obj(v: Any, path: str) -> dict:
    if not isinstance(v, dict):
        raise _fail(f"expected an object, got {_describe(v)}", path)
    return v


def _arr(v: Any, path: str) -> list:
    if not isinstance(v, list):
        raise _fail(f"expected an array, got {_describe(v)}", path)
    return v


def _member(obj: dict, key: str, path: str) -> Any:
    try:
        return obj[key]
    except KeyError:
        raise _fail(f"expected a member {key!r}", f"{path}/{key}") from None


def _check(codec: Codec, v: Any, path: str, skip: frozenset) -> Any:
    """Check ``v`` against ``codec``'s JSON form and return it normalised (numeric arrays as
    numpy arrays, numbers as Python numbers), ready for ``codec.from_json``."""
    if isinstance(codec, NumArray):
        return _numbers(v, codec.native, path)
    if isinstance(codec, Scalar):
        return _scalar(v, codec.kind, path)
    if isinstance(codec, Str):
        if not isinstance(v, str):
            raise _fail(f"expected a string, got {_describe(v)}", path)
        return v
    if isinstance(codec, Record):
        return _check_fields(v, codec.specs, 8, path, skip)
    if isinstance(codec, ListOf):
        items = _arr(v, path)
        elem = codec.elem
        for i, x in enumerate(items):
            items[i] = _check(elem, x, f"{path}/{i}", skip)
        return items
    if isinstance(codec, Wrapped):
        obj = _obj(v, path)
        obj[codec.key] = _check(codec.inner, _member(obj, codec.key, path), f"{path}/{codec.key}", skip)
        return obj
    if isinstance(codec, StrPair):
        pair = _arr(v, path)
        if len(pair) != 2 or not all(isinstance(s, str) for s in pair):
            raise _fail("expected a pair of strings [\"key\", \"value\"]", path)
        return pair
    if isinstance(codec, Columns):
        obj = _obj(v, path)
        for key in codec.keys:
            obj[key] = _numbers(_member(obj, key, path), codec.col.native, f"{path}/{key}")
        lengths = [len(obj[key]) for key in codec.keys]
        if len(set(lengths)) > 1:
            raise _fail(f"expected {'/'.join(codec.keys)} of equal length, got {lengths}", path)
        return obj
    if isinstance(codec, StructArray):
        for i, x in enumerate(_arr(v, path)):
            row = _obj(x, f"{path}/{i}")
            for key in codec.keys:
                row[key] = _int(_member(row, key, f"{path}/{i}"), "u16", f"{path}/{i}/{key}")
        return v
    if isinstance(codec, Tuple):
        obj = _obj(v, path)
        for key in codec.keys:
            obj[key] = _scalar(_member(obj, key, path), codec.elem.kind, f"{path}/{key}")
        return obj
    if isinstance(codec, RaggedList):
        items = _arr(v, path)
        columns = list(zip(codec.keys, (d.newbyteorder("=") for d in codec.dtypes)))
        if all(_ragged_column_ok(items, key, dtype) for key, dtype in columns):
            return items  # checked in bulk; the codec converts the lists as they are
        for i, x in enumerate(items):  # find (and name) the offending element
            row = _obj(x, f"{path}/{i}")
            for key, dtype in columns:
                row[key] = _numbers(_member(row, key, f"{path}/{i}"), dtype, f"{path}/{i}/{key}")
        return items
    return v  # a codec kind this checker does not know: left to its own from_json


def _check_fields(v: Any, specs: list, layout: int, path: str, skip: frozenset) -> dict:
    """Check (in place) the members of one record; fields at and after a skipped group take
    their defaults, as the binary reader leaves them unread."""
    root = _obj(v, path)
    skipping = False
    for f in specs:
        if f.since > layout:
            continue
        if f.skip is not None and f.skip in skip:
            skipping = True
        node, where = root, path
        for g in f.group:
            where += "/" + g
            if skipping:
                if not isinstance(node.get(g), dict):
                    node[g] = {}
                node = node[g]
            else:
                node = _obj(_member(node, g, where[:-len(g) - 1]), where)
        if skipping:
            node[f.json] = f.codec.to_json(f.codec.default())
            continue
        node[f.json] = _check(f.codec, _member(node, f.json, where), f"{where}/{f.json}", skip)
    return root


def _load_fields(member: Any, target: Any, specs: list, layout: int, where: str, skip: frozenset) -> None:
    _check_fields(member, specs, layout, where, skip)
    fields_from_json(member, target, specs, layout, where)


# --------------------------------------------------------------------------------------------
# Reading


def _signature(doc: dict) -> None:
    sig = doc.get("signature")
    chars = None
    try:
        value = sig["data"]["value"]
        if isinstance(value, list) and all(isinstance(c, str) for c in value):
            chars = "".join(value)
        elif isinstance(value, str):
            chars = value
    except (KeyError, TypeError):
        pass
    if chars != "DNA":
        got = "nothing" if sig is None else (repr(chars) if chars is not None else _describe(sig))
        raise DNASignatureError(f"expected the signature \"DNA\", got {got}", field="/signature")


def _version(doc: dict) -> FileVersion:
    ver = _obj(_member(doc, "version", ""), "/version")
    generation = _int(_member(ver, "generation", "/version"), "u16", "/version/generation")
    minor = _int(_member(ver, "version", "/version"), "u16", "/version/version")
    return FileVersion(generation, minor)


def _optional_u32(v: Any) -> Optional[int]:
    ok = isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 0xFFFFFFFF
    return v if ok else None


def _nth_member(doc: dict, key: str, n: int) -> Any:
    """The ``n``-th member called ``key`` (layers with one key appear once per entry)."""
    if isinstance(doc, _PairsDict):
        same = [v for k, v in doc.pairs if k == key]
        if len(same) > n:
            return same[n]
    return _member(doc, key, "")


def _layer_target(dna: DNA, attr: str, cls: type) -> Any:
    obj = getattr(dna, attr)
    if obj is None:
        obj = cls()
        setattr(dna, attr, obj)
    return obj


def _index_entries(doc: dict) -> list:
    index = _obj(_member(doc, "index", ""), "/index")
    entries = []
    for i, raw in enumerate(_arr(_member(index, "entries", "/index"), "/index/entries")):
        where = f"/index/entries/{i}"
        e = _obj(raw, where)
        ident = _int(_member(e, "id", where), "u32", where + "/id")
        lver = _int(_member(e, "version", where), "u32", where + "/version")
        # offset/size are informational: where the binary twin holds the layer
        entries.append(LayerEntry(ident, lver, offset=_optional_u32(e.get("offset")),
                                  size=_optional_u32(e.get("size"))))
    return entries


def _read_indexed(doc: dict, text: str, dna: DNA, flags: frozenset, unknown_layers: str,
                  skip: frozenset) -> None:
    entries = _index_entries(doc)
    keys = [e.key for e in entries]
    if len(set(keys)) < len(keys):  # one key per entry: parse again keeping repeated members
        doc = json.loads(text, strict=False, object_pairs_hook=_object_pairs)
    seen: dict = {}
    layout = dna.version.layout
    for entry, key in zip(entries, keys):
        ident, lver = entry.id, entry.layer_version
        n = seen.get(key, 0)
        seen[key] = n + 1
        layer = KNOWN.get((ident, lver))
        if layer is None:
            if unknown_layers != "preserve":
                continue
            blob = _nth_member(doc, key, n)
            if not isinstance(blob, str):
                raise _fail(f"expected the layer's bytes as a base64 string, got {_describe(blob)}", "/" + key)
            try:
                entry.blob = base64.b64decode(blob, validate=True)
            except (binascii.Error, ValueError) as error:
                raise _fail(f"expected base64 text ({error})", "/" + key) from None
            dna.layers.append(entry)
            continue
        dna.layers.append(entry)
        if layer.selection not in flags:
            continue
        member = _nth_member(doc, key, n)
        _load_fields(member, _layer_target(dna, layer.attr, layer.cls), layer.fields, layout, "/" + key, skip)


def _read_v21(doc: dict, dna: DNA, flags: frozenset, skip: frozenset) -> None:
    for name, tag in V21_MEMBERS:
        layer = BY_TAG[tag]
        if tag != "desc" and layer.selection not in flags:
            continue
        member = _member(doc, name, "")
        _load_fields(member, _layer_target(dna, layer.attr, layer.cls), layer.fields, 1, "/" + name, skip)


def read_json(data: Any, path: Optional[str] = None, layers: "str | Iterable[str] | None" = "all",
              unknown_layers: str = "preserve") -> DNA:
    """Parse a JSON DNA (the reference's or ours) from ``data`` (bytes or str).

    ``layers`` selects what to load like the binary reader (unselected layers stay
    ``None``); ``unknown_layers="ignore"`` drops layers this library does not know. The
    layer index is rebuilt from the document's ``index`` (offsets and sizes are ignored),
    and RBF pose controls are synthesised for files that have none.
    """
    if unknown_layers not in ("preserve", "ignore"):
        raise ValueError(f"unknown_layers must be 'preserve' or 'ignore', got {unknown_layers!r}")
    flags = resolve_layers(layers)
    skip = frozenset() if "blend_shapes" in flags else frozenset({"blend_shapes"})
    try:
        doc, text = _parse(data, path)
        if not isinstance(doc, dict):
            raise _fail(f"expected a JSON object at the top level, got {_describe(doc)}", "/")
        _signature(doc)
        version = _version(doc)
        if version.generation != 2:
            raise DNAVersionError(f"expected file format generation 2, got {version}", field="/version/generation")
        dna = DNA(version=version, descriptor=Descriptor())
        if version.layout == 1:
            _read_v21(doc, dna, flags, skip)
        else:
            _read_indexed(doc, text, dna, flags, unknown_layers, skip)
        if "rbf" in flags:
            synthesize_pose_controls(dna)
        return dna
    except DNAFormatError as error:
        if error.path is None and path is not None:
            raise error.with_path(path) from None
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError, RecursionError) as error:
        raise DNAFormatError(f"malformed JSON DNA ({type(error).__name__}: {error})", path=path) from None
