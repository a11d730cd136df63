"""``dnarig eval``: evaluate one pose or every frame of a clip and print or write the outputs."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

import numpy as np

from dnarig.cli.common import EVALUATION_LAYERS, dump_json, load_dna, make_rig, show_progress, usage_error

def _pose(pairs: Sequence[str]) -> dict[str, float]:
    """``NAME=VALUE`` pairs -> dict; a malformed pair is a usage error."""
    pose: dict[str, float] = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not sep or not name or number is None or not np.isfinite(number):
            usage_error(f"expected NAME=VALUE with a finite number, got {pair!r}")
        pose[name] = number
    return pose


def cmd_eval(args: argparse.Namespace) -> int:
    from dnarig.rig.results import SECTIONS, result_table, results_format, write_results
    if args.output:
        results_format(args.output)  # a bad suffix is reported before any work
    if args.file and "=" in args.file and not os.path.exists(args.file):
        args.pose.insert(0, args.file)  # a pose pair, not a file: the demo head is meant
        args.file = None
    dna, _ = load_dna(args.file, layers=EVALUATION_LAYERS)
    rig = make_rig(dna, args)
    sections = args.outputs or list(SECTIONS)
    if args.clip:
        if args.pose:
            usage_error("give a --clip or NAME=VALUE pairs, not both")
        from dnarig.anim.clip import evaluate_clip
        from dnarig.exchange.clip_files import read_clip
        clip = read_clip(args.clip, fps=args.fps)
        outputs = evaluate_clip(rig, clip, lod=args.lod, progress=show_progress(args))
        frames = len(clip.values)
    else:
        pose = _pose(args.pose)
        unknown = [n for n in pose if n not in (rig.raw_names if args.raw else rig.gui_names)]
        if unknown:
            kind = "raw" if args.raw else "GUI"
            print(f"dnarig: error: unknown {kind} control(s): {', '.join(unknown)}", file=sys.stderr)
            return 1
        # GUI poses leave the raw controls the GUI does not drive (quaternion inputs) at rest
        outputs = (rig.evaluate(raw=pose, lod=args.lod) if args.raw
                   else rig.evaluate(gui=pose, raw=rig.rest_raw, lod=args.lod))
        frames = 1
    if args.output:
        write_results(args.output, rig, outputs, sections)
        if not args.quiet:
            print(f"wrote {args.output} ({frames} frame(s), LOD {args.lod}: {', '.join(sections)})")
        return 0
    table = result_table(rig, outputs, sections)
    if args.json:
        dump_json({"frames": frames, "lod": args.lod,
               "sections": {s: dict(zip(names, v.T.tolist() if frames > 1 else v[0].tolist()))
                            for s, (names, v) in table.items()}})
        return 0
    for section, (names, values) in table.items():
        active = np.flatnonzero(np.any(values != 0, axis=0))
        print(f"{section}: {len(active)} of {len(names)} non-zero" + (" (last frame)" if frames > 1 else ""))
        for i in active[:args.limit] if args.limit > 0 else active:
            print(f"  {names[i]:<48} {values[-1, i]: .6g}")
        if 0 < args.limit < len(active):
            print(f"  ... {len(active) - args.limit} more (--limit 0 shows all)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from dnarig.rig.results import SECTIONS
    p = sub.add_parser("eval", help="evaluate a pose or a control clip",
                       description="Evaluate the rig for one pose given as NAME=VALUE pairs (GUI controls, or "
                       "raw with --raw) or for every frame of a clip (CSV or JSON), and print or write the "
                       "outputs: raw controls, correctives, joint deltas, blend shape weights, animated maps.")
    p.add_argument("file", nargs="?", help="DNA file; default: the bundled demo head")
    p.add_argument("pose", nargs="*", metavar="NAME=VALUE", help="control values of a single pose")
    p.add_argument("--clip", help="animation clip (.csv or .json) of control curves")
    p.add_argument("--fps", type=float, help="frame rate of a CSV clip without one")
    p.add_argument("--raw", action="store_true", help="NAME=VALUE pairs name raw controls, not GUI controls")
    p.add_argument("--lod", type=int, default=0, help="level of detail (default 0)")
    p.add_argument("--rotation", choices=["euler", "quaternion"], default="euler",
                   help="joint rotation output (default euler)")
    p.add_argument("--outputs", nargs="+", choices=list(SECTIONS),
                   metavar="SECTION", help="which outputs (default all)")
    p.add_argument("-o", "--output", metavar="OUT", help="write .csv, .json or .npz instead of printing")
    p.add_argument("--limit", type=int, default=20, help="values printed per section (0: all; default 20)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_eval)
