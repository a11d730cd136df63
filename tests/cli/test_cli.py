"""The ``dnarig`` command line: output, exit codes, conversions (run in-process via ``main``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

import dnarig
import dnarig.exchange.clip_files
import dnarig.rigs.demo_head
import dnarig.mesh.meshes
from dnarig.cli import main
from support.reference_view import corpus_dir

CORPUS = corpus_dir()
MANIFEST = json.loads((CORPUS / "manifest.json").read_text())


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("rig", ["tiny", "medium", "metahuman_scale_behavior"])
def test_info_json_counts_match_manifest(capsys, rig: str) -> None:
    code, out, _ = run(capsys, "info", str(CORPUS / f"{rig}.dna"), "--json")
    assert code == 0
    info = json.loads(out)
    dims = MANIFEST["rigs"][rig]["dimensions"]
    assert info["version"] == "2.8" and info["lod_count"] == dims["lod_count"]
    assert [row["joints"] for row in info["per_lod"]] == dims["joints_per_lod"]
    assert info["counts"]["joints"] == dims["joints"] and info["counts"]["psds"] == dims["psds"]
    assert info["counts"]["joint_group_values"] == dims["joint_group_values"]
    header = MANIFEST["rigs"][rig]["files"]["dna"]["header"]["layers"]
    assert info["layer_bytes"] == {f"{x['id']}{x['version']}": x["size"] for x in header}


def test_info_text_and_names(capsys) -> None:
    code, out, _ = run(capsys, "info", str(CORPUS / "tiny.dna"), "--names", "joints")
    assert code == 0
    assert "DNA 2.8, 3,999 bytes" in out and "spine_04" in out and "FACIAL_L_chin3" in out


def test_info_without_file_uses_the_demo_head(capsys) -> None:
    code, out, _ = run(capsys, "info", "--json")
    info = json.loads(out)
    assert code == 0 and info["file"] == "<bundled demo head>" and info["name"] == "dnarig demo head"
    assert info["lod_count"] == 3 and info["counts"]["vertices"] > 1000


def test_convert_json_and_back_is_identical(capsys, tmp_path: Path) -> None:
    j, b = tmp_path / "small.json", tmp_path / "small.dna"
    assert run(capsys, "convert", str(CORPUS / "small.dna"), str(j))[0] == 0
    assert json.loads(j.read_text())["desc1.1"]["name"] == "small"
    assert run(capsys, "convert", str(j), str(b), "--format", "binary")[0] == 0
    assert b.read_bytes() == (CORPUS / "small.dna").read_bytes()


def test_convert_version_warns_on_stderr(capsys, tmp_path: Path) -> None:
    out_path = tmp_path / "t22.dna"
    code, out, err = run(capsys, "convert", str(CORPUS / "tiny.dna"), str(out_path), "--version", "2.2")
    assert code == 0 and out_path.read_bytes() == (CORPUS / "tiny.v22.dna").read_bytes()
    assert "dnarig: warning: DNA 2.2 cannot hold the 'mlbh' layer" in err


def test_convert_lod_and_layer_stripping(capsys, tmp_path: Path) -> None:
    out_path = tmp_path / "m.dna"
    assert run(capsys, "convert", str(CORPUS / "medium.dna"), str(out_path), "--max-lod", "1",
               "--layers", "behavior", "-q")[0] == 0
    dna = dnarig.read(out_path)
    assert dna.descriptor.lod_count == 7 and dna.descriptor.db_max_lod == 1
    assert dna.geometry.meshes == []  # not selected: written empty


def test_validate_exit_codes(capsys, tmp_path: Path) -> None:
    assert run(capsys, "validate", str(CORPUS / "tiny.dna"))[0] == 0
    dna = dnarig.read(CORPUS / "tiny.dna")
    dna.definition.joint_hierarchy[3] = 200
    broken = tmp_path / "broken.dna"
    dnarig.write(dna, broken)
    code, out, _ = run(capsys, "validate", str(broken), "--json")
    report = json.loads(out)
    assert code == 1 and not report["valid"] and any("joint_hierarchy" in p for p in report["problems"])


def test_bad_input_is_one_line_error(capsys, tmp_path: Path) -> None:
    bad = tmp_path / "bad.dna"
    bad.write_bytes(b"NOPE" + bytes(20))
    code, out, err = run(capsys, "info", str(bad))
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and "bad.dna" in err and "signature" in err
    code, _, err = run(capsys, "info", str(tmp_path / "missing.dna"))
    assert code == 1 and "missing.dna" in err


def test_usage_errors_exit_2_and_help_works() -> None:
    cmd = [sys.executable, "-m", "dnarig"]
    assert subprocess.run(cmd + ["--help"], capture_output=True).returncode == 0
    for sub in ("info", "validate", "convert", "synth", "diff", "eval", "export", "demo", "bench", "view"):
        r = subprocess.run(cmd + [sub, "--help"], capture_output=True, text=True)
        assert r.returncode == 0 and "usage: dnarig" in r.stdout
    r = subprocess.run(cmd + ["convert", "a.dna", "b.dna", "--version", "3.1"], capture_output=True, text=True)
    assert r.returncode == 2 and "generation 2" in r.stderr


# -------------------------------------------------------------------------------- eval

def _raw_pairs(rig: str, frame: int) -> list[str]:
    z = np.load(CORPUS / f"{rig}.eval.npz")
    names = dnarig.read(CORPUS / f"{rig}.dna", layers="definition").definition.raw_control_names
    return [f"{n}={float(v)!r}" for n, v in zip(names, z["raw/inputs"][frame])]


@pytest.mark.parametrize("lod", [0, 2])
def test_eval_raw_pose_csv_matches_reference(capsys, tmp_path: Path, lod: int) -> None:
    """A raw pose given as NAME=VALUE pairs, written as CSV, holds the reference's outputs."""
    z = np.load(CORPUS / "medium.eval.npz")
    out_path = tmp_path / "pose.csv"
    code, out, _ = run(capsys, "eval", str(CORPUS / "medium.dna"), *_raw_pairs("medium", 5), "--raw",
                       "--lod", str(lod), "-o", str(out_path))
    assert code == 0 and "1 frame(s)" in out
    header = out_path.read_text().splitlines()[0].split(",")
    row = np.loadtxt(out_path, delimiter=",", skiprows=1, ndmin=2)[0]
    assert header[0] == "frame" and row[0] == 0
    joints = row[[i for i, h in enumerate(header) if h.endswith((".tx", ".ty", ".tz", ".rx", ".ry", ".rz",
                                                                  ".sx", ".sy", ".sz")) and not h.startswith("raw.")]]
    ref = z[f"raw/lod{lod}/joints_euler"][5]
    np.testing.assert_array_less(np.abs(joints - ref), 1e-4 + 1e-5 * np.abs(ref))
    bs = np.array([row[header.index(n)] for n in dnarig.read(CORPUS / "medium.dna", layers="definition")
                   .definition.blend_shape_channel_names])
    np.testing.assert_allclose(bs, z[f"raw/lod{lod}/blend_shapes"][5], atol=1e-6)


