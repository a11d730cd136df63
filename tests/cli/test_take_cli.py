"""``dnarig take``: a real take to a GUI clip for the demo head and a synthetic MetaHuman head, then
exported to .glb (Khronos validator clean)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dnarig.cli import main
from dnarig.exchange.clip_files import read_clip

DATA = Path(__file__).resolve().parents[1] / "data" / "anim"


def test_take_to_clip_fills_dropouts_and_spans_first_to_last_row(tmp_path, capsys):
    out = tmp_path / "s88.json"
    assert main(["take", str(DATA / "llf_alexdjulin_S88-001.csv.gz"), "-o", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["take_rows"] == 1939 and report["dropouts"] == 277
    clip = read_clip(out)
    # 64.69 s from the first row to the last at 30 fps: frame k at k / 30, through the last row
    assert clip.frame_count == report["frames"] == 1941 and clip.fps == 30.0 and clip.kind == "gui"
    assert "CTRL_C_jaw.ty" in clip.names and np.isfinite(clip.values).all()
    assert report["missing"] and "CTRL_C_mouth.tx" in report["missing"]


def test_take_options_and_bad_input(tmp_path, capsys):
    out = tmp_path / "dao.csv"
    assert main(["take", str(DATA / "llv_dao.gesichter"), "--fps", "24", "--neutral", "0", "--filter", "savgol",
                 "--format", "llv", "-o", str(out), "-q"]) == 0
    clip = read_clip(out)
    assert clip.fps == 24.0 and clip.frame_count == int(3.1044 * 24) + 1
    bad = tmp_path / "bad.csv"
    bad.write_text("Timecode,BlendShapeCount,JawOpen\n00:00:00:00.000,61,x\n")
    assert main(["take", str(bad), "-o", str(tmp_path / "x.json")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "row 2" in err and "JawOpen" in err
    with pytest.raises(SystemExit) as e:
        main(["take", str(bad), "-o", str(tmp_path / "x.txt")])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["take", str(bad), "--neutral", "soon", "-o", str(tmp_path / "x.json")])
    assert e.value.code == 2


def test_take_drives_the_synthetic_metahuman_head(tmp_path):
    dna = tmp_path / "mh.dna"
    assert main(["synth", "--preset", "metahuman-head", "-o", str(dna), "-q"]) == 0
    clip = tmp_path / "jm.json"
    assert main(["take", str(DATA / "llf_jmtechart_MySlate_3_Jason_Millers_iPhone.csv.gz"), "--dna", str(dna),
                 "-o", str(clip), "-q"]) == 0
    played = read_clip(clip)
    assert len(played.names) == 61 and played.fps == pytest.approx(59.94) and played.frame_count == 327


def test_take_on_the_demo_head_exports_to_a_valid_glb(tmp_path):
    from exchange.test_export import validate  # the Khronos validator, as the export tests run it

    clip = tmp_path / "apfel.json"
    assert main(["take", str(DATA / "llf_alexdjulin_apfel.csv.gz"), "--fps", "10", "-o", str(clip), "-q"]) == 0
    glb = tmp_path / "take.glb"
    assert main(["export", "--anim", str(clip), "--lod", "2", "-o", str(glb), "-q"]) == 0
    validate(glb)


def test_take_with_head_rotation_writes_a_glb_that_turns_the_head(tmp_path, capsys):
    from exchange.test_export import GLB

    glb = tmp_path / "dao.glb"
    assert main(["take", str(DATA / "llv_dao.gesichter"), "--fps", "10", "-o", str(tmp_path / "dao.json"),
                 "--glb", str(glb), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["head_rotation"] is True
    doc = GLB(glb).doc
    head = [i for i, n in enumerate(doc["nodes"]) if n.get("name") == "head"][0]
    assert {"node": head, "path": "rotation"} in [c["target"] for c in doc["animations"][0]["channels"]]
    with pytest.raises(SystemExit) as e:
        main(["take", str(DATA / "llv_dao.gesichter"), "-o", str(tmp_path / "x.json"), "--glb", str(tmp_path / "x.obj")])
    assert e.value.code == 2
