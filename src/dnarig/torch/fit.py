"""The inverse rig: the controls that reproduce targets, fitted through :class:`TorchRig`.

Targets (any mix, ``F`` frames each; :class:`Targets`, or :meth:`Targets.from_npz` for the
file layout ``dnarig eval -o X.npz`` writes): ``joints (F, J*A)``, ``blend_shapes (F, C)``,
``animated_maps (F, M)`` with their ``<section>_names`` (only the named columns count);
``vertices/<mesh name> (F, V, 3)`` posed vertex positions; ``landmarks (F, K, 3)`` with
``landmark_vertices (K,)`` and ``landmark_mesh``. ARKit blend-shape meshes are vertex targets:
one sculpted mesh per frame gives one fitted pose per shape.

The unknowns are GUI controls (bounded by their GUI -> raw ranges) or raw controls (``[0, 1]``
for those the GUI drives, ``[-1, 1]`` for quaternion inputs), per frame; all frames are fitted
in one batch. The objective is the mean squared error of each target section, plus
``smooth`` times the mean squared frame-to-frame change of the controls (temporal smoothness)
and ``sparsity`` times their mean absolute value (a prior towards few active controls).
``method="lbfgs"`` uses SciPy's L-BFGS-B (bounds enforced exactly, projected gradients: no
clamp in the graph), ``"adam"`` torch's Adam with the controls projected onto their bounds
after every step. ``init`` warm-starts from given controls (a previous fit, the previous
frames), else the rest pose.

A GUI fit by L-BFGS without ``init`` starts where a raw fit points: GUI -> raw is piecewise
linear with flat, saturated segments (a slider's far end often holds its raw control at 1),
where the GUI-space gradient is 0 and a descent from rest stalls on a plateau. So the raw
controls the GUI drives are fitted first (bounded by ``[0, 1]``, the others at rest: smooth
and well conditioned), each GUI control is set to the value on a grid over its range whose
mapped raw controls come closest to that fit, and the GUI fit starts from there. Controls on
a flat segment at the truth cannot be recovered (every value of the segment fits).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Union

import numpy as np
import torch

from dnarig.errors import DNAError
from dnarig.rig.results import result_table

from .base import to_numpy
from .deform import TorchMesh
from .rig import TorchRig

__all__ = ["Targets", "FitResult", "FitError", "fit", "control_bounds"]

SECTIONS = ("joints", "blend_shapes", "animated_maps")


class FitError(DNAError):
    """Targets that cannot be fitted: missing or mismatched arrays, unknown names or meshes."""


@dataclass
class Targets:
    """What to fit, ``F`` frames of any of: rig output sections with their column names,
    mesh vertex positions by mesh name, and landmarks on one mesh."""

    sections: dict = field(default_factory=dict)  # section -> (names, values (F, K))
    vertices: dict = field(default_factory=dict)  # mesh name -> (F, V, 3)
    landmarks: Optional[np.ndarray] = None  # (F, K, 3)
    landmark_vertices: Optional[np.ndarray] = None  # (K,)
    landmark_mesh: Optional[str] = None

    @classmethod
    def from_npz(cls, path: Union[str, Path]) -> "Targets":
        """Read ``T.npz`` (module doc for its keys)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError) as e:
            raise FitError(f"{path}: not a readable .npz file ({e})") from e
        t = cls()
        for s in SECTIONS:
            if s in data:
                if f"{s}_names" not in data:
                    raise FitError(f"{path}: {s!r} needs {s}_names beside it")
                values = np.asarray(data[s], np.float32)
                names = [str(n) for n in data[f"{s}_names"]]
                if values.ndim != 2 or values.shape[1] != len(names):
                    raise FitError(f"{path}: {s!r} has shape {values.shape}, expected (frames, {len(names)})")
                t.sections[s] = (names, values)
        for key, value in data.items():
            if key.startswith("vertices/"):
                t.vertices[key[len("vertices/"):]] = np.asarray(value, np.float32)
        if "landmarks" in data:
            if "landmark_vertices" not in data or "landmark_mesh" not in data:
                raise FitError(f"{path}: 'landmarks' needs 'landmark_vertices' and 'landmark_mesh'")
            t.landmarks = np.asarray(data["landmarks"], np.float32)
            t.landmark_vertices = np.asarray(data["landmark_vertices"], np.int64)
            t.landmark_mesh = str(data["landmark_mesh"])
        t.frames(path)
        return t

    def frames(self, where: object = "targets") -> int:
        """The common frame count ``F`` (raises :class:`FitError` when there is none or they differ)."""
        counts = {f"{s}": v.shape[0] for s, (_, v) in self.sections.items()}
        counts.update({f"vertices/{m}": v.shape[0] for m, v in self.vertices.items()})
        if self.landmarks is not None:
            counts["landmarks"] = self.landmarks.shape[0]
        if not counts:
            raise FitError(f"{where}: no targets (expected joints, blend_shapes, animated_maps, vertices/<mesh> "
                           "or landmarks)")
        if len(set(counts.values())) != 1:
            raise FitError(f"{where}: targets disagree on the frame count: {counts}")
        return next(iter(counts.values()))


