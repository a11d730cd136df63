"""``dnarig bake ... --out STORE.zarr`` on Dask distributed: the arrays equal the single-machine
bake bit for bit, a rerun resumes, a killed worker loses nothing, bad inputs are reported while
the rest completes, an unwritable store fails at once; on a LocalCluster of 2 worker processes
and on a scheduler and a worker started by the ``dask`` command line."""

from __future__ import annotations

import hashlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from dnarig.anim.bake import OUTPUTS, bake_clip
from dnarig.anim.clip import Clip, evaluate_clip
from dnarig.bake.run import bake_store
from dnarig.cli import main
from dnarig.dna.io import read
from dnarig.errors import StoreError
from dnarig.exchange.clip_files import write_clip
from dnarig.mesh.deform import DeformableMesh
from dnarig.rig.rig import Rig

DATA = Path(__file__).resolve().parents[1] / "data"
TINY = DATA / "conformance" / "tiny.dna"
SMALL = DATA / "conformance" / "small.dna"
TAKE = DATA / "anim" / "llv_dao.gesichter"


def ramp(dna_path: Path, frames: int, extra: str = "NOT_ON_ANY_DNA") -> Clip:
    names = list(read(dna_path).definition.gui_control_names) + [extra]
    t = np.linspace(0, 1, frames, dtype=np.float32)[:, None]
    return Clip(30.0, names, np.sin(3 * t + np.arange(len(names))) ** 2, "gui")


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as local:
        yield local


@pytest.fixture(scope="module")
def clip_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("clips") / "ramp.csv"
    write_clip(ramp(TINY, 40), path)
    return path


def arrays(url: Path) -> dict[str, np.ndarray]:
    root = zarr.open_group(str(url), mode="r")
    return {name: z[...] for name, z in root.arrays()} | {
        f"{g}/{name}": z[...] for g, sub in root.groups() if g != "_manifest" for name, z in _walk(sub)}


def chunk_files(url: Path) -> list[Path]:
    """The stored chunk objects (``.../c/<frame chunk>/...``) of every array, relative to the store."""
    return sorted(p.relative_to(url) for p in url.rglob("*")
                  if p.is_file() and "c" in p.relative_to(url).parts and "_manifest" not in p.parts)


def _walk(group):
    for name, z in group.arrays():
        yield name, z
    for g, sub in group.groups():
        for name, z in _walk(sub):
            yield f"{g}/{name}", z


def test_store_equals_single_machine_bake_and_resumes(cluster, clip_file, tmp_path) -> None:
    url = tmp_path / "s.zarr"
    outputs = ("joints", "blend_shapes", "animated_maps", "vertices")
    first = bake_store([str(clip_file)], [str(TINY)], str(url), cluster=cluster.scheduler_address,
                       lods=(0, 1), outputs=outputs, chunk_frames=16)
    assert first.failures == [] and first.frames == 2 * 40 and first.chunks == 2 * 3
    assert first.ignored == {"tiny/ramp": ["NOT_ON_ANY_DNA"]}
    dna = read(TINY)
    rig = Rig(read(TINY, layers=["behavior", "ml", "rbf", "twist_swing", "joint_behavior_metadata"]))
    clip = ramp(TINY, 40)
    clip = Clip(clip.fps, clip.names[:-1], clip.values[:, :-1], "gui")       # restricted to the DNA's controls
    root = zarr.open_group(str(url), mode="r")
    for lod in (0, 1):
        group = root[f"tiny/ramp/lod{lod}"]
        baked = bake_clip(rig, clip, lod=lod)
        for name in ("joints", "blend_shapes", "animated_maps"):
            assert group[name].dtype == np.float32 and group[name].chunks[0] == 16
            assert np.array_equal(group[name][...], baked[name]), (lod, name)
            assert group[name].attrs["names"] == list(baked[OUTPUTS[name]])
        evaluated = evaluate_clip(rig, clip, lod=lod)
        meshes = [int(m) for m in dna.definition.lod_mesh_mapping.for_lod(lod)]
        assert meshes
        for m in meshes:
            positions, _ = Rig(dna).deform(evaluated, DeformableMesh.from_dna(dna, m), normals=False)
            stored = group[f"vertices/{dna.definition.mesh_names[m]}"][...]
            assert stored.shape == (40, len(positions[0]), 3) and np.array_equal(stored, positions)
        attrs = dict(group.attrs)
        assert attrs["dna_sha256"] == hashlib.sha256(TINY.read_bytes()).hexdigest()
        assert attrs["fps"] == 30.0 and attrs["lod"] == lod and attrs["dnarig_version"] and attrs["frames"] == 40
    before = arrays(url)
    mtimes = {p: (url / p).stat().st_mtime_ns for p in chunk_files(url)}
    stored_arrays = sum(1 for lod in (0, 1) for _ in _walk(root[f"tiny/ramp/lod{lod}"]))
    assert stored_arrays == sum(3 + len(dna.definition.lod_mesh_mapping.for_lod(lod)) for lod in (0, 1))
    assert len(mtimes) == stored_arrays * 3       # 40 frames in chunks of 16: every chunk stored, all-zero ones too
    again = bake_store([str(clip_file)], [str(TINY)], str(url), cluster=cluster.scheduler_address,
                       lods=(0, 1), outputs=outputs, chunk_frames=16)
    assert (again.frames, again.chunks, again.frames_skipped, again.chunks_skipped) == (0, 0, 80, 6)
    assert {p: (url / p).stat().st_mtime_ns for p in chunk_files(url)} == mtimes    # nothing rewritten
    forced = bake_store([str(clip_file)], [str(TINY)], str(url), cluster=cluster.scheduler_address,
                        lods=(0, 1), outputs=outputs, chunk_frames=16, force=True)
    assert (forced.frames, forced.chunks, forced.chunks_skipped) == (80, 6, 0)
    after = arrays(url)
    assert before.keys() == after.keys() and all(np.array_equal(before[k], after[k]) for k in before)


