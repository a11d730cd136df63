"""LOD filtering and the "Ignore" policy's blend shape clean-up, as the reference reader
applies them while loading (``dna-format.md`` 10 and 11).

:func:`filter_lods` works in place on the layers that were loaded and reproduces the
reference's results exactly, quirks included: blend shape and animated map behaviour outputs
and blend shape target channel indices are *not* renumbered, a removed parent joint becomes
0, joints in no LOD at all are kept, and skin weights are renormalised in float32.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, Iterable, Optional, Sequence

import numpy as np

from dnarig.dna.codecs import Ragged
from dnarig.errors import DNAFormatError
from dnarig.dna.model import DNA, LODMapping

__all__ = ["lod_constraint", "has_impact", "filter_lods", "loaded_controls", "remove_unloaded_blend_shapes"]

_ATTRS = 9  # joint attributes per joint in the joint-group output indexing


# ----------------------------------------------------------------------------- constraint

def lod_constraint(lod_count: int, *, max_lod: Optional[int] = None, min_lod: Optional[int] = None,
                   lods: Optional[Iterable[int]] = None) -> list[int]:
    """The LODs to keep (``dna-format.md`` 10.1): ``sorted(lods)`` when a non-empty list is
    given (duplicates kept), else ``max_lod .. min_lod`` (defaults 0 and 65535); values
    ``>= lod_count`` are then dropped."""
    explicit = [int(x) for x in lods] if lods is not None else []
    if explicit:
        if any(x < 0 for x in explicit):
            raise ValueError(f"LOD indices must be >= 0, got {explicit}")
        chosen = sorted(explicit)
    else:
        lo = 0 if max_lod is None else int(max_lod)
        hi = 65535 if min_lod is None else int(min_lod)
        if lo < 0 or hi < 0:
            raise ValueError(f"max_lod and min_lod must be >= 0, got {max_lod}, {min_lod}")
        if lo > hi:
            raise ValueError(f"expected max_lod <= min_lod (max_lod is the most detailed LOD kept), "
                             f"got max_lod={lo}, min_lod={hi}")
        chosen = list(range(lo, min(hi + 1, lod_count)))
    return [x for x in chosen if x < lod_count]


def has_impact(constraint: Sequence[int], lod_count: int) -> bool:
    """False only when the constraint keeps every LOD ``0 .. lod_count-1`` (walked the
    reference's way, so duplicates of a full set count as no impact)."""
    k = 0
    for c in constraint:
        if k >= lod_count:
            break
        if c == k:
            k += 1
    return k != lod_count


# ----------------------------------------------------------------------------- helpers

def _by_position(arr: Any, constraint: Sequence[int]) -> np.ndarray:
    """The elements of a per-LOD array at the positions named in the constraint (ascending
    positions, each at most once)."""
    arr = np.asarray(arr)
    keep = sorted({c for c in constraint if c < len(arr)})
    return arr[np.asarray(keep, np.int64)] if keep else arr[:0]


def _discard_lods(mapping: LODMapping, constraint: Sequence[int]) -> None:
    """Keep the constraint's LODs of ``mapping`` and drop the index lists none of them uses
    (remaining lists keep their order; references are renumbered)."""
    lods = _by_position(mapping.lods, constraint).astype(np.int64)
    erased = np.setdiff1d(np.arange(len(mapping.indices)), lods)
    mapping.lods = (lods - np.searchsorted(erased, lods, side="left")).astype(np.uint16)
    used = set(lods.tolist())
    mapping.indices = [x for i, x in enumerate(mapping.indices) if i in used]


def _union(mapping: LODMapping) -> np.ndarray:
    """Sorted distinct indices of every list of the mapping."""
    if not mapping.indices:
        return np.zeros(0, np.int64)
    return np.unique(np.concatenate([np.asarray(x, np.int64) for x in mapping.indices]))


class _Remap:
    """``old index -> rank among kept indices`` for old indices ``0 .. n-1``."""

    def __init__(self, n: int, kept: np.ndarray, what: str) -> None:
        kept = np.asarray(kept, np.int64)
        kept = kept[(kept >= 0) & (kept < n)]
        self.n, self.what = n, what
        self.mask = np.zeros(n, bool)
        self.mask[kept] = True
        self.kept = np.nonzero(self.mask)[0]
        self.new = np.full(n, -1, np.int64)
        self.new[self.kept] = np.arange(len(self.kept))

    def __len__(self) -> int:
        return len(self.kept)

    def passes(self, idx: Any) -> np.ndarray:
        idx = np.asarray(idx, np.int64)
        ok = (idx >= 0) & (idx < self.n)
        out = np.zeros(idx.shape, bool)
        out[ok] = self.mask[idx[ok]]
        return out

    def __call__(self, idx: Any) -> np.ndarray:
        """Remap indices that must all be kept (else the data is malformed)."""
        idx = np.asarray(idx, np.int64)
        if not self.passes(idx).all():
            bad = idx[~self.passes(idx)][:5].tolist()
            raise DNAFormatError(f"LOD filtering: expected every {self.what} index to refer to a kept "
                                 f"{self.what}, got {bad}")
        return self.new[idx]

    def or_zero(self, idx: Any) -> np.ndarray:
        """Remap, sending removed (or out-of-range) indices to 0."""
        idx = np.asarray(idx, np.int64)
        out = np.zeros(idx.shape, np.int64)
        ok = self.passes(idx)
        out[ok] = self.new[idx[ok]]
        return out


def _remap_lists(mapping: LODMapping, remap: _Remap) -> None:
    mapping.indices = [remap(x).astype(np.uint16) for x in mapping.indices]


def _keep(seq: list, remap: _Remap) -> list:
    return [seq[i] for i in remap.kept.tolist() if i < len(seq)]


# ----------------------------------------------------------------------------- filtering

@dataclass
class _Kept:
    """What the definition step decided to keep (original numbering), and the new root."""

    meshes: Optional[_Remap] = None
    joints: Optional[_Remap] = None
    channels: Optional[_Remap] = None
    maps: Optional[_Remap] = None
    root: int = 0


def filter_lods(dna: DNA, constraint: Sequence[int]) -> DNA:
    """Keep only the LODs in ``constraint`` (from :func:`lod_constraint`), renumbered from 0,
    in place on every loaded layer (``dna-format.md`` 10.2-10.6). The descriptor is always
    updated; the other layers only when the constraint has an impact. Returns ``dna``."""
    constraint = [int(c) for c in constraint]
    original_lod_count = dna.lod_count
    if dna.descriptor is not None:
        d = dna.descriptor
        d.db_max_lod = (int(d.db_max_lod) + (constraint[0] if constraint else 0)) & 0xFFFF
        d.lod_count = len(constraint)
    if not has_impact(constraint, original_lod_count):
        return dna
    kept = _filter_definition(dna, constraint)
    if dna.behavior is not None:
        _filter_behavior(dna, constraint, kept)
    if dna.geometry is not None:
        _filter_geometry(dna, kept)
    if dna.ml is not None:
        _filter_ml(dna, constraint, kept)
    if dna.rbf is not None:
        _filter_rbf(dna, constraint)
    if dna.joint_behavior_metadata is not None and kept.joints is not None:
        reps = np.asarray(dna.joint_behavior_metadata.representations).reshape(-1, 3)
        rows = kept.joints.kept[kept.joints.kept < len(reps)]
        dna.joint_behavior_metadata.representations = reps[rows].copy()
    if dna.twist_swing is not None and kept.joints is not None:
        _filter_twist_swing(dna, kept.joints)
    return dna


def _filter_definition(dna: DNA, constraint: Sequence[int]) -> _Kept:
    kept = _Kept()
    d = dna.definition
    if d is None:
        return kept
    joint_count = len(d.joint_names)
    lod0 = d.lod_joint_mapping.for_lod(0)
    not_in_lod0 = np.setdiff1d(np.arange(joint_count), np.asarray(lod0, np.int64))
    for mapping in (d.lod_mesh_mapping, d.lod_joint_mapping, d.lod_blend_shape_mapping, d.lod_animated_map_mapping):
        _discard_lods(mapping, constraint)

    # meshes
    meshes = _Remap(len(d.mesh_names), _union(d.lod_mesh_mapping), "mesh")
    _remap_lists(d.lod_mesh_mapping, meshes)
    d.mesh_names = _keep(d.mesh_names, meshes)
    mesh_from = np.asarray(d.mesh_blend_shape_mesh_indices)
    mesh_to = np.asarray(d.mesh_blend_shape_channel_indices)
    ok = meshes.passes(mesh_from)
    d.mesh_blend_shape_mesh_indices = meshes(mesh_from[ok]).astype(np.uint16)
    d.mesh_blend_shape_channel_indices = mesh_to[ok].copy()

    # joints (joints in no LOD at all are kept)
    joints = _Remap(joint_count, np.union1d(_union(d.lod_joint_mapping), not_in_lod0), "joint")
    _remap_lists(d.lod_joint_mapping, joints)
    d.joint_names = _keep(d.joint_names, joints)
    hierarchy = np.asarray(d.joint_hierarchy, np.int64)
    hierarchy = hierarchy[joints.kept[joints.kept < len(hierarchy)]]
    hierarchy = joints.or_zero(hierarchy)  # reference quirk: a removed parent becomes 0
    d.joint_hierarchy = hierarchy.astype(np.uint16)
    roots = np.nonzero(hierarchy == np.arange(len(hierarchy)))[0]
    kept.root = int(roots[0]) if len(roots) else 0
    for name in ("neutral_joint_translations", "neutral_joint_rotations"):
        v = np.asarray(getattr(d, name), np.float32).reshape(-1, 3)
        setattr(d, name, v[joints.kept[joints.kept < len(v)]].copy())

    # blend shape channels
    channels = _Remap(len(d.blend_shape_channel_names), _union(d.lod_blend_shape_mapping), "blend shape channel")
    _remap_lists(d.lod_blend_shape_mapping, channels)
    d.blend_shape_channel_names = _keep(d.blend_shape_channel_names, channels)
    _filter_mesh_channel_mapping(d, channels)

    # animated maps
    maps = _Remap(len(d.animated_map_names), _union(d.lod_animated_map_mapping), "animated map")
    _remap_lists(d.lod_animated_map_mapping, maps)
    d.animated_map_names = _keep(d.animated_map_names, maps)

    kept.meshes, kept.joints, kept.channels, kept.maps = meshes, joints, channels, maps
    return kept


def _filter_mesh_channel_mapping(d, channels: _Remap) -> None:
    mesh_from = np.asarray(d.mesh_blend_shape_mesh_indices)
    mesh_to = np.asarray(d.mesh_blend_shape_channel_indices)
    ok = channels.passes(mesh_to)
    d.mesh_blend_shape_mesh_indices = mesh_from[ok].copy()
    d.mesh_blend_shape_channel_indices = channels(mesh_to[ok]).astype(np.uint16)


def _filter_behavior(dna: DNA, constraint: Sequence[int], kept: _Kept) -> None:
    b = dna.behavior
    joints = kept.joints
    for g in b.joint_groups:
        g.lods = _by_position(g.lods, constraint).astype(np.uint16)
        n = int(g.lods[0]) if len(g.lods) else 0
        cols = len(g.input_indices) if n else 0
        values = np.asarray(g.values, np.float32)
        g.input_indices = np.asarray(g.input_indices)[:cols].copy()
        out = np.asarray(g.output_indices, np.int64)[:n]
        if joints is not None:
            out = joints(out // _ATTRS) * _ATTRS + out % _ATTRS
        g.output_indices = (out & 0xFFFF).astype(np.uint16)
        g.values = values[:n * cols].copy()
        ji = np.asarray(g.joint_indices)
        if joints is not None:
            ji = joints(ji[joints.passes(ji)])
        g.joint_indices = np.asarray(ji).astype(np.uint16)
    kept_joint_count = len(joints) if joints is not None else 0
    b.joint_row_count = (max(kept_joint_count, 1) * _ATTRS) & 0xFFFF

    # blend shapes and animated maps: rows cut to the first LOD's count, outputs NOT renumbered
    b.blend_shape_lods = _by_position(b.blend_shape_lods, constraint).astype(np.uint16)
    n = int(b.blend_shape_lods[0]) if len(b.blend_shape_lods) else 0
    b.blend_shape_input_indices = np.asarray(b.blend_shape_input_indices)[:n].copy()
    b.blend_shape_output_indices = np.asarray(b.blend_shape_output_indices)[:n].copy()
    b.animated_map_lods = _by_position(b.animated_map_lods, constraint).astype(np.uint16)
    n = int(b.animated_map_lods[0]) if len(b.animated_map_lods) else 0
    am = b.animated_maps
    for name in ("input_indices", "output_indices", "from_values", "to_values", "slope_values", "cut_values"):
        setattr(am, name, np.asarray(getattr(am, name))[:n].copy())


def _filter_geometry(dna: DNA, kept: _Kept) -> None:
    geo = dna.geometry
    if kept.meshes is not None:
        geo.meshes = _keep(geo.meshes, kept.meshes)
    for mesh in geo.meshes:
        if kept.channels is not None and mesh.blend_shape_targets:
            # targets of dropped channels go; the others keep their (old) channel index
            mesh.blend_shape_targets = [t for t in mesh.blend_shape_targets
                                        if kept.channels.passes(int(t.blend_shape_channel_index))]
        if kept.joints is not None:
            mesh.skin_weights = _filter_skin_weights(mesh.skin_weights, kept.joints, kept.root)


def _filter_skin_weights(sw, joints: _Remap, root: int):
    """Drop influences of removed joints and renormalise the rest by ``1 / (1 - dropped)``
    in float32; a vertex left with nothing gets the root joint at weight 1."""
    weights, indices = sw.weights, sw.joint_indices
    n = len(weights)
    counts = np.asarray(weights.counts, np.int64)
    if len(indices) != n or not np.array_equal(np.asarray(indices.counts, np.int64), counts):
        raise DNAFormatError("expected as many skin weights as joint indices for every vertex")
    total = int(counts.sum())
    w = np.asarray(weights.values, np.float32)[:total]
    j = np.asarray(indices.values, np.int64)[:total]
    vid = np.repeat(np.arange(n), counts)
    pos = np.arange(total) - np.asarray(weights.offsets[:-1], np.int64)[vid]
    keep = joints.passes(j)
    # dropped weight per vertex, summed one influence after another in float32
    dropped = np.zeros(n, np.float32)
    if total:
        pad = np.zeros((n, int(counts.max())), np.float32)
        pad[vid, pos] = np.where(keep, np.float32(0), w)
        for k in range(pad.shape[1]):
            dropped += pad[:, k]
    kept_count = np.bincount(vid[keep], minlength=n) if total else np.zeros(n, np.int64)
    if len(joints) == 0:
        new_counts = kept_count
    else:
        new_counts = np.where(kept_count == 0, 1, kept_count)
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(new_counts, out=offsets[1:])
    new_w = np.empty(int(offsets[-1]), np.float32)
    new_j = np.empty(int(offsets[-1]), np.uint16)
    # kept influences, in order, renormalised
    rank = np.cumsum(keep) - 1
    first_rank = np.zeros(n, np.int64)
    if total:
        starts = np.asarray(weights.offsets[:-1], np.int64)
        excl = np.concatenate([[0], np.cumsum(keep)])  # kept elements before each position
        first_rank = excl[np.minimum(starts, total)]
    at = offsets[vid[keep]] + (rank[keep] - first_rank[vid[keep]])
    with np.errstate(divide="ignore", invalid="ignore"):  # all-dropped vertices keep no weight
        ratio = np.float32(1) / (np.float32(1) - dropped)
    with np.errstate(over="ignore", invalid="ignore"):
        new_w[at] = w[keep] * ratio[vid[keep]]
    new_j[at] = joints.new[j[keep]].astype(np.uint16)
    if len(joints):
        empty = np.nonzero(kept_count == 0)[0]
        new_w[offsets[empty]] = np.float32(1)
        new_j[offsets[empty]] = root
    return type(sw)(Ragged(new_w, offsets.copy()), Ragged(new_j, offsets.copy()))


def _filter_ml(dna: DNA, constraint: Sequence[int], kept: _Kept) -> None:
    ml = dna.ml
    if kept.meshes is not None:
        ml.mesh_region_names = _keep(ml.mesh_region_names, kept.meshes)
        ml.mesh_region_network_indices = _keep(ml.mesh_region_network_indices, kept.meshes)
    _discard_lods(ml.lod_neural_network_mapping, constraint)
    nets = _Remap(len(ml.neural_networks), _union(ml.lod_neural_network_mapping), "neural network")
    _remap_lists(ml.lod_neural_network_mapping, nets)
    ml.mesh_region_network_indices = [
        [nets(np.asarray(r)[nets.passes(r)]).astype(np.uint16) for r in regions]
        for regions in ml.mesh_region_network_indices]
    ml.neural_networks = _keep(ml.neural_networks, nets)

    # mlbe: operation sets, one LOD mapping each
    for t in ml.type_data:
        for s, mapping in enumerate(t.lod_operation_mappings):
            _discard_lods(mapping, constraint)
            if s >= len(t.operations):
                continue
            ops = _Remap(len(t.operations[s]), _union(mapping), "ML operation")
            _remap_lists(mapping, ops)
            t.operations[s] = _keep(t.operations[s], ops)
            for later in t.operations[s + 1:]:
                for op in later:
                    dep_set = np.asarray(op.dependency_set_indices, np.int64)
                    dep_op = np.asarray(op.dependency_operation_indices, np.int64)
                    m = min(len(dep_set), len(dep_op))
                    hit = np.zeros(len(dep_op), bool)
                    hit[:m] = (dep_set[:m] == s) & ops.passes(dep_op[:m])
                    if hit.any():
                        dep_op = dep_op.copy()
                        dep_op[hit] = ops.new[dep_op[hit]]
                        op.dependency_operation_indices = dep_op.astype(np.uint16)

    # mlbJoints
    from dnarig.dna.derived import ml_joint_attribute_count
    attrs = ml_joint_attribute_count(ml)
    if attrs is not None and kept.joints is not None and len(ml.joint_output_indices):
        out = np.asarray(ml.joint_output_indices, np.int64)
        inp = np.asarray(ml.joint_input_indices)
        ok = kept.joints.passes(out // attrs)
        out = out[ok]
        ml.joint_output_indices = ((kept.joints.new[out // attrs] * attrs + out % attrs) & 0xFFFF).astype(np.uint16)
        m = min(len(inp), len(ok))
        ml.joint_input_indices = np.concatenate([inp[:m][ok[:m]], inp[m:]]).astype(np.uint16)


def _filter_rbf(dna: DNA, constraint: Sequence[int]) -> None:
    rbf = dna.rbf
    _discard_lods(rbf.lod_solver_mapping, constraint)
    solvers = _Remap(len(rbf.solvers), _union(rbf.lod_solver_mapping), "RBF solver")
    _remap_lists(rbf.lod_solver_mapping, solvers)
    rbf.solvers = _keep(rbf.solvers, solvers)


def _filter_twist_swing(dna: DNA, joints: _Remap) -> None:
    ts = dna.twist_swing
    for name in ("twists", "swings"):
        setups = []
        for s in getattr(ts, name):
            out = np.asarray(s.output_joint_indices)
            ok = joints.passes(out)
            if not ok.any():
                continue
            w = np.asarray(s.blend_weights, np.float32)
            at = np.nonzero(ok)[0]
            s.output_joint_indices = joints(out[at]).astype(np.uint16)
            s.blend_weights = w[at[at < len(w)]]
            setups.append(s)
        setattr(ts, name, setups)


# ----------------------------------------------------------------------------- Ignore policy

def loaded_controls(dna: DNA, buf: Any = None) -> list[tuple[int, bool]]:
    """Which control-vector entries the reader counts as loaded (``dna-format.md`` 11 step 1),
    as consecutive ``(count, loaded)`` runs: ``R`` loaded with the definition, ``P`` with the
    behavior, then ``M`` x (ML loaded) when the file has an ``mlbh`` layer and ``Q`` x (RBF
    loaded) when it has ``rbfe``.

    Presence is judged by the layer index the DNA was read with (a 2.4 file has no ``rbfe``,
    so its synthesised pose controls count as not loaded). For a layer present in the file
    but not loaded, its control count (the first ``u32`` of the layer) is read from the raw
    binary ``buf`` when given, else taken as 0 (it only positions the controls after it)."""
    runs: list[tuple[int, bool]] = []
    if dna.definition is not None:
        runs.append((len(dna.definition.raw_control_names), True))
    if dna.behavior is not None:
        runs.append((int(dna.behavior.psd_count), True))
    entries = {e.tag: e for e in reversed(dna.layers)}  # the first entry of each tag wins

    def count_in_file(tag: str) -> int:
        e = entries.get(tag)
        if buf is None or e is None or e.offset is None or e.size is None or e.size < 4:
            return 0
        return struct.unpack_from(">I", buf, e.offset)[0] if e.offset + 4 <= len(buf) else 0

    present = set(entries) if dna.layers else {t for t, layer in (("mlbh", dna.ml), ("rbfe", dna.rbf))
                                                 if layer is not None}  # no index: JSON, 2.1, in memory
    if "mlbh" in present:
        runs.append((len(dna.ml.control_names), True) if dna.ml is not None else (count_in_file("mlbh"), False))
    if "rbfe" in present:
        runs.append((len(dna.rbf.pose_control_names), True) if dna.rbf is not None
                    else (count_in_file("rbfe"), False))
    return runs


def _is_loaded(runs: list[tuple[int, bool]], indices: np.ndarray) -> np.ndarray:
    """Per control index: inside a loaded run (indices past the last run are not loaded)."""
    ends = np.cumsum([n for n, _ in runs], dtype=np.int64)
    flags = np.array([f for _, f in runs] + [False], bool)
    return flags[np.searchsorted(ends, indices, side="right")]


def remove_unloaded_blend_shapes(dna: DNA, buf: Any = None,
                                 loaded: Optional[list[tuple[int, bool]]] = None) -> DNA:
    """UnknownLayerPolicy "Ignore" (``dna-format.md`` 11): remove the blend shape rows whose
    input control was not loaded (see :func:`loaded_controls`; an index at or past the end of
    that list counts as not loaded), then the channels they drove from every LOD list, the
    channels no LOD uses any more (names, mesh mapping, behaviour outputs and mesh targets
    renumbered). Does nothing when no control list was seen. Returns ``dna``."""
    if loaded is None:
        loaded = loaded_controls(dna, buf)
    b, d = dna.behavior, dna.definition
    if not loaded or b is None or d is None:
        return dna
    inputs = np.asarray(b.blend_shape_input_indices, np.int64)
    outputs = np.asarray(b.blend_shape_output_indices, np.int64)
    if len(inputs) != len(outputs):
        raise DNAFormatError(f"expected as many blend shape input as output indices, "
                             f"got {len(inputs)} and {len(outputs)}")
    ok = _is_loaded(loaded, inputs)
    if ok.all():
        return dna
    removed_rows = np.nonzero(~ok)[0]
    dropped_channels = np.unique(outputs[removed_rows])
    # each removed row below a LOD's row count lowers that count by one
    lods = np.asarray(b.blend_shape_lods, np.int64)
    b.blend_shape_lods = (lods - np.searchsorted(removed_rows, lods, side="left")).astype(np.uint16)
    b.blend_shape_input_indices = inputs[ok].astype(np.uint16)

    mapping = d.lod_blend_shape_mapping
    mapping.indices = [np.asarray(x)[~np.isin(x, dropped_channels)] for x in mapping.indices]
    channels = _Remap(len(d.blend_shape_channel_names), _union(mapping), "blend shape channel")
    _remap_lists(mapping, channels)
    d.blend_shape_channel_names = _keep(d.blend_shape_channel_names, channels)
    _filter_mesh_channel_mapping(d, channels)
    kept_outputs = outputs[ok]
    # a kept row whose channel no LOD lists any more keeps its value (the reference fails there)
    known = channels.passes(kept_outputs)
    kept_outputs[known] = channels.new[kept_outputs[known]]
    b.blend_shape_output_indices = kept_outputs.astype(np.uint16)
    if dna.geometry is not None:
        for mesh in dna.geometry.meshes:
            targets = [t for t in mesh.blend_shape_targets if channels.passes(int(t.blend_shape_channel_index))]
            for t in targets:
                t.blend_shape_channel_index = int(channels.new[int(t.blend_shape_channel_index)])
            mesh.blend_shape_targets = targets
    return dna
