"""``dnarig synth``: seeded synthetic rigs with the real MetaHuman head's and body's dimensions."""

from __future__ import annotations

import argparse
import json
import os
import sys

from dnarig.cli.common import version_arg
from dnarig.dna.io import write

def cmd_synth(args: argparse.Namespace) -> int:
    """Generate a synthetic rig (``dnarig.rigs.synth``) and write it (JSON for a .json suffix)."""
    import time
    from dnarig.rigs.synth import describe, synthesize
    start = time.perf_counter()
    dna = synthesize(args.preset, seed=args.seed, geometry=args.geometry)
    seconds = time.perf_counter() - start
    write(dna, args.output, version=args.version)
    counts = describe(dna)
    info = {"file": args.output, "bytes": os.path.getsize(args.output), "preset": args.preset, "seed": args.seed,
            "geometry": args.geometry, "seconds": round(seconds, 3), **counts}
    if args.json:
        json.dump(info, sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif not args.quiet:
        geo = (f", {len(counts['vertices_per_mesh'])} meshes with {sum(counts['vertices_per_mesh']):,} vertices"
               if args.geometry else "")
        print(f"wrote {args.output} ({args.preset}, seed {args.seed}: {counts['lods']} LODs, "
              f"{counts['gui_controls']} GUI / {counts['raw_controls']} raw controls, {counts['psds']} PSDs, "
              f"{counts['joints']} joints, {counts['joint_groups']} joint groups "
              f"({counts['joint_group_values']:,} values), {counts['blend_shapes']} blend shapes, "
              f"{counts['animated_maps']} animated maps, {counts['rbf_solvers']} RBF solvers "
              f"({counts['rbf_poses']} poses), {counts['twists']} twists / {counts['swings']} swings{geo}; "
              f"{info['bytes']:,} bytes)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from dnarig.rigs.synth import PRESETS
    p = sub.add_parser("synth", help="generate a synthetic rig at real MetaHuman scale",
                       description="Generate a valid, seeded synthetic rig (same preset and seed, same bytes) "
                       "and write it: binary DNA, or JSON for a .json suffix.")
    p.add_argument("--preset", choices=list(PRESETS), default="tiny",
                   help="dimensions: tiny and small exercise every layer, metahuman-head and metahuman-body "
                   "have the real rigs' sizes (default: tiny)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--geometry", action="store_true", help="also generate the meshes (skin weights, blend shape "
                   "targets)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output file (.dna, or .json)")
    p.add_argument("--version", type=version_arg, help="file format version to write (default: 2.8)")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_synth)
