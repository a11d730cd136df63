"""The ``dnarig`` command line (also ``python -m dnarig``).

Conventions: ``--help`` on every command, ``--json`` where the result is data, exit code 0 on
success, 1 when the input is bad (unreadable DNA, validation problems), 2 on usage errors;
errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from typing import Any, NoReturn, Optional, Sequence

import numpy as np

from . import __version__
from .binary import LAYERS, SELECTIONS, write_fields
from .codecs import Out
from .errors import DNAError, DNAWarning
from .io import read, write
from .model import DNA, FileVersion

ENUMS = {
    "archetype": ["asian", "black", "caucasian", "hispanic", "alien", "other"],
    "gender": ["male", "female", "other"],
    "translation_unit": ["cm", "m"],
    "rotation_unit": ["degrees", "radians"],
    "direction": ["left", "right", "up", "down", "front", "back"],
    "rotation_sequence": ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"],
    "face_winding_order": ["ccw", "cw"],
}

NAME_LISTS = {
    "gui": ("definition", "gui_control_names"),
    "raw": ("definition", "raw_control_names"),
    "joints": ("definition", "joint_names"),
    "blend_shapes": ("definition", "blend_shape_channel_names"),
    "animated_maps": ("definition", "animated_map_names"),
    "meshes": ("definition", "mesh_names"),
    "ml": ("ml", "control_names"),
    "rbf_poses": ("rbf", "pose_control_names"),
}


def _enum(kind: str, value: int) -> str:
    names = ENUMS[kind]
    return names[value] if 0 <= value < len(names) else f"unknown({value})"


DEMO_SOURCE = "<bundled demo head>"
#: what evaluation needs: everything but geometry
EVALUATION_LAYERS = ["behavior", "ml", "rbf", "twist_swing", "joint_behavior_metadata"]


def _load(path: Optional[str], **options: Any) -> tuple[DNA, str]:
    """The DNA at ``path``, or the bundled demo head when no file is given."""
    if path is None:
        from .demo_head import demo_head
        return demo_head(), DEMO_SOURCE
    return read(path, **options), path


def _rig(dna: DNA, args: argparse.Namespace):
    from .rig import Rig
    return Rig(dna, rotation=args.rotation)


def _progress(args: argparse.Namespace) -> bool:
    """Progress bars on long work, when a person is watching (stderr is a terminal)."""
    return not getattr(args, "quiet", False) and not getattr(args, "no_progress", False) and sys.stderr.isatty()


def _usage(message: str) -> NoReturn:
    """A usage error: one line on stderr, exit code 2 (as argparse does)."""
    print(f"dnarig: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _dump(data: Any) -> None:
    json.dump(data, sys.stdout, indent=2, ensure_ascii=False)
    sys.stdout.write("\n")


def layer_sizes(dna: DNA) -> dict[str, Optional[int]]:
    """Byte size of every layer: as stored in the file it was read from when known, else as
    it would be encoded at the DNA's version; ``None`` for a layer present but not loaded."""
    layout = dna.version.layout
    sizes: dict[str, Optional[int]] = {}
    for e in dna.layers:
        sizes[e.key] = e.size if e.size is not None else (len(e.blob) if e.blob is not None else None)
    for layer in LAYERS:
        key = f"{layer.tag}{layer.layer_version >> 16}.{layer.layer_version & 0xFFFF}"
        obj = getattr(dna, layer.attr)
        if layer.since > max(layout, 2) or obj is None or sizes.get(key) is not None:
            continue
        out = Out()
        out.layout = layout
        write_fields(out, obj, layer.fields, layout)
        sizes[key] = len(out)
    return sizes


