"""Read/write speed of the DNA format code on the MetaHuman-scale conformance rig.

Prints a table (figure, ours, reference, ratio) and optionally writes the figures as JSON::

    .venv/bin/python benchmarks/bench_format.py [--repeat 21] [--json out.json]

Every figure is the median of ``--repeat`` runs measured side by side in this process.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Callable, Optional

import dnarig

CORPUS = Path(os.environ.get("DNARIG_CONFORMANCE", Path(__file__).resolve().parents[1] / ".." / "shared" / "conformance"))
RIG = CORPUS / "metahuman_scale_behavior.dna"

#: measured on this machine with OpenRigLogic's Python bindings (issue #2 / #3 of this project):
#: the reference reads the whole file (all layers) in 17 ms, median.
REFERENCE_MS = {"read all layers": 17.0}
#: targets that have no reference figure
TARGET_MS = {"write binary": 100.0}


def median_ms(fn: Callable[[], object], repeat: int) -> float:
    fn()  # warm caches (page cache, imports)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3


def run(repeat: int, with_json: bool) -> list[dict]:
    dna = dnarig.read(RIG)
    data = dnarig.to_bytes(dna)
    rows = []

    def add(name: str, fn: Callable[[], object], n: Optional[int] = None) -> None:
        ms = median_ms(fn, n or repeat)
        ref = REFERENCE_MS.get(name)
        target = TARGET_MS.get(name)
        rows.append({"figure": name, "ours_ms": round(ms, 3), "reference_ms": ref, "target_ms": target,
                     "ratio": round(ref / ms, 2) if ref else None})

    add("read all layers", lambda: dnarig.read(RIG))
    add("read definition + behavior", lambda: dnarig.read(RIG, layers="behavior"))
    add("read descriptor only", lambda: dnarig.read(RIG, layers="descriptor"))
    add("read geometry", lambda: dnarig.read(RIG, layers="geometry"))
    add("read all, LOD 3..7 only", lambda: dnarig.read(RIG, max_lod=3))
    add("read from bytes in memory", lambda: dnarig.read(data))
    add("write binary", lambda: dnarig.to_bytes(dna))
    if with_json:
        text = dnarig.to_bytes(dna, format="json")
        add("write JSON", lambda: dnarig.to_bytes(dna, format="json"), 3)
        add("read JSON", lambda: dnarig.read(text), 3)
    return rows


def print_table(rows: list[dict]) -> None:
    print(f"{RIG.name}: {RIG.stat().st_size:,} bytes")
    print(f"{'figure':<30} {'ours':>10} {'reference':>10} {'ratio':>8}   note")
    for r in rows:
        ref = f"{r['reference_ms']:.1f} ms" if r["reference_ms"] else "-"
        ratio = f"{r['ratio']:.2f}x" if r["ratio"] else "-"
        note = f"target <= {r['target_ms']:.0f} ms" if r["target_ms"] else (
            "reference / ours (>1: we are faster)" if r["ratio"] else "")
        print(f"{r['figure']:<30} {r['ours_ms']:>7.2f} ms {ref:>10} {ratio:>8}   {note}")


def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--no-json", action="store_true", help="skip the (slow) JSON figures")
    ap.add_argument("--json", metavar="PATH", help="also write the figures to PATH")
    args = ap.parse_args(argv)
    rows = run(args.repeat, not args.no_json)
    print_table(rows)
    if args.json:
        Path(args.json).write_text(json.dumps({"rig": str(RIG), "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
