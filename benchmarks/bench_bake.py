"""Baking on Dask distributed against the single-process batch evaluation, on the MetaHuman-scale
head (``tests/data/conformance/metahuman_scale_behavior.dna``).

    .venv/bin/python benchmarks/bench_bake.py [--frames 4096] [--chunk-frames 512] [--repeat 2]

A clip of ``--frames`` frames over every GUI control is baked (joints, blend shapes, animated
maps at LOD 0). Its curves are real motion: the Live Link Face curves of
``tests/data/anim/llf_alexdjulin_S88-001.csv.gz`` (2,000 frames, looped), dealt out to the GUI
controls in turn and scaled to each control's range (``--random`` uses uniform noise instead,
which neither moves like a face nor compresses like one). It is baked once by
``evaluate_clip`` in this process (the baseline), then by
``dnarig.bake.run.bake_store`` into a Zarr store on a LocalCluster of 1 and of 2 worker
processes x 1 thread. The cluster is started and warmed (rigs compiled, kernels jitted) by a
first bake; the timed bakes rerun with ``force``. A second baseline runs the same chunk tasks one
after the other in this process (evaluation + Zarr writes with compression, no Dask). Figures:
frames/s (best of ``--repeat``) and the overhead against ``baseline time / workers`` for both
baselines (goal <= 15 % at 2 workers).
Workers run numba single-threaded (``WORKER_ENV``), and so do the baselines (this script sets
``NUMBA_NUM_THREADS=1`` before numba loads), so N workers are held to one N-th of a one-core
baseline. The machine's cores are shared, so read the ratios, measured side by side, not the absolutes.
"""

from __future__ import annotations

import argparse
import os

os.environ.update(NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
import tempfile
import time
from pathlib import Path

import numpy as np

from dnarig.anim.clip import Clip, evaluate_clip
from dnarig.bake.run import WORKER_ENV, bake_store
from dnarig.dna.io import read
from dnarig.exchange.clip_files import write_clip
from dnarig.rig.rig import Rig

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
HEAD = DATA / "conformance" / "metahuman_scale_behavior.dna"
TAKE = DATA / "anim" / "llf_alexdjulin_S88-001.csv.gz"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=4096)
    parser.add_argument("--chunk-frames", type=int, default=512)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--random", action="store_true", help="uniform noise curves instead of a real take's")
    args = parser.parse_args()
    from distributed import LocalCluster

    dna = read(HEAD, layers=["behavior", "ml", "rbf", "twist_swing", "joint_behavior_metadata"])
    names = list(dna.definition.gui_control_names)
    values = (np.random.default_rng(0).random((args.frames, len(names)), dtype=np.float32) if args.random
              else _real_curves(dna, args.frames))
    clip = Clip(30.0, names, values, "gui")
    rig = Rig(dna)
    evaluate_clip(rig, Clip(30.0, names, values[:64], "gui"))           # jit warm-up
    base = min(_timed(lambda: evaluate_clip(rig, clip)) for _ in range(args.repeat))
    print(f"{HEAD.name}: {len(names)} GUI controls, {args.frames} frames, chunks of {args.chunk_frames}")
    print(f"single process, batch evaluate_clip: {base:7.2f} s  {args.frames / base:8.0f} frames/s")
    with tempfile.TemporaryDirectory() as tmp:
        written = min(_timed(lambda: _in_process(clip, os.path.join(tmp, "p.zarr"), args.chunk_frames))
                      for _ in range(args.repeat))
        print(f"single process, evaluate + write Zarr: {written:5.2f} s  {args.frames / written:8.0f} frames/s"
              f"  (the store's chunks and compression, no Dask)")
        take = Path(tmp) / "take.npz"
        write_clip(clip, take)
        for workers in (1, 2):
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None, env=WORKER_ENV) as cluster:
                url = os.path.join(tmp, f"w{workers}.zarr")
                run = dict(cluster=cluster.scheduler_address, chunk_frames=args.chunk_frames)
                bake_store([str(take)], [str(HEAD)], url, **run)               # warm: compile and jit
                seconds = min(bake_store([str(take)], [str(HEAD)], url, force=True, **run).seconds
                              for _ in range(args.repeat))
            print(f"dask, {workers} worker(s) x 1 thread:    {seconds:7.2f} s  {args.frames / seconds:8.0f} frames/s"
                  f"  overhead vs evaluation / {workers}: {100 * (seconds / (base / workers) - 1):+6.1f} %,"
                  f" vs evaluation + write / {workers}: {100 * (seconds / (written / workers) - 1):+6.1f} %")


def _real_curves(dna, frames: int) -> np.ndarray:
    """``(frames, G)`` float32: the take's curves (dropouts held) looped to ``frames`` and dealt to
    the G GUI controls in turn, each mapped from [0, 1] onto the control's range."""
    from dnarig.anim.mapping import gui_ranges
    from dnarig.exchange.takes import read_take
    take = read_take(TAKE)
    curves = take.values[take.valid]
    curves = curves[:, np.isfinite(curves).all(axis=0) & (np.ptp(curves, axis=0) > 0)]
    curves = (curves - curves.min(axis=0)) / np.ptp(curves, axis=0)
    _, lo, hi = gui_ranges(dna)
    lo, hi = np.where(np.isfinite(lo), lo, 0.0), np.where(np.isfinite(hi), hi, 1.0)
    rows = np.arange(frames) % len(curves)
    cols = np.arange(len(lo)) % curves.shape[1]
    return (lo + curves[rows][:, cols] * (hi - lo)).astype(np.float32)


def _in_process(clip: Clip, url: str, chunk_frames: int) -> None:
    """The bake's chunk tasks run one after the other in this process, into a fresh store."""
    import hashlib

    from dnarig.bake.store import GroupSpec, open_store, prepare_group
    from dnarig.bake.tasks import Chunk, bake_chunk, describe
    data = HEAD.read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    outputs = ("joints", "blend_shapes", "animated_maps")
    open_store(url)
    prepare_group(url, GroupSpec("head/take", clip.frame_count, chunk_frames, tuple(describe(sha, data, 0, outputs)),
                                 {}), force=True)
    for k, start in enumerate(range(0, clip.frame_count, chunk_frames)):
        frames = min(chunk_frames, clip.frame_count - start)
        bake_chunk(Chunk(url, "head/take", k, start, frames, 0, outputs, sha), (clip, []), data)


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