def summary(dna: DNA, source: str, names: Sequence[str] = ()) -> dict:
    """Everything ``dnarig info`` reports, as plain data."""
    d = dna.descriptor
    info: dict = {
        "file": source,
        "file_bytes": os.path.getsize(source) if os.path.isfile(source) else None,
        "version": str(dna.version),
        "name": d.name,
        "archetype": _enum("archetype", d.archetype),
        "gender": _enum("gender", d.gender),
        "age": d.age,
        "metadata": dict(d.metadata),
        "units": {"translation": _enum("translation_unit", d.translation_unit),
                  "rotation": _enum("rotation_unit", d.rotation_unit)},
        "coordinate_system": [_enum("direction", a) for a in d.coordinate_system],
        "rotation_sequence": _enum("rotation_sequence", d.rotation_sequence),
        "rotation_sign": list(d.rotation_sign),
        "face_winding_order": _enum("face_winding_order", d.face_winding_order),
        "lod_count": d.lod_count,
        "db": {"name": d.db_name, "max_lod": d.db_max_lod, "complexity": d.db_complexity},
        "layer_bytes": layer_sizes(dna),
    }
    counts: dict = {}
    if dna.definition is not None:
        dfn = dna.definition
        counts.update(gui_controls=len(dfn.gui_control_names), raw_controls=len(dfn.raw_control_names),
                      joints=len(dfn.joint_names), blend_shape_channels=len(dfn.blend_shape_channel_names),
                      animated_maps=len(dfn.animated_map_names), meshes=len(dfn.mesh_names))
        info["per_lod"] = [{"joints": len(dfn.lod_joint_mapping.for_lod(l)),
                            "blend_shape_channels": len(dfn.lod_blend_shape_mapping.for_lod(l)),
                            "animated_maps": len(dfn.lod_animated_map_mapping.for_lod(l)),
                            "meshes": len(dfn.lod_mesh_mapping.for_lod(l))} for l in range(d.lod_count)]
    if dna.behavior is not None:
        b = dna.behavior
        counts.update(psds=b.psd_count, gui_to_raw_rows=len(b.gui_to_raw.input_indices),
                      joint_groups=len(b.joint_groups),
                      joint_group_values=int(sum(g.values.size for g in b.joint_groups)))
    if dna.geometry is not None:
        counts.update(vertices=int(sum(len(m.positions) for m in dna.geometry.meshes)),
                      faces=int(sum(len(m.faces) for m in dna.geometry.meshes)),
                      blend_shape_targets=int(sum(len(m.blend_shape_targets) for m in dna.geometry.meshes)))
    if dna.ml is not None:
        counts.update(ml_controls=len(dna.ml.control_names), neural_networks=len(dna.ml.neural_networks))
    if dna.rbf is not None:
        counts.update(rbf_solvers=len(dna.rbf.solvers), rbf_poses=len(dna.rbf.poses))
    if dna.twist_swing is not None:
        counts.update(twists=len(dna.twist_swing.twists), swings=len(dna.twist_swing.swings))
    info["counts"] = counts
    if names:
        info["names"] = {}
        for key in names:
            layer, attr = NAME_LISTS[key]
            obj = getattr(dna, layer)
            info["names"][key] = list(getattr(obj, attr)) if obj is not None else []
    return info


