"""The inputs of a bake: DNAs (bytes, SHA-256, parsed definition) and takes, either control clips
(``.csv``, ``.json``, ``.npz``, ``.dnaclip``) or any performance take ``dnarig take`` reads,
restricted to (or mapped onto) each DNA's controls by name."""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

from dnarig.anim.clip import Clip
from dnarig.anim.take import Take
from dnarig.errors import ClipError

__all__ = ["Character", "load_character", "load_take", "clip_for", "stem"]

_CLIP_ONLY = (".npz", ".dnaclip")


@dataclass(frozen=True)
class Character:
    """A DNA to bake onto: its file, bytes, SHA-256 (hex) and the DNA read for evaluation."""

    path: str
    data: bytes
    sha256: str
    dna: Any

    @property
    def stem(self) -> str:
        return stem(self.path)


def stem(path: Union[str, os.PathLike]) -> str:
    """A file's name without its extensions (``take.csv.gz`` -> ``take``)."""
    name = Path(path).name
    return name.split(".", 1)[0] or name


def load_character(path: str) -> Character:
    """Read the DNA at ``path`` (raises :class:`dnarig.errors.DNAError` when it is unusable)."""
    from dnarig.bake.tasks import EVALUATION_LAYERS
    from dnarig.dna.io import read
    data = Path(path).read_bytes()
    return Character(path, data, hashlib.sha256(data).hexdigest(), read(data, layers=EVALUATION_LAYERS))


def load_take(path: str) -> Union[Clip, Take]:
    """A clip file, or else a performance take; raises :class:`ClipError` when it is neither."""
    from dnarig.exchange.clip_files import read_clip
    from dnarig.exchange.takes import read_take
    if Path(path).suffix.lower() in _CLIP_ONLY:
        return read_clip(path)
    try:
        return read_clip(path)
    except ClipError as clip_error:
        try:
            return read_take(path)
        except ClipError as take_error:
            if Path(path).suffix.lower() in (".csv", ".json"):
                raise ClipError(f"neither a clip ({clip_error.reason}) nor a take ({take_error.reason})",
                                path=path) from None
            raise


def clip_for(source: Union[Clip, Take], dna: Any) -> tuple[Clip, list[str]]:
    """The clip of ``source`` for ``dna`` and the names it ignores: a clip keeps the controls the
    DNA has (the others are listed); a take is mapped by :func:`dnarig.anim.map_take` (the
    controls its mapping drives that the DNA lacks are listed)."""
    if isinstance(source, Take):
        from dnarig.anim.mapping import gui_ranges, map_take, plan_mapping
        clip = map_take(source, dna)
        return clip, list(plan_mapping(source.names, gui_ranges(dna)[0], None).missing)
    known = set(dna.definition.gui_control_names if source.kind == "gui" else dna.definition.raw_control_names)
    keep = [i for i, n in enumerate(source.names) if n in known]
    ignored = [n for n in source.names if n not in known]
    if not keep:
        raise ClipError(f"none of the clip's {len(source.names)} {source.kind} controls is on this DNA")
    return Clip(source.fps, [source.names[i] for i in keep], source.values[:, keep], source.kind), ignored
