"""A bake run on Dask distributed: every take onto every DNA at every LOD, chunk by chunk, on a
``LocalCluster`` (the default) or a running scheduler (``tcp://HOST:PORT``); done chunks are
skipped, failures are collected into the summary while the other work completes."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

from dnarig.anim.bake import OUTPUTS
from dnarig.bake.inputs import Character, load_character, load_take, stem
from dnarig.bake.store import (GroupSpec, done_chunks, group_path, open_store, prepare_group, store_bytes,
                               sweep_partial_writes)
from dnarig.bake.tasks import VERTICES, Chunk, bake_chunk, clip_info, describe, prepare_clip
from dnarig.errors import ClipError

__all__ = ["Summary", "bake_store", "local_cluster", "ALL_OUTPUTS", "DEFAULT_OUTPUTS", "WORKER_ENV", "LOCAL_CONFIG"]

ALL_OUTPUTS = (*OUTPUTS, VERTICES)
DEFAULT_OUTPUTS = tuple(OUTPUTS)


@dataclass
class Summary:
    """What a run did: frames baked and skipped (already done), chunk counts, seconds, bytes of
    the arrays written (uncompressed) and of the store, ignored controls per (DNA, take), and
    ``failures`` as ``{"file", "error"}`` records."""

    store: str
    frames: int = 0
    frames_skipped: int = 0
    chunks: int = 0
    chunks_skipped: int = 0
    seconds: float = 0.0
    bytes_written: int = 0
    store_bytes: Optional[int] = None
    groups: list = field(default_factory=list)
    ignored: dict = field(default_factory=dict)
    failures: list = field(default_factory=list)
    dashboard: Optional[str] = None

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    def as_dict(self) -> dict:
        return {"store": self.store, "frames": self.frames, "frames_skipped": self.frames_skipped,
                "chunks": self.chunks, "chunks_skipped": self.chunks_skipped, "seconds": round(self.seconds, 3),
                "frames_per_second": round(self.frames_per_second, 1), "bytes_written": self.bytes_written,
                "store_bytes": self.store_bytes, "groups": self.groups, "ignored_controls": self.ignored,
                "failures": self.failures, "dashboard": self.dashboard}


#: the environment of local worker processes: one thread each, numba's kernels included (the
#: parallelism is the workers')
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}

#: Dask settings of a local cluster (its scheduler and workers): no sampling profiler on the
#: workers (a stack sample every 10 ms), and the event-loop, system and memory monitors at 1-5 s
#: instead of 20 ms, 0.5 s and 0.1 s. An idle 1-worker cluster then burns 0.012 CPU-s/s instead
#: of 0.09 (measured), which at 2 workers is a few percent of the bake's CPU.
LOCAL_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                "distributed.admin.system-monitor.interval": "5s",
                "distributed.worker.memory.monitor-interval": "1s"}


def local_cluster(workers: int, **kwargs: Any) -> Any:
    """A ``LocalCluster`` of ``workers`` processes x 1 thread (:data:`WORKER_ENV`,
    :data:`LOCAL_CONFIG`); ``kwargs`` go to ``LocalCluster``."""
    import dask
    from distributed import LocalCluster
    with dask.config.set(LOCAL_CONFIG):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, env=WORKER_ENV, **kwargs)


def _client(cluster: str, workers: Optional[int]) -> tuple[Any, Any]:
    from distributed import Client
    if cluster == "local":
        local = local_cluster(workers or 2)
        return Client(local), local
    if not cluster.startswith("tcp://"):
        raise ValueError(f"--cluster must be local or tcp://HOST:PORT, got {cluster!r}")
    return Client(cluster, timeout="60s"), None


def _dashboard(client: Any) -> Optional[str]:
    try:
        return client.dashboard_link if "dashboard" in client.scheduler_info().get("services", {}) else None
    except Exception:
        return None


def bake_store(takes: Sequence[str], dnas: Sequence[str], url: str, *, cluster: str = "local",
               workers: Optional[int] = None, lods: Sequence[int] = (0,), outputs: Sequence[str] = DEFAULT_OUTPUTS,
               chunk_frames: int = 1024, force: bool = False, progress: bool = False,
               log: Any = None) -> Summary:
    """Bake every take onto every DNA at every LOD into the store at ``url`` (a path or fsspec
    URL). Raises :class:`dnarig.errors.StoreError` at once when the store cannot be written;
    unusable takes or DNAs and failed chunks are listed in ``Summary.failures``."""
    unknown = [o for o in outputs if o not in ALL_OUTPUTS]
    if unknown:
        raise ClipError(f"unknown output(s) {', '.join(unknown)}: expected {', '.join(ALL_OUTPUTS)}")
    if chunk_frames < 1:
        raise ValueError(f"chunk_frames must be at least 1, got {chunk_frames}")
    outputs, lods = tuple(outputs), tuple(dict.fromkeys(int(x) for x in lods))
    open_store(url)
    summary = Summary(url)
    started = time.perf_counter()
    characters: list[Character] = []
    for path in dnas:
        try:
            characters.append(load_character(path))
        except Exception as exc:
            summary.failures.append({"file": path, "error": f"{type(exc).__name__}: {exc}"})
    if not characters or not takes:
        summary.seconds = time.perf_counter() - started
        return summary
    from distributed import as_completed
    from tqdm import tqdm

    client, local = _client(cluster, workers)
    try:
        summary.dashboard = _dashboard(client)
        if summary.dashboard and log is not None:
            print(f"Dask dashboard: {summary.dashboard}", file=log)
        futures = _submit(client, url, characters, takes, lods, outputs, chunk_frames, force, summary)
        total = sum(n for *_, n in futures.values())
        with tqdm(total=total, unit="frame", desc="baking", disable=not progress, file=sys.stderr) as bar:
            for future in as_completed(list(futures)):
                take_path, path, k, n = futures[future]
                try:
                    result = future.result()
                except Exception as exc:
                    summary.failures.append({"file": take_path, "group": path, "chunk": k,
                                             "error": f"{type(exc).__name__}: {exc}"})
                    continue
                summary.frames += result["frames"]
                summary.bytes_written += result["bytes"]
                summary.chunks += 1
                bar.update(n)
        sweep_partial_writes(url, sorted({path for _, path, _, _ in futures.values()}))
    finally:
        client.close()
        if local is not None:
            local.close()
    summary.seconds = time.perf_counter() - started
    summary.store_bytes = store_bytes(url)
    return summary


def _submit(client: Any, url: str, characters: Sequence[Character], takes: Sequence[str], lods: tuple[int, ...],
            outputs: tuple[str, ...], chunk_frames: int, force: bool, summary: Summary) -> dict:
    """Prepare the store's groups and submit every chunk that is not done; returns ``{future:
    (take, group, chunk, frames)}``. The takes are read and mapped on the workers (their frames
    never pass through the client): the client gathers only each clip's frame count, fps, kind and
    ignored controls. Unusable takes and DNAs go to ``summary.failures``."""
    from dnarig import __version__
    scattered = {c.sha256: client.scatter(c.data, broadcast=True, hash=False) for c in characters}
    layouts = {(c.sha256, lod): client.submit(describe, c.sha256, scattered[c.sha256], lod, outputs, pure=False)
               for c in characters for lod in lods}
    sources = {path: client.submit(load_take, os.path.abspath(path), pure=False) for path in takes}
    prepared = {(c.sha256, path): client.submit(prepare_clip, sources[path], c.sha256, scattered[c.sha256],
                                                pure=False)
                for c in characters for path in takes}
    infos = {key: client.submit(clip_info, future, pure=False) for key, future in prepared.items()}
    futures: dict = {}
    broken_takes: set[str] = set()
    for character in characters:
        for take_path in takes:
            try:
                info = infos[(character.sha256, take_path)].result()
            except Exception as exc:
                try:
                    sources[take_path].result()
                except Exception:                            # the take itself: report it once
                    if take_path not in broken_takes:
                        broken_takes.add(take_path)
                        summary.failures.append({"file": take_path, "error": f"{type(exc).__name__}: {exc}"})
                    continue
                summary.failures.append({"file": take_path, "dna": character.path,
                                         "error": f"{type(exc).__name__}: {exc}"})
                continue
            if info.ignored:
                summary.ignored[f"{character.stem}/{stem(take_path)}"] = info.ignored
            for lod in lods:
                try:
                    arrays = layouts[(character.sha256, lod)].result()
                except Exception as exc:
                    summary.failures.append({"file": character.path, "error": f"{type(exc).__name__}: {exc}"})
                    break
                spec = GroupSpec(group_path(character.stem, stem(take_path), lod, len(lods) > 1),
                                 info.frames, chunk_frames, tuple(arrays),
                                 {"fps": info.fps, "lod": lod, "frames": info.frames,
                                  "chunk_frames": chunk_frames, "dnarig_version": __version__,
                                  "dna_sha256": character.sha256, "dna": stem(character.path),
                                  "take": stem(take_path), "kind": info.kind, "ignored_controls": info.ignored})
                prepare_group(url, spec, force)
                summary.groups.append(spec.path)
                done = done_chunks(url, spec.path)
                for k in range(spec.chunk_count):
                    start = k * chunk_frames
                    frames = min(chunk_frames, info.frames - start)
                    if k in done:
                        summary.chunks_skipped += 1
                        summary.frames_skipped += frames
                        continue
                    task = Chunk(url, spec.path, k, start, frames, lod, outputs, character.sha256, chunk_frames)
                    future = client.submit(bake_chunk, task, prepared[(character.sha256, take_path)],
                                           scattered[character.sha256], pure=False,
                                           key=f"bake-{spec.path}-{k}-{character.sha256[:8]}")
                    futures[future] = (take_path, spec.path, k, frames)
    return futures
