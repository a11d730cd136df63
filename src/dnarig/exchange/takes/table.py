"""Small CSV tables with text and numeric columns (ARKit-name, OpenFace and py-feat files),
read with the :mod:`csv` module so every problem names its line and column."""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from typing import Union

import numpy as np

from dnarig.errors import ClipError

__all__ = ["Table", "read_table", "MISSING"]

PathLike = Union[str, os.PathLike]
#: cells read as a missing value (a frame without a face), not as an error
MISSING = ("", "nan", "NaN", "NAN", "None", "null", "NA")
_F32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True)
class Table:
    """``header`` names, ``rows`` of cells and ``lines`` (1-based file line of each row)."""

    path: str
    header: list
    rows: list
    lines: list

    def has(self, name: str) -> bool:
        return name in self.header

    def numbers(self, names: list) -> np.ndarray:
        """Columns ``names`` as ``(rows, len(names))`` float64; missing cells are NaN, anything
        else unparsable or out of float32 range raises :class:`ClipError` naming row and column."""
        idx = [self.header.index(n) for n in names]
        out = np.empty((len(self.rows), len(idx)))
        for r, row in enumerate(self.rows):
            for k, c in enumerate(idx):
                cell = row[c].strip()
                if cell in MISSING:
                    out[r, k] = np.nan
                    continue
                try:
                    v = float(cell)
                except ValueError:
                    raise ClipError(f"{cell[:40]!r} is not a number", path=self.path, row=self.lines[r],
                                    column=names[k]) from None
                if not abs(v) <= _F32_MAX:
                    raise ClipError(f"{cell[:40]!r} is not a finite float32 number", path=self.path,
                                    row=self.lines[r], column=names[k])
                out[r, k] = v
        return out


def read_table(path: PathLike, data: bytes) -> Table:
    """Parse ``data`` as CSV with a header row; every row must have the header's width."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ClipError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
    header, rows, lines = None, [], []
    try:
        for cells in reader:
            if not cells or all(not c.strip() for c in cells):
                continue
            if header is None:
                header = [c.strip() for c in cells]
                if len(set(header)) != len(header) or any(not h for h in header):
                    raise ClipError("the header names a column twice or has an empty name",
                                    path=path, row=reader.line_num)
                continue
            if len(cells) != len(header):
                column = header[len(cells)] if len(cells) < len(header) else None
                raise ClipError(f"expected {len(header)} cells like the header, got {len(cells)}",
                                path=path, row=reader.line_num, column=column)
            rows.append(cells)
            lines.append(reader.line_num)
    except csv.Error as exc:
        raise ClipError(f"malformed CSV: {exc}", path=path, row=reader.line_num) from None
    if header is None:
        raise ClipError("empty file: no header row", path=path)
    if not rows:
        raise ClipError("no frames after the header", path=path)
    return Table(os.fspath(path), header, rows, lines)
