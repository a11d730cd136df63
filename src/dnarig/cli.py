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
from typing import Any, Optional, Sequence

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


def _load(path: Optional[str], **options: Any) -> tuple[DNA, str]:
    if path is None:
        from .examples import two_joint_rig
        return two_joint_rig(), "<built-in two-joint example>"
    return read(path, **options), path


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
        json.dump(info, sys.stdout, indent=2, ensure_ascii=False)
        sys.stdout.write("\n")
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


def _version(text: str) -> str:
    try:
        v = FileVersion.parse(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    if v.generation != 2:
        raise argparse.ArgumentTypeError(f"only generation 2 can be written, got {text}")
    return str(v)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dnarig", description="Read, write and inspect MetaHuman DNA rigs.")
    parser.add_argument("--version", action="version", version=f"dnarig {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    layer_names = sorted(SELECTIONS)

    p = sub.add_parser("info", help="summarise a DNA file", description="Summarise a DNA file: version, "
                       "layers and their sizes, counts per LOD, names on request.")
    p.add_argument("file", nargs="?", help="DNA file (binary or JSON); default: the built-in example rig")
    p.add_argument("--names", nargs="+", choices=list(NAME_LISTS) + ["all"], metavar="KIND",
                   help=f"also list names: {', '.join(NAME_LISTS)} or all")
    p.add_argument("--layers", nargs="+", default=["all"], choices=layer_names, metavar="LAYER",
                   help="load only these layers (faster on big files)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("validate", help="check the format's semantic rules",
                       description="Check indices, LOD sets, hierarchy and table shapes; exit 1 on problems.")
    p.add_argument("file", nargs="?", help="DNA file; default: the built-in example rig")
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
