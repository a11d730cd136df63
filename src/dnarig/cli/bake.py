"""``dnarig bake``: takes evaluated on rigs into joint, blend-shape, animated-map (and vertex)
curves: one take onto one DNA into ``BAKED.npz`` on this machine, or many takes onto many DNAs at
several LODs into a Zarr v3 store on Dask distributed (resumable, fault tolerant)."""

from __future__ import annotations

import argparse
import io
import os
import sys

from dnarig.cli.common import EVALUATION_LAYERS, dump_json, load_dna, show_progress, usage_error

_OUTPUTS = ("joints", "blend_shapes", "animated_maps", "vertices")


def _lods(text: str) -> tuple[int, ...]:
    try:
        lods = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LODs like 0,3, got {text!r}") from None
    if not lods or min(lods) < 0:
        raise argparse.ArgumentTypeError(f"expected LODs >= 0 like 0,3, got {text!r}")
    return lods


def _outputs(text: str) -> tuple[str, ...]:
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [n for n in names if n not in _OUTPUTS]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"unknown output(s) {', '.join(bad) or text!r}: expected {','.join(_OUTPUTS)}")
    return names


def _bake_npz(args: argparse.Namespace) -> int:
    import numpy as np

    from dnarig.anim.bake import bake_clip
    from dnarig.bake.inputs import clip_for, load_take
    from dnarig.dna.io import atomic_write
    from dnarig.exchange.clip_files import read_clip
    from dnarig.rig.rig import Rig
    if len(args.lods) != 1 or "vertices" in args.outputs:
        usage_error("a .npz bake holds one LOD and no vertices: bake into a store (--out STORE.zarr) instead")
    lod = args.lods[0]
    dna, _ = load_dna(args.dna[0] if args.dna else None, layers=EVALUATION_LAYERS)
    clip = read_clip(args.takes[0], fps=args.fps) if args.fps else clip_for(load_take(args.takes[0]), dna)[0]
    baked = bake_clip(Rig(dna), clip, lod=lod, outputs=args.outputs, progress=show_progress(args))
    buf = io.BytesIO()
    np.savez(buf, **baked)
    atomic_write(args.output, buf.getvalue())
    shapes = {k: list(v.shape) for k, v in baked.items() if k in _OUTPUTS}
    if args.json:
        dump_json({"output": args.output, "frames": clip.frame_count, "lod": lod, "shapes": shapes,
                   "bytes": os.path.getsize(args.output)})
    elif not args.quiet:
        print(f"wrote {args.output} ({clip.frame_count} frames at LOD {lod}: "
              + ", ".join(f"{k} {tuple(s)}" for k, s in shapes.items()) + ")")
    return 0


def _bake_store(args: argparse.Namespace) -> int:
    from dnarig.bake.run import bake_store
    if not args.dna:
        usage_error("a store bake needs at least one --dna FILE")
    if not (args.cluster == "local" or args.cluster.startswith("tcp://")):
        usage_error(f"--cluster must be local or tcp://HOST:PORT, got {args.cluster!r}")
    summary = bake_store(args.takes, args.dna, args.output, cluster=args.cluster, workers=args.workers,
                         lods=args.lods, outputs=args.outputs, chunk_frames=args.chunk_frames, force=args.force,
                         progress=show_progress(args), log=None if args.json or args.quiet else sys.stderr)
    if args.json:
        dump_json(summary.as_dict())
    elif not args.quiet:
        size = "" if summary.store_bytes is None else f", store {summary.store_bytes / 1e6:.1f} MB"
        print(f"baked {summary.frames} frames in {summary.chunks} chunks ({summary.frames_skipped} frames in "
              f"{summary.chunks_skipped} chunks already done) into {len(summary.groups)} groups of {args.output} "
              f"in {summary.seconds:.1f} s: {summary.frames_per_second:.0f} frames/s, "
              f"{summary.bytes_written / 1e6:.1f} MB of arrays{size}")
        for group, names in summary.ignored.items():
            more = f" and {len(names) - 6} more (--json lists all)" if len(names) > 6 else ""
            print(f"  {group}: {len(names)} control(s) the DNA lacks, ignored: {', '.join(names[:6])}{more}")
    for failure in summary.failures:
        print(f"dnarig: failed: {failure['file']}: {failure['error']}", file=sys.stderr)
    return 1 if summary.failures else 0


def cmd_bake(args: argparse.Namespace) -> int:
    if args.chunk_frames < 1:
        usage_error(f"--chunk-frames must be at least 1, got {args.chunk_frames}")
    if args.output.lower().endswith(".npz"):
        if len(args.takes) != 1 or len(args.dna or []) > 1:
            usage_error("a .npz bake is one take onto one DNA: bake into a store (--out STORE.zarr) instead")
        return _bake_npz(args)
    return _bake_store(args)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bake", help="bake takes onto rigs: one into BAKED.npz, or many onto many DNAs into a Zarr "
                       "store on Dask",
                       description="Evaluate every frame of each take (a control clip, or any performance take "
                       "`dnarig take` reads, mapped onto each DNA) on each DNA at each LOD and write the curves "
                       "an engine plays: joints (frames, joints, 9) deltas from the neutral pose, blend_shapes "
                       "(frames, channels), animated_maps (frames, maps) and optionally vertices (frames, V, 3) "
                       "per mesh. With one take, one DNA and -o BAKED.npz: a single-machine bake. Any other "
                       "path or fsspec URL is a Zarr v3 store, STORE/<dna-stem>/<take-stem>[/lod<N>]/<output>, "
                       "baked on Dask distributed in chunks of frames; a rerun skips done chunks.")
    p.add_argument("takes", nargs="+", metavar="TAKES", help="clips (.csv, .json, .npz, .dnaclip) or takes")
    p.add_argument("--dna", action="append", metavar="FILE", help="a rig (repeat for several); "
                   "default for a .npz bake: the bundled demo head")
    p.add_argument("-o", "--out", "--output", dest="output", required=True, metavar="STORE.zarr|BAKED.npz")
    p.add_argument("--cluster", default="local", metavar="local|tcp://HOST:PORT",
                   help="a LocalCluster (default) or the address of a running Dask scheduler")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes of the LocalCluster (default 2)")
    p.add_argument("--lods", "--lod", dest="lods", type=_lods, default=(0,), metavar="0,3",
                   help="levels of detail (default 0; --lod N is --lods N)")
    p.add_argument("--outputs", type=_outputs, default=("joints", "blend_shapes", "animated_maps"),
                   metavar=",".join(_OUTPUTS), help="what to bake (default joints,blend_shapes,animated_maps)")
    p.add_argument("--chunk-frames", type=int, default=1024, metavar="N", help="frames per chunk (default 1024)")
    p.add_argument("--force", action="store_true", help="redo every chunk, done or not")
    p.add_argument("--fps", type=float, help="frame rate of a CSV clip without one (.npz bake)")
    p.add_argument("--json", action="store_true", help="machine-readable summary")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_bake)
