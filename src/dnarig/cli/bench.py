"""``dnarig bench``: the benchmark suite on synthetic MetaHuman-scale rigs."""

from __future__ import annotations

import argparse

from dnarig.cli.common import dump_json, show_progress

def cmd_bench(args: argparse.Namespace) -> int:
    from dnarig.bench import print_table, run_suite
    rows = run_suite(quick=args.quick, repeat=args.repeat, progress=show_progress(args))
    if args.json_out:
        from dnarig.bench import write_json
        write_json(args.json_out, rows)
    if args.json:
        import dataclasses
        dump_json([dataclasses.asdict(r) for r in rows])
    else:
        print_table(rows)
        if args.json_out:
            print(f"wrote {args.json_out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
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
