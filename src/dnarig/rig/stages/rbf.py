"""RBF pose controls (``riglogic-eval.md`` 9): radial-basis solvers over raw controls.

Each solver compares its (converted) raw inputs with its targets (one per pose), turns the
distances into kernel weights, for interpolative solvers multiplies them by the inverse of
the targets' kernel matrix and clamps them to [0, 1], normalises, scales by the pose scales,
cuts weights at the threshold, and finally adds ``outputWeight * weight * product(inputs)``
to every control its poses write (having zeroed that output set first).

Everything is float32 and follows the reference's operation order, because some of it is
ill-conditioned: the quaternion distance ``acos(2 d^2 - 1)`` near ``d^2 = 1`` and the kernel
matrix inverse when targets lie close together. Sums run in the reference's order (never
numpy's pairwise or BLAS summation), ``acos`` and ``exp`` are the C library's ``acosf`` and
``expf`` (glibc, which the reference calls too; its ``expf`` is not correctly rounded) and the
inverse is the reference's float32 Crout LU (9.6), not ``numpy.linalg.inv``. With all of that
the stage reproduces the golden corpus bit for bit.

Building a rig does the per-solver work here (converted targets, radius, inverse kernel
matrix, output sets, per-LOD solver lists) and packs the solvers into flat arrays
(:func:`pack_solvers`); evaluation is one compiled kernel, :func:`dnarig.rig.kernels.rbf_solvers`,
which runs frame by frame, solver by solver in LOD order, pose by pose in target order. The
build-time helpers :func:`convert_input`, :func:`distances` and :func:`kernel` call the same
compiled per-value functions, so there is one implementation of the maths.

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
* A pose that reads a control written by its own solver (or an earlier one) sees the live
  value: the output set is zeroed before the solver's inputs are read, and poses add their
  contributions in order. Solvers sharing outputs: the later one zeroes and rewrites them.
* Malformed data the reference would read out of bounds (indices past the control vector,
  target values that do not fill ``poses x inputs``, swing/twist inputs not a multiple of 4,
  unknown enumeration values) raises ``ValueError`` at build time.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property
from typing import Optional, Sequence

import numpy as np

from dnarig.rig import kernels as K
from dnarig.dna.model import DNA, RBFBehavior, RBFSolver
from dnarig.dna.rotations import DEG2RAD
from dnarig.rig.stages.base import F32, Frame, Layout
from dnarig.rig.stages.compile_kernels import lu_inverse_f32

__all__ = ["RBFSolvers", "CompiledSolver", "RBFConditioningWarning", "lu_inverse", "convert_input",
           "distances", "kernel", "pack_solvers"]

# DNA enumerations (dna-format / riglogic-eval 9); the kernel's are the same numbers
ADDITIVE, INTERPOLATIVE = 0, 1
AUTOMATIC_RADIUS_ON = 0
EUCLIDEAN, QUATERNION, SWING, TWIST = K.RBF_EUCLIDEAN, K.RBF_QUATERNION, K.RBF_SWING, K.RBF_TWIST
ONLY_ABOVE_ONE, ALWAYS = 0, 1
GAUSSIAN, EXPONENTIAL, LINEAR, CUBIC, QUINTIC = (K.RBF_GAUSSIAN, K.RBF_EXPONENTIAL, K.RBF_LINEAR, K.RBF_CUBIC,
                                                 K.RBF_QUINTIC)

_ZERO, _ONE, _TWO = F32(0), F32(1), F32(2)
_TINY = F32(1e-20)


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
    n = q.shape[-1]
    out = np.empty((q.size // n if n else 0, n), F32)
    K.rbf_convert_rows(np.ascontiguousarray(q).reshape(-1), n, int(method), int(axis), out)
    return out.reshape(q.shape)


def distances(targets: np.ndarray, x: np.ndarray, method: int) -> np.ndarray:
    """9.4: ``(N, K)`` distances of inputs ``x (N, n)`` to ``targets (K, n)``, float32, summed
    in the reference's order (the target is the left operand of every difference/product)."""
    t = np.ascontiguousarray(targets, F32)
    xs = np.ascontiguousarray(x, F32)
    if t.ndim != 2 or xs.ndim != 2 or t.shape[1] != xs.shape[1]:
        raise ValueError(f"distances: expected targets (K, n) and inputs (N, n), got {t.shape} and {xs.shape}")
    out = np.empty((xs.shape[0], t.shape[0]), F32)
    K.rbf_distances(t.reshape(-1), xs.reshape(-1), t.shape[1], int(method), out)
    return out


