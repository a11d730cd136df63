"""``dnarig blender-addon``: build the Blender extension zip (the add-on with its wheels)."""

from __future__ import annotations

import argparse
import os
import sys


def cmd_blender_addon(args: argparse.Namespace) -> int:
    from dnarig.blender.extension import build_extension
    if args.wheel_dir is not None and not os.path.isdir(args.wheel_dir):
        print(f"dnarig: error: {args.wheel_dir}: not a directory", file=sys.stderr)
        return 1
    try:
        path = build_extension(args.output, pythons=args.python, wheel_dir=args.wheel_dir)
    except RuntimeError as e:
        print(f"dnarig: error: {e}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"wrote {path} ({os.path.getsize(path):,} bytes); install it in Blender 4.2+ with "
              f"Edit > Preferences > Get Extensions > Install from Disk")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from dnarig.blender.extension import BLENDER_PYTHONS
    p = sub.add_parser("blender-addon", help="build the Blender extension (.zip) with the wheels it needs",
                       description="Write a Blender 4.2+ extension zip: the add-on (File > Import > MetaHuman "
                       "DNA: a live rig with its face board, clip keying, baking) with wheels of dnarig and its "
                       "dependencies for this platform, so it installs offline.")
    p.add_argument("-o", "--output", required=True, metavar="ZIP", help="the extension zip to write")
    p.add_argument("--python", nargs="+", default=list(BLENDER_PYTHONS), metavar="X.Y",
                   help=f"Python versions to bundle wheels for (default: {' '.join(BLENDER_PYTHONS)}, "
                   "Blender 4.2-4.5 and 5.x)")
    p.add_argument("--wheel-dir", metavar="DIR", help="take the dependency wheels from DIR instead of pip download")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_blender_addon)
