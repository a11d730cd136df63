"""Play any clip on any DNA by control name: rename through an optional remap, keep the controls
the target rig has and report the rest.

A remap file is JSON ``{"source control": "target control", ...}`` (GUI or raw names, as the
clip's kind); names it does not list pass unchanged.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Union

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.anim.json_files import read_json
from dnarig.errors import ClipError

__all__ = ["RetargetReport", "retarget", "load_remap"]

PathLike = Union[str, os.PathLike]


@dataclass(frozen=True)
class RetargetReport:
    """``kept``: target controls the clip drives; ``missing``: clip controls (after the remap)
    the target lacks, dropped; ``extra``: target controls the clip does not drive (left at rest)."""

    kept: tuple
    missing: tuple
    extra: tuple

    def as_dict(self) -> dict:
        return {"kept": list(self.kept), "missing": list(self.missing), "extra": list(self.extra)}


def load_remap(path: PathLike) -> dict:
    """A remap file (see the module docstring) as a dict."""
    doc = read_json(path)
    if not isinstance(doc, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in doc.items()):
        raise ClipError('a remap is an object of "source control": "target control"', path=path)
    return doc


def _target_names(rig_or_dna: Any, kind: str) -> list:
    if hasattr(rig_or_dna, "gui_names"):
        return list(rig_or_dna.gui_names if kind == "gui" else rig_or_dna.raw_names)
    d = rig_or_dna.definition
    return list(d.gui_control_names if kind == "gui" else d.raw_control_names)


def retarget(clip: Clip, rig_or_dna: Any, remap: Union[dict, PathLike, None] = None) -> tuple:
    """``(clip, report)``: ``clip`` with its controls renamed by ``remap`` (a dict or a remap
    file) and restricted to those of the target rig or DNA, in the target's order. Two source
    controls renamed onto one target add up. Raises :class:`ClipError` when no control is left."""
    if remap is not None and not isinstance(remap, dict):
        remap = load_remap(remap)
    remap = remap or {}
    target = _target_names(rig_or_dna, clip.kind)
    index = {n: i for i, n in enumerate(target)}
    renamed = [remap.get(n, n) for n in clip.names]
    columns: dict = {}
    for k, name in enumerate(renamed):
        if name in index:
            columns.setdefault(name, []).append(k)
    kept = tuple(n for n in target if n in columns)
    missing = tuple(dict.fromkeys(n for n in renamed if n not in index))
    report = RetargetReport(kept, missing, tuple(n for n in target if n not in columns))
    if not kept:
        raise ClipError(f"none of the clip's {len(clip.names)} {clip.kind} controls is on the target "
                        f"(first missing: {', '.join(missing[:5])})")
    values = np.stack([clip.values[:, columns[n]].sum(axis=1) for n in kept], axis=1)
    return Clip(clip.fps, kept, values, clip.kind), report
