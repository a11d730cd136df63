"""Source curves onto a rig's GUI controls: the mapping table and :func:`map_take`.

The table is data (JSON, ``format: "dnarig-take-mapping/1"``): an ordered list of groups, each
``{"name", "kind": "unipolar" | "bipolar", "curves": {source curve: {GUI control: gain}}}``,
and optionally ``"head": {"joint", "yaw", "pitch", "roll"}``: the joint the take's head angles
(those curves) turn, see :mod:`dnarig.anim.head`.
A control's value is the sum of ``gain * calibrated curve`` over the entries of the *first*
group that has a curve in the take driving it; later groups are fall-backs (the FACS units
drive only what no ARKit shape in the take drives, the eye angles only eyes without
``eyeLook*`` shapes). Source names match case-insensitively. The bundled table is
``dnarig/anim/data/metahuman_mapping.json``; pass your own file as ``mapping=``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.anim.json_files import read_json
from dnarig.errors import ClipError
from dnarig.anim.calibration import calibrate
from dnarig.anim.filters import apply_filter
from dnarig.anim.take import Take

__all__ = ["Mapping", "MappingPlan", "load_mapping", "default_mapping", "plan_mapping", "map_take",
           "gui_ranges", "DEFAULT_MAPPING", "MAPPING_FORMAT"]

PathLike = Union[str, os.PathLike]
MAPPING_FORMAT = "dnarig-take-mapping/1"
DEFAULT_MAPPING = Path(__file__).with_name("data") / "metahuman_mapping.json"
KINDS = ("unipolar", "bipolar")


@dataclass(frozen=True)
class Group:
    name: str
    kind: str
    curves: dict  # lower-case source name -> (source name, {control: gain})


@dataclass(frozen=True)
class Mapping:
    """A parsed mapping table (see the module docstring); ``path`` where it came from."""

    groups: tuple
    path: Optional[str] = None
    #: ``(joint, (yaw curve, pitch curve, roll curve))`` the head angles turn, or None
    head: Optional[tuple] = None

    def entries(self) -> list:
        """Every ``(group, source curve, {control: gain})`` in table order."""
        return [(g.name, src, dict(targets)) for g in self.groups for src, targets in g.curves.values()]

    @classmethod
    def from_dict(cls, doc: Any, path: Optional[PathLike] = None) -> "Mapping":
        where = {"path": None if path is None else os.fspath(path)}
        if not isinstance(doc, dict) or not isinstance(doc.get("groups"), list):
            raise ClipError('a mapping is an object with a "groups" list', **where)
        if doc.get("format", MAPPING_FORMAT) != MAPPING_FORMAT:
            raise ClipError(f"mapping format {doc['format']!r} is not {MAPPING_FORMAT!r}", **where)
        groups = []
        for k, g in enumerate(doc["groups"]):
            if not isinstance(g, dict) or not isinstance(g.get("curves"), dict):
                raise ClipError(f'group {k} needs a "curves" object', column=f"groups[{k}]", **where)
            kind = g.get("kind", "unipolar")
            if kind not in KINDS:
                raise ClipError(f"kind must be one of {KINDS}, got {kind!r}", column=f"groups[{k}].kind", **where)
            curves = {}
            for src, targets in g["curves"].items():
                col = f"groups[{k}].curves.{src}"
                if not isinstance(targets, dict) or not targets:
                    raise ClipError("expected an object of GUI control -> gain", column=col, **where)
                for control, gain in targets.items():
                    if isinstance(gain, bool) or not isinstance(gain, (int, float)) or not np.isfinite(gain):
                        raise ClipError(f"gain of {control} must be a finite number, got {gain!r}", column=col,
                                        **where)
                if src.lower() in curves:
                    raise ClipError("the group names this curve twice", column=col, **where)
                curves[src.lower()] = (src, {c: float(v) for c, v in targets.items()})
            groups.append(Group(str(g.get("name", f"group{k}")), kind, curves))
        head = doc.get("head")
        if head is not None:
            keys = ("joint", "yaw", "pitch", "roll")
            if not isinstance(head, dict) or not all(isinstance(head.get(key), str) and head[key] for key in keys):
                raise ClipError(f'"head" must be an object with the strings {", ".join(keys)}', column="head",
                                **where)
            head = (head["joint"], (head["yaw"], head["pitch"], head["roll"]))
        return cls(tuple(groups), where["path"], head)


def load_mapping(path: PathLike) -> Mapping:
    """Read a mapping table from a JSON file."""
    doc = read_json(path)
    return Mapping.from_dict(doc, path)


@lru_cache(maxsize=1)
def default_mapping() -> Mapping:
    """The bundled ARKit / FACS / eye-angle -> MetaHuman GUI table."""
    return load_mapping(DEFAULT_MAPPING)


@dataclass(frozen=True)
class MappingPlan:
    """What a table does to one take on one rig: ``controls = calibrated[:, sources] @ matrix``
    with ``matrix (len(sources), len(controls))`` float32. ``unmapped``: take curves no entry
    uses; ``missing``: controls the table would drive that the rig lacks; ``undriven``: rig
    GUI controls nothing drives; ``bipolar``: the sources calibrated as angles."""

    sources: tuple
    controls: tuple
    matrix: np.ndarray
    bipolar: tuple
    unmapped: tuple
    missing: tuple
    undriven: tuple

    def report(self) -> dict:
        return {"sources": list(self.sources), "controls": list(self.controls), "unmapped": list(self.unmapped),
                "missing": list(self.missing), "undriven": list(self.undriven)}


def plan_mapping(curves: tuple, gui_names: list, mapping: Optional[Mapping] = None) -> MappingPlan:
    """Plan the mapping of source ``curves`` (a take's names) onto GUI controls ``gui_names``."""
    mapping = default_mapping() if mapping is None else mapping
    present = {c.lower(): c for c in curves}
    rig = set(gui_names)
    owner: dict = {}  # control -> index of the first group driving it from a present curve
    for k, g in enumerate(mapping.groups):
        for key, (_, targets) in g.curves.items():
            if key in present:
                for control in targets:
                    owner.setdefault(control, k)
    terms, used, bipolar, missing = [], set(), set(), set()
    for k, g in enumerate(mapping.groups):
        for key, (_, targets) in g.curves.items():
            if key not in present:
                continue
            for control, gain in targets.items():
                if owner[control] != k:
                    continue
                if control not in rig:
                    missing.add(control)
                    continue
                terms.append((present[key], control, gain))
                used.add(present[key])
                if g.kind == "bipolar":
                    bipolar.add(present[key])
    sources = tuple(c for c in curves if c in used)
    controls = tuple(n for n in gui_names if any(t[1] == n for t in terms))
    s_index, c_index = {s: i for i, s in enumerate(sources)}, {c: i for i, c in enumerate(controls)}
    matrix = np.zeros((len(sources), len(controls)), np.float32)
    for src, control, gain in terms:
        matrix[s_index[src], c_index[control]] += gain
    return MappingPlan(sources, controls, matrix, tuple(s for s in sources if s in bipolar),
                       tuple(c for c in curves if c not in used), tuple(sorted(missing)),
                       tuple(n for n in gui_names if n not in c_index))


def gui_ranges(rig_or_dna: Any) -> tuple:
    """``(names, lo (G,), hi (G,))`` of a rig's or DNA's GUI controls: each control's range is the
    span of its GUI -> raw rows (``[-inf, inf]`` for a control no row reads)."""
    if hasattr(rig_or_dna, "gui_to_raw_table"):
        names, table = list(rig_or_dna.gui_names), rig_or_dna.gui_to_raw_table
        inputs, lo, hi = table.inputs, table.lo, table.hi
    else:
        names = list(rig_or_dna.definition.gui_control_names)
        t = rig_or_dna.behavior.gui_to_raw
        inputs = np.asarray(t.input_indices, np.int64)
        a, b = np.asarray(t.from_values, np.float32), np.asarray(t.to_values, np.float32)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
    low = np.full(len(names), np.inf, np.float32)
    high = np.full(len(names), -np.inf, np.float32)
    np.minimum.at(low, inputs, lo)
    np.maximum.at(high, inputs, hi)
    unread = low > high
    low[unread], high[unread] = -np.inf, np.inf
    return names, low, high


def map_take(take: Take, rig_or_dna: Any, mapping: Union[Mapping, PathLike, None] = None, *,
             fps: Optional[float] = None, neutral: Union[str, int, None] = "auto", filter: str = "one-euro",
             fill: str = "linear") -> Clip:
    """A GUI-control clip of ``take`` for a :class:`dnarig.Rig` or DNA, as ``dnarig take`` makes:
    resampled to ``fps`` (default the take's) with dropouts and gaps filled (``fill``),
    calibrated (``neutral``: ``"auto"``, a frame index or ``"none"``), mapped through
    ``mapping`` (the bundled table, a :class:`Mapping` or a JSON path), filtered (``filter``:
    ``"one-euro"``, ``"savgol"`` or ``"none"``) and clamped at each control's own range. Frame
    ``k`` of the clip is at ``k / fps`` after the take's first row."""
    if mapping is not None and not isinstance(mapping, Mapping):
        mapping = load_mapping(mapping)
    names, low, high = gui_ranges(rig_or_dna)
    plan = plan_mapping(take.names, names, mapping)
    if not plan.controls:
        raise ClipError("the mapping drives none of this rig's GUI controls from this take's curves "
                        f"(take curves: {', '.join(take.names[:8])}{'...' if len(take.names) > 8 else ''})",
                        path=take.path)
    regular = take.select(plan.sources).resample(fps, fill)
    cal = calibrate(regular, neutral, plan.bipolar)
    controls = cal.apply(regular.values) @ plan.matrix
    clip = apply_filter(Clip(regular.fps, plan.controls, controls, "gui"), filter)
    index = [names.index(c) for c in plan.controls]
    values = np.clip(clip.values, low[index], high[index])
    return Clip(clip.fps, clip.names, values, "gui")
