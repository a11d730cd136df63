"""``dnarig convert``: between binary and JSON, format versions, layer and LOD subsets."""

from __future__ import annotations

import argparse
import os

from dnarig.cli.common import version_arg
from dnarig.dna.binary import SELECTIONS
from dnarig.dna.io import read, write

def cmd_convert(args: argparse.Namespace) -> int:
    dna = read(args.input, layers=args.layers, max_lod=args.max_lod, min_lod=args.min_lod, lods=args.lods,
               unknown_layers=args.unknown_layers)
    write(dna, args.output, version=args.version, format=args.format)
    if not args.quiet:
        fmt = args.format or ("json" if args.output.lower().endswith(".json") else "binary")
        version = args.version or str(dna.version)
        print(f"wrote {args.output} (DNA {version}, {fmt}, {os.path.getsize(args.output):,} bytes)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    layer_names = sorted(SELECTIONS)
    p = sub.add_parser("convert", help="convert between binary and JSON, versions, layer and LOD subsets",
                       description="Read INPUT (binary or JSON) and write OUTPUT, optionally at another format "
                       "version, with only some layers or LODs.")
    p.add_argument("input")
    p.add_argument("output")
    p.add_argument("--version", type=version_arg, help="target format version, e.g. 2.8 (default: the input's)")
    p.add_argument("--format", choices=["binary", "json"], help="default: json for a .json suffix, else binary")
    p.add_argument("--layers", nargs="+", default=["all"], choices=layer_names, metavar="LAYER",
                   help=f"keep only these layers: {', '.join(layer_names)}")
    p.add_argument("--max-lod", type=int, help="most detailed LOD to keep")
    p.add_argument("--min-lod", type=int, help="least detailed LOD to keep")
    p.add_argument("--lods", type=int, nargs="+", help="explicit LODs to keep")
    p.add_argument("--unknown-layers", choices=["preserve", "ignore"], default="preserve")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_convert)
