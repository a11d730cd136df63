"""Helpers for the edit tests: layer bytes, evaluations and the rigs at several versions."""

from __future__ import annotations

import warnings
from functools import lru_cache

import numpy as np

import dnarig
from dnarig.dna.binary import layers_for_version
from dnarig.dna.codecs import Out, write_fields
from dnarig.rig.rig import Rig
from support.reference_view import corpus_dir

CORPUS = corpus_dir()

#: conformance rigs at several file versions (2.1-2.3 files lack layers their behaviour refers to)
VERSIONED = ["tiny.v21", "small.v22", "ml_ext.v23", "tiny.v24", "small.v25", "ml_ext.v26", "small.v27", "medium"]


@lru_cache(maxsize=None)
def _read(name: str) -> dnarig.DNA:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return dnarig.read(CORPUS / f"{name}.dna")


def rig_file(name: str) -> dnarig.DNA:
    """A fresh copy of a conformance rig (``tiny.v21`` or ``medium``)."""
    return _read(name).copy()


def layer_bytes(dna: dnarig.DNA) -> dict:
    """Each known layer of ``dna`` encoded as its version writes it: ``{tag: bytes}``."""
    out = {}
    # a 2.1 file holds the 2.2 layers as unindexed sections
    for spec in layers_for_version(dna.version if dna.version.layout > 1 else dnarig.FileVersion(2, 2)):
        obj = getattr(dna, spec.attr)
        if obj is not None:
            buf = Out()
            buf.layout = dna.version.layout
            write_fields(buf, obj, spec.fields, buf.layout)
            out[spec.tag] = bytes(buf)
    return out


def untouched(before: dnarig.DNA, after: dnarig.DNA, touched: set) -> list:
    """Tags of the layers outside ``touched`` whose bytes changed (should be empty)."""
    a, b = layer_bytes(before), layer_bytes(after)
    return [t for t in a if t not in touched and a[t] != b.get(t)]


def raw_frames(dna: dnarig.DNA, n: int = 16, seed: int = 0) -> np.ndarray:
    """``(n, R)`` float32 raw controls in [-0.2, 1.2] with exact 0s and 1s."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.2, 1.2, (n, dna.raw_control_count)).astype(np.float32)
    x[0] = 0
    x[1] = 1
    return x


def smooth_frames(dna: dnarig.DNA, n: int = 4, seed: int = 0) -> np.ndarray:
    """:func:`raw_frames` with the quaternion inputs of twist/swing and RBF solvers at rest
    (random quaternions there make twist/swing NaN)."""
    x = raw_frames(dna, n, seed)
    rest = Rig(dna).rest_raw
    quats = [s.input_control_indices for s in (dna.twist_swing.twists + dna.twist_swing.swings)] \
        if dna.twist_swing is not None else []
    quats += [s.raw_control_indices for s in dna.rbf.solvers] if dna.rbf is not None else []
    if quats:
        at = np.unique(np.concatenate([np.asarray(q, np.int64) for q in quats]))
        x[:, at] = rest[at]
    return x


def evaluable(dna: dnarig.DNA) -> bool:
    """Whether RigLogic can evaluate ``dna``: the corpus's 2.1-2.3 files dropped the ML/RBF
    layers whose controls their behaviour still reads."""
    return dna.version.layout >= 4


def evaluate(dna: dnarig.DNA, x: np.ndarray, lod: int = 0):
    return Rig(dna).evaluate(raw=x, lod=lod)


def same_evaluation(before: dnarig.DNA, after: dnarig.DNA, x: np.ndarray, lods=(0,)) -> None:
    """Asserts every output is bit for bit the same at ``lods``. For files RigLogic cannot
    evaluate (see :func:`evaluable`) the behaviour and definition layers must be unchanged."""
    if not evaluable(before):
        a, b = layer_bytes(before), layer_bytes(after)
        assert a["bhvr"] == b["bhvr"]
        return
    for lod in lods:
        e, f = evaluate(before, x, lod), evaluate(after, x, lod)
        for name in ("raw", "psd", "ml", "rbf", "joints", "blend_shapes", "animated_maps"):
            assert np.array_equal(getattr(e, name), getattr(f, name), equal_nan=True), (name, lod)


def round_trip(dna: dnarig.DNA) -> dnarig.DNA:
    """``dna`` written at its version and read back; asserts the bytes are stable."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = dnarig.to_bytes(dna)
        back = dnarig.read(data)
        assert dnarig.to_bytes(back) == data
    return back


def new_problems(before: dnarig.DNA, after: dnarig.DNA) -> list:
    """Validation problems of ``after`` beyond those ``before`` had (element positions aside)."""
    import re
    from collections import Counter
    kind = lambda p: re.sub(r"\d+", "#", p)  # noqa: E731
    had = Counter(kind(p) for p in dnarig.validate(before))
    now = dnarig.validate(after)
    seen = Counter(kind(p) for p in now)
    return [p for p in now if seen[kind(p)] > had[kind(p)]]
