"""Blend shape targets read in bulk and made into objects on first use (``Mesh.blend_shape_targets``)."""

from __future__ import annotations

import copy
import pickle
import struct
from pathlib import Path

import numpy as np

import dnarig
from dnarig.dna.model import BlendShapeTarget

SMALL = Path(__file__).resolve().parents[1] / "data" / "conformance" / "small.dna"


def test_targets_are_made_on_first_use_from_the_file_bytes() -> None:
    dna = dnarig.read(SMALL)
    mesh = dna.geometry.meshes[0]
    assert "blend_shape_targets" not in vars(mesh)  # still pending after the read
    targets = mesh.blend_shape_targets
    assert len(targets) == 24 and all(type(t) is BlendShapeTarget for t in targets)
    assert mesh.blend_shape_targets is targets  # made once, then an ordinary attribute
    # the file's own bytes: each target is u32 n, n xs, u32 n, n ys, u32 n, n zs, u32 m, m u32 vertices, u16 channel
    raw = SMALL.read_bytes()
    t0 = targets[0]
    n = len(t0.deltas)
    blob = struct.pack(f">I{n}f", n, *t0.deltas[:, 0]) + struct.pack(f">I{n}f", n, *t0.deltas[:, 1])
    assert n > 0 and raw.count(blob) >= 1
    assert t0.deltas.dtype == np.float32 and t0.vertex_indices.dtype == np.uint32
    assert all(isinstance(t.blend_shape_channel_index, int) for t in targets)


def test_copies_and_assignment() -> None:
    dna = dnarig.read(SMALL)
    deep, pickled = copy.deepcopy(dna), pickle.loads(pickle.dumps(dna))
    mesh = dna.geometry.meshes[1]
    for other in (deep, pickled):
        theirs = other.geometry.meshes[1].blend_shape_targets
        assert len(theirs) == len(mesh.blend_shape_targets) == 7
        assert all(np.array_equal(a.deltas, b.deltas) and np.array_equal(a.vertex_indices, b.vertex_indices)
                   and a.blend_shape_channel_index == b.blend_shape_channel_index
                   for a, b in zip(theirs, mesh.blend_shape_targets))
    theirs[0].deltas[:] = 1  # a copy's arrays are its own
    assert not np.array_equal(mesh.blend_shape_targets[0].deltas, theirs[0].deltas)
    fresh = dnarig.read(SMALL).geometry.meshes[2]
    fresh.blend_shape_targets = []  # replaces the pending targets before they were made
    assert fresh.blend_shape_targets == [] and "_pending_targets" not in vars(fresh)


def test_round_trip_without_touching_targets(tmp_path: Path) -> None:
    out = tmp_path / "small.dna"
    dnarig.write(dnarig.read(SMALL), out)
    assert out.read_bytes() == SMALL.read_bytes()
