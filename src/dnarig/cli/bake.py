"""``dnarig bake``: a control clip evaluated into joint, blend-shape and animated-map curves."""

from __future__ import annotations

import argparse
import io
import os

from dnarig.cli.common import EVALUATION_LAYERS, dump_json, load_dna, show_progress, usage_error


def cmd_bake(args: argparse.Namespace) -> int:
    import numpy as np

    from dnarig.anim.bake import bake_clip
    from dnarig.dna.io import atomic_write
    from dnarig.exchange.clip_files import read_clip
    from dnarig.rig.rig import Rig
    if not args.output.lower().endswith(".npz"):
        usage_error(f"{args.output}: the output must end in .npz")
    dna, _ = load_dna(args.dna, layers=EVALUATION_LAYERS)
    clip = read_clip(args.clip, fps=args.fps)
    baked = bake_clip(Rig(dna), clip, lod=args.lod, progress=show_progress(args))
    buf = io.BytesIO()
    np.savez(buf, **baked)
    atomic_write(args.output, buf.getvalue())
    shapes = {k: list(v.shape) for k, v in baked.items() if k in ("joints", "blend_shapes", "animated_maps")}
    if args.json:
        dump_json({"output": args.output, "frames": clip.frame_count, "lod": args.lod, "shapes": shapes,
                   "bytes": os.path.getsize(args.output)})
    elif not args.quiet:
        print(f"wrote {args.output} ({clip.frame_count} frames at LOD {args.lod}: "
              + ", ".join(f"{k} {tuple(s)}" for k, s in shapes.items()) + ")")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bake", help="bake a clip into joint, blend-shape and animated-map curves (.npz)",
                       description="Evaluate every frame of a control clip on a rig and write the curves an "
                       "engine plays: joints (frames, joints, 9) deltas from the neutral pose, blend_shapes "
                       "(frames, channels), animated_maps (frames, maps), their *_names, and fps.")
    p.add_argument("clip", metavar="CLIP", help="control clip (.csv, .json, .npz or .dnaclip)")
    p.add_argument("--dna", metavar="FILE", help="the rig; default: the bundled demo head")
    p.add_argument("--lod", type=int, default=0, help="level of detail (default 0)")
    p.add_argument("-o", "--output", required=True, metavar="BAKED.npz")
    p.add_argument("--fps", type=float, help="frame rate of a CSV clip without one")
    p.add_argument("--json", action="store_true", help="machine-readable summary")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_bake)
