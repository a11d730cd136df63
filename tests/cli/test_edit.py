"""``dnarig edit IN -o OUT --commands EDITS.json``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import dnarig
from dnarig.cli import main
from support.edits import CORPUS

SMALL = str(CORPUS / "small.v25.dna")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_edit_writes_the_edited_rig(tmp_path, capsys):
    src = dnarig.read(SMALL)
    positions = np.asarray(src.geometry.meshes[0].positions) * 2
    np.save(tmp_path / "p.npy", positions)
    joint = src.definition.joint_names[5]
    (tmp_path / "edits.json").write_text(json.dumps([
        {"op": "rename", "kind": "mesh", "from": src.definition.mesh_names[0], "to": "head_lod0"},
        {"op": "remove_joint", "name": joint},
        {"op": "set_vertex_positions", "mesh": "head_lod0", "positions_file": "p.npy"},
        {"op": "scale", "factor": 0.01},
    ]))
    code, out, err = run(capsys, "edit", SMALL, "-o", str(tmp_path / "out.dna"),
                         "--commands", str(tmp_path / "edits.json"), "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["commands"] == 4 and summary["joints"] == len(src.definition.joint_names) - 1
    dna = dnarig.read(tmp_path / "out.dna")
    assert str(dna.version) == "2.5"
    assert dna.definition.mesh_names[0] == "head_lod0" and joint not in dna.definition.joint_names
    np.testing.assert_allclose(dna.geometry.meshes[0].positions, positions * 0.01, rtol=1e-6)


@pytest.mark.parametrize("content, message", [
    ("[{\"op\": \"rename\",", "invalid JSON at line 1"),
    ("{\"op\": \"translate\"}", "expected a JSON array of commands"),
    ("[{\"op\": \"translate\", \"offset\": [0, 0, 0]}, {\"op\": \"fly\"}]", "command 1 (fly): unknown op 'fly'"),
    ("[{\"op\": \"remove_blend_shape\", \"name\": \"no_such\"}]",
     "command 0 (remove_blend_shape): the rig has no blend shape named 'no_such'"),
    ("[{\"op\": \"set_skin_weights\", \"mesh\": 0, \"file\": \"nowhere.npy\"}]",
     "command 0 (set_skin_weights): cannot read array file"),
])
def test_bad_input_exits_1_with_one_line_and_writes_nothing(tmp_path, capsys, content, message):
    (tmp_path / "edits.json").write_text(content)
    out_path = tmp_path / "out.dna"
    code, out, err = run(capsys, "edit", SMALL, "-o", str(out_path), "--commands", str(tmp_path / "edits.json"))
    assert code == 1
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not out_path.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["edits.json"]  # no temporary file left either


def test_edit_needs_output_and_commands(capsys):
    with pytest.raises(SystemExit) as e:
        main(["edit", SMALL])
    assert e.value.code == 2
