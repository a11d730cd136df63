"""``dnarig view``: the face board in the browser."""

from __future__ import annotations

import argparse

from dnarig.cli.common import load_dna

def cmd_view(args: argparse.Namespace) -> int:
    from dnarig.viewer import serve
    dna, _ = load_dna(args.file)
    serve(dna, host=args.host, port=args.port, open_browser=not args.no_browser, livelink_port=args.livelink_port)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="live face board in the browser",
                       description="Serve the rig's face board (sliders, 3D view, inspectors) on a local web "
                       "server and open it in the browser.")
    p.add_argument("file", nargs="?", help="DNA file with geometry; default: the bundled demo head")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, loopback only)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0 picks a free one)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--livelink-port", type=int, metavar="PORT",
                   help="also listen for Live Link Face UDP packets on PORT (e.g. 11111) and drive the board")
    p.set_defaults(func=cmd_view)
