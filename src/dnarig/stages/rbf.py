"""RBF pose controls (``riglogic-eval.md`` 9): radial-basis solvers over raw controls.

Each solver compares its (converted) raw inputs with its targets (one per pose), turns the
distances into kernel weights, for interpolative solvers multiplies them by the inverse of
the targets' kernel matrix and clamps them to [0, 1], normalises, scales by the pose scales,
cuts weights at the threshold, and finally adds ``outputWeight * weight * product(inputs)``
to every control its poses write (having zeroed that output set first).

Everything is float32 and follows the reference's operation order, because some of it is
ill-conditioned: the quaternion distance ``acos(2 d^2 - 1)`` near ``d^2 = 1`` and the kernel
matrix inverse when targets lie close together. Sums run in the reference's order (never
numpy's pairwise or BLAS summation), ``acos`` is glibc's (:func:`dnarig.libm32.acosf`), ``exp``
is glibc's (:func:`expf`, which is not correctly rounded) and the inverse is the reference's
float32 Crout LU (9.6), not ``numpy.linalg.inv``. With all of that the stage reproduces the
golden corpus bit for bit. Frames are evaluated together, pose-major (``(K, N)`` arrays), with
one Python-level loop over solvers, input components and targets.

Degenerate data, and what happens (the reference's behaviour, reproduced):

* ``weight > threshold`` is the last test every weight passes, and NaN fails it, so NaN
  weights become 0: NaN raw inputs, zero quaternions fed to swing/twist solvers (0/0), a zero
  radius (``0/0`` at distance 0), an automatic radius with fewer than two targets (NaN) and
  a singular kernel matrix all end up as zero weights, never as NaN outputs. (A NaN or zero
  radius zeroes every weight of its solver; it is reported with a
  :class:`RBFConditioningWarning` at build time.)
* A NaN or infinite *pose input control* (the product ``iw``) or output weight still reaches
  the outputs (``omega * w * iw``, with ``0 * inf = NaN``), exactly as in the reference.
* Always-normalising solvers whose weights sum to a subnormal number get ``1/sum = inf``
  and hence infinite outputs, as in the reference.
* Coincident targets make the kernel matrix singular; the LU then uses a ``1e-20`` pivot
  (or, if a row is all zero, keeps the matrix un-inverted), which the reference does too.
  Such solvers are flagged (:attr:`CompiledSolver.singular`) and a
  :class:`RBFConditioningWarning` is issued when the rig is built.
* Malformed data the reference would read out of bounds (indices past the control vector,
  target values that do not fill ``poses x inputs``, swing/twist inputs not a multiple of 4,
  unknown enumeration values) raises ``ValueError`` at build time.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..libm32 import acosf, expf
from ..model import DNA, RBFBehavior, RBFSolver
from ..rotations import DEG2RAD
from .base import F32, Frame, Layout

__all__ = ["RBFSolvers", "CompiledSolver", "RBFConditioningWarning", "lu_inverse", "convert_input",
           "distances", "kernel"]

# DNA enumerations (dna-format / riglogic-eval 9)
ADDITIVE, INTERPOLATIVE = 0, 1
AUTOMATIC_RADIUS_ON = 0
EUCLIDEAN, QUATERNION, SWING, TWIST = 0, 1, 2, 3
ONLY_ABOVE_ONE, ALWAYS = 0, 1
GAUSSIAN, EXPONENTIAL, LINEAR, CUBIC, QUINTIC = 0, 1, 2, 3, 4

_ZERO, _ONE, _TWO = F32(0), F32(1), F32(2)
_TINY = F32(1e-20)
_SMALL = 1 << 16  # up to this many products, one 3-D pass beats a loop over targets


class RBFConditioningWarning(RuntimeWarning):
    """A solver is degenerate: singular kernel matrix (coincident targets), or a radius that is
    0 or NaN (automatic radius with fewer than two targets), so its weights are meaningless or 0."""


# ------------------------------------------------------------------------------ maths

def convert_input(q: np.ndarray, method: int, axis: int) -> np.ndarray:
    """9.3: the swing or twist part of each quaternion ``(..., 4g)``; other methods unchanged.

    Zero quaternions (and, for twist, quaternions with no axis/w part) give NaN (0/0)."""
    q = np.asarray(q, F32)
    if method not in (SWING, TWIST):
        return q
    g = q.reshape(q.shape[:-1] + (-1, 4))
    x, y, z, w = g[..., 0], g[..., 1], g[..., 2], g[..., 3]
    out = np.zeros_like(g)
    with np.errstate(all="ignore"):
        if method == TWIST:
            c = g[..., axis]
            m = np.sqrt(c * c + w * w)
            out[..., axis] = c / m
            out[..., 3] = w / m
        elif axis == 0:
            wn = -np.sqrt(x * x + w * w)
            out[..., 1] = (w * y - x * z) / wn
            out[..., 2] = (w * z + x * y) / wn
            out[..., 3] = wn
        elif axis == 1:
            wn = -np.sqrt(y * y + w * w)
            out[..., 0] = (w * x + y * z) / wn
            out[..., 2] = (w * z - y * x) / wn
            out[..., 3] = wn
        else:
            wn = -np.sqrt(z * z + w * w)
            out[..., 0] = (w * x - z * y) / wn
            out[..., 1] = (w * y + z * x) / wn
            out[..., 3] = wn
    return out.reshape(q.shape)


def _distances_t(targets: np.ndarray, xt: np.ndarray, method: int) -> np.ndarray:
    """``(K, N)`` distances of the inputs ``xt (n, N)`` (one column per frame) to ``targets
    (K, n)``; pose-major so that every step is one pass over contiguous rows."""
    k, n = targets.shape
    frames = xt.shape[1]
    acc = np.zeros((k, frames), F32)
    with np.errstate(all="ignore"):
        if method == EUCLIDEAN:
            for i in range(n):
                diff = targets[:, i:i + 1] - xt[i]
                acc = acc + diff * diff
            return np.sqrt(acc)
        for g in range(n // 4):  # trailing values that do not fill a quaternion are ignored, as in the reference
            c = 4 * g
            dot = targets[:, c:c + 1] * xt[c]
            for i in range(c + 1, c + 4):
                dot = dot + targets[:, i:i + 1] * xt[i]
            dsq = dot * dot
            arc = np.where(dsq > _ONE, _ZERO, acosf(_TWO * dsq - _ONE))
            acc = acc + arc * arc
        return np.sqrt(acc)


def distances(targets: np.ndarray, x: np.ndarray, method: int) -> np.ndarray:
    """9.4: ``(N, K)`` distances of inputs ``x (N, n)`` to ``targets (K, n)``, float32, summed
    in the reference's order (the target is the left operand of every difference/product)."""
    t = np.asarray(targets, F32)
    xt = np.ascontiguousarray(np.asarray(x, F32).T)
    return _distances_t(t, xt, method).T


