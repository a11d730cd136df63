"""The demo job (``dnarig demo``): the bundled demo head through a short expression sequence.

It writes, into one folder:

- ``demo_head.dna`` — the rig itself, to inspect with the other commands;
- ``demo_head.glb`` — the skinned, morphable head with the sequence baked as an animation
  (open it in Blender, three.js's editor or any glTF viewer);
- ``demo_sheet.png`` — a contact sheet of the face at each expression;
- ``demo_clip.json`` — the control curves of the sequence, a clip ``dnarig eval`` and
  ``dnarig export --anim`` accept;
- ``speech/`` — the head saying a LibriVox line (:func:`speech_demo`): the WAV, its lip-sync
  clip and visemes, an animated ``.glb`` and a GIF preview (and an MP4 with the sound where
  ffmpeg is installed);
- ``mix/`` — a real take mixed with an emotion layer, procedural blinks and saccades and a
  light reaction (:func:`mix_demo`): the timeline and take to rerun with ``dnarig mix``, the
  baked clip ``demo_mix.json``, ``demo_mix.glb`` and the contact sheet ``demo_mix_sheet.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Mapping, Union

import numpy as np

from dnarig.cli.common import dump_json

__all__ = ["expression_clip", "run_demo", "speech_demo", "mix_demo"]

#: times (seconds) of the mixed take shown in its contact sheet
MIX_SHEET_TIMES = (0.3, 1.0, 1.6, 2.4, 3.2, 4.0, 4.6, 5.6)


def expression_clip(expressions: Mapping[str, Mapping[str, float]], fps: float = 30.0, hold: float = 0.5,
                    blend: float = 0.5):
    """A GUI clip visiting each expression in turn: ``blend`` seconds of linear
    interpolation from the previous one, then ``hold`` seconds still, ending back at the
    first. Controls an expression does not name are 0 in it."""
    from dnarig.anim.clip import Clip
    names = tuple(dict.fromkeys(n for e in expressions.values() for n in e))
    poses = np.array([[float(e.get(n, 0.0)) for n in names] for e in expressions.values()], np.float32)
    poses = np.concatenate([poses, poses[:1]])
    n_blend, n_hold = max(int(round(blend * fps)), 1), max(int(round(hold * fps)), 0)
    frames = [np.repeat(poses[:1], n_hold, axis=0)]
    for a, b in zip(poses[:-1], poses[1:]):
        t = (np.arange(1, n_blend + 1, dtype=np.float32) / n_blend)[:, None]
        frames.append(a + (b - a) * t)
        frames.append(np.repeat(b[None], n_hold, axis=0))
    return Clip(fps=float(fps), names=names, values=np.concatenate(frames).astype(np.float32), kind="gui")


def run_demo(out_dir: Union[str, Path] = "dnarig-demo", *, lod: int = 0) -> dict[str, Path]:
    """Build the demo head, evaluate its expression sequence, and write the files above.
    Returns ``{"dna", "glb", "png", "clip"}`` paths (and writes ``mix/``, see :func:`mix_demo`)."""
    from dnarig.exchange.clip_files import write_clip
    from dnarig.rigs.demo_head import DEMO_EXPRESSIONS, demo_head
    from dnarig.exchange.gltf import export_glb
    from dnarig.dna.io import write
    from dnarig.mesh.render import contact_sheet
    from dnarig.rig.rig import Rig

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dna = demo_head()
    rig = Rig(dna)
    clip = expression_clip(DEMO_EXPRESSIONS)
    paths = {"dna": out / "demo_head.dna", "glb": out / "demo_head.glb", "png": out / "demo_sheet.png",
             "clip": out / "demo_clip.json"}
    write(dna, paths["dna"])
    write_clip(clip, paths["clip"])
    export_glb(dna, paths["glb"], lod=lod, clip=clip, rig=rig)
    contact_sheet(dna, DEMO_EXPRESSIONS, paths["png"], lod=lod)
    paths.update(speech_demo(out / "speech", dna=dna, rig=rig, lod=lod))
    mix_demo(out, dna, rig, lod=lod)  # the layered take, into out/mix/
    return paths


#: frames per second of the GIF preview (the clip itself is 60 fps)
PREVIEW_FPS = 10.0


def speech_demo(out_dir: Union[str, Path], *, dna=None, rig=None, lod: int = 0,
                preview_fps: float = PREVIEW_FPS) -> dict[str, Path]:
    """Make the demo head say the bundled LibriVox line: lip sync its WAV with the transcript
    and write, into ``out_dir``, ``speech.wav``, ``speech_clip.json`` (60 fps GUI clip),
    ``speech_visemes.json``, ``speech.glb`` (the clip baked), ``speech.gif`` (the mouth at
    ``preview_fps``) and, with ffmpeg, ``speech.mp4`` with the sound. Returns
    ``{"speech_wav", "speech_clip", "speech_visemes", "speech_glb", "speech_gif"[, "speech_mp4"]}``."""
    import shutil
    from importlib import resources

    from dnarig.anim.lipsync import lipsync
    from dnarig.exchange.audio import read_audio
    from dnarig.exchange.clip_files import write_clip
    from dnarig.exchange.gltf import export_glb
    from dnarig.exchange.preview import have_ffmpeg, write_gif, write_mp4
    from dnarig.exchange.timing_files import write_visemes
    from dnarig.mesh.render import render_poses
    from dnarig.rig.rig import Rig
    from dnarig.rigs.demo_head import demo_head

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dna = demo_head() if dna is None else dna
    rig = Rig(dna) if rig is None else rig
    data = resources.files("dnarig.cli") / "data"
    paths = {"speech_wav": out / "speech.wav", "speech_clip": out / "speech_clip.json",
             "speech_visemes": out / "speech_visemes.json", "speech_glb": out / "speech.glb",
             "speech_gif": out / "speech.gif"}
    with resources.as_file(data / "demo_speech.wav") as wav:
        shutil.copyfile(wav, paths["speech_wav"])
    text = (data / "demo_speech.txt").read_text(encoding="utf-8")
    audio = read_audio(paths["speech_wav"])
    result = lipsync(audio.samples, audio.rate, text, controls=rig.gui_names)
    write_clip(result.clip, paths["speech_clip"])
    write_visemes(result.visemes, paths["speech_visemes"])
    export_glb(dna, paths["speech_glb"], lod=lod, clip=result.clip, rig=rig)
    step = max(int(round(result.clip.fps / preview_fps)), 1)
    poses = {str(k): dict(zip(result.clip.names, map(float, result.clip.values[k])))
             for k in range(0, result.clip.frame_count, step)}
    frames = render_poses(dna, poses, lod=lod, size=(160, 160), crop=(0.22, 0.78, 0.28, 0.62))
    fps = result.clip.fps / step
    write_gif(frames, paths["speech_gif"], fps)
    if have_ffmpeg():
        paths["speech_mp4"] = write_mp4(frames, out / "speech.mp4", fps, audio=paths["speech_wav"])
    return paths


def mix_demo(out_dir: Union[str, Path], dna, rig, *, lod: int = 0) -> dict[str, Path]:
    """Mix the package's ``demo_timeline.json`` (the bundled real take, eyes masked out, under
    an emotion layer, procedural blinks and saccades and a light reaction) on ``rig`` and
    write into ``out_dir/mix``: the timeline and take, the baked clip, a ``.glb`` with it as
    animation and a contact sheet at :data:`MIX_SHEET_TIMES`, each labelled with the events
    that weigh in then (the take, blinks and saccades run throughout). Returns
    ``{"mix_timeline", "mix_clip", "mix_glb", "mix_png"}``."""
    import shutil
    from importlib.resources import as_file, files

    from dnarig.anim.mix import Timeline
    from dnarig.exchange.clip_files import write_clip
    from dnarig.exchange.gltf import export_glb
    from dnarig.exchange.timeline_files import read_timeline
    from dnarig.mesh.render import contact_sheet

    out = Path(out_dir) / "mix"
    out.mkdir(parents=True, exist_ok=True)
    with as_file(files("dnarig.anim") / "data") as data:
        for name in ("demo_timeline.json", "demo_take.json", "LICENSE-demo_take.txt"):
            shutil.copyfile(data / name, out / name)
    spec = read_timeline(out / "demo_timeline.json")
    timeline = Timeline(rig, spec, lod=lod)
    clip = timeline.bake()
    paths = {"mix_timeline": out / "demo_timeline.json", "mix_clip": out / "demo_mix.json",
             "mix_glb": out / "demo_mix.glb", "mix_png": out / "demo_mix_sheet.png"}
    write_clip(clip, paths["mix_clip"])
    export_glb(dna, paths["mix_glb"], lod=lod, clip=clip, rig=rig)
    sheet = {}
    for t in MIX_SHEET_TIMES:
        k = min(int(round(t * clip.fps)), clip.frame_count - 1)
        events = [l.name for l in timeline.layers if l.start > 0 and l.weights(np.array([k / clip.fps]))[0] > 0.05]
        sheet[f"{k / clip.fps:.1f} s {' + '.join(events)}"] = dict(zip(clip.names, clip.values[k].tolist()))
    contact_sheet(dna, sheet, paths["mix_png"], lod=lod)
    return paths


def cmd_demo(args: argparse.Namespace) -> int:
    from dnarig.cli.demo import run_demo
    paths = run_demo(args.output, lod=args.lod)
    if args.json:
        dump_json({k: str(v) for k, v in paths.items()})
    else:
        from dnarig.rigs.demo_head import DEMO_EXPRESSIONS
        print(f"dnarig demo: the bundled demo head through {len(DEMO_EXPRESSIONS)} expressions "
              f"({', '.join(DEMO_EXPRESSIONS)})")
        print(f"  rig            {paths['dna']}")
        print(f"  animated glTF  {paths['glb']}  (open in Blender or any glTF viewer)")
        print(f"  contact sheet  {paths['png']}")
        print(f"  control clip   {paths['clip']}")
        print(f"  speech         {paths['speech_gif']}  (the head saying a LibriVox line; clip "
              f"{paths['speech_clip'].name}, {paths['speech_glb'].name}"
              f"{', ' + paths['speech_mp4'].name + ' with sound' if 'speech_mp4' in paths else ''})")

        mix = paths["dna"].parent / "mix"
        print(f"  mixed take     {mix}/  (.glb, contact sheet, clip; dnarig mix {mix / 'demo_timeline.json'})")
        print("next: dnarig view (live face board), dnarig eval --clip " + str(paths["clip"]))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the bundled demo head: writes a .glb and a PNG contact sheet",
                       description="Build the bundled demo head, run it through a short expression sequence, "
                       "and write the rig, an animated glTF and a PNG contact sheet of the expressions.")
    p.add_argument("-o", "--output", default="dnarig-demo", metavar="DIR",
                   help="output folder (default ./dnarig-demo)")
    p.add_argument("--lod", type=int, default=0, help="level of detail (default 0)")
    p.add_argument("--json", action="store_true", help="print the written paths as JSON")
    p.set_defaults(func=cmd_demo)
