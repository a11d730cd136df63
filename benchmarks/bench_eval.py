"""Evaluation speed on the MetaHuman-scale conformance rig, beside the C++ reference.

    .venv/bin/python benchmarks/bench_eval.py [--repeat 51] [--batch 4096] [--json out.json]

Prints figure / ours / reference / ratio. The reference figures were measured on this
machine with OpenRigLogic (RigLogic 13.2.5, AVX build, float storage) and are quoted from
the project's evaluation issue; ours are medians measured in this process, side by side
with a pure-numpy baseline (per-group gather + matmul + scatter of the joint groups).
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Optional

import numpy as np

import dnarig
from harness import RIG, median_seconds
from dnarig.bench import BATCH_TARGET_FPS, REFERENCE as SUITE_REFERENCE, Row, print_table, row, write_json
from dnarig.rig.rig import Rig


#: OpenRigLogic on this machine, from the package's suite (value only; units as its names say)
REFERENCE = {name: value for name, (value, _unit) in SUITE_REFERENCE.items()}


def median_us(fn: Callable[[], object], repeat: int) -> float:
    return median_seconds(fn, repeat) * 1e6


def numpy_joints(rig: Rig, controls: np.ndarray, lod: int) -> np.ndarray:
    """Baseline: the joint groups with plain numpy (gather, matmul, scatter per group)."""
    out = np.zeros((controls.shape[0], rig.layout.joints * rig.layout.attributes), np.float32)
    for p in rig.linear_groups.parts:
        r, c = p.rows[lod], p.cols[lod]
        if r:
            out[:, p.outputs[:r]] = controls[:, p.inputs[:c]] @ p.matrix[:r, :c].T
    return out


def run(repeat: int, batch: int) -> list[Row]:
    dna = dnarig.read(RIG)
    rows: list[Row] = []

    def add(name: str, ours: float, unit: str, ref: Optional[float] = None, note: str = "") -> None:
        rows.append(row(RIG.stem, name, ours, unit, ref, note))

    Rig(dna)  # load the compiled kernels once
    add("build rig", median_us(lambda: Rig(dna), max(repeat // 5, 3)) / 1e3, "ms", REFERENCE["build rig"])
    rig = Rig(dna)
    rng = np.random.default_rng(0)
    x = rng.random(rig.layout.raw).astype(np.float32)
    for lod, ref in ((0, "evaluate LOD 0"), (3, None), (7, "evaluate LOD 7")):
        add(f"evaluate(raw=x) LOD {lod}", median_us(lambda: rig.evaluate(raw=x, lod=lod), repeat), "us",
            REFERENCE.get(ref) if ref else None)
    inst = rig.instance()

    def round_trip() -> None:
        inst.set_raw(x)
        out = inst.calculate()
        out.joints, out.blend_shapes, out.animated_maps  # noqa: B018 - read the three outputs

    add("instance round trip LOD 0", median_us(round_trip, repeat), "us",
        REFERENCE["instance round trip"])
    one_core = Rig(dna, parallel=False)
    for lod, ref in ((0, "evaluate LOD 0"), (3, None), (7, "evaluate LOD 7")):
        add(f"evaluate(raw=x) LOD {lod}, one core", median_us(lambda: one_core.evaluate(raw=x, lod=lod), repeat),
            "us", REFERENCE.get(ref) if ref else None, note="Rig(dna, parallel=False)")
    controls = np.tile(rig.initial_controls, (1, 1))
    controls[:, :rig.layout.raw] = x
    add("numpy baseline: joints only, 1 frame", median_us(lambda: numpy_joints(rig, controls, 0), repeat), "us",
        note="pure-numpy joint groups, for comparison")
    X = rng.random((batch, rig.layout.raw)).astype(np.float32)
    t = median_us(lambda: one_core.evaluate(raw=X, lod=0), 3)
    add(f"batch {batch} frames LOD 0, one core", batch / t * 1e6, "frames/s",
        REFERENCE["batch, one core"],
        note=f"target {BATCH_TARGET_FPS:,.0f} frames/s (5x reference)")
    t = median_us(lambda: rig.evaluate(raw=X, lod=0), 3)
    add(f"batch {batch} frames LOD 0, all cores", batch / t * 1e6, "frames/s",
        REFERENCE["batch, one core"])
    frame = one_core.new_frame(batch)
    frame.controls[:, :rig.layout.raw] = X
    t = median_us(lambda: one_core.linear_groups.run(frame, 0), 3)
    add(f"joint groups only: batch {batch}, one core", batch / t * 1e6, "frames/s",
        note="the linear joint-group kernel alone (tiles of frames)")
    t = median_us(lambda: numpy_joints(rig, frame.controls, 0), 3)
    add(f"numpy baseline: joints only, batch {batch}", batch / t * 1e6, "frames/s",
        note="BLAS matmul per group (summation order depends on the batch)")
    for k in (0, 3, 7):
        small = Rig(dna, max_lod=k)
        add(f"joint matrix bytes, max_lod={k}", small.linear_groups.values.nbytes / 1e6, "MB")
    rows += body_rows(repeat, batch)
    return rows


def body_rows(repeat: int, batch: int) -> list[Row]:
    """The synthetic MetaHuman-5-like body: 72 RBF solvers on joint quaternions, twist/swing."""
    from dnarig.rigs.synth import synthesize
    body = synthesize("metahuman-body", seed=0)
    rng = np.random.default_rng(1)
    out = []
    for rotation in ("euler", "quaternion"):
        rig = Rig(body, rotation=rotation)
        q = rng.normal(size=(batch, rig.layout.raw // 4, 4)).astype(np.float32)
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        X = q.reshape(batch, -1)
        for lod in (0, 3):
            t = median_us(lambda: rig.evaluate(raw=X[0], lod=lod), repeat)
            out.append(row("metahuman-body", f"{rotation}: evaluate 1 frame LOD {lod}", t, "us",
                           note="72 RBF solvers, 12 twist/swing"))
        t = median_us(lambda: rig.evaluate(raw=X, lod=0), 3)
        out.append(row("metahuman-body", f"{rotation}: batch {batch} LOD 0", batch / t * 1e6, "frames/s"))
    return out


def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=51)
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--json", metavar="PATH", help="also write the figures to PATH")
    args = ap.parse_args(argv)
    print(f"{RIG.name}: 263 raw controls, 545 PSDs, 870 joints in 122 groups, 2 M joint values")
    rows = run(args.repeat, args.batch)
    print_table(rows)
    if args.json:
        write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
