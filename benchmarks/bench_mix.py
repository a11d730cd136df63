"""Mixing cost: a layered timeline mixed and evaluated at LOD 0 on the MetaHuman-scale head,
beside the evaluation alone of the same controls.

    .venv/bin/python benchmarks/bench_mix.py [--frames 4096] [--live 600] [--repeat 7]

The timeline: a looping take on the mouth and jaw (override), an emotion crossfade, blinks,
saccades around a gaze, breathing, idle micro-motion and a light reaction. ``batched`` mixes and
evaluates every frame in one call; ``live`` steps the timeline one frame a call
(``timeline.step()``). The baseline is ``rig.evaluate`` of the already mixed controls, the same
way (one batch, or one frame a call). Runs alternate and the medians are compared; the target is
a ratio of at most 1.2.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.anim.mix import Timeline, parse_timeline
from dnarig.rig.rig import Rig
from dnarig.rigs.synth import synthesize

TARGET = 1.2


def timeline_for(rig: Rig, frames: int) -> Timeline:
    rng = np.random.default_rng(0)
    talk_names = tuple(n for n in rig.gui_names if "_mouth" in n or "_jaw" in n)
    talk = Clip(30.0, talk_names, rng.uniform(0.0, 0.6, (300, len(talk_names))).astype(np.float32))
    doc = {"fps": 30, "duration": (frames - 1) / 30, "layers": [
        {"clip": "talk", "loop": True, "mask": {"regions": ["mouth", "jaw"]}},
        {"event": "emotion", "at": 1.0, "emotion": "happy", "crossfade": 0.5},
        {"event": "emotion", "at": 20.0, "emotion": "sad", "crossfade": 1.0},
        {"procedural": "blink", "seed": 1}, {"procedural": "saccade", "seed": 2, "gaze": [0.1, 0.0]},
        {"procedural": "breathing", "seed": 3}, {"procedural": "idle", "seed": 4},
        {"event": "light", "at": 2.0, "intensity": 0.8}]}
    return Timeline(rig, parse_timeline(doc, path="bench", load_clip=lambda ref, where: talk))


def alternate(a, b, repeat: int) -> tuple[float, float]:
    """Median seconds of ``a()`` and ``b()``, run in turns."""
    ta, tb = [], []
    for _ in range(repeat):
        for fn, out in ((a, ta), (b, tb)):
            start = time.perf_counter()
            fn()
            out.append(time.perf_counter() - start)
    return statistics.median(ta), statistics.median(tb)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=4096)
    ap.add_argument("--live", type=int, default=600, help="frames stepped one at a time per run")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    rig = Rig(synthesize("metahuman-head", seed=0, geometry=False))
    timeline = timeline_for(rig, args.frames)
    gui = timeline.controls()
    rest = rig.rest_raw
    assert np.array_equal(timeline.evaluate().joints, rig.evaluate(gui=gui, raw=rest).joints)
    timeline.evaluate(), rig.evaluate(gui=gui[:1], raw=rest)  # warm up the kernels

    alone, mixed = alternate(lambda: rig.evaluate(gui=gui, raw=rest, lod=0), lambda: timeline.evaluate(lod=0),
                             args.repeat)
    n = args.live

    def live_alone() -> None:
        for k in range(n):
            rig.evaluate(gui=gui[k:k + 1], raw=rest, lod=0)

    def live_mixed() -> None:
        timeline.reset()
        for _ in range(n):
            timeline.step()

    l_alone, l_mixed = alternate(live_alone, live_mixed, args.repeat)
    mix_only = statistics.median([_time(timeline.controls) for _ in range(args.repeat)])
    print(f"MetaHuman-scale head ({len(rig.gui_names)} GUI controls), 8 layers, LOD 0")
    print(f"{'figure':44s} {'alone':>12s} {'mix + eval':>12s} {'ratio':>7s}")
    print(f"{f'batched, {len(gui)} frames (ms)':44s} {alone * 1e3:12.1f} {mixed * 1e3:12.1f} {mixed / alone:7.3f}")
    print(f"{f'live, one frame a call (us per frame)':44s} {l_alone / n * 1e6:12.0f} {l_mixed / n * 1e6:12.0f} "
          f"{l_mixed / l_alone:7.3f}")
    print(f"mixing alone, {len(gui)} frames: {mix_only * 1e3:.1f} ms ({mix_only / len(gui) * 1e6:.1f} us a frame)")
    ok = mixed / alone <= TARGET and l_mixed / l_alone <= TARGET
    print(f"target: ratio <= {TARGET} both ways: {'met' if ok else 'NOT met'}")


def _time(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
