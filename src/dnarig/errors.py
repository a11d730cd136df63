"""The exception hierarchy of dnarig.

Every problem with a DNA file is reported as a :class:`DNAError` subclass that says *where*
(file, byte offset, field) and *what was expected*, so that a pipeline log line is enough to
find the broken byte.
"""

from __future__ import annotations

import os
from typing import Optional


class DNAError(Exception):
    """Base class of every error dnarig raises about DNA data."""


class DNAFormatError(DNAError):
    """Malformed DNA content (the reference's error 202, and everything it does not check)."""

    def __init__(
        self,
        message: str,
        *,
        path: Optional[os.PathLike | str] = None,
        offset: Optional[int] = None,
        field: Optional[str] = None,
    ) -> None:
        self.path = None if path is None else os.fspath(path)
        self.offset = offset
        self.field = field
        self.reason = message
        super().__init__(self._render())

    def _render(self) -> str:
        where = []
        if self.path is not None:
            where.append(str(self.path))
        if self.offset is not None:
            where.append(f"offset {self.offset}")
        if self.field:
            where.append(f"field {self.field}")
        return (": ".join([", ".join(where), self.reason]) if where else self.reason)

    def with_path(self, path: os.PathLike | str) -> "DNAFormatError":
        """Return the same error naming ``path`` (used when bytes came from a file)."""
        return type(self)(self.reason, path=path, offset=self.offset, field=self.field)


class DNASignatureError(DNAFormatError):
    """The data does not start with ``DNA`` (reference error 200)."""


class DNAVersionError(DNAFormatError):
    """Parsed, but the generation is not 2 (reference error 201), or a version cannot be written."""


class DNAValidationError(DNAError):
    """Semantic rules of the format are broken (see :func:`dnarig.dna.validate`)."""

    def __init__(self, problems: list[str], path: Optional[str] = None) -> None:
        self.problems = list(problems)
        self.path = path
        head = f"{path}: " if path else ""
        shown = "; ".join(self.problems[:5])
        more = f" (and {len(self.problems) - 5} more)" if len(self.problems) > 5 else ""
        super().__init__(f"{head}{len(self.problems)} validation problem(s): {shown}{more}")


class ClipError(DNAError):
    """A clip file or a clip's contents are unusable; ``path``, ``row`` and ``column`` say where."""

    def __init__(self, message: str, *, path: Optional[os.PathLike | str] = None, row: Optional[int] = None,
                 column: Optional[str] = None) -> None:
        self.path = None if path is None else os.fspath(path)
        self.row, self.column, self.reason = row, column, message
        where = [p for p in (self.path,
                             None if row is None else f"row {row}",
                             None if column is None else f"column {column!r}") if p]
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


class ClipFormatError(ClipError):
    """A packed clip file (``.dnaclip``) is truncated, corrupt or of an unknown version;
    ``offset`` is the byte where the problem was found."""

    def __init__(self, message: str, *, path: Optional[os.PathLike | str] = None, offset: int = 0) -> None:
        super().__init__(f"offset {offset}: {message}", path=path)
        self.offset, self.reason = offset, message




class AudioError(DNAError):
    """Audio that cannot be used (not a WAV, truncated, empty, unreadable); ``path`` names the file."""

    def __init__(self, message: str, *, path: Optional[os.PathLike | str] = None) -> None:
        self.path = None if path is None else os.fspath(path)
        self.reason = message
        super().__init__(f"{self.path}: {message}" if self.path else message)


class TimingError(DNAError):
    """Phone or viseme timings that cannot be used; ``path`` and ``item`` (0-based entry) say where."""

    def __init__(self, message: str, *, path: Optional[os.PathLike | str] = None, item: Optional[int] = None,
                 field: Optional[str] = None) -> None:
        self.path = None if path is None else os.fspath(path)
        self.item, self.field, self.reason = item, field, message
        where = [p for p in (self.path, None if item is None else f"item {item}",
                             None if field is None else f"field {field!r}") if p]
        super().__init__(f"{', '.join(where)}: {message}" if where else message)

class DNAWarning(UserWarning):
    """Something was dropped or adjusted while converting (e.g. writing an older version)."""


class PacketError(ClipError):
    """A Live Link Face packet (in a capture file or off the network) is unusable; ``packet``
    (0-based) and ``column`` (the packet field) say where."""

    def __init__(self, message: str, *, path: Optional[os.PathLike | str] = None, packet: Optional[int] = None,
                 column: Optional[str] = None) -> None:
        super().__init__(message, path=path, column=column)
        self.packet = packet
        where = [p for p in (self.path, None if packet is None else f"packet {packet}",
                             None if column is None else f"column {column!r}") if p]
        self.args = (f"{', '.join(where)}: {message}" if where else message,)


class EditError(DNAError):
    """An edit command failed (:mod:`dnarig.edit`): names the command index, the op and the problem."""

    def __init__(self, problem: str, *, index: Optional[int] = None, op: Optional[str] = None) -> None:
        self.problem, self.index, self.op = problem, index, op
        where = f"command {index} ({op}): " if index is not None else ""
        super().__init__(where + problem)


class TimelineError(ClipError):
    """A timeline file (:mod:`dnarig.anim.mix`) is unusable: ``path`` names the file and
    ``where`` the JSON path of the bad value (``$.layers[2].mask.regions[0]``)."""

    def __init__(self, message: str, *, path: Optional[os.PathLike | str] = None, where: Optional[str] = None) -> None:
        super().__init__(message, path=path)
        self.where = where
        self.args = (": ".join(p for p in (self.path, where, message) if p),)


class StoreError(DNAError):
    """A bake store (a Zarr v3 store at a path or fsspec URL) cannot be opened or written;
    ``url`` says which."""

    def __init__(self, message: str, *, url: Optional[str] = None) -> None:
        self.url, self.reason = url, message
        super().__init__(f"{url}: {message}" if url else message)
