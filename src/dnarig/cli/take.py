"""``dnarig take``: a performance take (Live Link Face, ARKit, Audio2Face, OpenFace, py-feat) to a
GUI-control clip for a DNA."""

from __future__ import annotations

import argparse
import os

from dnarig.cli.common import EVALUATION_LAYERS, dump_json, load_dna, usage_error


def _neutral(text: str):
    if text in ("auto", "none"):
        return text
    try:
        frame = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected auto, none or a frame number, got {text!r}") from None
    if frame < 0:
        raise argparse.ArgumentTypeError(f"a frame number is >= 0, got {frame}")
    return frame


def _fps(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < value <= 1000:
        raise argparse.ArgumentTypeError(f"fps must be in (0, 1000], got {text}")
    return value


def cmd_take(args: argparse.Namespace) -> int:
    from dnarig.anim.head import head_motion
    from dnarig.anim.mapping import gui_ranges, load_mapping, map_take, plan_mapping
    from dnarig.exchange.clip_files import write_clip
    from dnarig.exchange.takes import read_take

    if os.path.splitext(args.output)[1].lower() not in (".json", ".csv"):
        usage_error(f"{args.output}: the output clip must end in .json or .csv")
    if args.glb and os.path.splitext(args.glb)[1].lower() != ".glb":
        usage_error(f"{args.glb}: --glb must end in .glb")
    take = read_take(args.input, args.format)
    dna, source = load_dna(args.dna, **({} if args.glb else {"layers": EVALUATION_LAYERS}))
    mapping = load_mapping(args.mapping) if args.mapping else None
    clip = map_take(take, dna, mapping, fps=args.fps, neutral=args.neutral, filter=args.filter)
    write_clip(clip, args.output)
    head = head_motion(take, args.fps, mapping, neutral=args.neutral, filter=args.filter)
    if head is not None and head.joint not in dna.definition.joint_names:
        head = None  # a DNA without that joint: the clip alone
    if args.glb:
        from dnarig.exchange.gltf import export_glb
        export_glb(dna, args.glb, clip=clip, head=head)
    plan = plan_mapping(take.names, gui_ranges(dna)[0], mapping)
    report = {"output": args.output, "dna": source, "format": take.source, "take_rows": take.frame_count,
              "dropouts": int((~take.valid).sum()), "take_fps": take.fps, "frames": clip.frame_count,
              "fps": clip.fps, "seconds": round(clip.frame_count / clip.fps, 3), "neutral": args.neutral,
              "filter": args.filter, "glb": args.glb, "head_rotation": head is not None, **plan.report()}
    if args.json:
        dump_json(report)
    elif not args.quiet:
        print(f"wrote {args.output}: {clip.frame_count} frames at {clip.fps:g} fps, {len(clip.names)} GUI controls "
              f"of {source}, from a {take.source} take of {take.frame_count} rows ({report['dropouts']} dropouts "
              f"filled)")
        if args.glb:
            print(f"wrote {args.glb}: the clip{' and the head rotation' if head is not None else ''} as an animation")
        if plan.unmapped:
            print(f"  take curves the mapping does not use ({len(plan.unmapped)}): {', '.join(plan.unmapped)}")
        if plan.missing:
            print(f"  controls the mapping drives that this DNA lacks ({len(plan.missing)}): "
                  f"{', '.join(plan.missing)}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from dnarig.anim.filters import FILTERS
    from dnarig.exchange.takes import FORMATS

    p = sub.add_parser("take", help="map a performance take (Live Link Face, ARKit, Audio2Face, FACS) onto a DNA",
                       description="Read a performance take, resample it (dropouts and gaps filled, never "
                       "dropped), calibrate it to the performer, map it through the ARKit/FACS -> MetaHuman "
                       "table, filter it and write a GUI-control clip for the DNA: frame k at k / fps after "
                       "the take's first row, through its last.")
    p.add_argument("input", metavar="IN", help="the take: .csv, .json or .gesichter (gzip read transparently)")
    p.add_argument("--format", choices=FORMATS, default="auto", help="input format (default: auto, sniffed)")
    p.add_argument("--dna", metavar="FILE", help="target DNA; default: the bundled demo head")
    p.add_argument("--fps", type=_fps, help="clip frame rate (default: the take's)")
    p.add_argument("--neutral", type=_neutral, default="auto", metavar="auto|FRAME|none",
                   help="performer's neutral: auto (low percentiles, default), a clip frame, or none")
    p.add_argument("--filter", choices=FILTERS, default="one-euro", help="smoothing (default: one-euro)")
    p.add_argument("--mapping", metavar="FILE", help="your own mapping table (JSON) instead of the bundled one")
    p.add_argument("-o", "--output", required=True, metavar="CLIP", help="output clip, .json or .csv")
    p.add_argument("--glb", metavar="FILE", help="also export the DNA animated by the clip and the take's head "
                   "rotation (headYaw/Pitch/Roll turn the head joint) as a .glb")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_take)
