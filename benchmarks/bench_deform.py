"""Deformation speed on the synthetic MetaHuman-scale head (24,049 vertices, 782 channels).

    .venv/bin/python benchmarks/bench_deform.py [--repeat 21]

Prints per-frame milliseconds of blend shapes, skinning, normals and the whole
``deform()`` (plus the skin matrices of :mod:`dnarig.rig.skeleton`), for batch 1 and batch 16,
for the numba kernels of :mod:`dnarig.mesh.deform` beside the earlier pure-numpy path (kept here
only as the baseline: bincount scatter for blend shapes, einsum per influence for skinning,
bincount for normals, float64). Every channel has a non-zero weight and every joint a pose
delta. Medians of ``--repeat`` calls, both paths timed in the same process.
"""

from __future__ import annotations

import argparse

import numpy as np

from harness import median_seconds
from dnarig.mesh.deform import DeformableMesh, apply_blend_shapes, deform, linear_blend_skinning, vertex_normals
from dnarig.rig.skeleton import Skeleton
from dnarig.rigs.synth import synthesize


def numpy_blend_shapes(mesh: DeformableMesh, weights: np.ndarray) -> np.ndarray:
    """Baseline: every delta weighted and accumulated with one float64 ``bincount``."""
    flat = weights.reshape(-1, weights.shape[-1])
    b, v = flat.shape[0], len(mesh.positions)
    contrib = flat[:, mesh.delta_channels, None] * mesh.delta_values
    bins = (np.arange(b)[:, None, None] * v + mesh.delta_vertices[None, :, None]) * 3 + np.arange(3)
    offsets = np.bincount(bins.ravel(), weights=contrib.ravel(), minlength=b * v * 3)
    return mesh.positions + offsets.astype(np.float32).reshape(weights.shape[:-1] + (v, 3))


def numpy_skinning(mesh: DeformableMesh, positions: np.ndarray, skin: np.ndarray) -> np.ndarray:
    """Baseline: gather each influence's matrices for all vertices, float64 einsum."""
    pos, mats = positions.astype(np.float64), skin[..., :3, :].astype(np.float64)
    out = np.zeros_like(pos)
    for i in range(mesh.skin_weights.shape[1]):
        m = mats[..., mesh.skin_joints[:, i], :, :]
        out += mesh.skin_weights[:, i, None] * (np.einsum("...ij,...j->...i", m[..., :3], pos) + m[..., 3])
    return out.astype(np.float32)


def numpy_normals(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Baseline: float64 cross products scattered to the corners with ``bincount``."""
    pos = positions.astype(np.float64).reshape((-1,) + positions.shape[-2:])
    b, v = pos.shape[:2]
    p0, p1, p2 = (pos[:, triangles[:, c]] for c in range(3))
    face = np.cross(p1 - p0, p2 - p0)
    bins = ((np.arange(b)[:, None, None] * v + triangles[None]) * 3)[..., None] + np.arange(3)
    acc = np.bincount(bins.ravel(), weights=np.broadcast_to(face[:, :, None], bins.shape).ravel(),
                      minlength=b * v * 3).reshape(b, v, 3)
    norm = np.linalg.norm(acc, axis=-1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0).astype(np.float32).reshape(positions.shape)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21)
    args = parser.parse_args()

    dna = synthesize("metahuman-head", seed=0, geometry=True)
    mesh, skeleton = DeformableMesh.from_dna(dna, 0), Skeleton.from_dna(dna)
    channels = len(dna.definition.blend_shape_channel_names)
    rng = np.random.default_rng(0)
    print(f"mesh 0: {len(mesh.positions)} vertices, {len(mesh.triangles)} triangles, {len(mesh.delta_vertices)} "
          f"deltas over {channels} channels, {mesh.skin_weights.shape[1]} influences max, "
          f"{skeleton.joint_count} joints; ms per frame, median of {args.repeat}")
    print(f"{'batch':>5} {'figure':<14} {'numpy':>8} {'numba':>8} {'speed-up':>8}")
    for batch in (1, 16):
        lead = () if batch == 1 else (batch,)
        weights = rng.uniform(0.05, 1.0, size=lead + (channels,)).astype(np.float32)
        deltas = rng.normal(size=lead + (skeleton.joint_count, 9)) * ([0.1] * 3 + [2.0] * 3 + [0.01] * 3)
        skin = skeleton.skin_matrices(deltas)
        blended = apply_blend_shapes(mesh.positions, mesh.delta_values, mesh.delta_vertices, mesh.delta_channels,
                                     weights)
        figures = {
            "blend shapes": (lambda: numpy_blend_shapes(mesh, weights), lambda: deform(mesh, weights, None, False)),
            "skinning": (lambda: numpy_skinning(mesh, blended, skin),
                         lambda: linear_blend_skinning(blended, mesh.skin_joints, mesh.skin_weights, skin)),
            "normals": (lambda: numpy_normals(blended, mesh.triangles),
                        lambda: vertex_normals(blended, mesh.triangles)),
            "vertices": (lambda: numpy_skinning(mesh, numpy_blend_shapes(mesh, weights), skin),
                         lambda: deform(mesh, weights, skin, False)),
            "total": (lambda: (lambda p: (p, numpy_normals(p, mesh.triangles)))(
                          numpy_skinning(mesh, numpy_blend_shapes(mesh, weights), skin)),
                      lambda: deform(mesh, weights, skin)),
            "skin matrices": (None, lambda: skeleton.skin_matrices(deltas)),
        }
        for name, (old, new) in figures.items():
            t_new = median_seconds(new, args.repeat) * 1e3 / batch
            if old is None:
                print(f"{batch:>5} {name:<14} {'-':>8} {t_new:8.3f}")
                continue
            t_old = median_seconds(old, max(3, args.repeat // 4)) * 1e3 / batch
            print(f"{batch:>5} {name:<14} {t_old:8.3f} {t_new:8.3f} {t_old / t_new:7.1f}x")
        new_p, new_n = deform(mesh, weights, skin)
        old_p = numpy_skinning(mesh, numpy_blend_shapes(mesh, weights), skin)
        print(f"{batch:>5} max |numba - numpy|: positions {np.abs(new_p - old_p).max():.2e}, "
              f"normals of the same positions {np.abs(new_n - numpy_normals(new_p, mesh.triangles)).max():.2e}")


if __name__ == "__main__":
    main()
