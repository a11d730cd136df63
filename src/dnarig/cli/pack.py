"""``dnarig pack`` / ``dnarig unpack``: clips to and from the packed ``.dnaclip`` format."""

from __future__ import annotations

import argparse
import math
import os

from dnarig.cli.common import dump_json, usage_error


def _error_bound(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value == 0 or (math.isfinite(value) and value > 0)):
        raise argparse.ArgumentTypeError(f"the error bound must be 0 or positive, got {text}")
    return value


def cmd_pack(args: argparse.Namespace) -> int:
    from dnarig.exchange.clip_files import read_clip
    from dnarig.exchange.dnaclip import write_dnaclip
    if not args.output.lower().endswith(".dnaclip"):
        usage_error(f"{args.output}: the output must end in .dnaclip")
    clip = read_clip(args.clip, fps=args.fps)
    write_dnaclip(clip, args.output, args.error)
    size_in, size_out = clip.values.nbytes, os.path.getsize(args.output)
    if args.json:
        dump_json({"output": args.output, "frames": clip.frame_count, "curves": len(clip.names),
                   "error": args.error, "float32_bytes": size_in, "bytes": size_out, "ratio": size_in / size_out})
    elif not args.quiet:
        print(f"wrote {args.output} ({clip.frame_count} frames x {len(clip.names)} curves, "
              f"{'lossless' if args.error == 0 else f'error <= {args.error:g}'}, {size_out:,} bytes, "
              f"{size_in / size_out:.2f}x smaller than float32)")
    return 0


def cmd_unpack(args: argparse.Namespace) -> int:
    from dnarig.exchange.clip_files import write_clip
    from dnarig.exchange.dnaclip import read_dnaclip
    suffix = os.path.splitext(args.output)[1].lower()
    if suffix not in (".json", ".csv", ".npz"):
        usage_error(f"{args.output}: the output must end in .json, .csv or .npz")
    packed = read_dnaclip(args.input)
    clip = packed.to_clip()
    write_clip(clip, args.output)
    if args.json:
        dump_json({"output": args.output, "frames": clip.frame_count, "curves": len(clip.names),
                   "fps": clip.fps, "kind": clip.kind, "error": packed.error})
    elif not args.quiet:
        print(f"wrote {args.output} ({clip.frame_count} frames x {len(clip.names)} curves at {clip.fps:g} fps)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pack", help="pack a clip into a compact .dnaclip (lossless or within an error)",
                       description="Compress a control clip (.csv, .json, .npz or .dnaclip) into a .dnaclip: "
                       "bit-exact with --error 0 (the default), or every value within E with --error E.")
    p.add_argument("clip", metavar="CLIP", help="the clip to pack")
    p.add_argument("-o", "--output", required=True, metavar="OUT.dnaclip")
    p.add_argument("--error", type=_error_bound, default=0.0, metavar="0|E",
                   help="largest |decoded - original| of any value (default 0: lossless)")
    p.add_argument("--fps", type=float, help="frame rate of a CSV clip without one")
    p.add_argument("--json", action="store_true", help="machine-readable summary")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_pack)
    p = sub.add_parser("unpack", help="unpack a .dnaclip into a .json, .csv or .npz clip",
                       description="Decode a .dnaclip into a clip file.")
    p.add_argument("input", metavar="IN.dnaclip")
    p.add_argument("-o", "--output", required=True, metavar="CLIP", help="output .json, .csv or .npz")
    p.add_argument("--json", action="store_true", help="machine-readable summary")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_unpack)
