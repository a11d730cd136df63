"""Blender names for DNA names: Blender keeps at most 63 bytes of a bone, shape-key, vertex-group
or object name, and DNA names can be longer (the synthetic MetaHuman head has 90 to 100 blend
shape channels over 63 characters, by seed).

:class:`NameMap` keeps names that fit as they are and shortens the others to a 54-byte prefix,
``~`` and 8 hexadecimal digits of the name's SHA-1, so every long name still has its own
Blender name (one to one, the same for every import of the same names) and the prefix keeps it
readable. A clash with another name is resolved by trying the next digest (``sha1(name + "#1")``
and so on).
"""

from __future__ import annotations

import hashlib
import warnings
from typing import Iterable

from dnarig.errors import DNAWarning

__all__ = ["NameMap", "BLENDER_NAME_BYTES"]

#: the longest name Blender stores, in UTF-8 bytes (its ``MAX_NAME`` is 64 with the NUL)
BLENDER_NAME_BYTES = 63
_PREFIX_BYTES = BLENDER_NAME_BYTES - 9


def _prefix(name: str) -> str:
    """The longest prefix of ``name`` whose UTF-8 form fits in the prefix budget."""
    data = name.encode("utf-8")[:_PREFIX_BYTES]
    return data.decode("utf-8", errors="ignore")


class NameMap:
    """DNA names -> Blender names, one to one, for one kind of name (``kind`` is for messages).

    ``blender[i]`` is the Blender name of ``names[i]``; :meth:`dna_name` goes back. A warning
    (:class:`dnarig.DNAWarning`) says how many names were shortened, with the first one."""

    def __init__(self, names: Iterable[str], kind: str = "name", warn: bool = True) -> None:
        self.names = [str(n) for n in names]
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"the {kind} names are not unique")
        fits = [len(n.encode("utf-8")) <= BLENDER_NAME_BYTES for n in self.names]
        taken = {n for n, ok in zip(self.names, fits) if ok}
        self.blender: list[str] = []
        for name, ok in zip(self.names, fits):
            if ok:
                self.blender.append(name)
                continue
            attempt = 0
            while True:
                salt = name if attempt == 0 else f"{name}#{attempt}"
                short = f"{_prefix(name)}~{hashlib.sha1(salt.encode('utf-8')).hexdigest()[:8]}"
                if short not in taken:
                    break
                attempt += 1
            taken.add(short)
            self.blender.append(short)
        self.shortened = {b: n for b, n, ok in zip(self.blender, self.names, fits) if not ok}
        self._back = dict(zip(self.blender, self.names))
        if warn and self.shortened:
            first = next(iter(self.shortened.items()))
            warnings.warn(f"{len(self.shortened)} {kind} names are longer than Blender's {BLENDER_NAME_BYTES} "
                          f"bytes and were shortened (e.g. {first[1]!r} -> {first[0]!r}); the name map keeps "
                          f"them apart", DNAWarning, stacklevel=2)

    def __len__(self) -> int:
        return len(self.names)

    def dna_name(self, blender_name: str) -> str:
        """The DNA name behind a Blender name (KeyError for a name this map did not make)."""
        return self._back[blender_name]

    def index(self, blender_name: str) -> int:
        """Position in the DNA list of the name behind ``blender_name``."""
        return self.blender.index(blender_name)
