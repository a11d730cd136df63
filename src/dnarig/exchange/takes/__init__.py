"""Performance takes from files: :func:`read_take` reads Live Link Face CSVs and UDP packet
captures, ARKit-name CSV/JSON, Audio2Face JSON, OpenFace 2 and py-feat CSVs (gzipped or not)
into a :class:`dnarig.anim.take.Take`; ``format="auto"`` sniffs which."""

from __future__ import annotations

import os
from typing import Optional, Union

from dnarig.errors import ClipError
from dnarig.anim.take import Take
from dnarig.exchange.takes.arkit import read_a2f, read_arkit_csv, read_arkit_json
from dnarig.exchange.takes.facs import OPENFACE_AU, PYFEAT_AU, read_openface, read_pyfeat
from dnarig.exchange.takes.livelinkface import CSV_HEADER_START, decode_packet, read_livelinkface_csv, read_llv, sniff_llv
from dnarig.exchange.takes.scan import read_bytes

__all__ = ["read_take", "sniff", "FORMATS", "decode_packet"]

PathLike = Union[str, os.PathLike]
#: ``format=`` values of :func:`read_take` (and ``dnarig take --format``)
FORMATS = ("auto", "livelinkface", "llv", "arkit", "a2f", "openface", "pyfeat")


def sniff(data: bytes) -> Optional[str]:
    """The format of ``data`` (gunzipped), or ``None``."""
    head = data[:4096].lstrip(b"\xef\xbb\xbf").lstrip()
    if head[:1] in (b"{", b"["):
        return "a2f" if b'"facsNames"' in data[:1 << 16] and b'"weightMat"' in data else "arkit"
    if sniff_llv(data):
        return "llv"
    try:
        first = head.split(b"\n", 1)[0].decode("utf-8")
    except UnicodeDecodeError:
        return None
    if first.startswith(CSV_HEADER_START):
        return "livelinkface"
    cells = [c.strip() for c in first.split(",")]
    if any(OPENFACE_AU.match(c) for c in cells):
        return "openface"
    if any(PYFEAT_AU.match(c) for c in cells):
        return "pyfeat"
    return "arkit" if len(cells) > 1 else None


def read_take(path: PathLike, format: str = "auto", *, fps: Optional[float] = None) -> Take:
    """Read the take at ``path`` (gzip read transparently). ``format`` is one of
    :data:`FORMATS`; ``fps`` sets the capture rate of formats whose stamps are frame numbers
    (ARKit-name, Audio2Face, OpenFace, py-feat; default 30 or the file's). Malformed input
    raises :class:`ClipError` naming the file, row or packet, and column."""
    if format not in FORMATS:
        raise ClipError(f"unknown take format {format!r}: expected one of {', '.join(FORMATS)}", path=path)
    data = read_bytes(path)
    if not data.strip():
        raise ClipError("empty file: a zero-length take", path=path)
    kind = sniff(data) if format == "auto" else format
    if kind is None:
        raise ClipError("not a take format dnarig knows (Live Link Face CSV or packets, ARKit-name CSV/JSON, "
                        "Audio2Face JSON, OpenFace or py-feat CSV)", path=path)
    if kind == "livelinkface":
        return read_livelinkface_csv(path, data)
    if kind == "llv":
        return read_llv(path, data)
    if kind == "arkit":
        head = data.lstrip(b"\xef\xbb\xbf").lstrip()[:1]
        return (read_arkit_json if head in (b"{", b"[") else read_arkit_csv)(path, data, fps)
    return {"a2f": read_a2f, "openface": read_openface, "pyfeat": read_pyfeat}[kind](path, data, fps)
