"""The ``dnarig`` command line (also ``python -m dnarig``).

Conventions: ``--help`` on every command, ``--json`` where the result is data, exit code 0 on
success, 1 when the input is bad (unreadable DNA, validation problems), 2 on usage errors;
errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Optional, Sequence

from dnarig import __version__
from dnarig.cli import bench, convert, demo, evaluate, export, inspection, synth, view
from dnarig.cli import bake, pack, take
from dnarig.errors import DNAError, DNAWarning

#: the command modules, in the order ``dnarig --help`` lists them; each has ``register(sub)``
#: adding its subcommand(s) with ``func=`` set to the function that runs it
COMMANDS = (inspection, convert, synth, evaluate, export, demo, bench, view, take, pack, bake)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dnarig", description="Read, write, evaluate, export and view MetaHuman "
                                     "DNA rigs. Commands that take a FILE use the bundled demo head without one.")
    parser.add_argument("--version", action="version", version=f"dnarig {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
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