def kernel(d: np.ndarray, radius: F32, function: int) -> np.ndarray:
    """9.5: kernel weights of distances ``d`` (float32, NaN-safe as the reference: the
    ``max(u, 0)`` of the polynomial kernels maps NaN to 0)."""
    if function not in (GAUSSIAN, EXPONENTIAL, LINEAR, CUBIC, QUINTIC):
        raise ValueError(f"unknown RBF function type {function}")
    d = np.array(d, F32, order="C")
    out = np.empty_like(d)
    K.rbf_kernel(d.reshape(-1), F32(radius), int(function), out.reshape(-1))
    return out


def lu_inverse(matrix: np.ndarray) -> tuple[np.ndarray, bool]:
    """9.6: the reference's float32 inverse (Crout LU with row-scaled partial pivoting, then
    one solve per unit vector). Returns ``(inverse, singular)``; ``singular`` is True when a
    zero pivot was replaced by ``1e-20`` or a zero row made the decomposition fail, in which
    case (as in the reference) the matrix itself is returned un-inverted.

    The pivot is the last row of largest ``|a[i, j]| / max|row i|`` (NaN never wins; row 0
    when every candidate is NaN); the solves skip the leading zeros of each unit vector, as
    the reference's ``ii`` does. Compiled (:func:`~dnarig.rig.stages.compile_kernels.lu_inverse_f32`)."""
    a = np.array(matrix, F32)
    if a.shape[0] == 0:
        return a, False
    inverse, singular = lu_inverse_f32(a)
    return inverse, bool(singular)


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
    pose_lists: tuple  # per target: (input indices, output indices, output weights)

    @property
    def interpolative(self) -> bool:
        return self.coefficients is not None

    @cached_property
    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """This solver alone, packed for the kernels (:func:`pack_solvers`)."""
        return pack_solvers([self])

    @cached_property
    def controls(self) -> int:
        """Length a control vector needs for this solver (1 + the largest index it uses)."""
        used = [self.inputs, self.outputs] + [i for i, _, _ in self.pose_lists]
        return 1 + max((int(a.max()) for a in used if len(a)), default=-1)

    def weights(self, x: np.ndarray) -> np.ndarray:
        """Final pose weights ``(N, K)`` for raw inputs ``x (N, n)`` (9.2 up to the cut-off)."""
        x = np.ascontiguousarray(x, F32)
        if x.ndim != 2 or x.shape[1] != len(self.inputs):
            raise ValueError(f"RBF solver {self.name!r}: expected inputs (N, {len(self.inputs)}), got {x.shape}")
        out = np.empty((x.shape[0], len(self.targets)), F32)
        K.rbf_weights(x, 0, *self.packed, out)
        return out

    def run(self, v: np.ndarray) -> None:
        """Evaluate this solver alone on the control vectors ``v (N, C)`` (float32) in place."""
        K.rbf_solvers(_checked(v, self.controls), _FIRST, *self.packed)


_FIRST = np.zeros(1, np.intp)
_FIRST.flags.writeable = False


_F32 = np.dtype(F32)


def _checked(v: np.ndarray, width: int) -> np.ndarray:
    """``v`` if it holds float32 control vectors ``(N, >= width)``: the kernel does not check
    bounds (other shapes and read-only arrays fail in the kernel's typing)."""
    if v.dtype is not _F32 or v.shape[-1] < width:
        raise ValueError(f"RBF: expected float32 control vectors (N, >= {width}), got {v.dtype} {v.shape}")
    return v


