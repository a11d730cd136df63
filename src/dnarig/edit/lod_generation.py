"""``generate_lods``: lower LODs made from LOD 0 by mesh decimation (``fast-simplification``),
with skin weights, blend shape deltas, UVs and normals transferred barycentrically, and a
joint subset per LOD chosen by skinning influence."""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from dnarig.dna.codecs import Ragged
from dnarig.dna.model import DNA, BlendShapeTarget, LODMapping, Mesh
from dnarig.edit.indices import ATTRS, skin_from_triplets
from dnarig.edit.lods import freeze_column_order, set_lods
from dnarig.errors import EditError
from dnarig.mesh.deform import fan_triangles

if TYPE_CHECKING:  # scipy is imported where it is used, so that ``import dnarig.edit`` stays light
    import scipy.sparse as sp

#: candidate triangles (nearest centroids) searched for each new vertex's closest point
_CANDIDATES = 16
_MLP = 3


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Barycentric coordinates ``(..., 3)`` of the point of triangle ``(a, b, c)`` closest to
    ``p`` (all ``(..., 3)`` float64), by Voronoi regions of the vertices, edges and face."""
    ab, ac, ap = b - a, c - a, p - a
    bp, cp = p - b, p - c
    d1, d2, d3, d4, d5, d6 = _dot(ab, ap), _dot(ac, ap), _dot(ab, bp), _dot(ac, bp), _dot(ab, cp), _dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    one, zero = np.ones_like(d1), np.zeros_like(d1)
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        out = np.stack([1 - v - w, v, w], axis=-1)
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        cases = [  # lowest priority first: a later case overrides
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), np.stack([zero, 1 - t, t], -1)),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), np.stack([1 - d2 / (d2 - d6), zero, d2 / (d2 - d6)], -1)),
            ((d6 >= 0) & (d5 <= d6), np.stack([zero, zero, one], -1)),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), np.stack([1 - d1 / (d1 - d3), d1 / (d1 - d3), zero], -1)),
            ((d3 >= 0) & (d4 <= d3), np.stack([zero, one, zero], -1)),
            ((d1 <= 0) & (d2 <= 0), np.stack([one, zero, zero], -1)),
        ]
        for mask, value in cases:
            out = np.where(mask[..., None], value, out)
    bad = ~np.isfinite(out).all(axis=-1)  # degenerate triangles: their first corner
    out[bad] = (1.0, 0.0, 0.0)
    return out


def barycentric_transfer(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> sp.csr_array:
    """The ``(len(points), len(vertices))`` matrix that interpolates per-vertex data of the
    triangle mesh ``(vertices, triangles)`` at the closest surface point of each of ``points``
    (three barycentric weights per row)."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree
    tri = vertices[triangles]  # (T, 3, 3)
    k = min(_CANDIDATES, len(triangles))
    _, cand = cKDTree(tri.mean(axis=1)).query(points, k=k)
    cand = cand.reshape(len(points), k)
    t = tri[cand]  # (N, k, 3, 3)
    bary = closest_on_triangles(points[:, None, :], t[:, :, 0], t[:, :, 1], t[:, :, 2])
    closest = np.einsum("nkc,nkcd->nkd", bary, t)
    best = np.argmin(np.linalg.norm(closest - points[:, None, :], axis=-1), axis=1)
    rows = np.arange(len(points))
    weights, corners = bary[rows, best], triangles[cand[rows, best]]
    return sp.csr_array((weights.reshape(-1), (np.repeat(rows, 3), corners.reshape(-1))),
                        shape=(len(points), len(vertices)))


def _triangles(mesh: Mesh) -> np.ndarray:
    """The mesh's faces as ``(T, 3)`` position indices (fan-triangulated)."""
    corners = fan_triangles(mesh.faces.offsets, mesh.faces.values)
    return np.asarray(mesh.layout_positions, np.int64)[corners]


