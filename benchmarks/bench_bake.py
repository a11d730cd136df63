"""Baking on Dask distributed against the single-process batch evaluation, on the MetaHuman-scale
head (``tests/data/conformance/metahuman_scale_behavior.dna``).

    .venv/bin/python benchmarks/bench_bake.py [--frames 4096] [--chunk-frames 512] [--repeat 2]

A clip of ``--frames`` frames over every GUI control is baked (joints, blend shapes, animated
maps at LOD 0). Its curves are real motion: the Live Link Face curves of
``tests/data/anim/llf_alexdjulin_S88-001.csv.gz`` (2,000 frames, looped), dealt out to the GUI
controls in turn and scaled to each control's range (``--random`` uses uniform noise instead,
which neither moves like a face nor compresses like one).

It is baked, in ``--repeat`` interleaved rounds: by ``evaluate_clip`` in this process (the
baseline; also ``rig.evaluate`` alone, its batches not joined); by the bake's chunk tasks run one
after the other in this process (evaluation + the store's writes, no Dask); by
``dnarig.bake.run.bake_store`` into a Zarr store on a LocalCluster of 1 and of 2 worker
processes x 1 thread (both started and warmed first: rigs compiled, kernels jitted; every timed
bake writes a fresh store, as a first bake does); and a bake of a 1-frame take gives the fixed cost of a run.

Figures (best of ``--repeat``): wall seconds and frames/s, with the overhead against ``baseline
time / workers`` (goal <= 15 % at 2 workers against evaluation alone), with and without the
per-run cost; and CPU seconds (this process, where the client and the LocalCluster's scheduler
run, plus the workers') against the evaluation's. On a loaded machine, where N workers do not
get N cores, the CPU figure is the one that shows what the bake adds. Workers run numba
single-threaded (``dnarig.bake.run.local_cluster``), and so do the baselines (this script sets
``NUMBA_NUM_THREADS=1`` before numba loads), so N workers are held to one N-th of a one-core
baseline.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import shutil

os.environ.update(NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

from dnarig.anim.clip import Clip, evaluate_batches, evaluate_clip
from dnarig.bake.run import bake_store, local_cluster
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
    from distributed import Client

    dna = read(HEAD, layers=["behavior", "ml", "rbf", "twist_swing", "joint_behavior_metadata"])
    names = list(dna.definition.gui_control_names)
    values = (np.random.default_rng(0).random((args.frames, len(names)), dtype=np.float32) if args.random
              else _real_curves(dna, args.frames))
    clip = Clip(30.0, names, values, "gui")
    rig = Rig(dna)
    evaluate_clip(rig, Clip(30.0, names, values[:64], "gui"))           # jit warm-up
    print(f"{HEAD.name}: {len(names)} GUI controls, {args.frames} frames, chunks of {args.chunk_frames}")
    times: dict[str, list[tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        take, one = Path(tmp) / "take.npz", Path(tmp) / "one.npz"
        write_clip(clip, take)
        write_clip(Clip(30.0, names, values[:1], "gui"), one)
        clusters = {}
        for workers in (1, 2):
            cluster = stack.enter_context(local_cluster(workers, dashboard_address=None))
            with Client(cluster.scheduler_address) as client:
                pids = list(client.run(os.getpid).values())
            clusters[workers] = (cluster.scheduler_address, [psutil.Process(pid) for pid in pids])
            _bake(cluster.scheduler_address, take, os.path.join(tmp, f"w{workers}.zarr"), args.chunk_frames)  # warm
        runs = {"batches": lambda url: _drain(evaluate_batches(rig, clip)),
                "evaluate": lambda url: evaluate_clip(rig, clip),
                "evaluate + write": lambda url: _in_process(clip, url, args.chunk_frames)}
        for workers, (address, _) in clusters.items():
            runs[f"dask {workers}"] = functools.partial(_bake, address, take, chunk_frames=args.chunk_frames)
        runs["dask 2, a 1-frame take"] = functools.partial(_bake, clusters[2][0], one, chunk_frames=args.chunk_frames)
        for _ in range(args.repeat):                                      # interleaved rounds
            for name, fn in runs.items():
                processes = clusters[int(name[5])][1] if name.startswith("dask") else []
                url = os.path.join(tmp, "timed.zarr")                     # a fresh store, as a first bake writes
                times.setdefault(name, []).append(_timed(functools.partial(fn, url), processes))
                shutil.rmtree(url, ignore_errors=True)
    wall = {name: min(w for w, _ in t) for name, t in times.items()}
    cpu = {name: min(c for _, c in t) for name, t in times.items()}
    fixed = wall["dask 2, a 1-frame take"]
    labels = {"batches": "one process, rig.evaluate in batches, not joined",
              "evaluate": "one process, batch evaluate_clip (the baseline)",
              "evaluate + write": "one process, evaluate + write the store", "dask 1": "dask, 1 worker x 1 thread",
              "dask 2": "dask, 2 workers x 1 thread"}
    for name, label in labels.items():
        print(f"{label:50s} {wall[name]:6.2f} s wall {args.frames / wall[name]:7.0f} frames/s {cpu[name]:6.2f} CPU s")
    for name in ("evaluate + write", "dask 1", "dask 2"):
        n = int(name[5]) if name.startswith("dask") else 1
        line = (f"  {labels[name]}: wall vs evaluate_clip / {n} {_pct(wall[name], wall['evaluate'] / n)}, vs evaluate"
                f" + write / {n} {_pct(wall[name], wall['evaluate + write'] / n)}")
        if name.startswith("dask"):
            line += f", without the per-run cost {_pct(wall[name] - fixed, wall['evaluate'] / n)}"
        print(line + f"; CPU vs evaluate_clip {_pct(cpu[name], cpu['evaluate'])}, vs rig.evaluate in batches"
                     f" {_pct(cpu[name], cpu['batches'])}")
    print(f"the per-run cost (dask, 2 workers, a 1-frame take): {fixed:.2f} s wall, "
          f"{cpu['dask 2, a 1-frame take']:.2f} CPU s")


def _drain(batches) -> None:
    for _ in batches:
        pass


def _pct(value: float, base: float) -> str:
    return f"{100 * (value / base - 1):+.1f} %"


def _bake(address: str, take: Path, url: str, chunk_frames: int) -> None:
    """One bake of ``take`` onto the head into the store ``url`` on the cluster at ``address``."""
    summary = bake_store([str(take)], [str(HEAD)], url, cluster=address, chunk_frames=chunk_frames)
    if summary.failures:
        raise RuntimeError(f"the bake failed: {summary.failures}")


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
    """The bake's chunk tasks run one after the other in this process, into the store ``url``."""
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
        bake_chunk(Chunk(url, "head/take", k, start, frames, 0, outputs, sha, chunk_frames), (clip, []), data)


def _timed(fn, processes: list) -> tuple[float, float]:
    """``(wall seconds, CPU seconds)`` of ``fn()``: CPU of this process (the client and the
    LocalCluster's scheduler run here) and of the worker ``processes`` (psutil)."""
    def cpu() -> float:
        return time.process_time() + sum(sum(p.cpu_times()[:2]) for p in processes)
    t, c = time.perf_counter(), cpu()
    fn()
    return time.perf_counter() - t, cpu() - c


if __name__ == "__main__":
    main()