def pack_solvers(solvers: Sequence[CompiledSolver]) -> tuple[np.ndarray, np.ndarray]:
    """``(ints int64, floats float32)``: the solvers laid out for :func:`dnarig.rig.kernels.rbf_solvers`,
    a header of ``RBF_HEADER`` values per solver first (fields: the ``RBF_*`` constants there)."""
    header = np.zeros((len(solvers), K.RBF_HEADER), np.int64)
    ints: list[np.ndarray] = [header.reshape(-1)]  # a view: the rows are filled in below
    floats: list[np.ndarray] = []
    n_ints, n_floats = header.size, 0

    def put(chunks: list, at: int, *arrays) -> int:
        for a in arrays:
            chunks.append(a)
            at += len(a)
        return at

    for s, sol in enumerate(solvers):
        h = header[s]
        k, n = sol.targets.shape
        h[K.RBF_INPUTS], h[K.RBF_TARGETS] = n, k
        h[K.RBF_DISTANCE], h[K.RBF_FUNCTION], h[K.RBF_AXIS] = sol.distance, sol.function, sol.twist_axis
        h[K.RBF_ALWAYS], h[K.RBF_INTERPOLATIVE] = sol.always_normalize, sol.interpolative
        ins = [i for i, _, _ in sol.pose_lists]
        outs = [o for _, o, _ in sol.pose_lists]
        h[K.RBF_INPUT_AT] = n_ints
        h[K.RBF_OUTPUT_AT] = n_ints + n
        h[K.RBF_OUTPUT_COUNT] = len(sol.outputs)
        n_ints = put(ints, n_ints, sol.inputs, sol.outputs)
        # pose CSR: K + 1 positions of the input lists, K + 1 of the output lists, then the lists
        h[K.RBF_POSE_INPUT_AT] = n_ints
        h[K.RBF_POSE_OUTPUT_AT] = n_ints + k + 1
        lists_at = n_ints + 2 * (k + 1)
        in_ptr = lists_at + np.concatenate([[0], np.cumsum([len(i) for i in ins], dtype=np.int64)])
        out_ptr = in_ptr[-1] + np.concatenate([[0], np.cumsum([len(o) for o in outs], dtype=np.int64)])
        n_ints = put(ints, n_ints, in_ptr, out_ptr, *ins, *outs)
        coefficients = sol.coefficients if sol.coefficients is not None else np.zeros((0, 0), F32)
        h[K.RBF_TARGET_AT] = n_floats
        h[K.RBF_SCALE_AT] = n_floats + k * n
        h[K.RBF_COEFFICIENT_AT] = n_floats + k * n + k
        h[K.RBF_PARAMETER_AT] = h[K.RBF_COEFFICIENT_AT] + coefficients.size
        h[K.RBF_OMEGA_AT] = h[K.RBF_PARAMETER_AT] + 2
        n_floats = put(floats, n_floats, sol.targets.reshape(-1), sol.scales, coefficients.T.reshape(-1),
                       np.array([sol.radius, sol.threshold], F32), *[om for _, _, om in sol.pose_lists])
    packed = (np.concatenate([np.asarray(a, np.int64) for a in ints]),
              np.concatenate([np.asarray(a, F32) for a in floats]) if floats else np.zeros(0, F32))
    _freeze(*packed)
    return packed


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

    _freeze(inputs, targets, scales, coefficients, outputs)

    for group in pose_lists:
        _freeze(*group)
    return CompiledSolver(name=name, inputs=inputs, targets=targets, scales=scales, radius=radius,
                          threshold=F32(solver.weight_threshold), distance=method, function=function,
                          twist_axis=axis, always_normalize=normalize == ALWAYS, coefficients=coefficients,
                          singular=singular, outputs=outputs,
                          pose_lists=tuple(pose_lists))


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
        self.packed = pack_solvers(self.solvers)
        self.controls = layout.controls

    def solver_indices(self, lod: int) -> np.ndarray:
        """Solvers evaluated at ``lod``, in evaluation order."""
        return self.lod_solvers[lod]

    def run(self, frame: Frame, lod: int) -> None:
        """Evaluate the LOD's solvers on all frames of ``frame.controls`` in place."""
        K.rbf_solvers(_checked(frame.controls, self.controls), self.lod_solvers[lod], *self.packed)
