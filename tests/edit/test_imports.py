"""``dnarig.edit`` without scipy: the package imports, and the ops that need no sparse
matrices or nearest-neighbour search run (the Blender add-on ships without scipy's 35 MB)."""

from __future__ import annotations

import json
import subprocess
import sys

from support.edits import CORPUS

SCRIPT = """
import json, sys, warnings
sys.modules["scipy"] = None  # any import of scipy (or scipy.x) now raises ImportError
import numpy as np
import dnarig, dnarig.edit
from dnarig.edit import apply_commands
warnings.simplefilter("ignore")
dna = dnarig.read(sys.argv[1])
d = dna.definition
positions = np.asarray(dna.geometry.meshes[0].positions) + np.float32(0.5)
weights = np.zeros((len(positions), len(d.joint_names)))
weights[:, 0], weights[::2, 1] = 1.0, 3.0
out = apply_commands(dna, [
    {"op": "rename", "kind": "joint", "from": d.joint_names[1], "to": "renamed"},
    {"op": "set_skin_weights", "mesh": d.mesh_names[0], "weights": weights},
    {"op": "remove_joint", "name": [n for j, n in enumerate(d.joint_names) if d.joint_hierarchy[j] != j][-1]},
    {"op": "scale", "factor": 0.01},
    {"op": "rotate", "degrees": [10, 20, 30]},
    {"op": "translate", "offset": [1, 2, 3]},
    {"op": "set_vertex_positions", "mesh": d.mesh_names[0], "positions": positions},
    {"op": "set_lods", "keep": [0]},
])
sw = out.geometry.meshes[0].skin_weights
print(json.dumps({"weights": np.asarray(sw.weights.values)[:3].tolist(), "scipy": sorted(m for m in sys.modules if m.startswith("scipy") and sys.modules[m] is not None),
                  "joints": len(out.definition.joint_names), "lods": out.lod_count}))
"""


def test_edit_imports_and_runs_without_scipy():
    rig = CORPUS / "tiny.dna"
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(rig)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["scipy"] == []
    assert got["weights"] == [0.25, 0.75, 1.0]  # vertex 0: 1 and 3 normalised; vertex 1: 1
    import dnarig
    dna = dnarig.read(rig)
    assert got["joints"] == len(dna.definition.joint_names) - 1 and got["lods"] == 1