def test_eval_json_and_npz(capsys, tmp_path: Path) -> None:
    z = np.load(CORPUS / "medium.eval.npz")
    code, out, _ = run(capsys, "eval", str(CORPUS / "medium.dna"), *_raw_pairs("medium", 2), "--raw",
                       "--outputs", "animated_maps", "--json")
    doc = json.loads(out)
    assert code == 0 and list(doc["sections"]) == ["animated_maps"]
    np.testing.assert_allclose(list(doc["sections"]["animated_maps"].values()), z["raw/lod0/animated_maps"][2],
                               atol=1e-6)
    npz = tmp_path / "pose.npz"
    assert run(capsys, "eval", str(CORPUS / "medium.dna"), *_raw_pairs("medium", 2), "--raw", "-o", str(npz))[0] == 0
    got = np.load(npz)
    assert got["joints"].shape == (1, 1800) and len(got["joints_names"]) == 1800
    np.testing.assert_allclose(got["psd"][0], z["raw/lod0/psd"][2], atol=1e-6)


def test_eval_errors(capsys) -> None:
    code, _, err = run(capsys, "eval", str(CORPUS / "medium.dna"), "CTRL_nope=1")
    assert code == 1 and "unknown GUI control(s): CTRL_nope" in err
    with pytest.raises(SystemExit) as e:
        main(["eval", str(CORPUS / "medium.dna"), "CTRL_L_ear_tighten.tx=inf"])
    assert e.value.code == 2 and "finite number" in capsys.readouterr().err