def test_takes_onto_two_dnas_and_bad_inputs_reported(cluster, clip_file, tmp_path, capsys) -> None:
    from dnarig.anim.mapping import map_take
    from dnarig.dna.io import write
    from dnarig.exchange.takes import read_take
    from dnarig.rigs.demo_head import demo_head
    demo, bad_take, bad_dna = tmp_path / "demo.dna", tmp_path / "broken.csv", tmp_path / "broken.dna"
    write(demo_head(), demo)
    bad_take.write_text("frame,CTRL_x\n0,not-a-number\n")
    bad_dna.write_bytes(b"DNA\x00" + os.urandom(64))
    url = tmp_path / "s.zarr"
    code = main(["bake", str(clip_file), str(TAKE), str(bad_take), "--dna", str(TINY), "--dna", str(demo),
                 "--dna", str(bad_dna), "--out", str(url), "--cluster", cluster.scheduler_address,
                 "--chunk-frames", "64", "--json"])
    captured = capsys.readouterr()
    assert code == 1
    assert f"failed: {bad_take}" in captured.err and f"failed: {bad_dna}" in captured.err
    import json
    summary = json.loads(captured.out)
    assert {f["file"] for f in summary["failures"]} == {str(bad_take), str(bad_dna), str(TAKE), str(clip_file)}
    dna = read(demo)
    clip = map_take(read_take(TAKE), dna)                          # the take as `dnarig take` maps it
    assert summary["groups"] == ["tiny/ramp", "demo/llv_dao"] and summary["frames"] == 40 + clip.frame_count
    root = zarr.open_group(str(url), mode="r")
    assert list(root["tiny"].group_keys()) == ["ramp"] and list(root["demo"].group_keys()) == ["llv_dao"]
    baked = bake_clip(Rig(dna), clip)
    group = root["demo/llv_dao"]
    assert group["joints"].shape[0] == clip.frame_count > 64
    for name in ("joints", "blend_shapes", "animated_maps"):
        assert np.array_equal(group[name][...], baked[name])


def test_unwritable_store_fails_fast(clip_file, tmp_path, capsys) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("in the way")
    started = time.perf_counter()
    with pytest.raises(StoreError, match="cannot write the store"):
        bake_store([str(clip_file)], [str(TINY)], str(blocker / "s.zarr"))
    assert main(["bake", str(clip_file), "--dna", str(TINY), "--out", str(blocker)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a-file" in err[0] and "store" in err[0]
    assert time.perf_counter() - started < 10                      # no cluster was started


def test_killed_worker_loses_nothing(cluster, tmp_path) -> None:
    from distributed import Client
    clip = tmp_path / "long.csv"
    write_clip(ramp(TINY, 240), clip)
    clean, killed = tmp_path / "clean.zarr", tmp_path / "killed.zarr"
    bake_store([str(clip)], [str(TINY)], str(clean), cluster=cluster.scheduler_address, chunk_frames=4)
    with Client(cluster.scheduler_address) as client:
        pids = list(client.run(os.getpid).values())
    manifest = killed / "_manifest" / "tiny" / "long"
    victims = []

    def kill_when_started() -> None:
        deadline = time.time() + 60
        while time.time() < deadline and not (manifest.exists() and len(list(manifest.glob("*.json"))) >= 3):
            time.sleep(0.01)
        os.kill(pids[0], signal.SIGKILL)
        victims.append(len(list(manifest.glob("*.json"))))

    killer = threading.Thread(target=kill_when_started)
    killer.start()
    summary = bake_store([str(clip)], [str(TINY)], str(killed), cluster=cluster.scheduler_address, chunk_frames=4)
    killer.join()
    assert victims and victims[0] < 60                            # killed mid-run
    assert summary.failures == [] and summary.frames == 240 and summary.chunks == 60
    a, b = arrays(clean), arrays(killed)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    chunks = chunk_files(clean)
    assert len(chunks) >= 2 * 60 and chunk_files(killed) == chunks and all((clean / c).read_bytes() == (killed / c).read_bytes() for c in chunks)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scheduler_and_worker_processes_over_tcp(clip_file, tmp_path) -> None:
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).parent / "dask")                # the `dask` command of this environment
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard"],
                              stderr=subprocess.DEVNULL)
    try:
        url = tmp_path / "s.zarr"
        assert main(["bake", str(clip_file), "--dna", str(TINY), "--out", str(url), "--cluster", address,
                     "--chunk-frames", "16", "-q"]) == 0
        rig = Rig(read(TINY))
        clip = ramp(TINY, 40)
        baked = bake_clip(rig, Clip(30.0, clip.names[:-1], clip.values[:, :-1]))
        assert np.array_equal(zarr.open_group(str(url), mode="r")["tiny/ramp/joints"][...], baked["joints"])
    finally:
        for process in (worker, scheduler):
            process.terminate()
            process.wait(timeout=30)