def _nearest_kept_ancestor(parents: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """For every joint, itself if kept, else its nearest kept ancestor (a root if none)."""
    target = np.arange(len(parents))
    for _ in range(len(parents)):
        move = ~kept[target] & (parents[target] != target)
        if not move.any():
            break
        target[move] = parents[target[move]]
    return target


def _joint_ranking(dna: DNA, meshes: Sequence[int]) -> np.ndarray:
    """Joints from most to least influential: each joint's skin weight over the LOD 0 meshes
    plus its descendants' (so a parent never ranks below a child), ties by depth and index."""
    d = dna.definition
    n = len(d.joint_names)
    parents = np.asarray(d.joint_hierarchy, np.int64)
    influence = np.zeros(n)
    for m in meshes:
        sw = dna.geometry.meshes[m].skin_weights
        influence += np.bincount(np.asarray(sw.joint_indices.values, np.int64),
                                 weights=np.asarray(sw.weights.values, np.float64), minlength=n)[:n]
    depth = np.zeros(n, np.int64)
    for j in range(n):  # parents come before children in a valid hierarchy
        depth[j] = 0 if parents[j] == j else depth[parents[j]] + 1
    subtree = influence.copy()
    for j in np.argsort(-depth, kind="stable"):
        if parents[j] != j:
            subtree[parents[j]] += subtree[j]
    return np.lexsort((np.arange(n), depth, -subtree))


def _decimate(mesh: Mesh, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """``(positions (V', 3) float64, triangles (T', 3))`` of the mesh reduced to about
    ``ratio`` of its triangles; the mesh itself when decimation leaves nothing."""
    import fast_simplification
    positions = np.asarray(mesh.positions, np.float64)
    tris = _triangles(mesh)
    if ratio < 1 and len(tris) > 1:
        p, t = fast_simplification.simplify(positions.astype(np.float32), tris.astype(np.int32),
                                            target_reduction=1.0 - ratio)
        if len(t):
            used = np.unique(t)
            remap = np.zeros(len(p), np.int64)
            remap[used] = np.arange(len(used))
            return np.asarray(p, np.float64)[used], remap[t]
    used = np.unique(tris) if len(tris) else np.arange(len(positions))
    remap = np.zeros(len(positions), np.int64)
    remap[used] = np.arange(len(used))
    return positions[used], remap[tris]


def _lod_mesh(dna: DNA, m: int, ratio: float, joint_target: np.ndarray, max_influence: int) -> tuple[Mesh, list]:
    """A decimated copy of mesh ``m`` with its data transferred; also its targets' channels."""
    import scipy.sparse as sp
    src = dna.geometry.meshes[m]
    points, tris = _decimate(src, ratio)
    old_p = np.asarray(src.positions, np.float64)
    src_tris = _triangles(src)
    B = barycentric_transfer(points, old_p, src_tris)
    n = len(points)
    # UVs and normals per source vertex (the average over its layouts, across seams), interpolated
    pos_of_layout = np.asarray(src.layout_positions, np.int64)
    uv = np.zeros((len(old_p), 2))
    nrm = np.zeros((len(old_p), 3))
    if len(src.texture_coordinates) and len(src.layout_texture_coordinates):
        np.add.at(uv, pos_of_layout, np.asarray(src.texture_coordinates, np.float64)[
            np.asarray(src.layout_texture_coordinates, np.int64)])
        uv /= np.maximum(np.bincount(pos_of_layout, minlength=len(old_p)), 1)[:, None]
    if len(src.normals) and len(src.layout_normals):
        np.add.at(nrm, pos_of_layout, np.asarray(src.normals, np.float64)[np.asarray(src.layout_normals, np.int64)])
    new_uv = B @ uv
    new_n = B @ nrm
    new_n /= np.maximum(np.linalg.norm(new_n, axis=1, keepdims=True), 1e-12)
    # skin weights: interpolated, moved to kept joints, the strongest few kept, normalised
    sw = src.skin_weights
    mesh = Mesh()
    mesh.positions = points.astype(np.float32)
    mesh.texture_coordinates = new_uv.astype(np.float32) if len(src.texture_coordinates) else np.zeros((0, 2), np.float32)
    mesh.normals = new_n.astype(np.float32) if len(src.normals) else np.zeros((0, 3), np.float32)
    layout = np.arange(n, dtype=np.uint32)
    mesh.layout_positions = layout
    mesh.layout_texture_coordinates = layout.copy() if len(src.texture_coordinates) else np.zeros(0, np.uint32)
    mesh.layout_normals = layout.copy() if len(src.normals) else np.zeros(0, np.uint32)
    mesh.faces = Ragged(tris.reshape(-1).astype(np.uint32), np.arange(0, 3 * len(tris) + 1, 3, dtype=np.int64))
    if len(sw):
        counts = np.asarray(sw.weights.counts, np.int64)
        total = int(counts.sum())
        W = sp.csr_array((np.asarray(sw.weights.values, np.float64)[:total],
                          (np.repeat(np.arange(len(counts)), counts),
                           joint_target[np.asarray(sw.joint_indices.values, np.int64)[:total]])),
                         shape=(len(old_p), len(joint_target)))
        coo = (B @ W).tocoo()
        keep = coo.data > 0
        vid, jid, w = coo.row[keep], coo.col[keep], coo.data[keep]
        order = np.lexsort((-w, vid))
        vid, jid, w = vid[order], jid[order], w[order]
        rank = np.arange(len(vid)) - np.searchsorted(vid, vid)
        top = rank < max(max_influence, 1)
        mesh.skin_weights = skin_from_triplets(n, vid[top].astype(np.int64), jid[top].astype(np.int64), w[top])
        mesh.maximum_influence_per_vertex = int(np.bincount(vid[top], minlength=n).max(initial=0))
    else:
        mesh.maximum_influence_per_vertex = src.maximum_influence_per_vertex
    targets, channels = [], []
    for t in src.blend_shape_targets:
        dense = np.zeros((len(old_p), 3))
        dense[np.asarray(t.vertex_indices, np.int64)] = np.asarray(t.deltas, np.float64)
        moved = (B @ dense).astype(np.float32)
        rows = np.nonzero((moved != 0).any(axis=1))[0]
        targets.append(BlendShapeTarget(moved[rows], rows.astype(np.uint32), int(t.blend_shape_channel_index)))
        channels.append(int(t.blend_shape_channel_index))
    mesh.blend_shape_targets = targets
    return mesh, channels


def _lod_name(name: str, k: int, taken: set) -> str:
    low = name.lower()
    at = low.rfind("lod0")
    base = name[:at] + name[at:at + 3] + str(k) + name[at + 4:] if at >= 0 else f"{name}_lod{k}"
    out, i = base, 1
    while out in taken:
        out, i = f"{base}_{i}", i + 1
    return out


def _ratios(count: int, ratios: Optional[Sequence[float]]) -> list[float]:
    if not isinstance(count, (int, np.integer)) or isinstance(count, bool) or count < 1:
        raise EditError(f"count must be a positive integer (the number of LODs), got {count!r}")
    if ratios is None:
        ratios = [0.5 ** k for k in range(1, count)]
    r = [float(x) for x in ratios]
    if len(r) == count and count and r[0] == 1.0:
        r = r[1:]
    if len(r) != count - 1 or any(not (0 < x <= 1) for x in r) or any(b > a for a, b in zip([1.0] + r, r)):
        raise EditError(f"ratios must give LODs 1..{count - 1} a fraction of LOD 0's triangles in (0, 1], "
                        f"not increasing ({count - 1} values, or {count} starting with 1), got {list(ratios)!r}")
    return r


def generate_lods(dna: DNA, count: int, ratios: Optional[Sequence[float]] = None) -> DNA:
    """Replace the rig's LODs by ``count`` LODs made from LOD 0 (in place; returns ``dna``).

    LOD ``k >= 1`` has LOD 0's meshes decimated to ``ratios[k - 1]`` of their triangles
    (default ``0.5 ** k``), named ``..lod<k>..``, with skin weights, blend shape deltas, UVs
    and normals interpolated barycentrically at each new vertex's closest point on LOD 0;
    and the ``ratios[k - 1]`` most influential joints (skin weight of a joint and its
    descendants: ancestor-closed, nested), the others' skin weights going to their nearest
    kept ancestor. Quaternion-represented joints are kept at every LOD, so that LOD 0
    evaluates as before. Blend shapes, animated maps, RBF solvers and ML networks of LOD 0 are used
    at every LOD; joint-group rows are reordered so that each LOD's rows are a prefix."""
    r = _ratios(count, ratios)
    if dna.geometry is None or dna.definition is None:
        raise EditError("generate_lods needs the definition and geometry layers")
    if dna.lod_count > 1:
        set_lods(dna, [0])
    d, b = dna.definition, dna.behavior
    lod0_meshes = np.asarray(d.lod_mesh_mapping.for_lod(0), np.int64)
    lod0_joints = np.asarray(d.lod_joint_mapping.for_lod(0), np.int64)
    parents = np.asarray(d.joint_hierarchy, np.int64)
    ranking = [j for j in _joint_ranking(dna, lod0_meshes) if j in set(lod0_joints.tolist())]
    if dna.joint_behavior_metadata is not None:  # quaternion joints (and their ancestors) stay at every LOD:
        forced = np.zeros(len(parents), bool)   # RigLogic multiplies their per-column rotations in an order
        forced[dna.joint_behavior_metadata.rotation_representation(len(parents)) == 1] = True  # set by the
        for _ in range(len(parents)):  # LODs that use each column, so dropping them would change LOD 0
            up = forced.copy()
            up[parents[forced]] = True
            if (up == forced).all():
                break
            forced = up
        ranking = [j for j in ranking if forced[j]] + [j for j in ranking if not forced[j]]
        least = int(forced[ranking].sum())
    else:
        least = 1
    if b is not None and dna.joint_behavior_metadata is not None:
        freeze_column_order(dna, 1)
    joint_lists, mesh_lists = [np.sort(lod0_joints)], [lod0_meshes]
    taken = set(d.mesh_names)
    pairs = list(zip(np.asarray(d.mesh_blend_shape_mesh_indices).tolist(),
                     np.asarray(d.mesh_blend_shape_channel_indices).tolist()))
    regions = dna.ml is not None and len(dna.ml.mesh_region_names) == len(d.mesh_names)
    for k, ratio in enumerate(r, start=1):
        keep = max(least, int(np.ceil(ratio * len(ranking))))
        kept = np.zeros(len(parents), bool)
        kept[ranking[:keep]] = True
        joint_lists.append(np.sort(np.asarray(ranking[:keep], np.int64)))
        target = _nearest_kept_ancestor(parents, kept)
        new_meshes = []
        for m in lod0_meshes:
            mesh, channels = _lod_mesh(dna, int(m), ratio, target, int(dna.geometry.meshes[m].maximum_influence_per_vertex))
            name = _lod_name(d.mesh_names[m], k, taken)
            taken.add(name)
            at = len(d.mesh_names)
            d.mesh_names.append(name)
            dna.geometry.meshes.append(mesh)
            pairs += [(at, c) for c in channels]
            if regions:
                dna.ml.mesh_region_names.append([])
                dna.ml.mesh_region_network_indices.append([])
            new_meshes.append(at)
        mesh_lists.append(np.asarray(new_meshes, np.int64))
    d.lod_joint_mapping = LODMapping.from_lists(joint_lists)
    d.lod_mesh_mapping = LODMapping.from_lists(mesh_lists)
    d.mesh_blend_shape_mesh_indices = np.array([p[0] for p in pairs], np.uint16)
    d.mesh_blend_shape_channel_indices = np.array([p[1] for p in pairs], np.uint16)
    for mapping in (d.lod_blend_shape_mapping, d.lod_animated_map_mapping):
        mapping.lods = np.zeros(count, np.uint16)
        mapping.indices = mapping.indices[:1] if mapping.indices else [np.zeros(0, np.uint16)]
    if dna.rbf is not None:
        m = dna.rbf.lod_solver_mapping
        m.lods, m.indices = np.zeros(count, np.uint16), (m.indices[:1] or [np.zeros(0, np.uint16)])
    if dna.ml is not None:
        _extend_ml(dna, count)
    if b is not None:
        depth = np.zeros(len(parents), np.int64)
        for lod, idx in enumerate(joint_lists):
            depth[idx[depth[idx] == lod]] = lod + 1
        for g in b.joint_groups:
            row_depth = depth[np.asarray(g.output_indices, np.int64) // ATTRS]
            order = np.argsort(-row_depth, kind="stable")
            g.output_indices = np.asarray(g.output_indices)[order].copy()
            g.values = np.ascontiguousarray(g.matrix[order]).reshape(-1)
            g.lods = np.array([np.count_nonzero(row_depth > lod) for lod in range(count)], np.uint16)
        b.blend_shape_lods = np.full(count, len(b.blend_shape_output_indices), np.uint16)
        b.animated_map_lods = np.full(count, len(b.animated_maps.output_indices), np.uint16)
    dna.descriptor.lod_count = count
    return dna


def _extend_ml(dna: DNA, count: int) -> None:
    """LOD 0's networks and ML operations at every LOD; MLP row counts repeated."""
    ml = dna.ml
    m = ml.lod_neural_network_mapping
    m.lods, m.indices = np.zeros(count, np.uint16), (m.indices[:1] or [np.zeros(0, np.uint16)])
    for td in ml.type_data:
        for mapping in td.lod_operation_mappings:
            mapping.lods, mapping.indices = np.zeros(count, np.uint16), (mapping.indices[:1] or
                                                                         [np.zeros(0, np.uint16)])
        for ops in td.operations:
            for op in ops:
                p = np.asarray(op.parameters)
                if int(op.operation_type) == _MLP and len(p) > 1:
                    op.parameters = np.concatenate([p[:1], np.repeat(p[1:], count)]).astype(p.dtype)
