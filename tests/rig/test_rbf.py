"""The RBF stage (``dnarig.rig.stages.rbf``, ``riglogic-eval.md`` 9) against the reference.

Stage-only checks: every frame's golden control vector ``[raw | psd | ml | rbf]`` (the values
the reference's ``calculate`` saw and produced) is fed to the RBF stage alone, and the RBF block
it writes is compared with the golden ``<mode>/lod<L>/rbf``. The outputs of the solvers that run
are first overwritten with NaN, so a solver that did not zero and recompute them would fail.

Tolerances, per case (rig, solver): 1e-5 where the problem is well conditioned; 1e-3, the
conformance README's allowance for RBF controls, for the interpolative solvers whose kernel
matrix is ill-conditioned (condition number > 100, listed in ``ILL_CONDITIONED`` with what a
less exact evaluation costs there; ``test_ill_conditioned_cases_are_the_listed_ones`` keeps the
list honest). The README's other ill-conditioned case, the quaternion distance
``acos(2 d^2 - 1)`` near ``d^2 = 1``, needs no allowance: the stage computes it op by op in
float32 as the reference does (a float64 distance is up to 2e-2 off on ``small``). In fact the
stage reproduces the golden values bit for bit everywhere (``test_stage_is_bit_exact``), since it
repeats the reference's float32 LU, its summation order and glibc's ``expf``/``acosf``.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import warnings
from functools import lru_cache

import numpy as np
import pytest

import dnarig
from dnarig.rig.rig import Rig
from dnarig.rig.stages.base import F32, Frame, Layout
from dnarig.dna.libm32 import expf
from dnarig.rig.stages.rbf import RBFConditioningWarning, RBFSolvers, distances, kernel, lu_inverse
from support.reference_view import corpus_dir

CORPUS = corpus_dir()
RIGS = ["tiny", "small", "medium", "ml_ext", "metahuman_scale_behavior"]
MODES = ["raw", "gui"]

TOLERANCE_WELL = 1e-5
TOLERANCE_ILL = 1e-3
#: interpolative solvers with an ill-conditioned kernel matrix, and why they get TOLERANCE_ILL
ILL_CONDITIONED = {
    ("medium", "RBF_shoulder_c"): "twist distance, quintic kernel, 4 targets, cond(K) ~ 860: a float64 solve "
                                  "on float32 distances is ~2e-5 off the golden values",
    ("metahuman_scale_behavior", "RBF_neck_l"): "quaternion distance, gaussian kernel, 37 targets, cond(K) ~ 270: "
                                                "a float64 solve is ~8e-6 off, and a correctly rounded exp instead "
                                                "of glibc's expf already ~1e-6",
}
COND_LIMIT = 100.0


@lru_cache(maxsize=None)
def golden(rig: str):
    return np.load(CORPUS / f"{rig}.eval.npz"), json.loads((CORPUS / f"{rig}.eval.json").read_text())


@lru_cache(maxsize=None)
def dna(rig: str):
    return dnarig.read(CORPUS / f"{rig}.dna")


@lru_cache(maxsize=None)
def stage(rig: str) -> RBFSolvers:
    return RBFSolvers(dna(rig), Layout.of(dna(rig), False))


def frame_of(controls: np.ndarray) -> Frame:
    n = len(controls)
    empty = np.zeros((n, 0), F32)
    return Frame(controls=np.array(controls, F32), joints=empty, blend_shapes=empty.copy(), animated_maps=empty.copy())


def golden_controls(z, mode: str, lod: int) -> np.ndarray:
    key = f"{mode}/lod{lod}"
    return np.concatenate([z[f"{key}/raw"], z[f"{key}/psd"], z[f"{key}/ml"], z[f"{key}/rbf"]], axis=1)


def run_stage(rig: str, mode: str, lod: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ours, golden, per-column tolerance) of the RBF block at ``lod``."""
    z, _ = golden(rig)
    st = stage(rig)
    lay = Layout.of(dna(rig), False)
    frame = frame_of(golden_controls(z, mode, lod))
    tol = np.full(lay.rbf, TOLERANCE_WELL)
    for s in st.solver_indices(lod):
        solver = st.solvers[s]
        frame.controls[:, solver.outputs] = np.nan  # must be zeroed and recomputed
        cols = solver.outputs - lay.rbf_offset
        tol[cols] = TOLERANCE_ILL if (rig, solver.name) in ILL_CONDITIONED else TOLERANCE_WELL  # last writer wins
    st.run(frame, lod)
    return frame.controls[:, lay.rbf_offset:], z[f"{mode}/lod{lod}/rbf"], tol


