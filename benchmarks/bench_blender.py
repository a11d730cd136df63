"""Live-update rate of the Blender add-on on the synthetic MetaHuman-scale head at LOD 0
(870 bones, 782 shape keys on a 24,049-vertex head, 174 board controls), headless.

    .venv/bin/dnarig blender-addon -o dnarig_blender.zip --python 3.13
    .venv-blender/bin/python benchmarks/bench_blender.py dnarig_blender.zip [--dna head.dna] [--updates 30]

Installs the zip into a fresh Blender user folder, imports the head (with and without the DNA's
custom normals) and times full updates: set board values, ``update_tag()``,
``view_layer.update()`` (the add-on's handler evaluates the rig and writes the pose and the
blend-shape weights; Blender then poses, mixes shape keys, skins and normals), for three kinds
of change: one slider dragged (jaw), 10-control expressions, every control random; and
playback of a keyed 10-control take with ``scene.frame_set``. Prints updates/s (wall clock,
total time over all updates), the process's CPU time per update (user + system, all
threads: on a shared machine the steadier figure) and the share spent in the add-on's handler.

Each is measured twice, in interleaved rounds: as the add-on runs (the rig evaluated in
``depsgraph_update_pre`` / ``frame_change_pre``: one scene evaluation per update) and, as the
baseline, with those two handlers removed, so the rig runs in the ``_post`` handlers as the
first add-on did and Blender evaluates the scene twice per update.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time

os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="dnarig-bench-user-")
import bpy  # noqa: E402
import numpy as np  # noqa: E402


def _install(zip_path: str) -> None:
    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                    enable_on_install=True) == {"FINISHED"}


def _scenarios(rig, updates: int, rng) -> dict:
    lo, hi = rig.gui_ranges()
    g = len(lo)
    jaw = rig.gui_names.index("CTRL_C_jaw.ty")
    drag = np.zeros((updates, g), np.float32)
    drag[:, jaw] = np.linspace(0.05, hi[jaw], updates)
    expr = np.zeros((updates, g), np.float32)
    for row in expr:
        idx = rng.choice(g, 10, replace=False)
        row[idx] = lo[idx] + (hi[idx] - lo[idx]) * rng.random(10)
    every = (lo + (hi - lo) * rng.random((updates, g))).astype(np.float32)
    return {"one slider (jaw)": drag, "10-control expressions": expr, "all 174 controls random": every}


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _time_updates(rig_ob, names, frames, state) -> tuple[float, float, float]:
    """(updates/s, handler share of the wall time, CPU ms per update) over ``frames``."""
    vl = bpy.context.view_layer
    handler = 0.0
    sync = state.sync

    def timed(ob, force=False, frame=None):
        nonlocal handler
        t = time.perf_counter()
        wrote = sync(ob, force, frame)
        handler += time.perf_counter() - t
        return wrote

    state.sync = timed
    t0, c0 = time.perf_counter(), _cpu()
    for row in frames:
        for n, v in zip(names, row.tolist()):
            rig_ob[n] = v
        rig_ob.update_tag()
        vl.update()
    total, cpu = time.perf_counter() - t0, _cpu() - c0
    state.sync = sync
    return len(frames) / total, handler / total, cpu / len(frames) * 1000


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("zip")
    ap.add_argument("--dna", help="the head (default: synthesize metahuman-head seed 0)")
    ap.add_argument("--updates", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds per scenario (median)")
    args = ap.parse_args()
    _install(os.path.abspath(args.zip))
    import dnarig
    from dnarig.rigs.synth import synthesize
    live = sys.modules["bl_ext.user_default.dnarig_blender.live"]
    path = args.dna
    if path is None:
        path = os.path.join(tempfile.mkdtemp(), "metahuman_head.dna")
        dnarig.write(synthesize("metahuman-head", seed=0, geometry=True), path)
    rng = np.random.default_rng(0)
    print(f"bpy {bpy.app.version_string}, {os.cpu_count()} CPUs; updates/s at LOD 0, {args.updates} updates each, "
          f"{args.rounds} interleaved rounds; 'one pass': rig evaluated before the scene (the add-on), "
          f"'two passes': after it (the baseline)")
    pre = ((bpy.app.handlers.depsgraph_update_pre, live.before_depsgraph_update),
           (bpy.app.handlers.frame_change_pre, live.before_frame_change))

    def one_pass(on: bool) -> None:
        for handlers, fn in pre:
            if on and fn not in handlers:
                handlers.append(fn)
            elif not on and fn in handlers:
                handlers.remove(fn)

    for normals in (False, True):
        data = bpy.data
        data.batch_remove([*data.objects, *data.meshes, *data.armatures, *data.actions])
        t = time.perf_counter()
        bpy.ops.import_scene.metahuman_dna(filepath=path, lod=0, custom_normals=normals)
        rig_ob = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
        print(f"\nimport ({'DNA custom normals' if normals else 'smooth normals'}): {time.perf_counter() - t:.1f} s")
        state = live.live(rig_ob)
        names = state.gui_names
        scenarios = _scenarios(state.rig, args.updates, rng)
        _time_updates(rig_ob, names, scenarios["one slider (jaw)"][:3], state)  # warm-up
        for label, frames in scenarios.items():
            got: dict = {True: [], False: []}
            for _ in range(args.rounds):
                for on in (True, False):
                    one_pass(on)
                    got[on].append(_time_updates(rig_ob, names, frames, state))
            one_pass(True)
            active = int(np.mean((state.binding.evaluate(frames).blend_shapes != 0).sum(1)))
            line = f"  {label:26s}"
            for on in (True, False):
                rate, share, cpu_ms = (float(np.median([r[i] for r in got[on]])) for i in range(3))
                line += (f"  {'one pass' if on else 'two passes'}: {rate:5.1f} updates/s {cpu_ms:6.1f} CPU ms "
                         f"(handler {share:4.0%})")
            cpu = [float(np.median([r[2] for r in got[on]])) for on in (True, False)]
            print(f"{line}  CPU ratio {cpu[1] / cpu[0]:.2f}x, ~{active} shape keys active")
        # playback: a keyed take, frame by frame
        take = scenarios["10-control expressions"]
        for f, row in enumerate(take, start=1):
            for n, v in zip(names, row.tolist()):
                rig_ob[n] = v
                rig_ob.keyframe_insert(f'["{n}"]', frame=f)
        scene = bpy.context.scene
        line = f"  {'playback (frame_set)':26s}"
        for on in (True, False):
            one_pass(on)
            scene.frame_set(len(take))
            t, c = time.perf_counter(), _cpu()
            for f in range(1, len(take) + 1):
                scene.frame_set(f)
            wall, cpu = time.perf_counter() - t, _cpu() - c
            line += (f"  {'one pass' if on else 'two passes'}: {len(take) / wall:5.1f} frames/s "
                     f"{cpu / len(take) * 1000:6.1f} CPU ms")
        one_pass(True)
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
