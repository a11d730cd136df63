"""Fast scanning of numeric CSV text (numba): the big Live Link Face and ARKit-name takes.

:func:`scan_numeric` splits the bytes after the header into lines and cells and parses every
numeric cell, remembering where the first bad cell of each line is, so a reader can name the
row and column of any problem without a second pass. :func:`parse_timecodes` reads Live Link
Face ``HH:MM:SS:FF.fff`` stamps.
"""

from __future__ import annotations

import gzip
import os
import zlib
from dataclasses import dataclass
from typing import Union

import numba as nb
import numpy as np

from dnarig.errors import ClipError

__all__ = ["Scan", "scan_numeric", "parse_timecodes", "read_bytes"]

PathLike = Union[str, os.PathLike]
_COMMA, _LF, _CR, _SPACE, _TAB = 44, 10, 13, 32, 9
GZIP_MAGIC = b"\x1f\x8b"
_POW10 = np.array([10.0 ** k for k in range(23)])


def read_bytes(path: PathLike) -> bytes:
    """The file's bytes, gunzipped when it starts with the gzip magic; a truncated or corrupt
    gzip stream raises :class:`ClipError`."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise ClipError(f"cannot read: {exc.strerror or exc}", path=path) from None
    if data[:2] == GZIP_MAGIC:
        try:
            data = gzip.decompress(data)
        except (EOFError, OSError, zlib.error) as exc:
            raise ClipError(f"broken gzip stream: {exc}", path=path) from None
    return data


@nb.njit(cache=True, nogil=True, inline="always")
def _number(buf, p, q):
    """Parse ``buf[p:q]`` as a decimal number (spaces around it allowed); ``(ok, value)``."""
    while p < q and (buf[p] == _SPACE or buf[p] == _TAB):
        p += 1
    while q > p and (buf[q - 1] == _SPACE or buf[q - 1] == _TAB):
        q -= 1
    if p >= q:
        return False, 0.0
    neg = False
    if buf[p] == 45 or buf[p] == 43:  # - +
        neg = buf[p] == 45
        p += 1
    mant = 0
    digits = 0  # significant digits kept in mant
    scale = 0
    seen = False
    while p < q and 48 <= buf[p] <= 57:
        seen = True
        if digits < 18:
            mant = mant * 10 + (buf[p] - 48)
            if mant:
                digits += 1
        else:
            scale += 1
        p += 1
    if p < q and buf[p] == 46:  # .
        p += 1
        while p < q and 48 <= buf[p] <= 57:
            seen = True
            if digits < 18:
                mant = mant * 10 + (buf[p] - 48)
                scale -= 1
                if mant:
                    digits += 1
            p += 1
    if not seen:
        return False, 0.0
    if p < q and (buf[p] == 101 or buf[p] == 69):  # e E
        p += 1
        eneg = False
        if p < q and (buf[p] == 45 or buf[p] == 43):
            eneg = buf[p] == 45
            p += 1
        if p >= q or not (48 <= buf[p] <= 57):
            return False, 0.0
        e = 0
        while p < q and 48 <= buf[p] <= 57:
            if e < 10000:
                e = e * 10 + (buf[p] - 48)
            p += 1
        scale += -e if eneg else e
    if p != q:
        return False, 0.0
    value = float(mant)
    if 0 < scale <= 22:
        value = value * _POW10[scale]
    elif -22 <= scale < 0:
        value = value / _POW10[-scale]
    elif scale != 0:
        value = value * 10.0 ** scale if scale > 0 else (value / 1e22) / 10.0 ** (-scale - 22)
    return True, -value if neg else value


@nb.njit(cache=True, nogil=True)
def _scan(buf, start, ncols, ntext):
    n = len(buf)
    rows = 0
    i = start
    while i < n:
        j = i
        while j < n and buf[j] != _LF:
            j += 1
        e = j
        if e > i and buf[e - 1] == _CR:
            e -= 1
        if e > i:
            rows += 1
        i = j + 1
    values = np.full((rows, ncols), np.nan)
    cells = np.zeros(rows, np.int64)
    lines = np.zeros(rows, np.int64)
    spans = np.zeros((rows, max(ntext, 1), 2), np.int64)
    bad = np.full(rows, -1, np.int64)
    r = 0
    line = 0
    i = start
    while i < n:
        j = i
        while j < n and buf[j] != _LF:
            j += 1
        line += 1
        e = j
        if e > i and buf[e - 1] == _CR:
            e -= 1
        if e > i:
            lines[r] = line
            c = 0
            p = i
            while True:
                q = p
                while q < e and buf[q] != _COMMA:
                    q += 1
                if c < ntext:
                    spans[r, c, 0] = p
                    spans[r, c, 1] = q
                elif c - ntext < ncols:
                    ok, v = _number(buf, p, q)
                    if ok and np.isfinite(v) and abs(v) <= 3.4028234663852886e38:
                        values[r, c - ntext] = v
                    elif bad[r] < 0:
                        bad[r] = c
                c += 1
                if q >= e:
                    break
                p = q + 1
            cells[r] = c
            r += 1
        i = j + 1
    return values, cells, lines, spans, bad


@dataclass(frozen=True)
class Scan:
    """Scanned lines: ``values (L, ncols)`` float64 (NaN where unparsed), ``cells (L,)`` cells
    per line, ``lines (L,)`` 1-based line numbers in the file, ``spans (L, ntext, 2)`` byte
    ranges of the leading text cells, ``bad (L,)`` index of the first unparsable numeric cell
    (-1: none)."""

    values: np.ndarray
    cells: np.ndarray
    lines: np.ndarray
    spans: np.ndarray
    bad: np.ndarray


def scan_numeric(buf: np.ndarray, start: int, ncols: int, ntext: int = 0, first_line: int = 1) -> Scan:
    """Scan ``buf`` (uint8) from byte ``start``: per non-empty line, ``ntext`` leading text
    cells then ``ncols`` numbers. ``first_line`` is the file line number of ``start``."""
    values, cells, lines, spans, bad = _scan(buf, int(start), int(ncols), int(ntext))
    return Scan(values, cells, lines + (first_line - 1), spans, bad)


@nb.njit(cache=True, nogil=True)
def _timecodes(buf, spans, base):
    """``HH:MM:SS:FF[.fff]`` per span -> seconds (``FF`` counted at ``base`` fps); NaN if bad."""
    out = np.full(len(spans), np.nan)
    for r in range(len(spans)):
        p, q = spans[r, 0], spans[r, 1]
        while p < q and buf[p] == _SPACE:
            p += 1
        while q > p and buf[q - 1] == _SPACE:
            q -= 1
        parts = np.zeros(3)
        k = 0
        ok = True
        while k < 3 and ok:
            s = p
            v = 0
            while p < q and 48 <= buf[p] <= 57:
                v = v * 10 + (buf[p] - 48)
                p += 1
            if p == s or p >= q or buf[p] != 58:  # ':'
                ok = False
                break
            parts[k] = v
            p += 1
            k += 1
        if not ok:
            continue
        good, ff = _number(buf, p, q)
        if not good or ff < 0 or parts[1] >= 60 or parts[2] >= 60:
            continue
        out[r] = parts[0] * 3600.0 + parts[1] * 60.0 + parts[2] + ff / base
    return out


def parse_timecodes(buf: np.ndarray, spans: np.ndarray, base: float = 60.0) -> np.ndarray:
    """Seconds ``(L,)`` float64 of the ``HH:MM:SS:FF.fff`` cells at ``spans (L, 2)`` (NaN for a
    malformed one). ``FF.fff`` counts frames at ``base`` fps whatever the capture rate, as Live
    Link Face writes them."""
    return _timecodes(buf, np.ascontiguousarray(spans, np.int64), float(base))
