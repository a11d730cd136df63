"""dnarig beside the C++ reference (OpenRigLogic), in one process, in interleaved rounds.

    .venv/bin/python benchmarks/bench_reference.py [--reference DIR] [--dna FILE] [--rounds 7]
                                                    [--clock wall|cpu] [--json out.json]

The reference is the SWIG build described in ``../shared/reference/README.md`` (default
``../shared/reference/openriglogic-13.2.5`` beside the repository). Without it the script says
so and prints dnarig's figures alone. One core on both sides: ``NUMBA_NUM_THREADS=1`` and
``OPENBLAS_NUM_THREADS=1`` are set before anything is imported. Each round times every figure
on both sides (the order alternating per round: reference first, then dnarig first), each
figure a median of many calls; the figures printed are medians over the rounds, so machine
noise hits both alike. ``--clock cpu`` times with the calling thread's CPU time, which holds up
better than wall time on a machine shared with other work (everything timed is single-threaded).

Figures (the issue's table): one frame at LOD 7 and LOD 0 (the reference's ``calculate()``
against ``Rig.evaluate(raw=x, lod=k)``, and against ``RigInstance.calculate()`` on an instance
whose controls are set, as the reference's are), the instance round trip (set 263 raw controls,
calculate, read joints, blend shapes and maps; the reference through its raw SWIG objects) at
LOD 0 and at LOD 7 (the issue does not name its LOD), reading all layers, building the rig, and a
batch of 4096 frames at LOD 0 as GFLOP/s of joint matrix (2 FLOP per value per frame) against the sgemm peak of the same core, a numpy
``(4096, 512) @ (512, 1024)`` timed in the same rounds.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable, Optional  # noqa: E402

import numpy as np  # noqa: E402

import dnarig  # noqa: E402
from dnarig.rig.rig import Rig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REFERENCE = ROOT / ".." / "shared" / "reference" / "openriglogic-13.2.5"
DEFAULT_DNA = ROOT / "tests" / "data" / "conformance" / "metahuman_scale_behavior.dna"
BATCH = 4096

#: figure -> (goal as a ratio dnarig / reference (times; for the batch: share of the sgemm
#: peak), "<=" or ">=")
GOALS = {
    "one frame, LOD 7": (1.0, "<="),
    "one frame, LOD 0": (0.95, "<="),
    "one frame, LOD 0, float16 storage": (None, ""),
    "instance calculate, LOD 7": (1.0, "<="),
    "instance calculate, LOD 0": (0.95, "<="),
    "instance round trip, LOD 0": (0.3, "<="),
    "instance round trip, LOD 7": (0.3, "<="),
    "read all layers": (0.3, "<="),
    "build the rig": (0.35, "<="),
    "batch of 4096, LOD 0 (GFLOP/s vs sgemm)": (0.8, ">="),
}


def clock(kind: str) -> Callable[[], float]:
    return time.thread_time if kind == "cpu" else time.perf_counter


def median_time(fn: Callable[[], object], repeat: int, now: Callable[[], float]) -> float:
    """Median seconds of ``repeat`` calls (after one untimed call)."""
    fn()
    times = []
    for _ in range(repeat):
        t = now()
        fn()
        times.append(now() - t)
    return statistics.median(times)


class Reference:
    """The reference's side of every figure (its modules loaded from ``path``)."""

    def __init__(self, path: Path, dna_path: Path, x: np.ndarray) -> None:
        sys.path.insert(0, str(path))
        import dna as rdna  # noqa: PLC0415 - the reference's SWIG modules, found only at run time
        import riglogic  # noqa: PLC0415
        self.rdna, self.riglogic, self.dna_path = rdna, riglogic, str(dna_path)
        self.reader = self.read()
        cfg = riglogic.Configuration()
        cfg.calculationType = riglogic.CalculationType_SSE
        cfg.floatingPointType = riglogic.FloatingPointType_Float
        cfg.rotationType = riglogic.RotationType_EulerAngles
        self.cfg = cfg
        self.rl = riglogic.RigLogic(self.reader, cfg)
        self.ri = riglogic.RigInstance(self.rl)
        self.rli, self.rii = self.rl._instance, self.ri._instance
        self.row = [float(v) for v in x]
        self.set_raw()

    def read(self):
        rdna = self.rdna
        stream = rdna.FileStream(self.dna_path, rdna.FileStream.AccessMode_Read, rdna.FileStream.OpenMode_Binary)
        reader = rdna.BinaryStreamReader(stream, rdna.DataLayer_All)
        reader.read()
        if not rdna.Status.isOk():
            raise RuntimeError(rdna.Status.get().message)
        reader._stream = stream  # keep the stream alive with its reader
        return reader

    def set_raw(self) -> None:
        set_raw = self.rii.setRawControl
        for i, v in enumerate(self.row):
            set_raw(i, v)

    def build(self) -> None:
        self.riglogic.RigLogic(self.reader, self.cfg)

    def calculate(self) -> None:
        self.rli.calculate(self.rii)

    def round_trip(self) -> None:
        self.set_raw()
        self.rli.calculate(self.rii)
        self.rii.getJointOutputs()
        self.rii.getBlendShapeOutputs()
        self.rii.getAnimatedMapOutputs()


