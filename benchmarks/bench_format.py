"""Read/write speed of the DNA format code on the MetaHuman-scale conformance rig.

Prints a table (figure, ours, reference, ratio) and optionally writes the figures as JSON::

    .venv/bin/python benchmarks/bench_format.py [--repeat 21] [--json out.json]

Every figure is the median of ``--repeat`` runs measured side by side in this process.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Optional

import numpy as np

import dnarig
from dnarig.rigs.synth import synthesize
from harness import RIG, median_seconds
from dnarig.bench import REFERENCE, Row, print_table, row, write_json


#: measured on this machine with OpenRigLogic's Python bindings (issue #2 / #3 of this project):
#: the reference reads the whole file (all layers) in 17 ms, median.
REFERENCE_MS = {"read all layers": REFERENCE["read all layers"][0]}
#: targets that have no reference figure
TARGET_MS = {"write binary": 100.0}


def median_ms(fn: Callable[[], object], repeat: int) -> float:
    return median_seconds(fn, repeat) * 1e3


def big_mesh(vertices: int = 24049, targets: int = 700, deltas: int = 2000, seed: int = 0) -> dnarig.Mesh:
    """A head-sized mesh (quads, 4 influences per vertex, sparse blend shape targets)."""
    rng = np.random.default_rng(seed)
    n_faces = vertices
    layout = np.arange(vertices, dtype=np.uint32)
    faces = rng.integers(0, vertices, (n_faces, 4)).astype(np.uint32)
    weights = np.full((vertices, 4), 0.25, np.float32)
    joints = rng.integers(0, 800, (vertices, 4)).astype(np.uint16)
    offsets = np.arange(0, 4 * vertices + 1, 4, dtype=np.int64)
    mesh = dnarig.Mesh(
        positions=rng.normal(size=(vertices, 3)).astype(np.float32),
        texture_coordinates=rng.random((vertices, 2)).astype(np.float32),
        normals=rng.normal(size=(vertices, 3)).astype(np.float32),
        layout_positions=layout, layout_texture_coordinates=layout, layout_normals=layout,
        faces=dnarig.Ragged(faces.reshape(-1), np.arange(0, 4 * n_faces + 1, 4, dtype=np.int64)),
        maximum_influence_per_vertex=4,
        skin_weights=dnarig.SkinWeights(dnarig.Ragged(weights.reshape(-1), offsets),
                                        dnarig.Ragged(joints.reshape(-1), offsets)),
        blend_shape_targets=[dnarig.BlendShapeTarget(rng.normal(size=(deltas, 3)).astype(np.float32),
                                                     np.sort(rng.choice(vertices, deltas, replace=False)).astype(np.uint32), t)
                             for t in range(targets)])
    return mesh


def run(repeat: int, with_json: bool) -> list[Row]:
    dna = dnarig.read(RIG)
    data = dnarig.to_bytes(dna)
    rows = []

    def add(name: str, fn: Callable[[], object], n: Optional[int] = None) -> None:
        ms = median_ms(fn, n or repeat)
        ref = REFERENCE_MS.get(name)
        target = TARGET_MS.get(name)
        rows.append(row(RIG.stem, name, ms, "ms", ref, f"target <= {target:.0f} ms" if target else ""))

    add("read all layers", lambda: dnarig.read(RIG))
    add("read definition + behavior", lambda: dnarig.read(data, layers="behavior"))
    stripped = dnarig.read(RIG)
    stripped.geometry = dnarig.Geometry()
    no_geometry = dnarig.to_bytes(stripped)
    add("  same, file without geometry", lambda: dnarig.read(no_geometry, layers="behavior"))
    stripped.geometry = dnarig.Geometry([big_mesh()])
    big_geometry = dnarig.to_bytes(stripped)
    add(f"  same, +{len(big_geometry) - len(no_geometry) >> 20} MB head geometry",
        lambda: dnarig.read(big_geometry, layers="behavior"))
    add("read geometry of that head mesh", lambda: dnarig.read(big_geometry, layers="geometry"), 5)
    add("write that head mesh file", lambda: dnarig.to_bytes(stripped), 5)
    # a whole synthetic MetaHuman head (~26 MB): 11 meshes (24,049 vertices in the largest),
    # 1..8 influences per vertex, triangles and quads, 2,862 blend shape targets
    head = synthesize("metahuman-head", 0, geometry=True)
    head_file = dnarig.to_bytes(head)
    add("read synthetic head geometry", lambda: dnarig.read(head_file, layers="geometry"), 9)
    add("write that synthetic head", lambda: dnarig.to_bytes(head), 5)
    add("read descriptor only", lambda: dnarig.read(RIG, layers="descriptor"))
    add("read geometry", lambda: dnarig.read(RIG, layers="geometry"))
    add("read all, LOD 3..7 only", lambda: dnarig.read(RIG, max_lod=3))
    add("read from bytes in memory", lambda: dnarig.read(data))
    add("write binary", lambda: dnarig.to_bytes(dna))
    if with_json:
        text = dnarig.to_bytes(dna, format="json")
        add("write JSON", lambda: dnarig.to_bytes(dna, format="json"), 3)
        add("read JSON", lambda: dnarig.read(text), 3)
    return rows


def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--no-json", action="store_true", help="skip the (slow) JSON figures")
    ap.add_argument("--json", metavar="PATH", help="also write the figures to PATH")
    args = ap.parse_args(argv)
    print(f"{RIG.name}: {RIG.stat().st_size:,} bytes")
    rows = run(args.repeat, not args.no_json)
    print_table(rows)
    if args.json:
        write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
