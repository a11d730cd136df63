"""``dnarig info``, ``dnarig validate`` and ``dnarig diff``: what a DNA file holds, whether it
keeps the format's rules, and how two files differ."""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Optional, Sequence

from dnarig.cli.common import dump_json, load_dna
from dnarig.dna.binary import LAYERS, SELECTIONS, write_fields
from dnarig.dna.codecs import Out
from dnarig.dna.io import read
from dnarig.dna.model import DNA
from dnarig.errors import DNAError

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


def cmd_info(args: argparse.Namespace) -> int:
    dna, source = load_dna(args.file, layers=args.layers)
    names = list(NAME_LISTS) if args.names == ["all"] else (args.names or [])
    info = summary(dna, source, names)
    if args.json:
        dump_json(info)
    else:
        _print_summary(info)
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from dnarig.dna.validate import validate
    dna, source = load_dna(args.file)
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


def cmd_diff(args: argparse.Namespace) -> int:
    """Exit 0 when the files match within the tolerances, 1 when they differ, 2 on trouble
    (as diff(1) does)."""
    from dnarig.dna.diff import diff
    try:
        a, b = read(args.a, layers=args.layers), read(args.b, layers=args.layers)
    except (DNAError, OSError) as e:
        print(f"dnarig: error: {e}", file=sys.stderr)
        return 2
    found = diff(a, b, atol=args.atol, rtol=args.rtol)
    if args.json:
        dump_json({"a": args.a, "b": args.b, "atol": args.atol, "rtol": args.rtol, "same": not found,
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


def register(sub: argparse._SubParsersAction) -> None:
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