def _print_summary(info: dict) -> None:
    w = sys.stdout.write
    size = f", {info['file_bytes']:,} bytes" if info["file_bytes"] is not None else ""
    w(f"{info['file']}: DNA {info['version']}{size}\n")
    w(f"  name {info['name']!r}, {info['archetype']}, {info['gender']}, age {info['age']}\n")
    w(f"  units {info['units']['translation']} / {info['units']['rotation']}, axes "
      f"{'/'.join(info['coordinate_system'])}, rotation {info['rotation_sequence']} "
      f"{tuple(info['rotation_sign'])}, winding {info['face_winding_order']}\n")
    w(f"  database {info['db']['name']!r} (max LOD {info['db']['max_lod']}, complexity "
      f"{info['db']['complexity']!r}), {info['lod_count']} LOD(s)\n")
    if info["metadata"]:
        w("  metadata: " + ", ".join(f"{k}={v!r}" for k, v in info["metadata"].items()) + "\n")
    w("  layers: " + ", ".join(f"{k} ({'not loaded' if n is None else f'{n:,} B'})"
                               for k, n in info["layer_bytes"].items()) + "\n")
    if info["counts"]:
        w("  counts: " + ", ".join(f"{k.replace('_', ' ')} {v:,}" for k, v in info["counts"].items()) + "\n")
    if info.get("per_lod"):
        w("  LOD   joints  blend shapes  animated maps  meshes\n")
        for l, row in enumerate(info["per_lod"]):
            w(f"  {l:>3} {row['joints']:>8} {row['blend_shape_channels']:>13} {row['animated_maps']:>14} "
              f"{row['meshes']:>7}\n")
    for key, values in info.get("names", {}).items():
        w(f"  {key} ({len(values)}):\n")
        for i, n in enumerate(values):
            w(f"    {i:>5}  {n}\n")


# -------------------------------------------------------------------------------- commands

