"""Authoring joint groups from a joint matrix (joint attribute x input control).

The behaviour's joint deltas are ``delta = M @ controls`` with ``M`` of shape
``(joints * 9, controls)``: row ``j * 9 + a`` is attribute ``a`` (tx ty tz rx ry rz sx sy sz)
of joint ``j``. RigLogic stores ``M`` as dense sub-matrices (joint groups). This module
builds them: small values pruned, joints grouped by region and by the inputs they share so
that each block is dense, rows ordered so that each LOD's rows are a prefix, and a report of
the error that pruning introduces per joint attribute over sampled poses. The rotation of a
quaternion-represented joint is a product of one quaternion per column, in column order
(``riglogic-eval.md`` 7.5), which the matrix does not carry: such joints take their order from
``quaternion_orders`` and get a group of their own for their rotation rows.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence

import numpy as np

from dnarig.dna.derived import ml_joint_attribute_count
from dnarig.dna.model import DNA, JointGroup
from dnarig.errors import EditError
from dnarig.edit.indices import ATTRS

if TYPE_CHECKING:  # scipy is imported where it is used, so that ``import dnarig.edit`` stays light
    import scipy.sparse as sp

#: bytes a group costs besides its values: five array counts and its LOD row counts (u16 each)
_GROUP_BYTES = 5 * 4


def joint_matrix(dna: DNA) -> sp.csr_array:
    """The behaviour's joint matrix ``(joints * 9, controls)`` float32, from every joint
    group's rows (LOD 0 rows; a later group's value for the same entry wins, as in RigLogic)."""
    import scipy.sparse as sp
    d, b = dna.definition, dna.behavior
    shape = (len(d.joint_names) * ATTRS,
             dna.raw_control_count + dna.psd_count + dna.ml_control_count + dna.rbf_pose_control_count)
    rows, cols, vals = [], [], []
    for g in b.joint_groups:
        n = int(g.lods[0]) if len(g.lods) else 0
        m = g.matrix[:n]
        r, c = np.nonzero(m)
        rows.append(np.asarray(g.output_indices, np.int64)[r])
        cols.append(np.asarray(g.input_indices, np.int64)[c])
        vals.append(m[r, c])
    if not rows:
        return sp.csr_array(shape, dtype=np.float32)
    r, c, v = (np.concatenate(x) for x in (rows, cols, vals))
    key = r * shape[1] + c
    _, last = np.unique(key[::-1], return_index=True)  # the last write of each entry wins
    last = len(key) - 1 - last
    return sp.csr_array((v[last].astype(np.float32), (r[last], c[last])), shape=shape)


def quaternion_joints(dna: DNA) -> np.ndarray:
    """``(joints,)`` bool: the joints whose rotation representation is quaternion (``jbmd``)."""
    jbmd, n = dna.joint_behavior_metadata, len(dna.definition.joint_names)
    return (jbmd.rotation_representation(n) == 1) if jbmd is not None else np.zeros(n, bool)


def linear_joint_outputs(dna: DNA) -> np.ndarray:
    """``(joints * 9,)`` bool: the joint outputs only the joint groups' linear sums write (not
    the rotations of quaternion-represented joints, not twist/swing or ML output joints)."""
    mask = np.ones((len(dna.definition.joint_names), 9), bool)
    mask[quaternion_joints(dna), 3:6] = False
    ts = dna.twist_swing
    for setup in (ts.twists + ts.swings) if ts is not None else []:
        mask[np.asarray(setup.output_joint_indices, np.int64)] = False
    if dna.ml is not None and len(dna.ml.joint_output_indices):
        mask[np.asarray(dna.ml.joint_output_indices, np.int64) // (ml_joint_attribute_count(dna.ml) or 9)] = False
    return mask.reshape(-1)


def quaternion_column_orders(dna: DNA) -> dict[int, np.ndarray]:
    """For every quaternion-represented joint with rotation rows, the controls in the order
    RigLogic multiplies their rotations (``riglogic-eval.md`` 7.5: its group's non-zero
    columns after pruning and the LOD column reordering; a later group wins). The joint
    matrix does not carry this order; pass it to :func:`joint_groups_from_matrix` as
    ``quaternion_orders`` to rebuild these joints as they evaluate."""
    from dnarig.rig.stages.joint_groups import split_group
    quat = quaternion_joints(dna)
    orders: dict[int, np.ndarray] = {}
    for g in (dna.behavior.joint_groups if dna.behavior is not None else []):
        part = split_group(g, quat, dna.lod_count, (0.0, 0.0, 0.0))[1]
        row_joint = np.asarray(part.outputs, np.int64) // ATTRS
        for j in np.unique(row_joint):
            used = (part.matrix[row_joint == j] != 0).any(axis=0)
            orders[int(j)] = np.asarray(part.inputs, np.int64)[used]
    return orders


def lod_joint_lists(dna: DNA) -> list[np.ndarray]:
    """The joint indices of every LOD (``definition.lod_joint_mapping``), LOD 0 first."""
    m = dna.definition.lod_joint_mapping
    return [np.asarray(m.for_lod(lod), np.int64) for lod in range(dna.lod_count)]


@dataclass
class PruningReport:
    """What pruning at ``threshold`` kept and the error it introduced.

    ``error`` ``(rows,)`` float64: per joint attribute ``j * 9 + a``, the largest absolute
    change of its delta over the sampled poses (controls uniform in [0, 1])."""

    threshold: float
    values_in: int  # non-zero values of the input matrix
    values_kept: int  # non-zero values stored after pruning
    groups: int
    stored_values: int  # values stored in the groups (dense blocks, zeros included)
    size_bytes: int  # the joint groups' size in the file
    samples: int
    error: np.ndarray = field(repr=False)

    def max_error(self) -> dict:
        """The largest error per kind of attribute: translation, rotation, scale."""
        kinds = np.arange(len(self.error)) % ATTRS // 3
        return {name: float(self.error[kinds == k].max(initial=0.0))
                for k, name in enumerate(("translation", "rotation", "scale"))}


@dataclass
class AuthoredJointGroups:
    groups: list  # of JointGroup
    report: PruningReport


def _clusters(support: sp.csr_array, rows: np.ndarray, region: np.ndarray, min_density: float) -> list[np.ndarray]:
    """Joints grouped greedily: start from joints with identical (region, inputs), then merge
    the pair of clusters of one region that saves the most bytes, while the merged block
    stays at least ``min_density`` non-zero. ``support`` ``(joints, controls)`` marks each
    joint's inputs, ``rows`` ``(joints,)`` counts its non-zero rows. Returns joint index arrays."""
    keys: dict = {}
    members: list[list[int]] = []
    indptr, indices = support.indptr, support.indices
    for j in range(support.shape[0]):
        key = (region[j], indices[indptr[j]:indptr[j + 1]].tobytes())
        if key not in keys:
            keys[key] = len(members)
            members.append([])
        members[keys[key]].append(j)
    if not members:
        return []
    first = np.array([m[0] for m in members], np.int64)
    dense = support[first].toarray() > 0  # (k, C) the inputs of each cluster
    r = np.array([rows[m].sum() for m in members], np.float64)
    c = dense.sum(axis=1).astype(np.float64)
    values = r * c  # non-zero values (each joint's rows use all of its inputs)
    reg = region[first]
    alive = np.ones(len(members), bool)

    def savings(i: np.ndarray, inter: np.ndarray) -> np.ndarray:
        """Bytes saved by merging each cluster ``i`` with every cluster ``(len(i), k)``, given
        their shared input counts ``inter``; -inf where not allowed."""
        union = c[i, None] + c[None, :] - inter
        merged = (r[i, None] + r[None, :]) * union
        out = 4 * ((r * c)[i, None] + (r * c)[None, :] - merged) + 2 * (c[i, None] + c[None, :] - union) \
            + _GROUP_BYTES
        ok = (reg[i, None] == reg[None, :]) & alive[None, :] & alive[i, None] & (out > 0) \
            & ((values[i, None] + values[None, :]) >= min_density * merged)
        ok[np.arange(len(i)), i] = False
        return np.where(ok, out, -np.inf)

    as_float = dense.astype(np.float32)
    saving = savings(np.arange(len(members)), as_float @ as_float.T)  # exact: integer counts
    while len(members) > 1:
        a, b = np.unravel_index(np.argmax(saving), saving.shape)
        if not np.isfinite(saving[a, b]):
            break
        members[a] += members[b]
        alive[b] = False
        dense[a] |= dense[b]
        r[a] += r[b]
        values[a] += values[b]
        c[a] = dense[a].sum()
        saving[b, :] = saving[:, b] = -np.inf
        shared = np.count_nonzero(dense & dense[a], axis=1).astype(np.float64)  # no BLAS: cheap and exact
        saving[a, :] = saving[:, a] = savings(np.array([a]), shared[None, :])[0]
    return [np.sort(np.asarray(members[i], np.int64)) for i in np.nonzero(alive)[0]]


