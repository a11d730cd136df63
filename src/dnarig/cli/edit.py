"""``dnarig edit``: run a list of edit commands (JSON) on a DNA and write the result."""

from __future__ import annotations

import argparse
import json
import os

from dnarig.cli.common import dump_json
from dnarig.dna.io import read, write
from dnarig.errors import EditError


def load_commands(path: str) -> list:
    """The command list in the JSON file ``path`` (an array of objects with an ``op``)."""
    try:
        with open(path, encoding="utf-8") as fh:
            commands = json.load(fh)
    except json.JSONDecodeError as e:
        raise EditError(f"{path}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    if not isinstance(commands, list):
        raise EditError(f"{path}: expected a JSON array of commands, got {type(commands).__name__}")
    return commands


def cmd_edit(args: argparse.Namespace) -> int:
    from dnarig.edit import apply_commands
    commands = load_commands(args.commands)
    dna = read(args.input)
    out = apply_commands(dna, commands, base_dir=os.path.dirname(os.path.abspath(args.commands)))
    write(out, args.output)
    summary = {"input": args.input, "output": args.output, "commands": len(commands),
               "ops": [c["op"] for c in commands], "version": str(out.version),
               "joints": len(out.definition.joint_names), "blend_shapes": len(out.definition.blend_shape_channel_names),
               "meshes": len(out.definition.mesh_names), "lods": out.lod_count}
    if args.json:
        dump_json(summary)
    elif not args.quiet:
        print(f"ran {len(commands)} command(s); wrote {args.output} (DNA {out.version}, "
              f"{os.path.getsize(args.output):,} bytes)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("edit", help="edit a rig with a list of commands (rename, remove, scale, calibrate, LODs...)",
                       description="Run the commands of EDITS.json (a JSON array of objects, each with an 'op' "
                       "and its arguments) in order on INPUT, validating after each, and write OUTPUT. File "
                       "arguments are relative to EDITS.json. Nothing is written when a command fails.")
    p.add_argument("input")
    p.add_argument("-o", "--output", required=True, help="the edited DNA (.json suffix: JSON)")
    p.add_argument("--commands", required=True, metavar="EDITS.json", help="the command list")
    p.add_argument("--json", action="store_true", help="print a summary as JSON")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_edit)
