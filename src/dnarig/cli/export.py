"""``dnarig export``: meshes, skeleton, morph targets and baked animation to glTF, or a posed OBJ."""

from __future__ import annotations

import argparse
import os
import sys

from dnarig.cli.common import load_dna, show_progress, usage_error

def cmd_export(args: argparse.Namespace) -> int:
    from dnarig.exchange.clip_files import read_clip
    dna, source = load_dna(args.file)
    if dna.geometry is None or not dna.geometry.meshes:
        print(f"dnarig: error: {source}: no geometry layer to export", file=sys.stderr)
        return 1
    clip = read_clip(args.anim, fps=args.fps) if args.anim else None
    suffix = os.path.splitext(args.output)[1].lower()
    if suffix == ".glb":
        from dnarig.exchange.gltf import export_glb
        export_glb(dna, args.output, lod=args.lod, clip=clip, blend_shapes=not args.no_blend_shapes,
                   all_joints=args.all_joints, progress=show_progress(args))
        written = f"{clip.frame_count} frames" if clip else "neutral"
    elif suffix == ".obj":
        from dnarig.exchange.obj import export_posed_obj
        from dnarig.mesh.meshes import lod_meshes
        outputs, written = None, "neutral"
        if clip is not None:
            from dnarig.anim.clip import evaluate_clip
            from dnarig.rig.rig import Rig
            frame = args.frame if args.frame >= 0 else clip.frame_count + args.frame
            if not 0 <= frame < clip.frame_count:
                usage_error(f"--frame {args.frame} outside the clip's {clip.frame_count} frames")
            rig = Rig(dna)
            one = type(clip)(clip.fps, clip.names, clip.values[frame:frame + 1], clip.kind)
            outputs = evaluate_clip(rig, one, lod=args.lod).frame(0)
            written = f"frame {frame} of {clip.frame_count}"
        export_posed_obj(args.output, dna, lod_meshes(dna, args.lod), outputs, units=args.units)
        written += f", {args.units}"
    else:
        usage_error(f"{args.output}: the output must end in .glb or .obj")
    if not args.quiet:
        print(f"wrote {args.output} (LOD {args.lod}, {written}, {os.path.getsize(args.output):,} bytes)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export meshes, skeleton and animation to glTF (.glb) or OBJ",
                       description="Write the skinned meshes of one LOD with their joint hierarchy and blend "
                       "shapes as morph targets to a glTF 2.0 binary (.glb), optionally with a control clip "
                       "baked as animation; or one posed frame as Wavefront OBJ (.obj).")
    p.add_argument("file", nargs="?", help="DNA file with geometry; default: the bundled demo head")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output .glb or .obj")
    p.add_argument("--lod", type=int, default=0, help="level of detail (default 0)")
    p.add_argument("--anim", metavar="CLIP", help="control clip (.csv, .json, .npz or .dnaclip) to bake as animation")
    p.add_argument("--fps", type=float, help="frame rate of a CSV clip without one")
    p.add_argument("--frame", type=int, default=-1, help="for .obj with --anim: the frame to pose (default last)")
    p.add_argument("--no-blend-shapes", action="store_true", help="glTF without morph targets")
    p.add_argument("--all-joints", action="store_true", help="glTF with every DNA joint, not only the LOD's joints, "
                   "the joints its meshes are skinned to and their ancestors")
    p.add_argument("--units", choices=["m", "cm"], default="m",
                   help="OBJ units (default m, as glTF; both in glTF's axes)")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_export)
