"""``dnarig fit``: eval -> fit -> eval is a round trip on the demo head; bad input exits 1/2."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torch", reason="dnarig[torch] is not installed (./test.sh installs it)")

from dnarig.cli import main  # noqa: E402


def test_eval_fit_eval_round_trip(tmp_path, capsys) -> None:
    pose = ["CTRL_C_jaw.ty=0.4", "CTRL_L_mouth_cornerPull.ty=0.7", "CTRL_R_brow_raiseIn.ty=0.3"]
    targets, clip, again = tmp_path / "t.npz", tmp_path / "c.json", tmp_path / "again.npz"
    assert main(["eval", *pose, "-o", str(targets), "-q"]) == 0
    assert main(["fit", "--targets", str(targets), "-o", str(clip), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 1 and summary["space"] == "gui"
    controls = json.loads(clip.read_text())["controls"]
    for pair in pose:
        name, value = pair.split("=")
        assert abs(controls[name][0] - float(value)) <= 1e-3
    assert main(["eval", "--clip", str(clip), "-o", str(again), "-q"]) == 0
    a, b = np.load(targets), np.load(again)
    np.testing.assert_allclose(b["joints"], a["joints"], atol=1e-3)
    np.testing.assert_allclose(b["blend_shapes"], a["blend_shapes"], atol=1e-4)


def test_bad_input(tmp_path, capsys) -> None:
    empty = tmp_path / "empty.npz"
    np.savez(empty, nothing=np.zeros(1))
    assert main(["fit", "--targets", str(empty), "-o", str(tmp_path / "c.json")]) == 1
    assert "no targets" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["fit", "--targets", str(empty), "-o", str(tmp_path / "c.txt")])
    assert e.value.code == 2