def _depths(lods: Sequence[Any], joints: int) -> np.ndarray:
    """Per joint, the number of leading LODs that list it (0: in no LOD)."""
    depth = np.zeros(joints, np.int64)
    for lod, idx in enumerate(lods):
        idx = np.asarray(idx, np.int64)
        at = idx[(idx >= 0) & (idx < joints)]
        depth[at[depth[at] == lod]] = lod + 1
    return depth


def _group(m: sp.csr_array, joints: np.ndarray, depth: np.ndarray, lod_count: int, rank: np.ndarray) -> JointGroup:
    """One joint group of ``joints``: rows ordered by LOD depth (deepest first), joint and
    attribute; columns by ``rank`` (controls,)."""
    joints = joints[np.lexsort((joints, -depth[joints]))]
    rows = np.concatenate([j * ATTRS + np.arange(ATTRS) for j in joints])
    block = m[rows]
    nz = np.diff(block.indptr) > 0
    rows, block = rows[nz], block[nz]
    cols = np.unique(block.indices)
    cols = cols[np.argsort(rank[cols], kind="stable")]
    values = block[:, cols].toarray().astype(np.float32)
    row_depth = depth[rows // ATTRS]
    lods = np.array([np.count_nonzero(row_depth > lod) for lod in range(lod_count)], np.uint16)
    return JointGroup(lods, cols.astype(np.uint16), rows.astype(np.uint16), values.reshape(-1),
                      joints.astype(np.uint16))


def joint_groups_from_matrix(matrix: Any, lods: Sequence[Any], *, threshold: float = 0.0,
                             regions: Optional[Sequence[Any]] = None, min_density: float = 0.5,
                             samples: int = 256, seed: int = 0,
                             column_order: Optional[Sequence[int]] = None,
                             quaternion_orders: Optional[Mapping[int, Sequence[int]]] = None) -> AuthoredJointGroups:
    """Joint groups for the joint matrix ``matrix`` ``(joints * 9, controls)`` (dense or
    ``scipy.sparse``; float32 values are stored).

    ``lods``: the joint indices of each LOD, LOD 0 first, nested (as
    :func:`lod_joint_lists` gives); rows of joints in no LOD are dropped. Values with
    ``|v| < threshold`` are pruned. ``regions`` ``(joints,)``: labels; joints of different
    regions never share a group. ``min_density``: the least fraction of non-zero values a
    merged group keeps. The report samples ``samples`` poses (controls uniform in [0, 1],
    ``seed``) and measures each joint attribute's change caused by pruning.

    ``column_order``: controls in the order their columns should take inside a group (the
    rest follow, ascending); default ascending. It changes float32 rounding only.

    ``quaternion_orders``: ``{joint: controls}`` for quaternion-represented joints, whose
    rotation RigLogic composes from one quaternion per column in column order (7.5), an order
    the matrix does not carry (:func:`quaternion_column_orders` reads a rig's). Each such
    joint's rotation rows get a group of their own with the columns in that order (controls
    not listed follow, ascending), which RigLogic's LOD column reordering leaves as it is;
    its other rows are grouped like any joint's."""
    import scipy.sparse as sp
    m0 = sp.csr_array(matrix, dtype=np.float32)
    m0.eliminate_zeros()
    n_rows, n_cols = m0.shape
    if n_rows % ATTRS:
        raise EditError(f"the joint matrix must have joints * {ATTRS} rows, got {n_rows}")
    joints = n_rows // ATTRS
    if not np.isfinite(m0.data).all():
        raise EditError("the joint matrix must be finite")
    depth = _depths(lods, joints)
    m = m0.copy()
    m.data[np.abs(m.data) < threshold] = 0
    m.data[np.repeat(depth[np.arange(n_rows) // ATTRS] == 0, np.diff(m.indptr))] = 0
    m.eliminate_zeros()
    quat = {int(j): np.asarray(o, np.int64) for j, o in (quaternion_orders or {}).items()}
    if any(not 0 <= j < joints for j in quat):
        raise EditError(f"quaternion_orders names joints outside 0..{joints - 1}")
    rotation_row = np.zeros(n_rows, bool)
    for j in quat:
        rotation_row[j * ATTRS + 3:j * ATTRS + 6] = True
    m_rot = sp.csr_array(sp.diags_array(rotation_row.astype(np.float32)) @ m)  # rows kept apart
    m_lin = sp.csr_array(sp.diags_array((~rotation_row).astype(np.float32)) @ m)  # the others, clustered
    m_rot.eliminate_zeros()
    m_lin.eliminate_zeros()
    region = np.zeros(joints, object) if regions is None else np.asarray(list(regions), object)
    if len(region) != joints:
        raise EditError(f"regions must have one label per joint ({joints}), got {len(region)}")
    per_joint = sp.csr_array((np.ones(m_lin.nnz), m_lin.indices, m_lin.indptr), shape=m.shape)
    pick = sp.csr_array((np.ones(n_rows), (np.arange(n_rows) // ATTRS, np.arange(n_rows))), shape=(joints, n_rows))
    support = (pick @ per_joint).tocsr()
    support.data[:] = 1
    support.sort_indices()
    row_counts = np.bincount(np.arange(n_rows)[np.diff(m_lin.indptr) > 0] // ATTRS, minlength=joints)
    live = np.nonzero(row_counts)[0]
    clusters = _clusters(support[live], row_counts[live], region[live], min_density)
    rank = np.full(n_cols, n_cols, np.int64) + np.arange(n_cols)
    if column_order is not None:
        order = np.asarray(column_order, np.int64)
        rank[order] = np.arange(len(order))
    groups = [_group(m_lin, live[c], depth, len(lods), rank) for c in clusters]
    for j, order in quat.items():
        own = np.full(n_cols, n_cols, np.int64) + np.arange(n_cols)
        own[order] = np.arange(len(order))
        g = _group(m_rot, np.array([j]), depth, len(lods), own)
        if len(g.output_indices):
            groups.append(g)
    groups.sort(key=lambda g: (int(g.output_indices[0]) if len(g.output_indices) else 0))
    stored = sum(g.values.size for g in groups)
    size = sum(_GROUP_BYTES + 4 * g.values.size + 2 * (len(g.input_indices) + len(g.output_indices)
                                                         + len(g.joint_indices) + len(g.lods)) for g in groups)
    x = np.random.default_rng(seed).uniform(0.0, 1.0, (n_cols, samples))
    error = np.abs((m0 - m) @ x).max(axis=1) if samples else np.zeros(n_rows)
    report = PruningReport(float(threshold), int(m0.nnz), int(m.nnz), len(groups), int(stored), int(size),
                           int(samples), np.asarray(error, np.float64))
    return AuthoredJointGroups(groups, report)


def set_joint_groups(dna: DNA, groups: list) -> DNA:
    """Replace the behaviour's joint groups by ``groups`` (in place; returns ``dna``)."""
    dna.behavior.joint_groups = list(groups)
    return dna