def kernel(d: np.ndarray, radius: F32, function: int) -> np.ndarray:
    """9.5: kernel weights of distances ``d`` (float32, NaN-safe as the reference: the
    ``max(u, 0)`` of the polynomial kernels maps NaN to 0)."""
    d = np.asarray(d, F32)
    r = F32(radius)
    with np.errstate(all="ignore"):
        if function == GAUSSIAN:
            return expf(-d / (r * r))
        if function == EXPONENTIAL:
            return expf((F32(-2) * d) / r)
        b = d / r
        if function == LINEAR:
            u = _ONE - b
        elif function == CUBIC:
            u = _ONE - b * (b * b)
        elif function == QUINTIC:
            u = _ONE - b * (b * (b * (b * b)))
        else:
            raise ValueError(f"unknown RBF function type {function}")
        return np.where(u > _ZERO, u, _ZERO)


def lu_inverse(matrix: np.ndarray) -> tuple[np.ndarray, bool]:
    """9.6: the reference's float32 inverse (Crout LU with row-scaled partial pivoting, then
    one solve per unit vector). Returns ``(inverse, singular)``; ``singular`` is True when a
    zero pivot was replaced by ``1e-20`` or a zero row made the decomposition fail, in which
    case (as in the reference) the matrix itself is returned un-inverted."""
    a = np.array(matrix, F32)
    k = a.shape[0]
    if k == 0:
        return a, False
    with np.errstate(all="ignore"):
        big = np.fmax.reduce(np.abs(a), axis=1, initial=_ZERO)  # NaN never wins a '>' test
        if (big == 0).any():
            return np.array(matrix, F32), True
        scale = _ONE / big
        perm = np.zeros(k, np.intp)
        singular = False
        for j in range(k):
            # a[i][j] -= a[i][m] * a[m][j] for m < min(i, j), m ascending; a[m][j] is final when used
            for m in range(j):
                a[m + 1:, j] = a[m + 1:, j] - a[m + 1:, m] * a[m, j]
            dum = scale[j:] * np.abs(a[j:, j])
            finite = ~np.isnan(dum)
            if finite.any():
                best = dum[finite].max()
                imax = j + int(np.nonzero(finite & (dum == best))[0][-1])  # '>=': the last maximum
            else:
                imax = 0
            if imax != j:
                a[[imax, j]] = a[[j, imax]]
                scale[imax] = scale[j]
            perm[j] = imax
            if a[j, j] == 0:
                a[j, j] = _TINY
                singular = True
            if j != k - 1:
                a[j + 1:, j] = a[j + 1:, j] * (_ONE / a[j, j])
        # back-substitution for all unit vectors at once (one column each)
        b = np.eye(k, dtype=F32)
        first = np.zeros(k, np.intp)  # 'ii' of the reference, per column
        for i in range(k):
            p = perm[i]
            s = b[p].copy()
            b[p] = b[i]
            started = first != 0
            for jj in range(i):
                use = started & (jj >= first - 1)
                s = np.where(use, s - a[i, jj] * b[jj], s)
            first = np.where(~started & (s != 0), i + 1, first)
            b[i] = s
        for i in range(k - 1, -1, -1):
            s = b[i].copy()
            for jj in range(i + 1, k):
                s = s - a[i, jj] * b[jj]
            b[i] = s / a[i, i]
    return b, singular