def cmd_info(args: argparse.Namespace) -> int:
    dna, source = _load(args.file, layers=args.layers)
    names = list(NAME_LISTS) if args.names == ["all"] else (args.names or [])
    info = summary(dna, source, names)
    if args.json:
        _dump(info)
    else:
        _print_summary(info)
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from .validate import validate
    dna, source = _load(args.file)
    problems = validate(dna)
    if args.json:
        json.dump({"file": source, "valid": not problems, "problems": problems}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif problems:
        for p in problems:
            print(f"{source}: {p}")
        print(f"{source}: {len(problems)} problem(s)", file=sys.stderr)
    else:
        print(f"{source}: valid")
    return 1 if problems else 0


def cmd_convert(args: argparse.Namespace) -> int:
    dna = read(args.input, layers=args.layers, max_lod=args.max_lod, min_lod=args.min_lod, lods=args.lods,
               unknown_layers=args.unknown_layers)
    write(dna, args.output, version=args.version, format=args.format)
    if not args.quiet:
        fmt = args.format or ("json" if args.output.lower().endswith(".json") else "binary")
        version = args.version or str(dna.version)
        print(f"wrote {args.output} (DNA {version}, {fmt}, {os.path.getsize(args.output):,} bytes)")
    return 0


def cmd_synth(args: argparse.Namespace) -> int:
    """Generate a synthetic rig (``dnarig.synth``) and write it (JSON for a .json suffix)."""
    import time
    from .synth import describe, synthesize
    start = time.perf_counter()
    dna = synthesize(args.preset, seed=args.seed, geometry=args.geometry)
    seconds = time.perf_counter() - start
    write(dna, args.output, version=args.version)
    counts = describe(dna)
    info = {"file": args.output, "bytes": os.path.getsize(args.output), "preset": args.preset, "seed": args.seed,
            "geometry": args.geometry, "seconds": round(seconds, 3), **counts}
    if args.json:
        json.dump(info, sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif not args.quiet:
        geo = (f", {len(counts['vertices_per_mesh'])} meshes with {sum(counts['vertices_per_mesh']):,} vertices"
               if args.geometry else "")
        print(f"wrote {args.output} ({args.preset}, seed {args.seed}: {counts['lods']} LODs, "
              f"{counts['gui_controls']} GUI / {counts['raw_controls']} raw controls, {counts['psds']} PSDs, "
              f"{counts['joints']} joints, {counts['joint_groups']} joint groups "
              f"({counts['joint_group_values']:,} values), {counts['blend_shapes']} blend shapes, "
              f"{counts['animated_maps']} animated maps, {counts['rbf_solvers']} RBF solvers "
              f"({counts['rbf_poses']} poses), {counts['twists']} twists / {counts['swings']} swings{geo}; "
              f"{info['bytes']:,} bytes)")
    return 0


def cmd_diff(args: argparse.Namespace) -> int:
    """Exit 0 when the files match within the tolerances, 1 when they differ, 2 on trouble
    (as diff(1) does)."""
    from .diff import diff
    try:
        a, b = read(args.a, layers=args.layers), read(args.b, layers=args.layers)
    except (DNAError, OSError) as e:
        print(f"dnarig: error: {e}", file=sys.stderr)
        return 2
    found = diff(a, b, atol=args.atol, rtol=args.rtol)
    if args.json:
        _dump({"a": args.a, "b": args.b, "atol": args.atol, "rtol": args.rtol, "same": not found,
               "differences": [d.to_json() for d in found]})
    else:
        shown = found if args.limit <= 0 else found[:args.limit]
        for d in shown:
            print(d)
        if len(shown) < len(found):
            print(f"... {len(found) - len(shown)} more (--limit 0 shows all)")
        if not args.quiet:
            print(f"{args.a} and {args.b}: " + ("no differences" if not found else f"{len(found)} difference(s)"),
                  file=sys.stderr)
    return 1 if found else 0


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
            _usage(f"expected NAME=VALUE with a finite number, got {pair!r}")
        pose[name] = number
    return pose


def cmd_eval(args: argparse.Namespace) -> int:
    from .results import SECTIONS, result_table, results_format, write_results
    if args.output:
        results_format(args.output)  # a bad suffix is reported before any work
    if args.file and "=" in args.file and not os.path.exists(args.file):
        args.pose.insert(0, args.file)  # a pose pair, not a file: the demo head is meant
        args.file = None
    dna, _ = _load(args.file, layers=EVALUATION_LAYERS)
    rig = _rig(dna, args)
    sections = args.outputs or list(SECTIONS)
    if args.clip:
        if args.pose:
            _usage("give a --clip or NAME=VALUE pairs, not both")
        from .clips import evaluate_clip, read_clip
        clip = read_clip(args.clip, fps=args.fps)
        outputs = evaluate_clip(rig, clip, lod=args.lod, progress=_progress(args))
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
        _dump({"frames": frames, "lod": args.lod,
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


def cmd_export(args: argparse.Namespace) -> int:
    from .clips import read_clip
    dna, source = _load(args.file)
    if dna.geometry is None or not dna.geometry.meshes:
        print(f"dnarig: error: {source}: no geometry layer to export", file=sys.stderr)
        return 1
    clip = read_clip(args.anim, fps=args.fps) if args.anim else None
    suffix = os.path.splitext(args.output)[1].lower()
    if suffix == ".glb":
        from .export.gltf import export_glb
        export_glb(dna, args.output, lod=args.lod, clip=clip, blend_shapes=not args.no_blend_shapes,
                   progress=_progress(args))
    elif suffix == ".obj":
        from .export.obj import export_posed_obj
        from .meshes import lod_meshes
        outputs = None
        if clip is not None:
            from .clips import evaluate_clip
            from .rig import Rig
            frame = args.frame if args.frame >= 0 else clip.frame_count + args.frame
            if not 0 <= frame < clip.frame_count:
                _usage(f"--frame {args.frame} outside the clip's {clip.frame_count} frames")
            rig = Rig(dna)
            one = type(clip)(clip.fps, clip.names, clip.values[frame:frame + 1], clip.kind)
            outputs = evaluate_clip(rig, one, lod=args.lod).frame(0)
        export_posed_obj(args.output, dna, lod_meshes(dna, args.lod), outputs)
    else:
        _usage(f"{args.output}: the output must end in .glb or .obj")
    if not args.quiet:
        print(f"wrote {args.output} (LOD {args.lod}{', ' + str(clip.frame_count) + ' frames' if clip else ''}, "
              f"{os.path.getsize(args.output):,} bytes)")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo
    paths = run_demo(args.output, lod=args.lod)
    if args.json:
        _dump({k: str(v) for k, v in paths.items()})
    else:
        from .demo_head import DEMO_EXPRESSIONS
        print(f"dnarig demo: the bundled demo head through {len(DEMO_EXPRESSIONS)} expressions "
              f"({', '.join(DEMO_EXPRESSIONS)})")
        print(f"  rig            {paths['dna']}")
        print(f"  animated glTF  {paths['glb']}  (open in Blender or any glTF viewer)")
        print(f"  contact sheet  {paths['png']}")
        print(f"  control clip   {paths['clip']}")
        print("next: dnarig view (live face board), dnarig eval --clip " + str(paths["clip"]))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import print_table, run_suite
    rows = run_suite(quick=args.quick, repeat=args.repeat, progress=_progress(args))
    if args.json_out:
        from .bench import write_json
        write_json(args.json_out, rows)
    if args.json:
        import dataclasses
        _dump([dataclasses.asdict(r) for r in rows])
    else:
        print_table(rows)
        if args.json_out:
            print(f"wrote {args.json_out}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from .viewer import serve
    dna, _ = _load(args.file)
    serve(dna, host=args.host, port=args.port, open_browser=not args.no_browser)
    return 0


def _version(text: str) -> str:
    try:
        v = FileVersion.parse(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    if v.generation != 2:
        raise argparse.ArgumentTypeError(f"only generation 2 can be written, got {text}")
    return str(v)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dnarig", description="Read, write, evaluate, export and view MetaHuman "
                                     "DNA rigs. Commands that take a FILE use the bundled demo head without one.")
    parser.add_argument("--version", action="version", version=f"dnarig {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    layer_names = sorted(SELECTIONS)

    p = sub.add_parser("info", help="summarise a DNA file", description="Summarise a DNA file: version, "
                       "layers and their sizes, counts per LOD, names on request.")
    p.add_argument("file", nargs="?", help="DNA file (binary or JSON); default: the bundled demo head")
    p.add_argument("--names", nargs="+", choices=list(NAME_LISTS) + ["all"], metavar="KIND",
                   help=f"also list names: {', '.join(NAME_LISTS)} or all")
    p.add_argument("--layers", nargs="+", default=["all"], choices=layer_names, metavar="LAYER",
                   help="load only these layers (faster on big files)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("validate", help="check the format's semantic rules",
                       description="Check indices, LOD sets, hierarchy and table shapes; exit 1 on problems.")
    p.add_argument("file", nargs="?", help="DNA file; default: the bundled demo head")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("convert", help="convert between binary and JSON, versions, layer and LOD subsets",
                       description="Read INPUT (binary or JSON) and write OUTPUT, optionally at another format "
                       "version, with only some layers or LODs.")
    p.add_argument("input")
    p.add_argument("output")
    p.add_argument("--version", type=_version, help="target format version, e.g. 2.8 (default: the input's)")
    p.add_argument("--format", choices=["binary", "json"], help="default: json for a .json suffix, else binary")
    p.add_argument("--layers", nargs="+", default=["all"], choices=layer_names, metavar="LAYER",
                   help=f"keep only these layers: {', '.join(layer_names)}")
    p.add_argument("--max-lod", type=int, help="most detailed LOD to keep")
    p.add_argument("--min-lod", type=int, help="least detailed LOD to keep")
    p.add_argument("--lods", type=int, nargs="+", help="explicit LODs to keep")
    p.add_argument("--unknown-layers", choices=["preserve", "ignore"], default="preserve")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_convert)

    from .results import SECTIONS
    from .synth import PRESETS
    p = sub.add_parser("synth", help="generate a synthetic rig at real MetaHuman scale",
                       description="Generate a valid, seeded synthetic rig (same preset and seed, same bytes) "
                       "and write it: binary DNA, or JSON for a .json suffix.")
    p.add_argument("--preset", choices=list(PRESETS), default="tiny",
                   help="dimensions: tiny and small exercise every layer, metahuman-head and metahuman-body "
                   "have the real rigs' sizes (default: tiny)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--geometry", action="store_true", help="also generate the meshes (skin weights, blend shape "
                   "targets)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output file (.dna, or .json)")
    p.add_argument("--version", type=_version, help="file format version to write (default: 2.8)")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_synth)

    p = sub.add_parser("diff", help="what differs between two DNA files",
                       description="Compare two DNA files field by field: layers, names added or removed, "
                       "counts, values beyond a tolerance. Exit 0 when they match, 1 when they differ, 2 on "
                       "unreadable input.")
    p.add_argument("a", metavar="A")
    p.add_argument("b", metavar="B")
    p.add_argument("--atol", type=float, default=0.0, help="absolute tolerance for float values (default 0)")
    p.add_argument("--rtol", type=float, default=0.0, help="relative tolerance for float values (default 0)")
    p.add_argument("--layers", nargs="+", default=["all"], choices=layer_names, metavar="LAYER",
                   help="compare only these layers")
    p.add_argument("--limit", type=int, default=50, help="differences to print (0: all; default 50)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line on stderr")
    p.set_defaults(func=cmd_diff)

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

    p = sub.add_parser("export", help="export meshes, skeleton and animation to glTF (.glb) or OBJ",
                       description="Write the skinned meshes of one LOD with their joint hierarchy and blend "
                       "shapes as morph targets to a glTF 2.0 binary (.glb), optionally with a control clip "
                       "baked as animation; or one posed frame as Wavefront OBJ (.obj).")
    p.add_argument("file", nargs="?", help="DNA file with geometry; default: the bundled demo head")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output .glb or .obj")
    p.add_argument("--lod", type=int, default=0, help="level of detail (default 0)")
    p.add_argument("--anim", metavar="CLIP", help="control clip (.csv or .json) to bake as animation")
    p.add_argument("--fps", type=float, help="frame rate of a CSV clip without one")
    p.add_argument("--frame", type=int, default=-1, help="for .obj with --anim: the frame to pose (default last)")
    p.add_argument("--no-blend-shapes", action="store_true", help="glTF without morph targets")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("demo", help="run the bundled demo head: writes a .glb and a PNG contact sheet",
                       description="Build the bundled demo head, run it through a short expression sequence, "
                       "and write the rig, an animated glTF and a PNG contact sheet of the expressions.")
    p.add_argument("-o", "--output", default="dnarig-demo", metavar="DIR",
                   help="output folder (default ./dnarig-demo)")
    p.add_argument("--lod", type=int, default=0, help="level of detail (default 0)")
    p.add_argument("--json", action="store_true", help="print the written paths as JSON")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("bench", help="benchmark reading, evaluation, deformation and export",
                       description="Measure read time per layer set, rig build, single-frame evaluation at "
                       "LOD 0/3/7, batch throughput, deformation and export on synthetic MetaHuman-scale head "
                       "and body rigs, beside the C++ reference's figures.")
    p.add_argument("--quick", action="store_true", help="fewer repeats and smaller batches (a smoke run)")
    p.add_argument("--repeat", type=int, default=21, help="timed repeats per figure (median; default 21)")
    p.add_argument("--json-out", metavar="OUT", help="also write the results as JSON (to compare versions)")
    p.add_argument("--json", action="store_true", help="print the results as JSON instead of a table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("view", help="live face board in the browser",
                       description="Serve the rig's face board (sliders, 3D view, inspectors) on a local web "
                       "server and open it in the browser.")
    p.add_argument("file", nargs="?", help="DNA file with geometry; default: the bundled demo head")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, loopback only)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0 picks a free one)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.set_defaults(func=cmd_view)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", DNAWarning)
            code = args.func(args)
        for w in caught:
            print(f"dnarig: warning: {w.message}", file=sys.stderr)
        return code
    except DNAError as e:
        print(f"dnarig: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"dnarig: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
