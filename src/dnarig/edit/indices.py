"""Index bookkeeping shared by the edit ops: renumbering after a removal, dropping rows of
LOD-prefixed tables, looking names up."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from dnarig.dna.codecs import Ragged
from dnarig.dna.model import DNA, ConditionalTable, JointGroup, LODMapping, SkinWeights
from dnarig.errors import EditError

ATTRS = 9  # joint attributes per joint in the joint-group output indexing

_TABLE_FIELDS = ("input_indices", "output_indices", "from_values", "to_values", "slope_values", "cut_values")


def find(names: Sequence[str], name: Any, what: str) -> int:
    """The index of ``name`` in ``names`` (an int is taken as an index), else :class:`EditError`."""
    if isinstance(name, (int, np.integer)) and not isinstance(name, bool):
        if 0 <= int(name) < len(names):
            return int(name)
        raise EditError(f"{what} index {int(name)} out of range (the rig has {len(names)})")
    try:
        return list(names).index(name)
    except ValueError:
        raise EditError(f"the rig has no {what} named {name!r}") from None


def renumber_after(n: int, removed: int) -> np.ndarray:
    """``old -> new`` index map ``(n,)`` int64 after removing ``removed``; the removed index maps to -1."""
    new = np.arange(n, dtype=np.int64)
    new[removed + 1:] -= 1
    new[removed] = -1
    return new


def remap(values: Any, new: np.ndarray, dtype=np.uint16) -> np.ndarray:
    """``new[values]`` (every value must be kept) in ``dtype``."""
    v = new[np.asarray(values, np.int64)]
    if (v < 0).any():
        raise EditError("internal: a removed index is still referenced")
    return v.astype(dtype)


def drop_from_mapping(mapping: LODMapping, new: np.ndarray) -> None:
    """Remove the indices ``new`` maps to -1 from every LOD list and renumber the rest."""
    out = []
    for lst in mapping.indices:
        v = new[np.asarray(lst, np.int64)]
        out.append(v[v >= 0].astype(np.uint16))
    mapping.indices = out


def prefix_lods(lods: Any, keep: np.ndarray) -> np.ndarray:
    """Per-LOD row counts after keeping the rows where ``keep`` is true: LOD ``l`` keeps the
    kept rows among its first ``lods[l]``."""
    before = np.concatenate([[0], np.cumsum(keep, dtype=np.int64)])
    return before[np.asarray(lods, np.int64)].astype(np.uint16)


def keep_table_rows(table: ConditionalTable, keep: np.ndarray) -> None:
    for name in _TABLE_FIELDS:
        setattr(table, name, np.asarray(getattr(table, name))[keep].copy())


def keep_group_rows(group: JointGroup, keep: np.ndarray) -> None:
    """Keep the rows of ``group`` where ``keep`` is true (columns unchanged); ``joint_indices``
    keeps the joints that still have rows, in their order."""
    m = group.matrix
    group.values = np.ascontiguousarray(m[keep]).reshape(-1)
    group.output_indices = np.asarray(group.output_indices)[keep].copy()
    group.lods = prefix_lods(group.lods, keep)
    left = np.unique(group.output_indices.astype(np.int64) // ATTRS)
    ji = np.asarray(group.joint_indices)
    group.joint_indices = ji[np.isin(ji, left)].copy()


def skin_to_dense_rows(weights: Ragged, joints: Ragged) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat ``(vertex, joint, weight)`` triplets of a mesh's skin weights (int64, int64, float32)."""
    counts = np.asarray(weights.counts, np.int64)
    total = int(counts.sum())
    vid = np.repeat(np.arange(len(counts)), counts)
    return vid, np.asarray(joints.values, np.int64)[:total], np.asarray(weights.values, np.float32)[:total]


def skin_from_triplets(n: int, vid: np.ndarray, jid: np.ndarray, w: np.ndarray):
    """Skin weights from ``(vertex, joint, weight)`` triplets sorted by vertex: weights of each
    vertex renormalised to sum 1 (float64 sums, float32 stored)."""
    from dnarig.dna.model import SkinWeights
    order = np.lexsort((jid, vid))
    vid, jid, w = vid[order], jid[order], np.asarray(w, np.float64)[order]
    sums = np.bincount(vid, weights=w, minlength=n)
    w = (w / sums[vid]).astype(np.float32)
    counts = np.bincount(vid, minlength=n)
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    return SkinWeights(Ragged(w, offsets), Ragged(jid.astype(np.uint16), offsets.copy()))


def roots(dna: DNA) -> np.ndarray:
    """Indices of the root joints (their own parent)."""
    h = np.asarray(dna.definition.joint_hierarchy, np.int64)
    return np.nonzero(h == np.arange(len(h)))[0]