# -------------------------------------------------------------------------------- diff

def test_diff_identical_files(capsys) -> None:
    code, out, err = run(capsys, "diff", str(CORPUS / "medium.dna"), str(CORPUS / "medium.dna"))
    assert code == 0 and out == "" and "no differences" in err


def test_diff_reports_values_names_and_tolerance(capsys, tmp_path: Path) -> None:
    dna = dnarig.read(CORPUS / "medium.dna")
    before = dna.behavior.joint_groups[4].values.copy()
    dna.behavior.joint_groups[4].values[[3, 9]] += np.float32(0.25)
    old_name = dna.definition.joint_names[7]
    dna.definition.joint_names[7] = "FACIAL_renamed"
    edited = tmp_path / "edited.dna"
    dnarig.write(dna, edited)
    code, out, _ = run(capsys, "diff", str(CORPUS / "medium.dna"), str(edited), "--json")
    doc = json.loads(out)
    by_path = {(d["path"], d["kind"]): d for d in doc["differences"]}
    assert code == 1 and not doc["same"] and len(doc["differences"]) == 3
    values = by_path[("behavior.joint_groups[4].values", "changed")]
    gap = np.abs(dna.behavior.joint_groups[4].values.astype(np.float64) - before.astype(np.float64))
    assert values["count"] == 2 and values["max_abs"] == pytest.approx(gap.max(), rel=1e-12)
    assert by_path[("definition.joint_names", "added")]["detail"] == "FACIAL_renamed"
    assert by_path[("definition.joint_names", "removed")]["detail"] == old_name
    code, out, _ = run(capsys, "diff", str(CORPUS / "medium.dna"), str(edited), "--atol", "0.3", "--json")
    assert [d["path"] for d in json.loads(out)["differences"]] == ["definition.joint_names"] * 2


def test_diff_version_downgrade_lists_dropped_layers(capsys) -> None:
    code, out, _ = run(capsys, "diff", str(CORPUS / "tiny.dna"), str(CORPUS / "tiny.v21.dna"), "--json")
    kinds = {(d["path"], d["kind"]) for d in json.loads(out)["differences"]}
    header = {x["id"] for x in MANIFEST["rigs"]["tiny"]["files"]["dna"]["header"]["layers"]}
    newer = {"mlbh": "ml", "rbfb": "rbf", "twsw": "twist_swing", "jbmd": "joint_behavior_metadata"}
    assert code == 1 and ("version", "changed") in kinds
    assert {p for p, k in kinds if k == "removed"} == {newer[t] for t in header if t in newer}


def test_diff_unreadable_input_exits_2(capsys, tmp_path: Path) -> None:
    bad = tmp_path / "bad.dna"
    bad.write_bytes(b"junk")
    code, _, err = run(capsys, "diff", str(CORPUS / "tiny.dna"), str(bad))
    assert code == 2 and "bad.dna" in err


# -------------------------------------------------------------------------------- export, demo, bench, view

def test_export_glb_and_obj_from_the_command_line(capsys, tmp_path: Path) -> None:
    glb, obj = tmp_path / "demo.glb", tmp_path / "demo.obj"
    clip = tmp_path / "clip.csv"
    clip.write_text("# fps=24\nframe,CTRL_C_jaw.ty,CTRL_L_mouth_cornerPull.ty\n0,0,0\n1,0.5,0.2\n2,1,1\n")
    code, out, _ = run(capsys, "export", "-o", str(glb), "--lod", "1", "--anim", str(clip))
    assert code == 0 and "LOD 1, 3 frames" in out
    scene = trimesh.load(glb)
    assert len(scene.geometry) == len(dnarig.mesh.meshes.lod_meshes(dnarig.rigs.demo_head.demo_head(), 1))
    code, out, _ = run(capsys, "export", "-o", str(obj), "--anim", str(clip), "--frame", "2")
    assert code == 0 and obj.read_text().count("\no ") == len(dnarig.mesh.meshes.lod_meshes(dnarig.rigs.demo_head.demo_head(), 0))
    assert "frame 2 of 3, m" in out and "3 frames" not in out  # one frame written, not the clip
    metres = np.array([[float(x) for x in line.split()[1:]] for line in obj.read_text().splitlines()
                       if line.startswith("v ")])
    code, out, _ = run(capsys, "export", "-o", str(obj), "--anim", str(clip), "--frame", "2", "--units", "cm")
    centimetres = np.array([[float(x) for x in line.split()[1:]] for line in obj.read_text().splitlines()
                            if line.startswith("v ")])
    assert code == 0 and "frame 2 of 3, cm" in out
    np.testing.assert_allclose(centimetres, 100 * metres, rtol=1e-6)
    with pytest.raises(SystemExit) as e:
        main(["export", "-o", str(tmp_path / "x.fbx")])
    assert e.value.code == 2


