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
