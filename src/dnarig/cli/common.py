"""What every ``dnarig`` command shares: loading a DNA (or the bundled demo head), building
its rig, progress bars, usage errors and JSON output."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, NoReturn, Optional

from dnarig.dna.io import read
from dnarig.dna.model import DNA, FileVersion

DEMO_SOURCE = "<bundled demo head>"
#: what evaluation needs: everything but geometry
EVALUATION_LAYERS = ["behavior", "ml", "rbf", "twist_swing", "joint_behavior_metadata"]


def load_dna(path: Optional[str], **options: Any) -> tuple[DNA, str]:
    """The DNA at ``path``, or the bundled demo head when no file is given."""
    if path is None:
        from dnarig.rigs.demo_head import demo_head
        return demo_head(), DEMO_SOURCE
    return read(path, **options), path


def make_rig(dna: DNA, args: argparse.Namespace):
    from dnarig.rig.rig import Rig
    return Rig(dna, rotation=args.rotation)


def show_progress(args: argparse.Namespace) -> bool:
    """Progress bars on long work, when a person is watching (stderr is a terminal)."""
    return not getattr(args, "quiet", False) and not getattr(args, "no_progress", False) and sys.stderr.isatty()


def usage_error(message: str) -> NoReturn:
    """A usage error: one line on stderr, exit code 2 (as argparse does)."""
    print(f"dnarig: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def dump_json(data: Any) -> None:
    json.dump(data, sys.stdout, indent=2, ensure_ascii=False)
    sys.stdout.write("\n")


def version_arg(text: str) -> str:
    try:
        v = FileVersion.parse(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    if v.generation != 2:
        raise argparse.ArgumentTypeError(f"only generation 2 can be written, got {text}")
    return str(v)
