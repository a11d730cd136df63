"""``dnarig fit``: the inverse rig, controls fitted to targets (needs the ``[torch]`` extra)."""

from __future__ import annotations

import argparse
import sys

from dnarig.cli.common import dump_json, load_dna, usage_error


def cmd_fit(args: argparse.Namespace) -> int:
    if args.smooth < 0 or args.sparsity < 0 or args.iterations < 1:
        usage_error("--smooth and --sparsity must be >= 0 and --iterations >= 1")
    if not args.output.lower().endswith((".json", ".csv")):
        usage_error(f"{args.output}: the clip must end in .json or .csv")
    try:
        from dnarig.torch.fit import Targets, fit
    except ImportError as e:
        print(f"dnarig: error: dnarig fit needs PyTorch and SciPy: pip install 'dnarig[torch]' ({e})", file=sys.stderr)
        return 1
    from dnarig.anim.clip import Clip
    from dnarig.exchange.clip_files import read_clip, write_clip
    from dnarig.rig.rig import Rig

    targets = Targets.from_npz(args.targets)
    dna, _ = load_dna(args.file)
    joints = targets.sections.get("joints")
    rotation = "quaternion" if joints is not None and any(n.endswith(".qw") for n in joints[0]) else "euler"
    rig = Rig(dna, rotation=rotation)
    init = None
    if args.init:
        clip = read_clip(args.init, kind=args.space)
        init = clip.to_controls(rig)
        if len(init) not in (1, targets.frames()):
            usage_error(f"--init {args.init}: {len(init)} frames, the targets have {targets.frames()}")
    result = fit(rig, targets, lod=args.lod, space=args.space, smooth=args.smooth, sparsity=args.sparsity,
                 method=args.method, init=init, dna=dna, iterations=args.iterations)
    write_clip(Clip(args.fps, result.names, result.controls, result.space), args.output)
    summary = {"frames": int(result.controls.shape[0]), "controls": len(result.names), "space": result.space,
               "lod": args.lod, "loss": result.loss, "iterations": result.iterations, "output": args.output}
    if args.json:
        dump_json(summary)
    elif not args.quiet:
        print(f"wrote {args.output} ({summary['frames']} frame(s) of {summary['controls']} {result.space} controls; "
              f"loss {result.loss:.3g} after {result.iterations} iterations)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit controls to targets (the inverse rig; needs dnarig[torch])",
                       description="Fit GUI (or raw) controls, bounded by their ranges, to targets in an .npz: "
                       "joints / blend_shapes / animated_maps as 'dnarig eval -o X.npz' writes them (with their "
                       "*_names), vertices/<mesh name> (F, V, 3), or landmarks (F, K, 3) with landmark_vertices "
                       "(K,) and landmark_mesh. All frames are fitted in one batch; the result is a clip that "
                       "'dnarig eval --clip' reads.")
    p.add_argument("file", nargs="?", help="DNA file; default: the bundled demo head")
    p.add_argument("--targets", required=True, metavar="T.npz", help="the targets (see above)")
    p.add_argument("-o", "--output", required=True, metavar="CLIP.json", help="the fitted clip (.json or .csv)")
    p.add_argument("--lod", type=int, default=0, help="level of detail (default 0)")
    p.add_argument("--space", choices=["gui", "raw"], default="gui", help="controls to fit (default gui)")
    p.add_argument("--smooth", type=float, default=0.0, metavar="W", help="temporal smoothness weight (default 0)")
    p.add_argument("--sparsity", type=float, default=0.0, help="weight of the prior towards few active controls")
    p.add_argument("--method", choices=["lbfgs", "adam"], default="lbfgs", help="optimiser (default lbfgs)")
    p.add_argument("--iterations", type=int, default=500, help="optimiser iterations (default 500)")
    p.add_argument("--init", metavar="CLIP", help="warm start from this clip (1 frame, or one per target frame)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate written into the clip (default 30)")
    p.add_argument("--json", action="store_true", help="machine-readable summary")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_fit)
