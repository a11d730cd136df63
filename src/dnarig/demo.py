"""The demo job (``dnarig demo``): the bundled demo head through a short expression sequence.

It writes, into one folder:

- ``demo_head.dna`` — the rig itself, to inspect with the other commands;
- ``demo_head.glb`` — the skinned, morphable head with the sequence baked as an animation
  (open it in Blender, three.js's editor or any glTF viewer);
- ``demo_sheet.png`` — a contact sheet of the face at each expression;
- ``demo_clip.json`` — the control curves of the sequence, a clip ``dnarig eval`` and
  ``dnarig export --anim`` accept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Union

import numpy as np

__all__ = ["expression_clip", "run_demo"]


def expression_clip(expressions: Mapping[str, Mapping[str, float]], fps: float = 30.0, hold: float = 0.5,
                    blend: float = 0.5):
    """A GUI clip visiting each expression in turn: ``blend`` seconds of linear
    interpolation from the previous one, then ``hold`` seconds still, ending back at the
    first. Controls an expression does not name are 0 in it."""
    from .clips import Clip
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
    Returns ``{"dna", "glb", "png", "clip"}`` paths."""
    from .clips import write_clip
    from .demo_head import DEMO_EXPRESSIONS, demo_head
    from .export.gltf import export_glb
    from .io import write
    from .render import contact_sheet
    from .rig import Rig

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
    return paths
