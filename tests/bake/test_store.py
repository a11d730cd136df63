"""The bake store's own chunk writes (``dnarig.bake.store``, no cluster): each chunk object is
byte for byte what Zarr itself writes for the same values through the array's declared codecs,
so any Zarr v3 reader opens the store; the short last chunk too, written from a buffer that held a
full chunk before."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import zarr

from dnarig.bake.store import ArraySpec, ChunkBuffer, GroupSpec, done_chunks, open_store, prepare_group, write_chunk

SPECS = (ArraySpec("joints", (5, 9), tuple("abcde")), ArraySpec("blend_shapes", (7,), tuple("abcdefg")),
         ArraySpec("vertices/head", (6, 3), ("head",)))
FRAMES, CHUNK = 10, 4


def test_chunks_are_the_objects_zarr_writes(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    values = {a.name: np.cumsum(rng.standard_normal((FRAMES, *a.tail)), axis=0).astype(np.float32) for a in SPECS}
    values["joints"][:, 2] = 1.5                                     # a still joint, as most are
    ours, theirs = tmp_path / "ours.zarr", tmp_path / "zarr.zarr"
    for url in (ours, theirs):
        open_store(str(url))
        prepare_group(str(url), GroupSpec("dna/take", FRAMES, CHUNK, SPECS, {"fps": 30.0}), force=False)
    written = []
    buffers = {a.name: ChunkBuffer(a.tail, CHUNK) for a in SPECS}    # reused chunk after chunk
    for k, start in enumerate(range(0, FRAMES, CHUNK)):
        for a in SPECS:
            frames = values[a.name][start:start + CHUNK]
            buffers[a.name].clear()
            buffers[a.name].put(0, frames[:1])                       # batches of frames, as evaluated
            buffers[a.name].put(1, frames[1:])
        written.append(write_chunk(str(ours), "dna/take", k, start, buffers))
    assert written == [4 * 4 * (45 + 7 + 18)] * 2 + [2 * 4 * (45 + 7 + 18)]
    assert done_chunks(str(ours), "dna/take") == {0, 1, 2}
    group = zarr.open_group(str(theirs), mode="r+", path="dna/take")
    for a in SPECS:
        group[a.name][...] = values[a.name]                          # Zarr's own write path
    plain = zarr.open(str(ours), mode="r")
    for a in SPECS:
        assert np.array_equal(plain[f"dna/take/{a.name}"][...], values[a.name]), a.name
    objects = sorted(p.relative_to(theirs) for p in theirs.rglob("*") if p.is_file() and "c" in p.relative_to(theirs).parts)
    assert len(objects) == 3 * len(SPECS)
    assert sorted(p.relative_to(ours) for p in ours.rglob("*")
                  if p.is_file() and "c" in p.relative_to(ours).parts and "_manifest" not in p.parts) == objects
    assert all((ours / p).read_bytes() == (theirs / p).read_bytes() for p in objects)
    codecs = json.loads((ours / "dna/take/joints/zarr.json").read_text())["codecs"]
    assert [c["name"] for c in codecs] == ["transpose", "bytes", "blosc"]     # compressed, frames last
    assert codecs[0]["configuration"]["order"] == [1, 2, 0]


def test_partial_writes_of_killed_workers_are_swept(tmp_path: Path) -> None:
    from dnarig.bake.store import sweep_partial_writes
    chunk_dir = tmp_path / "store.zarr" / "head" / "take" / "joints" / "c"
    chunk_dir.mkdir(parents=True)
    (chunk_dir / "0").write_bytes(b"chunk")
    (chunk_dir / ".dnarig-abc123.tmp").write_bytes(b"torn")   # what a SIGKILL mid-write leaves
    other = tmp_path / "store.zarr" / "head" / "other" / "c"
    other.mkdir(parents=True)
    (other / ".dnarig-def456.tmp").write_bytes(b"not this run's")
    assert sweep_partial_writes(str(tmp_path / "store.zarr"), ["head/take"]) == 1
    assert sorted(p.name for p in chunk_dir.iterdir()) == ["0"]
    assert (other / ".dnarig-def456.tmp").exists()
