"""What differs between two DNA files, for pipeline reviews (``dnarig diff A B``).

The comparison walks both models field by field (the same dataclasses the reader fills), so
every layer and every field is covered without a list to keep in step with the format:

- a layer present in one file only is ``added`` / ``removed``;
- name lists (controls, joints, channels, ...) report the names ``added`` and ``removed``,
  or ``reordered`` when only their order changed;
- lists of records (joint groups, meshes, targets, solvers) report a changed ``count`` and
  compare the elements both have;
- arrays report a ``shape`` change, or the number of ``changed`` values beyond
  ``atol + rtol * |b|`` with the largest absolute difference and the first index that differs
  (integers compare exactly; NaN equals NaN);
- scalars and strings report both values.

Paths name the field the way the Python API does, e.g.
``behavior.joint_groups[3].values`` or ``geometry.meshes[0].blend_shape_targets[7].deltas``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from dnarig.dna.codecs import Ragged
from dnarig.dna.model import DNA, LAYER_ATTRIBUTES

__all__ = ["Difference", "diff"]

_NAME_SAMPLE = 8  # names listed per added/removed entry


@dataclass(frozen=True)
class Difference:
    """One difference: where (``path``), what kind, and a one-line human description."""

    path: str
    kind: str  # added | removed | reordered | count | shape | changed
    detail: str
    max_abs: Optional[float] = None  # for changed arrays: the largest |a - b|
    count: Optional[int] = None  # for changed arrays: how many values differ

    def to_json(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}

    def __str__(self) -> str:
        return f"{self.path}: {self.kind}: {self.detail}"


def diff(a: DNA, b: DNA, *, atol: float = 0.0, rtol: float = 0.0, layers: Optional[list[str]] = None,
         include_version: bool = True) -> list[Difference]:
    """Every difference between ``a`` and ``b``, in field order. ``atol``/``rtol`` bound how
    far float values may differ and still count as equal; ``layers`` limits the walk to some
    layer attributes (:data:`dnarig.dna.model.LAYER_ATTRIBUTES`)."""
    out: list[Difference] = []
    if include_version and a.version != b.version:
        out.append(Difference("version", "changed", f"{a.version} -> {b.version}"))
    for name in layers or LAYER_ATTRIBUTES:
        _compare(getattr(a, name), getattr(b, name), name, out, float(atol), float(rtol))
    unknown_a = {e.key for e in a.unknown_layers}
    unknown_b = {e.key for e in b.unknown_layers}
    if layers is None:
        for key in sorted(unknown_b - unknown_a):
            out.append(Difference(f"layers[{key}]", "added", "unknown layer kept verbatim"))
        for key in sorted(unknown_a - unknown_b):
            out.append(Difference(f"layers[{key}]", "removed", "unknown layer kept verbatim"))
    return out


def _compare(a: Any, b: Any, path: str, out: list[Difference], atol: float, rtol: float) -> None:
    if a is None or b is None:
        if a is not None or b is not None:
            out.append(Difference(path, "removed" if b is None else "added", "layer present in one file only"))
        return
    if isinstance(a, Ragged) and isinstance(b, Ragged):
        if not np.array_equal(a.offsets, b.offsets):
            out.append(Difference(path, "shape", f"{len(a)} lists of {len(a.values)} values -> "
                                              f"{len(b)} lists of {len(b.values)} values"))
        else:
            _arrays(a.values, b.values, path, out, atol, rtol)
        return
    if dataclasses.is_dataclass(a) and type(a) is type(b):
        for f in dataclasses.fields(a):
            _compare(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}", out, atol, rtol)
        return
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        _arrays(np.asarray(a), np.asarray(b), path, out, atol, rtol)
        return
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if _is_names(a) and _is_names(b):
            _names(list(a), list(b), path, out)
            return
        if len(a) != len(b):
            out.append(Difference(path, "count", f"{len(a)} -> {len(b)} elements"))
        for i, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{path}[{i}]", out, atol, rtol)
        return
    if isinstance(a, float) or isinstance(b, float):
        if not _close(np.float64(a), np.float64(b), atol, rtol):
            out.append(Difference(path, "changed", f"{a!r} -> {b!r}", max_abs=abs(float(a) - float(b)), count=1))
        return
    if a != b:
        out.append(Difference(path, "changed", f"{a!r} -> {b!r}"))


def _is_names(values: Any) -> bool:
    return len(values) > 0 and all(isinstance(v, str) for v in values)


def _names(a: list[str], b: list[str], path: str, out: list[Difference]) -> None:
    if a == b:
        return
    added = [n for n in b if n not in set(a)]
    removed = [n for n in a if n not in set(b)]
    if not added and not removed:
        moved = sum(x != y for x, y in zip(a, b))
        out.append(Difference(path, "reordered", f"same {len(a)} names, {moved} at other positions"))
        return
    for kind, names in (("added", added), ("removed", removed)):
        if names:
            shown = ", ".join(names[:_NAME_SAMPLE]) + (f", ... ({len(names)} in all)" if len(names) > _NAME_SAMPLE else "")
            out.append(Difference(path, kind, shown, count=len(names)))


def _close(a: np.ndarray, b: np.ndarray, atol: float, rtol: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return (np.abs(a - b) <= atol + rtol * np.abs(b)) | (np.isnan(a) & np.isnan(b)) | (a == b)


def _arrays(a: np.ndarray, b: np.ndarray, path: str, out: list[Difference], atol: float, rtol: float) -> None:
    if a.shape != b.shape:
        out.append(Difference(path, "shape", f"{a.shape} -> {b.shape}"))
        return
    if a.size == 0:
        return
    floating = a.dtype.kind == "f" or b.dtype.kind == "f"
    if floating:
        x, y = a.astype(np.float64), b.astype(np.float64)
        differs = ~_close(x, y, atol, rtol)
    else:
        x, y = a.astype(np.int64), b.astype(np.int64)
        differs = x != y
    n = int(np.count_nonzero(differs))
    if not n:
        return
    with np.errstate(invalid="ignore"):
        gaps = np.abs(x - y)[differs]
    largest = float(np.nanmax(gaps)) if np.any(np.isfinite(gaps)) else float("nan")
    first = tuple(int(i) for i in np.argwhere(differs)[0])
    where = first[0] if len(first) == 1 else first
    out.append(Difference(path, "changed", f"{n} of {a.size} values differ (max |a-b| {largest:.6g}; first at "
                                          f"[{where}]: {a[first]} -> {b[first]})",
                          max_abs=largest, count=n))
