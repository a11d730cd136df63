"""The ``dnarig`` command line: output, exit codes, conversions (run in-process via ``main``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import dnarig
from dnarig.cli import main
from reference_view import corpus_dir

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


def test_info_without_file_uses_builtin_example(capsys) -> None:
    code, out, _ = run(capsys, "info")
    assert code == 0 and "two-joint example" in out and "joints 2" in out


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
    for sub in ("info", "validate", "convert"):
        r = subprocess.run(cmd + [sub, "--help"], capture_output=True, text=True)
        assert r.returncode == 0 and "usage: dnarig" in r.stdout
    r = subprocess.run(cmd + ["convert", "a.dna", "b.dna", "--version", "3.1"], capture_output=True, text=True)
    assert r.returncode == 2 and "generation 2" in r.stderr