CASES = [(rig, mode) for rig in RIGS for mode in MODES]


@pytest.mark.parametrize("rig,mode", CASES, ids=[f"{r}-{m}" for r, m in CASES])
def test_stage_matches_golden(rig: str, mode: str) -> None:
    z, _ = golden(rig)
    failures = []
    for lod in z["eval_lods"]:
        ours, ref, tol = run_stage(rig, mode, int(lod))
        err = np.abs(ours - ref)
        bad = ~(err <= tol)  # NaN counts as bad
        if bad.any():
            failures.append(f"lod {lod}: {bad.sum()} values, max err {np.nanmax(err):.3g}, columns "
                            f"{sorted(set(np.nonzero(bad)[1].tolist()))}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("rig", RIGS)
def test_stage_is_bit_exact(rig: str) -> None:
    """Stronger than the tolerances: float32 bit patterns equal the reference's."""
    z, _ = golden(rig)
    for mode in MODES:
        for lod in z["eval_lods"]:
            ours, ref, _ = run_stage(rig, mode, int(lod))
            np.testing.assert_array_equal(ours.view(np.uint32), ref.view(np.uint32), err_msg=f"{mode} lod {lod}")


def test_ill_conditioned_cases_are_the_listed_ones() -> None:
    found = set()
    for rig in RIGS:
        for s in stage(rig).solvers:
            if s.interpolative:
                k = len(s.targets)
                pair = distances(s.targets, s.targets, s.distance)
                kmat = kernel(pair, s.radius, s.function).astype(np.float64)
                kmat = np.where(np.triu(np.ones((k, k), bool)), kmat, kmat.T)
                if np.linalg.cond(kmat) > COND_LIMIT:
                    found.add((rig, s.name))
    assert found == set(ILL_CONDITIONED)


@pytest.mark.parametrize("rig", RIGS)
def test_solver_indices_per_lod(rig: str) -> None:
    z, _ = golden(rig)
    r = Rig(dna(rig))
    for lod in z["eval_lods"]:
        np.testing.assert_array_equal(r.rbf_solver_indices(int(lod)), z[f"lod{lod}/rbf_solver_indices"])
    assert len(Rig(dna(rig), load_rbf=False).rbf_solver_indices(0)) == 0


@pytest.mark.parametrize("rig", RIGS)
def test_load_rbf_behavior_off(rig: str) -> None:
    """``flags/loadRBFBehavior_off``: RBF controls stay at their initial values (0), and what
    reads them (PSDs, joints, blend shapes) changes accordingly."""
    z, _ = golden(rig)
    r = Rig(dna(rig), load_rbf=False)
    assert r.rbf is None
    lod = int(z["eval_lods"][0])
    inst = r.instance()
    inst.set_lod(lod)
    rows = {k: [] for k in ("raw", "psd", "ml", "rbf", "joints_euler", "blend_shapes", "animated_maps",
                            "gui_from_raw")}
    for f in z["flags/raw_frame_indices"]:
        inst.set_raw(z["raw/inputs"][f])
        out = inst.calculate().copy()
        for k in ("raw", "psd", "ml", "rbf", "blend_shapes", "animated_maps"):
            rows[k].append(getattr(out, k))
        rows["joints_euler"].append(out.joints.reshape(-1))
        inst.map_raw_to_gui()
        rows["gui_from_raw"].append(inst.gui.copy())
    failures = []
    for k, v in rows.items():
        ours, ref = np.array(v), z[f"flags/loadRBFBehavior_off/{k}"]
        tol = 1e-4 + 1e-5 * np.abs(ref) if k == "joints_euler" else 1e-6
        if ours.shape != ref.shape or not (np.abs(ours - ref) <= tol).all():
            failures.append(f"{k}: {ours.shape} vs {ref.shape}, max err "
                            f"{np.abs(ours - ref).max() if ours.shape == ref.shape else '-'}")
    assert not failures, "\n".join(failures)
    assert (np.array(rows["rbf"]) == 0).all()


def test_batch_equals_frame_by_frame() -> None:
    """Vectorising over frames changes no bit: N frames at once == one at a time."""
    rng = np.random.default_rng(7)
    z, _ = golden("medium")
    st = stage("medium")
    v = golden_controls(z, "raw", 0)
    v = np.concatenate([v, v + rng.normal(0, 0.05, v.shape).astype(F32)]).astype(F32)
    batch = frame_of(v)
    st.run(batch, 0)
    for i in range(len(v)):
        one = frame_of(v[i:i + 1])
        st.run(one, 0)
        np.testing.assert_array_equal(one.controls.view(np.uint32), batch.controls[i:i + 1].view(np.uint32))


def test_rig_runs_rbf_before_psds() -> None:
    """The full ``Rig.evaluate`` computes the golden RBF controls of every raw frame."""
    z, _ = golden("metahuman_scale_behavior")
    out = Rig(dna("metahuman_scale_behavior")).evaluate(raw=z["raw/inputs"], lod=0)
    np.testing.assert_allclose(out.rbf, z["raw/lod0/rbf"], atol=TOLERANCE_WELL, rtol=0)
    np.testing.assert_allclose(out.psd, z["raw/lod0/psd"], atol=1e-6)


# ------------------------------------------------------------------------------ synthetic solvers

def variant(rig: str = "tiny", pose_controls=None, **changes) -> dnarig.DNA:
    """A copy of ``rig`` whose first solver has ``changes`` applied (and pose controls replaced)."""
    d = copy.deepcopy(dna(rig))
    d.rbf.solvers[0] = dataclasses.replace(d.rbf.solvers[0], **changes)
    if pose_controls is not None:
        d.rbf.pose_controls = pose_controls
    return d


def evaluate(d, controls: np.ndarray, st: RBFSolvers | None = None) -> np.ndarray:
    """The control vectors after the RBF stage of ``d`` (built unless ``st`` is given) at LOD 0."""
    st = st if st is not None else RBFSolvers(d, Layout.of(d, False))
    frame = frame_of(controls)
    st.run(frame, 0)
    return frame.controls


def base_controls(d, n: int = 1) -> np.ndarray:
    v = np.zeros((n, Layout.of(d, False).controls), F32)
    s = d.rbf.solvers[0]
    if s.distance_method != 0:
        v[:, np.asarray(s.raw_control_indices)[3::4]] = 1  # identity quaternions
    return v


def test_a_pose_reading_an_output_sees_the_live_value() -> None:
    """A pose whose input is another pose's output sees the value written just before it
    (9.2, ``iw`` reads the live vector), pose by pose."""
    d0 = dna("tiny")
    rbf = d0.rbf
    out0 = int(rbf.pose_controls[0].output_control_indices[0])
    pcs = copy.deepcopy(rbf.pose_controls)
    pcs[1] = dataclasses.replace(pcs[1], input_control_indices=np.array([out0], np.uint16))
    d = variant(pose_controls=pcs)
    st = RBFSolvers(d, Layout.of(d, False))
    solver = st.solvers[0]
    rng = np.random.default_rng(3)
    v = base_controls(d, 6)
    q = rng.normal(size=(6, 4)).astype(F32)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v[:, np.asarray(d.rbf.solvers[0].raw_control_indices)] = np.concatenate([solver.targets[:2], q[:4]])
    v[:, 0] = 0.5
    ours = evaluate(d, v)
    # the same, written out as the spec's loop
    expected = v.copy()
    expected[:, solver.outputs] = 0
    w = solver.weights(expected[:, solver.inputs])
    for t, (ins, outs, oms) in enumerate(solver.pose_lists):
        iw = np.ones(len(v), F32)
        for c in ins:
            iw = iw * expected[:, c]
        for c, om in zip(outs, oms):
            expected[:, c] = expected[:, c] + (om * w[:, t]) * iw
    np.testing.assert_array_equal(ours, expected)
    assert (ours[:, out0] != 0).any()


def test_zero_radius_gives_zero_weights() -> None:
    d = variant(radius=0.0, automatic_radius=1)
    with pytest.warns(RBFConditioningWarning):
        out = evaluate(d, base_controls(d, 2))
    lay = Layout.of(d, False)
    assert np.isfinite(out).all()
    assert (out[:, lay.rbf_offset:] == 0).all()


def test_automatic_radius_with_one_target() -> None:
    s = dna("tiny").rbf.solvers[0]
    d = variant(pose_indices=s.pose_indices[:1], raw_control_values=s.raw_control_values[:4], automatic_radius=0)
    with pytest.warns(RBFConditioningWarning):
        st = RBFSolvers(d, Layout.of(d, False))
    assert np.isnan(st.solvers[0].radius)  # the reference's NaN: 0 / (1 * 0 / 2)
    out = evaluate(d, base_controls(d), st)
    assert np.isfinite(out).all() and (out == base_controls(d)).all()


def test_coincident_targets_are_flagged_and_stay_finite() -> None:
    s = dna("tiny").rbf.solvers[0]
    values = np.array(s.raw_control_values, F32).reshape(3, 4)
    values[2] = values[1]
    d = variant(raw_control_values=values.reshape(-1))
    with pytest.warns(RBFConditioningWarning, match="singular"):
        st = RBFSolvers(d, Layout.of(d, False))
    assert st.solvers[0].singular
    rng = np.random.default_rng(1)
    v = base_controls(d, 8)
    q = rng.normal(size=(8, 4)).astype(F32)
    v[:, np.asarray(s.raw_control_indices)] = q / np.linalg.norm(q, axis=1, keepdims=True)
    out = evaluate(d, v, st)
    assert np.isfinite(out).all()


@pytest.mark.parametrize("method", [1, 2, 3])
def test_zero_and_nan_quaternion_inputs(method: int) -> None:
    """Zero quaternions (swing/twist: 0/0) and NaN inputs give zero weights, not NaN."""
    d = variant(distance_method=method)
    s = d.rbf.solvers[0]
    v = base_controls(d, 2)
    v[0, np.asarray(s.raw_control_indices)] = 0
    v[1, np.asarray(s.raw_control_indices)] = np.nan
    out = evaluate(d, v)
    lay = Layout.of(d, False)
    rbf = out[:, lay.rbf_offset:]
    assert np.isfinite(rbf).all()
    assert (rbf[1] == 0).all()
    if method != 1:
        assert (rbf[0] == 0).all()


def test_nan_pose_input_control_reaches_its_outputs() -> None:
    """Documented reference behaviour: ``omega * w * iw`` with a NaN ``iw`` is NaN even when w = 0."""
    d = dna("tiny")
    v = base_controls(d)
    v[0, 0] = np.nan  # pose 2's input control
    out = evaluate(d, v)
    outs = np.asarray(d.rbf.pose_controls[2].output_control_indices, np.intp)
    assert np.isnan(out[0, outs]).all()


@pytest.mark.parametrize("changes,match", [
    ({"raw_control_values": np.zeros(5, F32)}, "target values"),
    ({"function_type": 9}, "function type"),
    ({"distance_method": 7}, "distance method"),
    ({"raw_control_indices": np.array([0, 1, 2], np.uint16), "distance_method": 2,
      "raw_control_values": np.zeros(9, F32)}, "whole quaternions"),
    ({"raw_control_indices": np.array([0, 1, 2, 999], np.uint16)}, "beyond"),
])
def test_malformed_solvers_raise(changes, match) -> None:
    d = variant(**changes)
    with pytest.raises(ValueError, match=match):
        RBFSolvers(d, Layout.of(d, False))


def test_bad_lod_solver_index_raises() -> None:
    d = copy.deepcopy(dna("tiny"))
    d.rbf.lod_solver_mapping = dataclasses.replace(d.rbf.lod_solver_mapping,
                                                   indices=[np.array([0, 5], np.uint16)])
    with pytest.raises(ValueError, match="solver 5"):
        RBFSolvers(d, Layout.of(d, False))


# ------------------------------------------------------------------------------ maths

def test_lu_inverse_matches_numpy_when_well_conditioned() -> None:
    rng = np.random.default_rng(0)
    for k in (1, 2, 5, 12, 37):
        m = rng.normal(size=(k, k))
        m = (m @ m.T / k + np.eye(k)).astype(F32)
        inv, singular = lu_inverse(m)
        assert not singular and inv.dtype == F32
        np.testing.assert_allclose(inv, np.linalg.inv(m.astype(np.float64)), rtol=1e-4, atol=1e-5)


def test_lu_inverse_degenerate() -> None:
    m = np.array([[1, 2], [0, 0]], F32)  # a zero row: the reference keeps the matrix
    inv, singular = lu_inverse(m)
    assert singular and (inv == m).all()
    m = np.ones((3, 3), F32)  # rank 1: zero pivots become 1e-20
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inv, singular = lu_inverse(m)
    assert singular
    assert lu_inverse(np.zeros((0, 0), F32))[0].shape == (0, 0)


def test_expf() -> None:
    x = np.concatenate([np.linspace(-110, 90, 20001), [0, -0.0, np.inf, -np.inf, np.nan]]).astype(F32)
    ours = expf(x)
    ref = np.exp(x.astype(np.float64))
    finite = np.isfinite(ref) & (ref > 1e-37) & (ref < 3e38)
    # within one ulp of the exact value (glibc's expf is not always correctly rounded)
    assert (np.abs(ours[finite] - ref[finite]) <= np.spacing(np.abs(ours[finite]))).all()
    assert ours[-5] == 1 and ours[-4] == 1 and ours[-3] == np.inf and ours[-2] == 0 and np.isnan(ours[-1])
    assert expf(np.array([-104], F32))[0] == 0 and expf(np.array([89], F32))[0] == np.inf
