"""The ML stages' time per frame: the compiled kernels beside the numpy stages they replaced.

    .venv/bin/python benchmarks/bench_ml.py [--rounds 15] [--baseline 612060f]

For medium.dna and ml_ext.dna, one frame and a batch of 256: the ML networks stage (compiled
exact kernel, the numpy exact stage of commit ``--baseline`` read from git, and the
``exact=False`` BLAS path) and the ML joints stage (on a variant of the rig whose ML controls
drive joints, with a coordinate conversion, as no golden rig has ML joints; medium.dna's legacy
ML block cannot carry ML joints). Timings are
interleaved rounds (each round times every variant once), medians of CPU time per call
(``time.process_time``), so other processes on a shared machine count less.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

import dnarig
from harness import CORPUS
from dnarig.rig.rig import Rig
from dnarig.rig.stages.ml import MLNetworks

ROOT = Path(__file__).resolve().parents[1]
STAGE = "src/dnarig/rig/stages/ml.py"


def baseline_module(commit: str):
    """The numpy ML stages of ``commit`` (``None`` when git or the commit is not there)."""
    try:
        source = subprocess.run(["git", "show", f"{commit}:{STAGE}"], cwd=ROOT, capture_output=True, text=True,
                                check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    path = Path(tempfile.mkdtemp()) / "ml_baseline.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("ml_baseline", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["ml_baseline"] = module
    spec.loader.exec_module(module)
    return module


def ml_joints_variant(dna):
    """``dna`` with ML-driven joints: each joint of LOD 0 takes a quaternion rotation (4 ML
    controls) and a translation (3), from the ML controls in turn; ML convention x-left (a
    conversion). Returns (dna, number of joints)."""
    d = copy.deepcopy(dna)
    lay = Rig(dna).layout
    first, count = lay.ml_offset, lay.ml
    joints = list(d.definition.lod_joint_mapping.for_lod(0)) if count >= 7 else []
    inputs, outputs = [], []
    for j, joint in enumerate(joints):
        c = first + (7 * j) % (count - 6)
        inputs += list(range(c, c + 7))
        outputs += [joint * 10 + a for a in (3, 4, 5, 6, 0, 1, 2)]
    m = d.ml
    m.joint_parameter_keys = np.array([1, 3, 4, 5, 6, 7, 8, 9], np.uint16)
    m.joint_parameter_values = np.array([1, 0, 2, 4, 1, 1, 1, int(d.descriptor.rotation_sequence)], np.uint16)
    m.joint_input_indices = np.array(inputs, np.uint16)
    m.joint_output_indices = np.array(outputs, np.uint16)
    return d, len(joints)


def interleaved(variants: dict, rounds: int) -> dict:
    """Median CPU seconds per call of each variant, timed in interleaved rounds."""
    times: dict = {k: [] for k in variants}
    for fn in variants.values():
        fn()  # warm-up (and compilation)
    for _ in range(rounds):
        for k, fn in variants.items():
            reps, start = 0, time.process_time()
            while True:
                fn()
                reps += 1
                spent = time.process_time() - start
                if spent > 0.02:
                    break
            times[k].append(spent / reps)
    return {k: statistics.median(v) for k, v in times.items()}


def stage_call(stage, rig: Rig, n: int, joints: bool, seed: int) -> Callable[[], None]:
    rng = np.random.default_rng(seed)
    frame = rig.new_frame(n)
    frame.controls[:] = rng.uniform(-1, 1, frame.controls.shape).astype(np.float32)
    v0 = frame.controls.copy()
    if joints:
        def call() -> None:
            frame.controls[:] = v0  # the conversion writes the controls
            stage.run(frame, 0)
    else:
        def call() -> None:
            stage.run(frame, 0)
    return call


def main(argv: Optional[list] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--baseline", default="612060f", help="commit whose numpy ML stages are the baseline")
    a = p.parse_args(argv)
    old = baseline_module(a.baseline)
    print(f"baseline: numpy stages of {a.baseline}" if old else "baseline: not found (git), compiled only")
    print(f"{'rig':8} {'stage':9} {'N':>4} {'variant':14} {'us/frame':>10} {'ratio':>8}")
    for name in ("medium", "ml_ext"):
        dna = dnarig.read(CORPUS / f"{name}.dna")
        jdna, nj = ml_joints_variant(dna)
        rig, jrig = Rig(dna), Rig(jdna, rotation="quaternion")
        for n in (1, 256):
            nets = {"compiled": stage_call(rig.ml_networks, rig, n, False, 1),
                    "numpy-blas": stage_call(MLNetworks(dna, rig.layout, exact=False), rig, n, False, 1)}
            jts = {"compiled": stage_call(jrig.ml_joints, jrig, n, True, 2)} if jrig.ml_joints else {}
            if old:
                nets["numpy-exact"] = stage_call(old.MLNetworks(dna, rig.layout), rig, n, False, 1)
                if jts:
                    jts["numpy"] = stage_call(old.MLJoints(jdna, jrig.layout), jrig, n, True, 2)
            for stage, variants in (("networks", nets), (f"joints/{nj}", jts)):
                if not variants:
                    print(f"{name:8} {stage:9} {n:4} (ML joints need mlbe ML types: none in this rig)")
                    continue
                with np.errstate(all="ignore"):
                    t = interleaved(variants, a.rounds)
                for k, s in t.items():
                    ratio = t.get("numpy-exact", t.get("numpy", s)) / s
                    print(f"{name:8} {stage:9} {n:4} {k:14} {s / n * 1e6:10.2f} {ratio:7.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
