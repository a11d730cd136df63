"""Joint-group authoring and edit ops on the MetaHuman-scale conformance rig.

Rebuilds the rig's joint groups from its own joint matrix at thresholds 0, 1e-4 and 1e-3 and
prints, beside the rig's original groups (the baseline): groups, stored values, bytes, the
pruning error per kind of attribute, the evaluation difference against the original rig and
the batch evaluation speed; then times a few edit ops::

    .venv/bin/python benchmarks/bench_edit.py [--repeat 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import dnarig
from dnarig.edit import apply_commands
from dnarig.edit.joint_groups import joint_groups_from_matrix, joint_matrix, lod_joint_lists
from dnarig.rig.rig import Rig
from harness import RIG, median_seconds


def group_bytes(groups) -> int:
    return sum(20 + 4 * g.values.size + 2 * (len(g.input_indices) + len(g.output_indices) + len(g.joint_indices)
                                           + len(g.lods)) for g in groups)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--frames", type=int, default=1024)
    ap.add_argument("--json")
    args = ap.parse_args()
    dna = dnarig.read(RIG)
    x = np.random.default_rng(0).uniform(0, 1, (args.frames, dna.raw_control_count)).astype(np.float32)
    base_rig = Rig(dna)
    base = base_rig.evaluate(raw=x).joints
    base_fps = args.frames / median_seconds(lambda: base_rig.evaluate(raw=x), args.repeat)
    matrix, lods = joint_matrix(dna), lod_joint_lists(dna)
    rows = [{"threshold": "original", "groups": len(dna.behavior.joint_groups),
             "stored_values": sum(g.values.size for g in dna.behavior.joint_groups),
             "bytes": group_bytes(dna.behavior.joint_groups), "nonzero": int(matrix.nnz), "author_s": None,
             "max_error": None, "eval_max_abs": 0.0, "frames_per_s": base_fps}]
    for threshold in (0.0, 1e-4, 1e-3):
        t = time.perf_counter()
        authored = joint_groups_from_matrix(matrix, lods, threshold=threshold)
        seconds = time.perf_counter() - t
        out = dna.copy()
        out.behavior.joint_groups = authored.groups
        rig = Rig(out)
        got = rig.evaluate(raw=x).joints
        r = authored.report
        rows.append({"threshold": threshold, "groups": r.groups, "stored_values": r.stored_values,
                     "bytes": r.size_bytes, "nonzero": r.values_kept, "author_s": seconds,
                     "max_error": r.max_error(), "eval_max_abs": float(np.abs(got - base).max()),
                     "frames_per_s": args.frames / median_seconds(lambda: rig.evaluate(raw=x), args.repeat)})
    print(f"joint groups of {RIG.name} ({len(dna.definition.joint_names)} joints, {args.frames} frames, "
          f"LOD 0; a shared machine: ratios matter more than absolute figures)")
    print(f"{'threshold':>9} {'groups':>6} {'stored':>9} {'bytes':>9} {'saved':>6} {'non-zero':>8} {'author':>7} "
          f"{'frames/s':>9} {'vs orig':>7} {'eval max|d|':>11}  pruning error t/r/s")
    for row in rows:
        saved = 1 - row["bytes"] / rows[1]["bytes"]
        err = row["max_error"]
        err_s = "-" if err is None else "/".join(f"{err[k]:.2g}" for k in ("translation", "rotation", "scale"))
        author = "-" if row["author_s"] is None else f"{row['author_s']:.1f}s"
        print(f"{row['threshold']!s:>9} {row['groups']:>6} {row['stored_values']:>9,} {row['bytes']:>9,} "
              f"{saved:>6.1%} {row['nonzero']:>8,} {author:>7} {row['frames_per_s']:>9,.0f} "
              f"{row['frames_per_s'] / base_fps:>6.2f}x {row['eval_max_abs']:>11.2g}  {err_s}")
    ops = {
        "remove_joint": [{"op": "remove_joint", "name": dna.definition.joint_names[-1]}],
        "scale": [{"op": "scale", "factor": 0.01}],
        "set_lods [0, 4]": [{"op": "set_lods", "keep": [0, 4]}],
        "remove_blend_shape": [{"op": "remove_blend_shape", "name": dna.definition.blend_shape_channel_names[0]}],
    }
    print("edit ops (apply_commands: copy + op + validate), median:")
    timings = {}
    for name, commands in ops.items():
        timings[name] = median_seconds(lambda: apply_commands(dna, commands), args.repeat)
        print(f"  {name:<20} {timings[name] * 1e3:8.0f} ms")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"joint_groups": rows, "ops_s": timings}, fh, indent=2)


if __name__ == "__main__":
    main()
