"""``dnarig.read`` and ``dnarig.write``: files in, :class:`~dnarig.dna.model.DNA` out, and back.

The format (binary or JSON) is recognised from the content on reading and chosen by argument
or file suffix on writing. Writes go to a temporary file that is renamed into place, so a
failed write never leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import tempfile
from typing import Any, Iterable, Iterator, Optional, Union

from dnarig.dna.binary import read_binary, write_binary
from dnarig.dna.coordsys import transform_coordinate_system
from dnarig.errors import DNAFormatError
from dnarig.dna.jsonio import read_json, write_json
from dnarig.dna.lods import filter_lods, lod_constraint, remove_unloaded_blend_shapes
from dnarig.dna.model import DNA, FileVersion

#: files read by path keep large joint matrices mapped until first used (not on Windows, where a
#: mapped file cannot be replaced, so writing the DNA back to its own path would fail)
KEEP_MAPPED = os.name != "nt"

PathLike = Union[str, "os.PathLike[str]"]
Source = Union[PathLike, bytes, bytearray, memoryview]


def _is_json(head: bytes) -> bool:
    return head.lstrip()[:1] == b"{"


def read(source: Source, *, layers: "str | Iterable[str]" = "all", max_lod: Optional[int] = None,
         min_lod: Optional[int] = None, lods: Optional[Iterable[int]] = None,
         unknown_layers: str = "preserve", coordinate_system: Any = None) -> DNA:
    """Read a DNA file (binary or JSON, recognised by content) or bytes.

    ``layers``: one of, or a list of, ``"descriptor"``, ``"definition"``, ``"behavior"``,
    ``"geometry"``, ``"geometry_without_blend_shapes"``, ``"rbf"``, ``"twist_swing"``,
    ``"ml"``, ``"joint_behavior_metadata"``, ``"all"``; each pulls in what it depends on.
    Layers not selected are skipped by offset and left ``None``.

    ``max_lod`` (most detailed LOD kept), ``min_lod`` (least detailed) or an explicit
    ``lods`` list keep only those LODs, renumbered from 0 with every index remapped as the
    reference does. ``unknown_layers="ignore"`` drops layers this library does not know and
    blend shape channels driven by controls of layers that were not loaded.

    ``coordinate_system``: ``None`` keeps the stored coordinate system; a
    :class:`~dnarig.dna.coordsys.CoordinateConvention` (or a mapping of its fields, e.g.
    ``{"axes": ("left", "up", "back"), "rotation_sequence": "zyx", "rotation_sign": (-1, 1, -1),
    "face_winding_order": "cw"}``) converts the DNA to it after loading and LOD filtering, as
    :func:`dnarig.dna.coordsys.transform_coordinate_system` does.

    Large joint matrices of a binary file are not copied at once: each group's ``values``
    stays a view of the memory-mapped file (of the ``bytes`` given) until it is first used,
    and :class:`dnarig.Rig` compiles straight from it. Replacing the file (as
    :func:`write` does) is safe meanwhile; truncating it in place is not.
    """
    with _buffer(source) as (buf, path):
        if _is_json(bytes(buf[:64])):
            dna = read_json(bytes(buf), path=path, layers=layers, unknown_layers=unknown_layers)
        else:
            dna = read_binary(buf, path=path, layers=layers, unknown_layers=unknown_layers,
                              mapped=path is not None and KEEP_MAPPED)
        if max_lod is not None or min_lod is not None or lods is not None:
            filter_lods(dna, lod_constraint(dna.lod_count, max_lod=max_lod, min_lod=min_lod, lods=lods))
        if unknown_layers == "ignore":
            remove_unloaded_blend_shapes(dna, buf)
    if coordinate_system is not None:
        transform_coordinate_system(dna, coordinate_system)
    return dna


@contextlib.contextmanager
def _buffer(source: Source) -> Iterator[tuple[Any, Optional[str]]]:
    """The bytes of ``source``: itself, or a read-only memory map of the file it names."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        yield source, None
        return
    path = os.fspath(source)
    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size == 0:
            yield b"", path
            return
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    view = memoryview(mm)
    try:
        yield view, path
    finally:
        try:  # arrays still held as views of the map (MappedFields) keep it open until they go
            view.release()
            mm.close()
        except BufferError:
            pass  # the map is closed when those arrays (or a propagating error's frames) are collected


def to_bytes(dna: DNA, *, version: "str | FileVersion | None" = None, format: str = "binary") -> bytes:
    """The file content of ``dna`` at ``version`` (default: its own), ``binary`` or ``json``."""
    v = dna.version if version is None else FileVersion.parse(version)
    if format == "binary":
        return write_binary(dna, v)
    if format == "json":
        return write_json(dna, v)
    raise ValueError(f"format must be 'binary' or 'json', got {format!r}")


def write(dna: DNA, path: PathLike, *, version: "str | FileVersion | None" = None,
          format: Optional[str] = None) -> None:
    """Write ``dna`` to ``path``, atomically. ``format`` defaults to ``json`` for a ``.json``
    suffix and ``binary`` otherwise; ``version`` (e.g. ``"2.8"``) defaults to the DNA's own."""
    path = os.fspath(path)
    if format is None:
        format = "json" if path.lower().endswith(".json") else "binary"
    data = to_bytes(dna, version=version, format=format)
    atomic_write(path, data)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: PathLike, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path`` and rename it into place."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".dnarig-", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would outlive the rename
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


__all__ = ["read", "write", "to_bytes", "atomic_write", "DNAFormatError"]
