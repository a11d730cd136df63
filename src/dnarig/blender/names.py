"""Blender names for DNA names: Blender keeps at most 63 bytes of a bone, shape-key, vertex-group
or object name, and DNA names can be longer (the synthetic MetaHuman head has 90 to 100 blend
shape channels over 63 characters, by seed).

:class:`NameMap` keeps names that fit as they are and shortens the others with
:func:`dnarig.exchange.names.short_names` (a 54-byte prefix, ``~`` and 8 hexadecimal digits of
the name's SHA-1), so every long name still has its own Blender name, one to one, the same for
every import of the same names and the same as in a ``.glb`` that ``dnarig export`` writes.
"""

from __future__ import annotations

import warnings
from typing import Iterable

from dnarig.errors import DNAWarning
from dnarig.exchange.names import BLENDER_NAME_BYTES, short_names

__all__ = ["NameMap", "BLENDER_NAME_BYTES"]


class NameMap:
    """DNA names -> Blender names, one to one, for one kind of name (``kind`` is for messages).

    ``blender[i]`` is the Blender name of ``names[i]``; :meth:`dna_name` goes back. A warning
    (:class:`dnarig.DNAWarning`) says how many names were shortened, with the first one."""

    def __init__(self, names: Iterable[str], kind: str = "name", warn: bool = True) -> None:
        self.names = [str(n) for n in names]
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"the {kind} names are not unique")
        self.blender: list[str] = short_names(self.names)
        fits = [b == n for b, n in zip(self.blender, self.names)]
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