def measure(args: argparse.Namespace) -> dict:
    now = clock(args.clock)
    dna = dnarig.read(args.dna)
    rig = Rig(dna)
    rig16 = Rig(dna, storage="float16")
    x = np.random.default_rng(0).random(rig.layout.raw).astype(np.float32)
    X = np.random.default_rng(1).random((BATCH, rig.layout.raw)).astype(np.float32)
    a = np.random.default_rng(2).random((4096, 512)).astype(np.float32)
    b = np.random.default_rng(3).random((512, 1024)).astype(np.float32)
    instances = {k: rig.instance(lod=k) for k in (0, 7)}
    for inst in instances.values():
        inst.set_raw(x)

    def round_trip(k: int) -> None:
        inst = instances[k]
        inst.set_raw(x)
        out = inst.calculate()
        out.joints, out.blend_shapes, out.animated_maps  # noqa: B018 - read the three outputs

    ref = None
    if args.reference is not None and (args.reference / "riglogic.py").exists():
        ref = Reference(args.reference, args.dna, x)
    values = sum(int(p.rows[0]) * int((p.inputs[:p.cols[0]] >= 0).sum()) for p in rig.linear_groups.parts)  # no padding
    r = args.repeat
    ours: dict[str, list] = {k: [] for k in GOALS}
    theirs: dict[str, list] = {k: [] for k in GOALS}
    sgemm: list = []
    for rnd in range(args.rounds):
        print(f"round {rnd + 1}/{args.rounds}", file=sys.stderr, flush=True)
        for k in (7, 0):
            def ours_k(k=k) -> float:
                return median_time(lambda: rig.evaluate(raw=x, lod=k), r, now)

            def ref_k(k=k) -> float:
                ref.rii.setLOD(k)
                return median_time(ref.calculate, r, now)

            pair = [(ours[f"one frame, LOD {k}"], ours_k), (theirs[f"one frame, LOD {k}"], ref_k)]
            for store, fn in (pair if rnd % 2 else pair[::-1]):
                if fn is ours_k or ref is not None:
                    store.append(fn())
        ours["one frame, LOD 0, float16 storage"].append(median_time(lambda: rig16.evaluate(raw=x, lod=0), r, now))
        jobs = [(f"instance calculate, LOD {k}", lambda k=k: median_time(instances[k].calculate, r, now),
                 lambda k=k: ref.rii.setLOD(k) or median_time(ref.calculate, r, now)) for k in (7, 0)]
        jobs += [(f"instance round trip, LOD {k}", lambda k=k: median_time(lambda: round_trip(k), r, now),
                 lambda k=k: ref.rii.setLOD(k) or median_time(ref.round_trip, r, now)) for k in (0, 7)]
        jobs += [("read all layers", lambda: median_time(lambda: dnarig.read(args.dna), max(r // 20, 3), now),
                  lambda: median_time(ref.read, max(r // 20, 3), now)),
                 ("build the rig", lambda: median_time(lambda: Rig(dna), max(r // 40, 3), now),
                  lambda: median_time(ref.build, max(r // 40, 3), now))]
        for name, fo, fr in jobs:
            order = ((ours, fo), (theirs, fr)) if rnd % 2 else ((theirs, fr), (ours, fo))
            for store, fn in order:
                if store is ours or ref is not None:
                    store[name].append(fn())
        name = "batch of 4096, LOD 0 (GFLOP/s vs sgemm)"
        t_batch = median_time(lambda: rig.evaluate(raw=X, lod=0), 1, now)
        t_sgemm = median_time(lambda: a @ b, 3, now)
        ours[name].append(2.0 * values * BATCH / t_batch / 1e9)
        sgemm.append(2.0 * 4096 * 512 * 1024 / t_sgemm / 1e9)
        if ref is not None:
            theirs[name].append(2.0 * values / statistics.median(theirs["one frame, LOD 0"]) / 1e9)
    return {"ours": {k: statistics.median(v) for k, v in ours.items() if v},
            "reference": {k: statistics.median(v) for k, v in theirs.items() if v},
            "sgemm": statistics.median(sgemm), "reference_found": ref is not None, "clock": args.clock,
            "rounds": args.rounds, "joint_values_lod0": values}


def report(res: dict) -> list[dict]:
    rows = []
    for name, (goal, sense) in GOALS.items():
        if name not in res["ours"]:
            continue
        ours = res["ours"][name]
        ref = res["reference"].get(name)
        if name.startswith("batch"):
            ratio, unit = ours / res["sgemm"], "GFLOP/s"
            ref_text = f"sgemm {res['sgemm']:.1f}"
        else:
            ratio, unit = (ours / ref if ref else None), "s"
            ref_text = _time(ref) if ref else "-"
        ok = "" if ratio is None or goal is None else ("yes" if (ratio <= goal if sense == "<=" else ratio >= goal)
                                                       else "NO")
        rows.append({"figure": name, "dnarig": ours, "reference": ref, "ratio": ratio,
                     "goal": f"{sense} {goal}" if goal else "", "met": ok,
                     "text": (f"{ours:.1f} GFLOP/s" if unit == "GFLOP/s" else _time(ours), ref_text)})
    return rows


def _time(seconds: Optional[float]) -> str:
    if seconds is None:
        return "-"
    return f"{seconds * 1e3:.2f} ms" if seconds >= 1e-3 else f"{seconds * 1e6:.1f} us"


def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE,
                    help="folder of the reference's dna.py / riglogic.py (default: %(default)s)")
    ap.add_argument("--dna", type=Path, default=DEFAULT_DNA, help="the rig (default: %(default)s)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=200, help="calls per one-frame figure and round")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    ap.add_argument("--json", type=Path, help="also write the figures to this file")
    args = ap.parse_args(argv)
    if not (args.reference / "riglogic.py").exists():
        print(f"reference not found at {args.reference}: dnarig figures only (no reference columns)")
        args.reference = None
    else:
        print(f"reference: {args.reference.resolve()}")
    res = measure(args)
    rows = report(res)
    print(f"{args.dna.name}: {res['joint_values_lod0']:,} joint-matrix values at LOD 0; one core each; "
          f"{res['rounds']} interleaved rounds, medians; {res['clock']} clock")
    print(f"{'figure':42} {'dnarig':>14} {'reference':>16} {'ratio':>7} {'goal':>7} {'met':>4}")
    for row in rows:
        ratio = f"{row['ratio']:.2f}" if row["ratio"] is not None else "-"
        print(f"{row['figure']:42} {row['text'][0]:>14} {row['text'][1]:>16} {ratio:>7} {row['goal']:>7} "
              f"{row['met']:>4}")
    if args.json:
        args.json.write_text(json.dumps({"rows": [{k: v for k, v in r.items() if k != "text"} for r in rows],
                                         "sgemm_gflops": res["sgemm"], "clock": res["clock"]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
