"""Speed of the differentiable rig (:mod:`dnarig.torch`) against the numpy backend.

    .venv/bin/python benchmarks/bench_torch.py [--repeat 5] [--threads 1] [--clock wall|cpu]

CPU: frames/s of ``TorchRig`` forward and forward + backward (the gradient of a loss on joints
and blend shapes with respect to the raw controls) beside the numpy backend's forward
(``rig.evaluate``), on the demo head and the synthetic MetaHuman-scale head (263 raw controls,
545 PSDs, 870 joints, 782 channels), LOD 0, float32; then forward + backward with the
deformation of the 24,049-vertex head mesh. GPU: the same with deformation for batches 1 to
4096 where CUDA is available; otherwise the section says so. Medians of ``--repeat`` runs,
all timed in one process, interleaved per batch; ``--clock cpu`` times CPU seconds of the
process (honest on a shared machine for one-thread runs; it counts every thread of the numpy
backend's kernels), ``wall`` (default) elapsed seconds.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import torch

from dnarig.mesh.deform import DeformableMesh
from dnarig.rig.rig import Rig
from dnarig.rigs.demo_head import demo_head
from dnarig.rigs.synth import synthesize
from dnarig.torch import TorchRig
from harness import median_seconds as wall_median

CLOCK = {"wall": wall_median}


def median_seconds(fn, repeat: int) -> float:
    return CLOCK["use"](fn, repeat)


def cpu_median(fn, repeat: int) -> float:
    """Median CPU seconds of the process over ``repeat`` calls after one warm-up call."""
    return wall_median(fn, repeat, clock=time.process_time)


def _inputs(rig: Rig, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (n, rig.layout.raw)).astype(np.float32)
    x[:, rig.undriven_raw] = rig.rest_raw[rig.undriven_raw]
    return x


def _step(model: TorchRig, x: torch.Tensor, mesh=None) -> None:
    x = x.detach().requires_grad_(True)
    out = model(raw=x)
    loss = out.joints.square().mean() + out.blend_shapes.square().mean()
    if mesh is not None:
        loss = loss + model.deform(out, mesh)[0].square().mean()
    loss.backward()


def _rate(seconds: float, n: int) -> str:
    return f"{n / seconds:>10,.0f}"


def cpu(name: str, dna, batches, repeat: int) -> None:
    rig = Rig(dna)
    model = TorchRig(rig, 0)
    print(f"\n{name}, CPU, LOD 0, float32: frames/s")
    print(f"{'batch':>6} {'numpy fwd':>10} {'torch fwd':>10} {'torch f+b':>10} {'f+b / numpy':>12}")
    for n in batches:
        x = _inputs(rig, n)
        t = torch.from_numpy(x)
        base = median_seconds(lambda: rig.evaluate(raw=x), repeat)
        with torch.no_grad():
            fwd = median_seconds(lambda: model(raw=t), repeat)
        both = median_seconds(lambda: _step(model, t), repeat)
        print(f"{n:>6} {_rate(base, n)} {_rate(fwd, n)} {_rate(both, n)} {base / both:>11.2f}x")


def deformation(dna, batches, repeat: int, device: torch.device) -> None:
    rig = Rig(dna)
    model = TorchRig(rig, 0, device=device)
    mesh = model.mesh(DeformableMesh.from_dna(dna, 0))
    numpy_mesh = DeformableMesh.from_dna(dna, 0)
    print(f"\nMetaHuman-scale head + deformation of {mesh.vertex_count:,} vertices, {device.type}: frames/s")
    print(f"{'batch':>6} {'numpy fwd':>10} {'torch f+b':>10}")
    for n in batches:
        x = _inputs(rig, n)
        t = torch.from_numpy(x).to(device)
        base = median_seconds(lambda: rig.deform(rig.evaluate(raw=x), numpy_mesh), repeat) if n <= 64 else None

        def run():
            _step(model, t, mesh)
            if device.type == "cuda":
                torch.cuda.synchronize()
        both = median_seconds(run, repeat)
        print(f"{n:>6} {_rate(base, n) if base else '-':>10} {_rate(both, n)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1)")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="elapsed or process CPU seconds")
    args = parser.parse_args()
    CLOCK["use"] = cpu_median if args.clock == "cpu" else wall_median
    warnings.simplefilter("ignore")
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} intra-op thread(s), {args.clock} clock; numpy backend: "
          "numba kernels")
    head = synthesize("metahuman-head", seed=0, geometry=True)
    cpu("demo head", demo_head(), (1, 256), args.repeat)
    cpu("MetaHuman-scale head", head, (1, 256), args.repeat)
    deformation(head, (1, 16), args.repeat, torch.device("cpu"))
    if torch.cuda.is_available():
        print(f"\nGPU: {torch.cuda.get_device_name(0)}")
        deformation(head, (1, 16, 256, 1024, 4096), args.repeat, torch.device("cuda"))
    else:
        print("\nGPU: no CUDA device here (torch.cuda.is_available() is False): GPU section skipped")


if __name__ == "__main__":
    main()