# ------------------------------------------------------------------------------ compiled solver

@dataclass(frozen=True)
class CompiledSolver:
    """One solver, ready to evaluate (arrays are not to be modified)."""

    name: str
    inputs: np.ndarray  # (n,) control indices read as x
    targets: np.ndarray  # (K, n) converted targets
    scales: np.ndarray  # (K,) pose scales
    radius: F32  # radians for angular files (explicit radius), or the automatic mean distance
    threshold: F32
    distance: int
    function: int
    twist_axis: int
    always_normalize: bool
    coefficients: Optional[np.ndarray]  # (K, K) inverse kernel matrix (interpolative), else None
    singular: bool
    outputs: np.ndarray  # (O,) sorted distinct controls the poses write
    pose_inputs: np.ndarray  # (K, A) control indices multiplied into each pose's input weight
    pose_input_used: np.ndarray  # (K, A) bool
    slot_pose: np.ndarray  # (O, B) target index k of each contribution to output o, in order
    slot_weight: np.ndarray  # (O, B) its output weight
    slot_used: np.ndarray  # (O, B) bool
    sequential: bool  # a pose reads a control this solver writes: evaluate pose by pose
    pose_lists: tuple  # per target: (input indices, output indices, output weights)

    @property
    def interpolative(self) -> bool:
        return self.coefficients is not None

    def weights(self, x: np.ndarray) -> np.ndarray:
        """Final pose weights ``(N, K)`` for raw inputs ``x (N, n)`` (9.2 up to the cut-off)."""
        return self._weights_t(np.ascontiguousarray(np.asarray(x, F32).T)).T

    def _weights_t(self, xt: np.ndarray) -> np.ndarray:
        """``(K, N)`` weights for inputs ``xt (n, N)``."""
        k = len(self.targets)
        if self.distance in (SWING, TWIST):
            xt = np.ascontiguousarray(convert_input(xt.T, self.distance, self.twist_axis).T)
        phi = kernel(_distances_t(self.targets, xt, self.distance), self.radius, self.function)
        with np.errstate(all="ignore"):
            if self.coefficients is not None:
                # w_i = sum_j C[i][j] phi_j from 0.0, j ascending. Summing without the leading
                # 0.0 differs at most in the sign of a zero result, which '+ 0' then fixes.
                if k * k * phi.shape[1] <= _SMALL:
                    prod = self.coefficients[:, :, None] * phi[None, :, :]
                    w = np.add.accumulate(prod, axis=1)[:, -1] + _ZERO
                else:
                    w = np.zeros_like(phi)
                    for j in range(k):
                        w = w + self.coefficients[:, j:j + 1] * phi[j]
                w = np.minimum(np.maximum(w, _ZERO), _ONE)  # NaN stays NaN, as std::min/max here
            else:
                w = phi
            total = np.add.accumulate(w, axis=0)[-1] + _ZERO  # sequential, as the reference's loop
            ratio = np.where((total > _ONE) | self.always_normalize, _ONE / total, _ONE)
            w = (w * ratio) * self.scales[:, None]
            return np.where(w > self.threshold, w, _ZERO)

    def run(self, v: np.ndarray) -> None:
        """Evaluate on the control vectors ``v (N, C)`` in place."""
        frames = v.shape[0]
        v[:, self.outputs] = 0
        k = len(self.targets)
        if k == 0:
            return
        w = self._weights_t(np.ascontiguousarray(v[:, self.inputs].T))
        with np.errstate(all="ignore"):
            if self.sequential:
                for t, (ins, outs, omegas) in enumerate(self.pose_lists):
                    iw = np.ones(frames, F32)
                    for c in ins:
                        iw = iw * v[:, c]
                    for c, om in zip(outs, omegas):
                        v[:, c] = v[:, c] + (om * w[t]) * iw
                return
            iw = np.ones((k, frames), F32)
            for a in range(self.pose_inputs.shape[1]):
                col = np.ascontiguousarray(v[:, self.pose_inputs[:, a]].T)
                iw = np.where(self.pose_input_used[:, a:a + 1], iw * col, iw)
            acc = np.zeros((len(self.outputs), frames), F32)
            for b in range(self.slot_pose.shape[1]):
                kk = self.slot_pose[:, b]
                term = (self.slot_weight[:, b:b + 1] * w[kk]) * iw[kk]
                acc = acc + np.where(self.slot_used[:, b:b + 1], term, _ZERO)
            v[:, self.outputs] = acc.T


