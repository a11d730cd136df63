"""Per-frame time of the joint stage's compiled pieces (twist/swing, quaternion joint groups, the
linear groups with their Euler -> quaternion conversion, the whole joint stage), one frame and
a batch, on medium.dna and ml_ext.dna, optionally side by side with another source tree.

    .venv/bin/python benchmarks/bench_compiled_stages.py [--baseline-src DIR] [--rounds 3] [--batch 256]

``--baseline-src`` is the ``src`` folder of another checkout (e.g. the numpy stages before
they were compiled: ``git archive 612060f src | tar -x -C /tmp/base`` gives ``/tmp/base/src``).
Each round runs one measuring process per tree, alternately (interleaved rounds); every figure
is the median CPU time per call (``time.process_time``) over repeated loops, then the median
over rounds. Prints figure / ours / baseline / ratio in microseconds per call.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

CORPUS = Path(os.environ.get("DNARIG_CONFORMANCE", Path(__file__).resolve().parents[1] / "tests" / "data" / "conformance"))
RIGS = ("medium", "ml_ext")


def _per_call_us(fn, calls: int, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t = time.process_time()
        for _ in range(calls):
            fn()
        times.append((time.process_time() - t) / calls)
    return float(np.median(times)) * 1e6


def measure(batch: int) -> dict:
    """``{figure: microseconds per call}`` for the dnarig this process imports."""
    import dnarig
    from dnarig.rig.rig import Rig

    out = {}
    for name in RIGS:
        dna = dnarig.read(CORPUS / f"{name}.dna")
        for rotation in ("euler", "quaternion"):
            rig = Rig(dna, rotation=rotation)
            for n in (1, batch):
                rng = np.random.default_rng(0)
                frame = rig.new_frame(n)
                frame.controls[:] = rng.uniform(-1, 1, frame.controls.shape).astype(np.float32)
                for s in rig.twist_swing.setups:
                    q = rng.standard_normal((n, 4)).astype(np.float32)
                    frame.controls[:, s.inputs] = q / np.linalg.norm(q, axis=1, keepdims=True)
                calls, repeat = (200, 15) if n == 1 else (max(1, 2000 // n), 9)
                stages = {"twist_swing": lambda: rig.twist_swing.run(frame, 0),
                          "quaternion_groups": lambda: rig.quaternion_groups.run(frame, 0),
                          "joint_stage": lambda: rig.calculate_joints(frame, 0)}
                if rotation == "quaternion":
                    stages["linear_groups+convert"] = lambda: rig.linear_groups.run(frame, 0)
                for stage, fn in stages.items():
                    out[f"{name} {rotation} N={n} {stage}"] = _per_call_us(fn, calls, repeat)
    return out


def _run(src: str, batch: int) -> dict:
    env = dict(os.environ, PYTHONPATH=src)
    done = subprocess.run([sys.executable, __file__, "--measure", "--batch", str(batch)], env=env, check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-src", help="src folder of the tree to compare with")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.measure:
        print(json.dumps(measure(a.batch)))
        return
    ours_src = str(Path(__file__).resolve().parents[1] / "src")
    trees = {"ours": ours_src} | ({"baseline": a.baseline_src} if a.baseline_src else {})
    runs: dict = {k: [] for k in trees}
    for _ in range(a.rounds):
        for k, src in trees.items():
            runs[k].append(_run(src, a.batch))
    med = {k: {f: float(np.median([r[f] for r in v])) for f in v[0]} for k, v in runs.items()}
    print(f"{'figure (us per call, CPU time)':48s} {'ours':>10s} {'baseline':>10s} {'ratio':>8s}")
    for f, ours in med["ours"].items():
        base = med.get("baseline", {}).get(f)
        tail = f"{base:10.2f} {base / ours:7.1f}x" if base else ""
        print(f"{f:48s} {ours:10.2f} {tail}")


if __name__ == "__main__":
    main()