def test_demo_writes_glb_png_and_clip(capsys, tmp_path: Path) -> None:
    code, out, _ = run(capsys, "demo", "-o", str(tmp_path / "d"), "--json")
    paths = {k: Path(v) for k, v in json.loads(out).items()}
    assert code == 0 and {"dna", "glb", "png", "clip"} <= set(paths)
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert dnarig.read(paths["dna"]).descriptor.name == "dnarig demo head"
    clip = dnarig.exchange.clip_files.read_clip(paths["clip"])
    doc = json.loads(paths["glb"].read_bytes()[20:20 + int.from_bytes(paths["glb"].read_bytes()[12:16], "little")])
    times = doc["accessors"][doc["animations"][0]["samplers"][0]["input"]]
    assert times["count"] == clip.frame_count and times["max"][0] == pytest.approx((clip.frame_count - 1) / clip.fps)


def test_bench_quick_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, "-m", "dnarig", "bench", "--quick", "--json-out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = json.loads(out.read_text())["rows"]
    figures = {(row["rig"], row["figure"]) for row in rows}
    assert {("metahuman-head", f"evaluate LOD {l}") for l in (0, 3, 7)} <= figures
    for row in rows:
        assert row["ours"] > 0
        if row["reference"] is not None:
            expected = row["ours"] / row["reference"] if row["unit"] == "frames/s" else row["reference"] / row["ours"]
            assert row["ratio"] == pytest.approx(expected)
    assert "evaluate LOD 0" in r.stdout and "ratio" in r.stdout


def test_view_serves_the_demo_head() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "dnarig", "view", "--port", "0", "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = proc.stdout.readline()
        url = line[line.index("http://"):].split()[0]
        assert url.startswith("http://127.0.0.1:")
        import urllib.request
        rig = json.loads(urllib.request.urlopen(url.rstrip("/") + "/api/rig", timeout=30).read())
        assert any(c["name"] == "CTRL_C_jaw.ty" for c in rig["controls"])
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_every_command_on_a_synthetic_rig(capsys, tmp_path: Path) -> None:
    """synth -> info, validate, convert, diff, eval, export on its output."""
    rig_path, json_path = tmp_path / "small.dna", tmp_path / "small.json"
    assert run(capsys, "synth", "--preset", "small", "--geometry", "-o", str(rig_path), "-q")[0] == 0
    dna = dnarig.read(rig_path)
    code, out, _ = run(capsys, "info", str(rig_path), "--json")
    assert code == 0 and json.loads(out)["counts"]["joints"] == len(dna.definition.joint_names)
    assert run(capsys, "validate", str(rig_path))[0] == 0
    assert run(capsys, "convert", str(rig_path), str(json_path), "-q")[0] == 0
    code, _, err = run(capsys, "diff", str(rig_path), str(json_path))
    assert code == 0 and "no differences" in err
    gui = dna.definition.gui_control_names[0]
    code, out, _ = run(capsys, "eval", str(rig_path), f"{gui}=0.5", "--json")
    assert code == 0 and json.loads(out)["sections"]["raw"]
    for name in ("small.glb", "small.obj"):
        code, out, _ = run(capsys, "export", str(rig_path), "-o", str(tmp_path / name), "--lod", "1")
        assert code == 0 and (tmp_path / name).stat().st_size > 0
    assert len(trimesh.load(tmp_path / "small.glb").geometry) == len(dnarig.mesh.meshes.lod_meshes(dna, 1))


def test_a_lod_the_rig_lacks_is_one_line(capsys, tmp_path: Path) -> None:
    code, _, err = run(capsys, "export", "-o", str(tmp_path / "x.glb"), "--lod", "9")
    assert code == 1 and err.count("\n") == 1 and "LOD 9" in err and "Traceback" not in err
    assert not (tmp_path / "x.glb").exists()