def _padded(rows: Sequence[Sequence], dtype) -> tuple[np.ndarray, np.ndarray]:
    width = max((len(r) for r in rows), default=0)
    out = np.zeros((len(rows), width), dtype)
    used = np.zeros((len(rows), width), bool)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
        used[i, :len(r)] = True
    return out, used


def _check(value: int, allowed: range, what: str, name: str) -> int:
    value = int(value)
    if value not in allowed:
        raise ValueError(f"RBF solver {name!r}: unknown {what} {value}")
    return value


def compile_solver(solver: RBFSolver, rbf: RBFBehavior, layout: Layout) -> CompiledSolver:
    """Prepare one solver (9.1): converted targets, radius, inverse kernel matrix, outputs."""
    name = solver.name
    inputs = np.array(solver.raw_control_indices, np.intp)
    poses = np.asarray(solver.pose_indices, np.intp)
    n, k = len(inputs), len(poses)
    stype = _check(solver.solver_type, range(2), "solver type", name)
    method = _check(solver.distance_method, range(4), "distance method", name)
    function = _check(solver.function_type, range(5), "function type", name)
    axis = _check(solver.twist_axis, range(3), "twist axis", name)
    normalize = _check(solver.normalize_method, range(2), "normalize method", name)
    controls = layout.controls
    if (inputs >= controls).any():
        raise ValueError(f"RBF solver {name!r}: input control index beyond the {controls} controls")
    if (poses >= len(rbf.poses)).any():
        raise ValueError(f"RBF solver {name!r}: pose index beyond the {len(rbf.poses)} poses")
    values = np.array(solver.raw_control_values, F32)  # copies: the DNA stays writable
    if len(values) != n * k:
        raise ValueError(f"RBF solver {name!r}: {len(values)} target values for {k} poses x {n} inputs")
    if method in (SWING, TWIST) and n % 4:
        raise ValueError(f"RBF solver {name!r}: swing/twist inputs must be whole quaternions, got {n} values")
    targets = convert_input(values.reshape(k, n), method, axis)
    scales = np.array([rbf.poses[p].scale for p in poses], F32)

    pair = distances(targets, targets, method) if k else np.zeros((0, 0), F32)  # pair[i, j] = dist(T_j, T_i)
    if int(solver.automatic_radius) == AUTOMATIC_RADIUS_ON:
        upper = pair[np.triu_indices(k, 1)]  # i ascending, then j ascending
        total = np.add.accumulate(np.concatenate([[_ZERO], upper]).astype(F32))[-1]
        with np.errstate(all="ignore"):
            count = F32(k) * F32(max(k - 1, 0)) / _TWO
            radius = F32(total / count)  # NaN when K < 2, as in the reference
    else:
        radius = F32(solver.radius)
        if layout.degrees:
            radius = F32(radius * DEG2RAD)

    if np.isnan(radius) or radius == 0:
        warnings.warn(f"RBF solver {name!r}: radius is {float(radius)} ({k} targets, automatic radius "
                      f"{'on' if int(solver.automatic_radius) == AUTOMATIC_RADIUS_ON else 'off'}); "
                      "every weight of this solver will be 0", RBFConditioningWarning, stacklevel=3)

    coefficients, singular = None, False
    if stype == INTERPOLATIVE:
        kmat = kernel(pair, radius, function)
        upper = np.triu(np.ones((k, k), bool))
        kmat = np.where(upper, kmat, kmat.T)  # computed for j >= i, mirrored
        coefficients, singular = lu_inverse(kmat)
        if not singular and not np.isfinite(coefficients).all():
            singular = True
        if singular:
            warnings.warn(f"RBF solver {name!r}: the kernel matrix of its {k} targets is singular "
                          "(coincident targets or a degenerate radius); its weights follow the reference's "
                          "float32 LU and are numerically meaningless", RBFConditioningWarning, stacklevel=3)

    pose_lists = []
    for p in poses:
        pc = rbf.pose_controls[p] if p < len(rbf.pose_controls) else None
        if pc is None:
            pose_lists.append((np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0, F32)))
            continue
        ins = np.array(pc.input_control_indices, np.intp)
        outs = np.array(pc.output_control_indices, np.intp)
        oms = np.array(pc.output_control_weights, F32)
        if len(outs) != len(oms):
            raise ValueError(f"RBF pose {rbf.poses[p].name!r}: {len(outs)} output controls but {len(oms)} weights")
        if (ins >= controls).any() or (outs >= controls).any():
            raise ValueError(f"RBF pose {rbf.poses[p].name!r}: control index beyond the {controls} controls")
        pose_lists.append((ins, outs, oms))
    outputs = np.unique(np.concatenate([o for _, o, _ in pose_lists] or [np.zeros(0, np.intp)])).astype(np.intp)
    read = np.concatenate([i for i, _, _ in pose_lists] or [np.zeros(0, np.intp)])
    sequential = bool(np.isin(read, outputs).any())

    pose_inputs, pose_input_used = _padded([i for i, _, _ in pose_lists], np.intp)
    slot = {int(o): [] for o in outputs}
    for t, (_, outs, oms) in enumerate(pose_lists):
        for c, om in zip(outs, oms):
            slot[int(c)].append((t, om))
    slot_pose, slot_used = _padded([[t for t, _ in slot[int(o)]] for o in outputs], np.intp)
    slot_weight, _ = _padded([[om for _, om in slot[int(o)]] for o in outputs], F32)
    _freeze(inputs, targets, scales, coefficients, outputs, pose_inputs, pose_input_used, slot_pose, slot_used,
            slot_weight)

    for group in pose_lists:
        _freeze(*group)
    return CompiledSolver(name=name, inputs=inputs, targets=targets, scales=scales, radius=radius,
                          threshold=F32(solver.weight_threshold), distance=method, function=function,
                          twist_axis=axis, always_normalize=normalize == ALWAYS, coefficients=coefficients,
                          singular=singular, outputs=outputs, pose_inputs=pose_inputs,
                          pose_input_used=pose_input_used, slot_pose=slot_pose, slot_weight=slot_weight,
                          slot_used=slot_used, sequential=sequential, pose_lists=tuple(pose_lists))


