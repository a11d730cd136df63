"""Draw docs/take_sheet.png: frames of a real Live Link Face take on the demo head, each with the
take's strongest source curves at that frame beside it.

    .venv/bin/python docs/take_sheet.py [TAKE] [-o docs/take_sheet.png]
"""

from __future__ import annotations

import argparse
import io
import tempfile
from pathlib import Path

import numpy as np

from dnarig.anim.mapping import map_take
from dnarig.dna.io import atomic_write
from dnarig.exchange import read_take
from dnarig.mesh.render import contact_sheet
from dnarig.rigs.demo_head import demo_head

ROOT = Path(__file__).resolve().parents[1]
TAKE = ROOT / "tests" / "data" / "anim" / "llf_alexdjulin_alex_rom_3.csv.gz"
#: frames to show: the take's peak of each of these curves, plus its most neutral frame
PEAKS = ("jawOpen", "mouthSmileLeft", "eyeBlinkLeft", "browInnerUp", "mouthFrownRight", "eyeLookOutLeft")
SHOWN = 7  # source curves listed per frame


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("take", nargs="?", default=str(TAKE))
    parser.add_argument("-o", "--output", default=str(ROOT / "docs" / "take_sheet.png"))
    args = parser.parse_args()
    from matplotlib.figure import Figure

    dna = demo_head()
    take = read_take(args.take)
    clip = map_take(take, dna)  # the defaults of `dnarig take`
    source = take.resample(clip.fps)
    arkit = [k for k, n in enumerate(source.names) if not n.endswith(("Yaw", "Pitch", "Roll"))]
    activity = source.values[:, arkit].sum(axis=1)
    frames = [int(np.argmin(activity))] + [int(np.argmax(source.curve(n))) for n in PEAKS]
    poses = {f"{k / clip.fps:.1f} s": dict(zip(clip.names, clip.values[k].tolist())) for k in frames}
    with tempfile.TemporaryDirectory() as tmp:
        sheet = contact_sheet(dna, poses, Path(tmp) / "sheet.png", columns=len(frames), size=(200, 250))
        from matplotlib.image import imread
        heads = imread(sheet)
    w = len(frames) * 200
    heads = heads[:, :w]
    fig = Figure(figsize=(w / 100, (heads.shape[0] + 190) / 100), dpi=100)
    fig.patch.set_facecolor("white")
    top = 190 / (heads.shape[0] + 190)
    ax = fig.add_axes((0, top, 1, 1 - top))
    ax.imshow(heads, interpolation="nearest")
    ax.axis("off")
    for c, k in enumerate(frames):
        values = source.values[k, arkit]
        order = np.argsort(values)[::-1][:SHOWN]
        bar = fig.add_axes(((c + 0.62) / len(frames), 0.03, 0.28 / len(frames), top - 0.05))
        names = [source.names[arkit[i]] for i in order]
        bar.barh(range(SHOWN), values[order], color="#c08060")
        bar.set_xlim(0, 1.1)
        bar.set_yticks(range(SHOWN), names, fontsize=6.5)
        bar.invert_yaxis()
        bar.tick_params(axis="x", labelsize=6)
        for y, v in enumerate(values[order]):
            bar.text(min(v, 1.1) + 0.02, y, f"{v:.2f}", va="center", fontsize=6)
        for side in ("top", "right"):
            bar.spines[side].set_visible(False)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, facecolor="white")
    atomic_write(args.output, buf.getvalue())
    print(f"wrote {args.output}: frames {frames} of {take.path} ({clip.frame_count} at {clip.fps:g} fps)")


if __name__ == "__main__":
    main()
