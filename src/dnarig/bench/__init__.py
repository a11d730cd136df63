"""The benchmark suite behind ``dnarig bench``: real-scale figures beside the C++ reference.

Everything runs on synthetic rigs with the real MetaHuman dimensions (:mod:`dnarig.rigs.synth`:
``metahuman-head`` with its 24,049-vertex mesh, ``metahuman-body``), so the suite needs no
file and gives comparable numbers on any machine. Each figure is the median of ``repeat``
timed calls after a warm-up call (compilation, caches). Machines are noisy: compare figures
from one run, side by side, never across machines.

Figures: read time per layer set, rig build, single-frame evaluation at LOD 0/3/7 and a
Python-level instance round trip, batch throughput on one core and on all cores, mesh
deformation (blend shapes + skinning + normals), and glTF export.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np

from dnarig.errors import DNAWarning

__all__ = ["REFERENCE", "BATCH_TARGET_FPS", "Row", "row", "median_seconds", "run_suite", "print_table", "write_json",
           "sgemm_gflops"]

#: OpenRigLogic (RigLogic 13.2.5, AVX build, float storage) on the project's machine, quoted
#: from the evaluation issue (#3). LOD 0 is its best build (SSE); its AVX build takes 336 us
#: and its scalar build 537 us.
REFERENCE = {
    "read all layers": (17.0, "ms"),
    "build rig": (59.0, "ms"),
    "evaluate LOD 0": (322.0, "us"),
    "evaluate LOD 7": (12.0, "us"),
    "instance round trip": (771.0, "us"),
    "batch, one core": (1e6 / 322.0, "frames/s"),
}
#: the evaluation issue's batch target: 5x the reference's frames per second, on one core
BATCH_TARGET_FPS = 5 * 1e6 / 322.0


@dataclass(frozen=True)
class Row:
    """One figure: ``ours`` in ``unit``, the reference's where there is one, and their ratio
    (> 1 means dnarig is faster)."""

    rig: str
    figure: str
    ours: float
    unit: str
    reference: Optional[float] = None
    ratio: Optional[float] = None
    note: str = ""


def median_seconds(fn: Callable[[], object], repeat: int,
                   clock: Callable[[], float] = time.perf_counter) -> float:
    """Median time of ``repeat`` calls of ``fn`` after one warm-up call, on ``clock`` (wall time;
    ``time.process_time`` gives what the code costs on a shared machine, where wall time also
    counts other people's processes)."""
    fn()
    times = []
    for _ in range(max(repeat, 1)):
        start = clock()
        fn()
        times.append(clock() - start)
    return statistics.median(times)


_SCALE = {"ms": 1e3, "us": 1e6}


def row(rig: str, figure: str, ours: float, unit: str, reference: Optional[float] = None, note: str = "") -> Row:
    """A figure in ``unit`` with the reference's value beside it: the ratio is reference time
    over ours, or our rate over the reference's for ``frames/s`` (> 1: dnarig is faster)."""
    ratio = None if reference is None else (ours / reference if unit == "frames/s" else reference / ours)
    return Row(rig, figure, ours, unit, reference, ratio, note)


def _row(rig: str, figure: str, seconds_or_rate: float, unit: str, note: str = "") -> Row:
    """A timed figure, with the reference's beside it when the reference measured it (on the head)."""
    ours = seconds_or_rate * _SCALE[unit] if unit in _SCALE else seconds_or_rate
    ref = REFERENCE.get(figure) if rig == "metahuman-head" else None
    return row(rig, figure, ours, unit, ref[0] if ref else None, note)


def _head_rows(repeat: int, batch: int, step: Callable[[str], None]) -> list[Row]:
    from dnarig.mesh.deform import DeformableMesh, pose
    from dnarig.exchange.gltf import export_glb
    from dnarig.dna.io import read, to_bytes
    from dnarig.rig.rig import Rig
    from dnarig.rig.skeleton import Skeleton
    from dnarig.rigs.synth import synthesize

    rows: list[Row] = []
    name = "metahuman-head"
    step("synthesise the MetaHuman-scale head")
    rigging = to_bytes(synthesize(name, seed=0))
    data = to_bytes(synthesize(name, seed=0, geometry=True))
    step("read")
    few = max(repeat // 4, 3)
    rows.append(_row(name, "read all layers", median_seconds(lambda: read(rigging), few), "ms",
                     f"{len(rigging) / 1e6:.1f} MB file without meshes, as the reference's"))
    with_meshes = f"{len(data) / 1e6:.1f} MB file with the 24,049-vertex head mesh"
    for layers in ("behavior", "geometry"):
        rows.append(_row(name, f"read {layers} layers", median_seconds(lambda: read(data, layers=layers), few),
                         "ms", with_meshes))
    dna = read(data)
    step("build rig")
    rows.append(_row(name, "build rig", median_seconds(lambda: Rig(dna), max(repeat // 4, 3)), "ms"))
    rig = Rig(dna)
    rng = np.random.default_rng(0)
    x = rng.random(len(rig.raw_names), dtype=np.float32)
    step("evaluate single frames")
    for lod in (0, 3, 7):
        rows.append(_row(name, f"evaluate LOD {lod}", median_seconds(lambda: rig.evaluate(raw=x, lod=lod), repeat),
                         "us", "rig.evaluate(raw=x), end to end"))
    inst = rig.instance()

    def round_trip() -> None:
        inst.set_raw(x)
        out = inst.calculate()
        out.joints.copy(), out.blend_shapes.copy(), out.animated_maps.copy()

    rows.append(_row(name, "instance round trip", median_seconds(round_trip, repeat), "us",
                     "set raw controls, calculate, read 3 outputs"))
    step("batch throughput")
    frames = rng.random((batch, len(rig.raw_names)), dtype=np.float32)
    one_core = Rig(dna, parallel=False)
    for label, r in (("batch, one core", one_core), ("batch, all cores", rig)):
        seconds = median_seconds(lambda: r.evaluate(raw=frames), max(repeat // 3, 2))
        rows.append(_row(name, label, batch / seconds, "frames/s",
                         f"{batch} frames at LOD 0" + (f"; target {BATCH_TARGET_FPS:,.0f}" if r is one_core else "")))
        if r is one_core:
            values = int((r.linear_groups.rows * r.linear_groups.cols)[:, 0].sum())
            peak = sgemm_gflops()
            ours = 2.0 * values * batch / seconds / 1e9
            rows.append(row(name, "batch, one core, joint matrix", ours, "GFLOP/s", None,
                            f"2 FLOP per joint-group value per frame: {ours / peak:.0%} of the sgemm peak"))
            rows.append(row(name, "sgemm peak, one core", peak, "GFLOP/s", None,
                            "numpy (4096, 512) @ (512, 1024) float32, one BLAS thread"))
    step("deform")
    mesh, skeleton = DeformableMesh.from_dna(dna, 0), Skeleton.from_dna(dna)
    outputs = rig.evaluate(raw=x)
    rows.append(_row(name, "deform head mesh", median_seconds(lambda: pose(mesh, skeleton, outputs), repeat), "ms",
                     f"{len(mesh.positions):,} vertices: blend shapes, skinning, normals"))
    step("export")
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", DNAWarning)  # the synthetic head's long names, shortened as expected
        target = Path(tmp) / "head.glb"
        rows.append(_row(name, "export glTF LOD 0", median_seconds(lambda: export_glb(dna, target), 2), "ms",
                         "skinned mesh, skeleton, morph targets"))
    return rows


def sgemm_gflops(repeat: int = 5) -> float:
    """The float32 matrix-multiply rate of one core: numpy ``(4096, 512) @ (512, 1024)`` with one
    BLAS thread (threadpoolctl, the ``bench`` extra; without it BLAS uses its default threads)."""
    rng = np.random.default_rng(0)
    a = rng.random((4096, 512), dtype=np.float32)
    b = rng.random((512, 1024), dtype=np.float32)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # the figure then says what BLAS does by default
        seconds = median_seconds(lambda: a @ b, repeat)
    else:
        with threadpool_limits(1, user_api="blas"):
            seconds = median_seconds(lambda: a @ b, repeat)
    return 2.0 * 4096 * 512 * 1024 / seconds / 1e9


def _body_rows(repeat: int, batch: int, step: Callable[[str], None]) -> list[Row]:
    from dnarig.dna.io import read, to_bytes
    from dnarig.rig.rig import Rig
    from dnarig.rigs.synth import synthesize

    name = "metahuman-body"
    step("synthesise the MetaHuman-scale body")
    dna = read(to_bytes(synthesize(name, seed=0)))
    rows = [_row(name, "build rig", median_seconds(lambda: Rig(dna, rotation="quaternion"), max(repeat // 4, 3)),
                 "ms", "quaternion outputs")]
    rig = Rig(dna, rotation="quaternion")
    rng = np.random.default_rng(1)
    x = rig.initial_controls[:len(rig.raw_names)] + 0.1 * rng.random(len(rig.raw_names), dtype=np.float32)
    step("evaluate the body")
    rows.append(_row(name, "evaluate LOD 0", median_seconds(lambda: rig.evaluate(raw=x), repeat), "us",
                     "RBF, twist/swing, quaternion joints"))
    frames = np.broadcast_to(x, (batch, len(x))) + 0.01 * rng.random((batch, len(x)), dtype=np.float32)
    seconds = median_seconds(lambda: rig.evaluate(raw=frames), max(repeat // 7, 2))
    rows.append(_row(name, "batch, all cores", batch / seconds, "frames/s", f"{batch} frames at LOD 0"))
    return rows


def run_suite(quick: bool = False, repeat: int = 21, progress: bool = False) -> list[Row]:
    """Run every figure; ``quick`` uses few repeats and small batches (a smoke run)."""
    from tqdm import tqdm

    if quick:
        repeat, batch = 3, 256
    else:
        batch = 4096
    bar = tqdm(total=9, disable=not progress, unit="step", leave=False)

    def step(what: str) -> None:
        bar.set_description(what)
        bar.update(1)

    try:
        return _head_rows(repeat, batch, step) + _body_rows(repeat, batch, step)
    finally:
        bar.close()


def _number(value: float) -> str:
    return f"{value:,.0f}" if abs(value) >= 100 else f"{value:,.3g}"


def print_table(rows: list[Row], file=None) -> None:
    """Rows as an aligned text table: rig, figure, ours, reference, ratio, note."""
    out = file or sys.stdout
    header = ("rig", "figure", "ours", "reference", "ratio", "note")
    lines = [header] + [(r.rig, r.figure, f"{_number(r.ours)} {r.unit}",
                         f"{_number(r.reference)} {r.unit}" if r.reference is not None else "",
                         f"{r.ratio:.2f}x" if r.ratio is not None else "", r.note) for r in rows]
    widths = [max(len(line[i]) for line in lines) for i in range(len(header) - 1)]
    for line in lines:
        cells = [c.rjust(w) if 2 <= i <= 4 else c.ljust(w) for i, (c, w) in enumerate(zip(line, widths))]
        out.write("  ".join(cells + [line[-1]]).rstrip() + "\n")
    out.write("ratio > 1: dnarig is faster. Reference: OpenRigLogic (C++, AVX build) on this project's machine, "
              "quoted from the evaluation issue.\n")


def write_json(path: Union[str, Path], rows: list[Row]) -> None:
    """The rows with the environment they were measured in, for comparing versions."""
    from dnarig import __version__
    from dnarig.dna.io import atomic_write

    doc = {"dnarig": __version__, "python": sys.version.split()[0], "numpy": np.__version__,
           "cpu_count": os.cpu_count(), "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
           "rows": [asdict(r) for r in rows]}
    atomic_write(path, json.dumps(doc, indent=2).encode())