def _freeze(*arrays: Optional[np.ndarray]) -> None:
    """Make compiled arrays read-only (a built stage never changes)."""
    for a in arrays:
        if a is not None:
            a.flags.writeable = False


# ------------------------------------------------------------------------------ the stage

class RBFSolvers:
    """The RBF stage: every solver compiled, and the solvers each LOD runs (in list order)."""

    def __init__(self, dna: DNA, layout: Layout) -> None:
        rbf = dna.rbf
        if rbf is None:
            raise ValueError("the DNA has no RBF behavior")
        self.solvers = tuple(compile_solver(s, rbf, layout) for s in rbf.solvers)
        lods = []
        for lod in range(layout.lod_count):
            idx = np.asarray(rbf.lod_solver_mapping.for_lod(lod), np.intp)
            if (idx >= len(self.solvers)).any():
                raise ValueError(f"RBF LOD {lod} lists solver {int(idx.max())} of {len(self.solvers)}")
            _freeze(idx)
            lods.append(idx)
        self.lod_solvers = tuple(lods)

    def solver_indices(self, lod: int) -> np.ndarray:
        """Solvers evaluated at ``lod``, in evaluation order."""
        return self.lod_solvers[lod]

    def run(self, frame: Frame, lod: int) -> None:
        """Evaluate the LOD's solvers on all frames of ``frame.controls`` in place."""
        v = frame.controls
        for s in self.lod_solvers[lod]:
            self.solvers[s].run(v)