@dataclass(frozen=True)
class FitResult:
    """Fitted controls ``(F, n)`` float32 named ``names`` (the rig's GUI or raw controls)."""

    controls: np.ndarray
    names: list
    space: str
    loss: float
    iterations: int


def control_bounds(rig, space: str) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds ``(n,)`` of the rig's GUI controls (the span of their GUI -> raw
    rows; 0 for a control without rows) or raw controls (``[0, 1]`` where the GUI drives them,
    ``[-1, 1]`` for the others, quaternion inputs)."""
    if space == "gui":
        table = rig.gui_to_raw_table
        n = len(rig.gui_names)
        lo, hi = np.zeros(n), np.zeros(n)
        np.minimum.at(lo, table.inputs, table.lo)
        np.maximum.at(hi, table.inputs, table.hi)
        return lo, hi
    if space != "raw":
        raise ValueError(f"space must be 'gui' or 'raw', got {space!r}")
    lo, hi = np.zeros(rig.layout.raw), np.ones(rig.layout.raw)
    lo[rig.undriven_raw] = -1
    return lo, hi


class _Objective:
    """The loss of a batch of control vectors, built once per fit."""

    def __init__(self, rig, model: TorchRig, targets: Targets, space: str, dna, smooth: float, sparsity: float,
                 weights: Optional[dict]) -> None:
        self.model, self.space, self.smooth, self.sparsity = model, space, smooth, sparsity
        self.weights = weights or {}
        self.frames = targets.frames()
        tensor = model.tensor
        rest = rig.evaluate(raw=rig.rest_raw, lod=model.lod)
        table = result_table(rig, rest, [s for s in SECTIONS if s in targets.sections])
        self.sections = []
        for s, (names, values) in targets.sections.items():
            ours = {n: i for i, n in enumerate(table[s][0])}
            cols = [(i, ours[n]) for i, n in enumerate(names) if n in ours]
            if not cols:
                raise FitError(f"targets: none of the {len(names)} {s} names belong to this rig")
            given, mine = (np.array(c, np.int64) for c in zip(*cols))
            self.sections.append((s, torch.from_numpy(mine), tensor(values[:, given])))
        self.meshes = {}
        wanted = list(targets.vertices) + ([targets.landmark_mesh] if targets.landmarks is not None else [])
        if wanted:
            if dna is None or dna.geometry is None:
                raise FitError("vertex and landmark targets need the DNA's geometry (dna=)")
            from dnarig.mesh.deform import DeformableMesh  # a numpy data class only
            names = list(dna.definition.mesh_names)
            for m in dict.fromkeys(wanted):
                if m not in names:
                    raise FitError(f"targets: no mesh named {m!r} (the rig has {', '.join(names)})")
                self.meshes[m] = model.mesh(DeformableMesh.from_dna(dna, names.index(m)))
        self.vertices = [(m, tensor(v)) for m, v in targets.vertices.items()]
        for m, v in self.vertices:
            if v.shape[1:] != (self.meshes[m].vertex_count, 3):
                raise FitError(f"targets: vertices/{m} has shape {tuple(v.shape)}, expected "
                               f"(frames, {self.meshes[m].vertex_count}, 3)")
        self.landmarks = None
        if targets.landmarks is not None:
            idx = torch.from_numpy(targets.landmark_vertices)
            if idx.numel() and (int(idx.max()) >= self.meshes[targets.landmark_mesh].vertex_count or int(idx.min()) < 0):
                raise FitError(f"targets: a landmark vertex is outside mesh {targets.landmark_mesh!r}")
            self.landmarks = (targets.landmark_mesh, idx, tensor(targets.landmarks))
        self.rest_raw = model.rest_raw

    def __call__(self, controls: torch.Tensor) -> torch.Tensor:
        model = self.model
        out = model(gui=controls, raw=self.rest_raw) if self.space == "gui" else model(raw=controls)
        loss = controls.new_zeros(())
        for s, cols, target in self.sections:
            pred = getattr(out, s).reshape(controls.shape[0], -1)[:, cols]
            loss = loss + self.weights.get(s, 1.0) * torch.mean((pred - target) ** 2)
        if self.meshes:
            posed = {m: model.deform(out, mesh, normals=False)[0] for m, mesh in self.meshes.items()}
            for m, target in self.vertices:
                loss = loss + self.weights.get("vertices", 1.0) * torch.mean((posed[m] - target) ** 2)
            if self.landmarks is not None:
                m, idx, target = self.landmarks
                loss = loss + self.weights.get("landmarks", 1.0) * torch.mean((posed[m][:, idx] - target) ** 2)
        if self.smooth and controls.shape[0] > 1:
            loss = loss + self.smooth * torch.mean((controls[1:] - controls[:-1]) ** 2)
        if self.sparsity:
            loss = loss + self.sparsity * torch.mean(torch.sqrt(controls * controls + 1e-12))
        return loss


def fit(rig, targets: Targets, *, lod: int = 0, space: str = "gui", smooth: float = 0.0, sparsity: float = 0.0,
        method: str = "lbfgs", init: Optional[np.ndarray] = None, dna=None, iterations: int = 500,
        learning_rate: float = 0.02, weights: Optional[dict] = None, dtype: torch.dtype = torch.float64,
        device: Optional[torch.device] = None) -> FitResult:
    """Fit the controls of ``rig`` (a :class:`dnarig.Rig`) at ``lod`` to ``targets`` (module
    doc). ``dna`` (the rig's DNA) is needed for vertex and landmark targets; ``weights`` scales
    the terms by name (``joints``, ``blend_shapes``, ``animated_maps``, ``vertices``, ``landmarks``)."""
    lo, hi = control_bounds(rig, space)
    model = TorchRig(rig, lod, dtype=dtype, device=device)
    objective = _Objective(rig, model, targets, space, dna, smooth, sparsity, weights)
    frames, n = objective.frames, len(lo)
    start = np.zeros((frames, n)) if space == "gui" else np.broadcast_to(rig.rest_raw, (frames, n)).copy()
    if init is not None:
        start = np.broadcast_to(np.asarray(init, np.float64), (frames, n)).copy()
    elif space == "gui" and method == "lbfgs":
        start = _gui_start(rig, model, targets, dna, weights, iterations)
    start = np.clip(start, lo, hi)
    if method == "lbfgs":
        controls, loss, steps = _lbfgs(objective, model, start, lo, hi, iterations)
    elif method == "adam":
        controls, loss, steps = _adam(objective, model, start, lo, hi, iterations, learning_rate)
    else:
        raise ValueError(f"method must be 'lbfgs' or 'adam', got {method!r}")
    names = list(rig.gui_names if space == "gui" else rig.raw_names)
    return FitResult(np.asarray(controls, np.float32), names, space, float(loss), steps)


def _gui_start(rig, model: TorchRig, targets: Targets, dna, weights: Optional[dict], iterations: int,
               grid: int = 2001) -> np.ndarray:
    """GUI controls ``(F, G)`` float64 whose mapped raw controls best match a raw-space fit of
    ``targets`` (the module doc): per control the closest of ``grid`` values over its range."""
    objective = _Objective(rig, model, targets, "raw", dna, 0.0, 0.0, weights)
    lo, hi = control_bounds(rig, "raw")
    rest = np.asarray(rig.rest_raw, np.float64)
    lo[rig.undriven_raw] = hi[rig.undriven_raw] = rest[rig.undriven_raw]  # as a GUI evaluation holds them
    start = np.broadcast_to(rest, (objective.frames, len(rest))).copy()
    raw, _, _ = _lbfgs(objective, model, start, lo, hi, iterations)
    table = rig.gui_to_raw_table
    g_lo, g_hi = control_bounds(rig, "gui")
    values = g_lo + (g_hi - g_lo) * np.linspace(0.0, 1.0, grid)[:, None]  # (grid, G)
    mapped = rig.gui_to_raw(values.astype(np.float32)).astype(np.float64)  # (grid, R)
    gui = np.zeros((len(raw), len(g_lo)))
    for g in range(len(g_lo)):
        outputs = np.unique(table.outputs[table.inputs == g])
        if len(outputs):  # mapped[:, outputs] depends on control g alone unless outputs are shared
            cost = ((mapped[None, :, outputs] - raw[:, None, outputs]) ** 2).sum(-1)  # (F, grid)
            gui[:, g] = values[np.argmin(cost, axis=1), g]
    return gui


def _lbfgs(objective, model, start, lo, hi, iterations):
    from scipy.optimize import minimize

    shape = start.shape

    def value_and_grad(x):
        c = torch.tensor(x.reshape(shape), dtype=model.dtype, device=model.device, requires_grad=True)
        loss = objective(c)
        loss.backward()
        return float(loss.detach()), to_numpy(c.grad).astype(np.float64).reshape(-1)

    bounds = list(zip(np.tile(lo, shape[0]), np.tile(hi, shape[0])))
    res = minimize(value_and_grad, start.reshape(-1), jac=True, method="L-BFGS-B", bounds=bounds,
                   options={"maxiter": iterations, "maxfun": 4 * iterations, "ftol": 1e-16, "gtol": 1e-12,
                            "maxcor": 20})
    return res.x.reshape(shape), res.fun, int(res.nit)


def _adam(objective, model, start, lo, hi, iterations, learning_rate):
    c = torch.tensor(start, dtype=model.dtype, device=model.device, requires_grad=True)
    low, high = model.tensor(lo), model.tensor(hi)
    optimizer = torch.optim.Adam([c], lr=learning_rate)
    loss = None
    for _ in range(iterations):
        optimizer.zero_grad()
        loss = objective(c)
        loss.backward()
        optimizer.step()
        with torch.no_grad():
            c.copy_(torch.maximum(torch.minimum(c, high), low))
    with torch.no_grad():
        loss = objective(c)
    return to_numpy(c), float(loss), iterations
