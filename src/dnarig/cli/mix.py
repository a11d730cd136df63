"""``dnarig mix``: bake a timeline of layers (clips, procedural life, reactions) to one clip."""

from __future__ import annotations

import argparse

import numpy as np

from dnarig.cli.common import EVALUATION_LAYERS, dump_json, load_dna


def cmd_mix(args: argparse.Namespace) -> int:
    from dnarig.anim.mix import Timeline
    from dnarig.exchange.clip_files import write_clip
    from dnarig.exchange.timeline_files import read_timeline
    from dnarig.rig.rig import Rig

    dna, source = load_dna(args.dna, layers=EVALUATION_LAYERS)
    spec = read_timeline(args.timeline)
    timeline = Timeline(Rig(dna), spec, lod=args.lod)
    clip = timeline.bake()
    write_clip(clip, args.output)
    summary = {"timeline": args.timeline, "rig": source, "output": args.output, "fps": clip.fps,
               "frames": clip.frame_count, "duration": spec.duration, "kind": clip.kind,
               "controls": len(clip.names), "layers": [{"name": l.name, "kind": l.kind, "where": l.where}
                                                       for l in spec.layers],
               "range": [float(np.min(clip.values)), float(np.max(clip.values))]}
    if args.json:
        dump_json(summary)
    else:
        print(f"dnarig mix: {len(spec.layers)} layers on {source} -> {args.output}: {clip.frame_count} frames "
              f"at {clip.fps:g} fps of {len(clip.names)} {clip.kind} controls")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("mix", help="bake a timeline of layered clips, procedural layers and reactions to a clip",
                       description="Mix a timeline file (JSON: layers of clips in override or additive mode "
                       "with weights, masks and crossfades, procedural blinks/saccades/breathing/idle, and "
                       "reactions such as light or startle) in control space on a rig, clamp to each control's "
                       "range, and write the result as a clip. Clip paths are relative to the timeline file.")
    p.add_argument("timeline", metavar="TIMELINE.json", help="the timeline file")
    p.add_argument("--dna", metavar="FILE", help="the rig (default: the bundled demo head)")
    p.add_argument("-o", "--output", required=True, metavar="CLIP.json", help="output clip (.json or .csv)")
    p.add_argument("--lod", type=int, default=0, help="LOD used to measure the eyes for look-at targets (default 0)")
    p.add_argument("--json", action="store_true", help="print a summary as JSON")
    p.set_defaults(func=cmd_mix)
