"""Baking on Dask distributed against the single-process batch evaluation, on the MetaHuman-scale
head (``tests/data/conformance/metahuman_scale_behavior.dna``).

    .venv/bin/python benchmarks/bench_bake.py [--frames 4096] [--chunk-frames 512] [--repeat 2]

A seeded clip of ``--frames`` frames over every GUI control is baked (joints, blend shapes,
animated maps at LOD 0): once by ``evaluate_clip`` in this process (the baseline), then by
``dnarig.bake.run.bake_store`` into a Zarr store on a LocalCluster of 1 and of 2 worker
processes x 1 thread. The cluster is started and warmed (rigs compiled, kernels jitted) by a
first bake; the timed bakes rerun with ``force``. Figures: frames/s (best of ``--repeat``) and
the overhead against the ideal ``baseline time / workers`` (goal <= 15 % at 2 workers).
The machine's cores are shared, so read the ratios, measured side by side, not the absolutes.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from dnarig.anim.clip import Clip, evaluate_clip
from dnarig.bake.run import bake_store
from dnarig.dna.io import read
from dnarig.exchange.clip_files import write_clip
from dnarig.rig.rig import Rig

HEAD = Path(__file__).resolve().parents[1] / "tests" / "data" / "conformance" / "metahuman_scale_behavior.dna"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=4096)
    parser.add_argument("--chunk-frames", type=int, default=512)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    from distributed import LocalCluster

    dna = read(HEAD, layers=["behavior", "ml", "rbf", "twist_swing", "joint_behavior_metadata"])
    names = list(dna.definition.gui_control_names)
    values = np.random.default_rng(0).random((args.frames, len(names)), dtype=np.float32)
    clip = Clip(30.0, names, values, "gui")
    rig = Rig(dna)
    evaluate_clip(rig, Clip(30.0, names, values[:64], "gui"))           # jit warm-up
    base = min(_timed(lambda: evaluate_clip(rig, clip)) for _ in range(args.repeat))
    print(f"{HEAD.name}: {len(names)} GUI controls, {args.frames} frames, chunks of {args.chunk_frames}")
    print(f"single process, batch evaluate_clip: {base:7.2f} s  {args.frames / base:8.0f} frames/s")
    with tempfile.TemporaryDirectory() as tmp:
        take = Path(tmp) / "take.npz"
        write_clip(clip, take)
        for workers in (1, 2):
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                url = os.path.join(tmp, f"w{workers}.zarr")
                run = dict(cluster=cluster.scheduler_address, chunk_frames=args.chunk_frames)
                bake_store([str(take)], [str(HEAD)], url, **run)               # warm: compile and jit
                seconds = min(bake_store([str(take)], [str(HEAD)], url, force=True, **run).seconds
                              for _ in range(args.repeat))
            ideal = base / workers
            print(f"dask, {workers} worker(s) x 1 thread:    {seconds:7.2f} s  {args.frames / seconds:8.0f} frames/s"
                  f"  speed-up {base / seconds:4.2f}x  overhead {100 * (seconds / ideal - 1):+5.1f} % vs ideal")


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
