"""``dnarig mix``: a timeline baked to a clip on the demo head and the MetaHuman-scale head."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import dnarig
from dnarig.cli import main
from dnarig.rigs.synth import synthesize
from support.mixing import demo_rig  # noqa: F401 (fixture)

DATA = Path(__file__).resolve().parents[1] / "data" / "anim"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_mix_bakes_the_issue_example_on_the_demo_head(capsys, tmp_path):
    out = tmp_path / "mixed.json"
    code, stdout, err = run(capsys, "mix", str(DATA / "timeline.json"), "-o", str(out), "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["frames"] == 121 and summary["kind"] == "gui" and len(summary["layers"]) == 4
    doc = json.loads(out.read_text())
    assert set(doc) == {"fps", "kind", "controls"} and doc["fps"] == 30.0 and doc["kind"] == "gui"
    jaw = doc["controls"]["CTRL_C_jaw.ty"]
    assert len(jaw) == 121  # frames k / 30 from 0 to 4.0 s
    assert jaw[3] == pytest.approx(0.2) and jaw[9] == pytest.approx(0.6)  # talk.json at 10 fps: frames 1 and 3
    blink = np.array(doc["controls"]["CTRL_L_eye_blink.ty"])
    assert blink.max() > 0.5 and blink.min() == 0.0  # procedural blinks (and the light's lids at 2 s)
    assert blink[int(2.5 * 30)] >= 0.45  # the light reaction holds the lids down


def test_mix_runs_on_the_metahuman_scale_head(capsys, tmp_path):
    dna_path = tmp_path / "head.dna"
    dnarig.write(synthesize("metahuman-head", seed=0, geometry=False), dna_path)
    out = tmp_path / "mixed.json"
    code, stdout, err = run(capsys, "mix", str(DATA / "timeline.json"), "--dna", str(dna_path), "-o", str(out),
                            "--json")
    assert code == 0, err
    doc = json.loads(out.read_text())
    squint = np.array(doc["controls"]["CTRL_L_eye_squintInner.ty"])  # the light's squint, this rig has it
    assert squint[int(2.6 * 30)] == pytest.approx(0.8) and squint[0] == 0.0


def test_bad_timeline_is_one_line_naming_file_and_path(capsys, tmp_path):
    for name in ("talk.json", "smile.json"):
        shutil.copy(DATA / name, tmp_path / name)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"layers": [{"clip": "talk.json"}, {"clip": "smile.json",
                                                                   "mask": {"regions": ["lips"]}}]}))
    code, _, err = run(capsys, "mix", str(bad), "-o", str(tmp_path / "o.json"))
    assert code == 1
    assert err.count("\n") == 1 and f"{bad}: $.layers[1].mask.regions[0]:" in err
    assert not (tmp_path / "o.json").exists()


def test_the_shipped_demo_timeline_mixes_the_take_on_the_demo_head(demo_rig):
    from importlib.resources import as_file, files

    from dnarig.anim.mix import Timeline
    from dnarig.exchange.clip_files import read_clip
    from dnarig.exchange.timeline_files import read_timeline

    with as_file(files("dnarig.anim") / "data") as data:
        take = read_clip(data / "demo_take.json")
        clip = Timeline(demo_rig, read_timeline(data / "demo_timeline.json")).bake()
        assert (data / "LICENSE-demo_take.txt").read_text().startswith("MIT License")
    assert take.frame_count == 181 and clip.frame_count == 181 and clip.fps == 30.0
    values = dict(zip(clip.names, clip.values.T))
    # the take drives the jaw (happy adds none to it) ...
    np.testing.assert_array_equal(values["CTRL_C_jaw.ty"], take.values[:, take.names.index("CTRL_C_jaw.ty")])
    # ... but not the eyes: the lids are the procedural blinks, and the flashlight's at 4.5 s
    lids = values["CTRL_L_eye_blink.ty"]
    assert lids[:15].max() == 0.0 and lids.max() == 1.0
    assert lids[int(4.5 * 30)] >= 0.45 * 0.9 - 1e-6
