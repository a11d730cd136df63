"""The inverse rig recovers known controls from synthetic targets (numpy's outputs for random
controls inside their ranges): max control error <= 1e-3 on the demo head and the synthetic
MetaHuman head, from rig outputs, vertices and landmarks; Adam, smoothness and warm starts."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from dnarig.mesh.deform import DeformableMesh
from dnarig.rig.results import result_table
from dnarig.rig.rig import Rig
from dnarig.rigs.demo_head import demo_head
from dnarig.rigs.synth import synthesize
from dnarig.torch.fit import FitError, Targets, control_bounds, fit


@lru_cache(maxsize=None)
def _rig(name: str):
    dna = demo_head() if name == "demo" else synthesize("metahuman-head", seed=0, geometry=True)
    return dna, Rig(dna)


def _truth(rig, frames: int, seed: int = 0) -> np.ndarray:
    lo, hi = control_bounds(rig, "gui")
    rng = np.random.default_rng(seed)
    return (lo + (hi - lo) * rng.uniform(0.15, 0.85, (frames, len(lo)))).astype(np.float32)


def _identifiable(controls: np.ndarray, outputs, step: float = 1e-3) -> np.ndarray:
    """Controls ``(F, n)`` the targets depend on at the true values, by central differences of
    ``outputs(controls) -> (F, ...)`` (numpy backend); the others cannot be recovered."""
    known = np.zeros(controls.shape, bool)
    for j in range(controls.shape[1]):
        up, down = controls.copy(), controls.copy()
        up[:, j] += step
        down[:, j] -= step
        change = np.abs(outputs(up) - outputs(down)).reshape(len(controls), -1).max(axis=1)
        known[:, j] = change > 1e-6
    return known


def _output_targets(rig, gui: np.ndarray, sections=("joints", "blend_shapes", "animated_maps")) -> Targets:
    out = rig.evaluate(gui=gui, raw=rig.rest_raw)
    return Targets(sections=dict(result_table(rig, out, sections)))


@pytest.mark.parametrize("name", ["demo", "metahuman"])
def test_recovers_gui_controls_from_outputs(name: str) -> None:
    """GUI controls from joints, blend shapes and animated maps. On the MetaHuman-scale head
    (174 GUI controls, 444 GUI -> raw rows with flat, saturated segments) a GUI descent from
    rest stalls; the fit starts from a raw fit mapped back (7.5e-7 measured)."""
    _, rig = _rig(name)
    truth = _truth(rig, 1 if name == "metahuman" else 2)
    sections = ("joints", "blend_shapes", "animated_maps")
    result = fit(rig, _output_targets(rig, truth, sections))
    assert result.names == rig.gui_names and result.controls.shape == truth.shape
    known = _identifiable(truth, lambda c: np.concatenate(
        [getattr(rig.evaluate(gui=c, raw=rig.rest_raw), s).reshape(len(c), -1) for s in sections], 1))
    assert known.sum() >= 0.9 * truth.size  # a control on a flat segment at its truth fits anywhere there
    assert np.abs(result.controls - truth)[known].max() <= 1e-3


@pytest.mark.parametrize("name", ["demo", "metahuman"])
def test_recovers_raw_controls_from_blend_shapes(name: str) -> None:
    """Raw controls of a GUI pose (on the MetaHuman-scale head: 263 raw controls, 545 PSDs,
    782 channels) from the blend-shape channel weights; the quaternion inputs the GUI does not
    drive are at rest, a unit quaternion (6e-8 measured on the MetaHuman-scale head)."""
    _, rig = _rig(name)
    raw = rig.evaluate(gui=_truth(rig, 2 if name == "demo" else 1, seed=1), raw=rig.rest_raw).raw
    targets = Targets(sections=dict(result_table(rig, rig.evaluate(raw=raw), ["blend_shapes"])))
    result = fit(rig, targets, space="raw")
    known = _identifiable(raw, lambda c: rig.evaluate(raw=c).blend_shapes)
    assert known.sum() >= raw.size // 2
    assert np.abs(result.controls - raw)[known].max() <= 1e-3


def test_recovers_controls_from_vertices_and_landmarks() -> None:
    dna, rig = _rig("demo")
    truth = _truth(rig, 1, seed=2)
    mesh_name = dna.definition.mesh_names[0]
    positions, _ = rig.deform(rig.evaluate(gui=truth, raw=rig.rest_raw), DeformableMesh.from_dna(dna, 0))
    from_vertices = fit(rig, Targets(vertices={mesh_name: positions}), dna=dna)
    mesh = DeformableMesh.from_dna(dna, 0)
    picks = np.arange(0, positions.shape[1], 7)

    def moved(c, where=slice(None)):
        return rig.deform(rig.evaluate(gui=c, raw=rig.rest_raw), mesh, normals=False)[0][:, where]

    known = _identifiable(truth, moved)
    assert known.sum() >= truth.size // 2  # the eyes and the like do not move this mesh
    assert np.abs(from_vertices.controls - truth)[known].max() <= 1e-3
    landmarks = Targets(landmarks=positions[:, picks], landmark_vertices=picks, landmark_mesh=mesh_name)
    known = _identifiable(truth, lambda c: moved(c, picks))
    assert np.abs(fit(rig, landmarks, dna=dna).controls - truth)[known].max() <= 1e-3


def test_adam_smoothness_and_warm_start() -> None:
    _, rig = _rig("demo")
    t = np.linspace(0, 1, 6, dtype=np.float32)[:, None]
    truth = _truth(rig, 1, seed=3) * (0.5 + 0.5 * t)  # a smooth clip of 6 frames
    targets = _output_targets(rig, truth)
    lbfgs = fit(rig, targets, smooth=1e-3)
    assert np.abs(lbfgs.controls - truth).max() <= 1e-2  # the smoothness term biases a little
    rough = fit(rig, targets, method="adam", iterations=60)
    warm = fit(rig, targets, method="adam", iterations=60, init=lbfgs.controls)
    assert warm.loss < rough.loss
    lo, hi = control_bounds(rig, "gui")
    assert (rough.controls >= lo - 1e-6).all() and (rough.controls <= hi + 1e-6).all()


def test_bad_targets() -> None:
    dna, rig = _rig("demo")
    with pytest.raises(FitError, match="no targets"):
        fit(rig, Targets())
    with pytest.raises(FitError, match="no mesh named"):
        fit(rig, Targets(vertices={"nope": np.zeros((1, 3, 3), np.float32)}), dna=dna)
    with pytest.raises(FitError, match="none of the 1 joints names"):
        fit(rig, Targets(sections={"joints": (["x.tx"], np.zeros((1, 1), np.float32))}))
