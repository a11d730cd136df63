"""Compiled per-frame kernels (numba) for the evaluation stages whose cost would otherwise be
Python or numpy call overhead per frame (PSDs, conditional tables, RBF solvers, quaternion
joint groups; the linear joint groups are :mod:`dnarig.rig.joint_kernels`).

Every kernel computes each frame's values with the same arithmetic in the same order,
whatever the batch around it, so a batch of N frames gives bit for bit the numbers of N
single-frame calls (``tests/test_evaluation.py`` checks it).
"""

from __future__ import annotations

import math
import types

import numba
import numpy as np

from dnarig.dna.rotation_kernels import scalar_euler_to_quaternion, scalar_quaternion_multiply, scalar_quaternion_to_euler
from dnarig.dna.rotations import DEG2RAD, RAD2DEG


def _renamed(fn, name: str):
    """``fn`` under another name, so that numba caches its second compilation separately."""
    code = fn.__code__.replace(co_name=name, co_qualname=name) if hasattr(fn.__code__, "co_qualname") \
        else fn.__code__.replace(co_name=name)
    twin = types.FunctionType(code, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    twin.__qualname__ = name
    return twin


@numba.njit(cache=True, parallel=True)
def _parallel_probe(n):  # pragma: no cover - compiled
    s = 0
    for i in numba.prange(n):
        s += i
    return s


def parallel_is_safe() -> bool:
    """Whether parallel kernels may run here: more than one core, and a threading layer that
    tolerates calls from several Python threads at once (OpenMP or TBB, not workqueue)."""
    global _PARALLEL_SAFE
    if _PARALLEL_SAFE is None:
        try:
            _parallel_probe(4)
            _PARALLEL_SAFE = numba.config.NUMBA_NUM_THREADS > 1 and numba.threading_layer() in ("omp", "tbb")
        except Exception:  # noqa: BLE001 - no usable threading layer: run serially
            _PARALLEL_SAFE = False
    return _PARALLEL_SAFE


_PARALLEL_SAFE = None


@numba.njit(cache=True, boundscheck=False, nogil=True)
def conditional_table(inputs, out, n_rows, input_index, output_index, lo, hi, slope, cut, skip):  # pragma: no cover
    """Conditional-table rows over each frame: within a run the first matching row adds
    ``slope * x + cut``; outputs are then clamped to [0, 1] (riglogic-eval 5.2)."""
    zero, one = np.float32(0), np.float32(1)
    for f in range(inputs.shape[0]):
        out[f, :] = zero
        r = 0
        while r < n_rows:
            x = inputs[f, input_index[r]]
            if lo[r] <= x and x <= hi[r]:
                out[f, output_index[r]] += slope[r] * x + cut[r]
                r += skip[r]
            r += 1
        for o in range(out.shape[1]):
            v = out[f, o]
            out[f, o] = zero if v < zero else (one if v > one else v)


@numba.njit(cache=True, boundscheck=False, nogil=True)
def copy_columns(src, src_index, dst, dst_index, n):  # pragma: no cover - compiled
    """``dst[f] = 0; dst[f, dst_index[:n]] = src[f, src_index[:n]]`` for each frame (later
    rows win on a repeated output, as numpy's assignment does)."""
    for f in range(src.shape[0]):
        dst[f, :] = np.float32(0)
        for i in range(n):
            dst[f, dst_index[i]] = src[f, src_index[i]]


@numba.njit(cache=True, boundscheck=False, nogil=True)
def psd_products(controls, computed, offset, columns, arity, weights):  # pragma: no cover - compiled
    """``v[offset + k] = min(1, w_k * prod(clamp01(v[c])))`` for each computed PSD ``k``; all
    inputs are read before any PSD of the frame is written (riglogic-eval 6.3). The frame's
    controls are clamped once, in one vectorised pass; ``computed`` in any order (grouped by
    arity, the product loops' trip counts are predictable)."""
    y = np.empty(len(computed), np.float32)
    clamped = np.empty(controls.shape[1], np.float32)
    for f in range(controls.shape[0]):
        for c in range(controls.shape[1]):
            x = controls[f, c]
            clamped[c] = np.float32(0) if x < 0 else (np.float32(1) if x > 1 else x)  # NaN stays NaN
        for i in range(len(computed)):
            k = computed[i]
            acc = weights[k]
            for j in range(arity[k]):
                acc = acc * clamped[columns[k, j]]
            y[i] = acc
        for i in range(len(computed)):
            controls[f, offset + computed[i]] = y[i] if y[i] < 1 else np.float32(1)


@numba.njit(cache=True, nogil=True)
def lod_column_order(used_by, n_lods):  # pragma: no cover - compiled
    """RigLogic's column swaps (riglogic-eval 7.3 step 4). ``used_by[c]``: how many leading
    LODs use column ``c``. Returns (permutation, columns used per LOD).

    At LOD ``l`` the last column (at or before ``start``) that LOD ``l`` does not use is
    swapped into ``start``; the columns between it and ``start`` are all used, so one
    downward scan per LOD suffices.
    """
    cols = len(used_by)
    order = np.arange(cols)
    counts = np.zeros(n_lods, np.int64)
    start = cols - 1
    lod = 0
    scan = cols - 1
    while start >= 0 and lod < n_lods:
        c = min(scan, start)
        while c >= 0 and used_by[order[c]] > lod:
            c -= 1
        if c >= 0:
            tmp = order[c]
            order[c] = order[start]
            order[start] = tmp
            start -= 1
            scan = c
        else:
            counts[lod] = start + 1
            lod += 1
            scan = start
    return order, counts


# ------------------------------------------------------------------------------ RBF solvers
# riglogic-eval 9, per frame. Every value is float32 and every operation is the reference's, in
# its order (see dnarig.rig.stages.rbf). ``math.acos`` / ``math.exp`` of a float32 lower to calls of
# the C library's ``acosf`` / ``expf`` (glibc, what the reference calls) and ``math.sqrt`` to
# ``sqrtss``; error_model="numpy" gives IEEE results for x/0 (inf, NaN) instead of exceptions.
# No fastmath: NaN tests and the summation order must stay as written. The helpers are inlined
# (a call taking arrays costs atomic reference-count updates) and take offsets, not slices.

RBF_EUCLIDEAN, RBF_QUATERNION, RBF_SWING, RBF_TWIST = 0, 1, 2, 3  # distance methods (DNA enumeration)
RBF_GAUSSIAN, RBF_EXPONENTIAL, RBF_LINEAR, RBF_CUBIC, RBF_QUINTIC = 0, 1, 2, 3, 4  # function types

# Packed solvers (built by dnarig.rig.stages.rbf.pack_solvers) are two flat arrays, ``ints``
# (int64) and ``floats`` (float32). Solver s's header is ints[s * RBF_HEADER + field] for the
# fields below; those marked [ints] / [floats] are offsets into the two arrays.
RBF_INPUTS = 0  # n: input controls
RBF_TARGETS = 1  # K: targets (poses)
RBF_DISTANCE = 2
RBF_FUNCTION = 3
RBF_AXIS = 4  # twist axis
RBF_ALWAYS = 5  # 1: always normalise, 0: only when the weights sum above 1
RBF_INTERPOLATIVE = 6  # 1: weights = clamp01(coefficients @ phi)
RBF_INPUT_AT = 7  # [ints] n input control indices
RBF_OUTPUT_AT = 8  # [ints] the distinct controls the poses write (zeroed first)
RBF_OUTPUT_COUNT = 9
RBF_POSE_INPUT_AT = 10  # [ints] K + 1 positions in ints: pose t multiplies controls ints[p[t]:p[t+1]]
RBF_POSE_OUTPUT_AT = 11  # [ints] K + 1 positions in ints: pose t adds to controls ints[p[t]:p[t+1]]
RBF_TARGET_AT = 12  # [floats] K x n targets, row-major
RBF_SCALE_AT = 13  # [floats] K pose scales
RBF_COEFFICIENT_AT = 14  # [floats] K x K inverse kernel matrix, transposed: [j * K + i] = C[i][j]
RBF_PARAMETER_AT = 15  # [floats] radius, threshold
RBF_OMEGA_AT = 16  # [floats] one output weight per pose output entry, in the same order
RBF_HEADER = 17


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
def rbf_convert(q, qa, n, method, axis, out):  # pragma: no cover - compiled
    """9.3: ``out[:n]`` = the swing or twist part of each quaternion of ``q[qa:qa + n]``; other
    methods copy. Zero quaternions (for twist: no axis/w part) give NaN (0/0)."""
    if method != RBF_SWING and method != RBF_TWIST:
        for i in range(n):
            out[i] = q[qa + i]
        return
    zero = np.float32(0)
    for c in range(0, n - 3, 4):
        x = q[qa + c]
        y = q[qa + c + 1]
        z = q[qa + c + 2]
        w = q[qa + c + 3]
        out[c] = zero
        out[c + 1] = zero
        out[c + 2] = zero
        if method == RBF_TWIST:
            a = q[qa + c + axis]
            m = math.sqrt(a * a + w * w)
            out[c + axis] = a / m
            out[c + 3] = w / m
        elif axis == 0:
            wn = -math.sqrt(x * x + w * w)
            out[c + 1] = (w * y - x * z) / wn
            out[c + 2] = (w * z + x * y) / wn
            out[c + 3] = wn
        elif axis == 1:
            wn = -math.sqrt(y * y + w * w)
            out[c] = (w * x + y * z) / wn
            out[c + 2] = (w * z - y * x) / wn
            out[c + 3] = wn
        else:
            wn = -math.sqrt(z * z + w * w)
            out[c] = (w * x - z * y) / wn
            out[c + 1] = (w * y + z * x) / wn
            out[c + 3] = wn


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
def rbf_distance(t, ta, x, xa, n, method):  # pragma: no cover - compiled
    """9.4: distance of the (converted) input ``x[xa:xa + n]`` to the target ``t[ta:ta + n]``;
    the target is the left operand. Quaternion-like: ``sqrt(sum_g acos(2 d_g^2 - 1)^2)`` over
    whole quaternions (trailing values ignored), ``acos`` taken as 0 where ``d_g^2 > 1``."""
    acc = np.float32(0)
    if method == RBF_EUCLIDEAN:
        for i in range(n):
            diff = t[ta + i] - x[xa + i]
            acc = acc + diff * diff
        return math.sqrt(acc)
    one = np.float32(1)
    for c in range(0, n - 3, 4):
        dot = t[ta + c] * x[xa + c]
        dot = dot + t[ta + c + 1] * x[xa + c + 1]
        dot = dot + t[ta + c + 2] * x[xa + c + 2]
        dot = dot + t[ta + c + 3] * x[xa + c + 3]
        dsq = dot * dot
        arc = np.float32(0) if dsq > one else math.acos(np.float32(2) * dsq - one)
        acc = acc + arc * arc
    return math.sqrt(acc)


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
def rbf_phi(d, radius, function):  # pragma: no cover - compiled
    """9.5: the kernel weight of distance ``d`` (the polynomial kernels' ``max(u, 0)`` maps NaN to 0)."""
    if function == RBF_GAUSSIAN:
        return math.exp(-d / (radius * radius))
    if function == RBF_EXPONENTIAL:
        return math.exp((np.float32(-2) * d) / radius)
    one = np.float32(1)
    b = d / radius
    if function == RBF_LINEAR:
        u = one - b
    elif function == RBF_CUBIC:
        u = one - b * (b * b)
    else:
        u = one - b * (b * (b * (b * b)))
    return u if u > np.float32(0) else np.float32(0)


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
def rbf_pose_weights(ints, floats, s, x, xc, phi, w):  # pragma: no cover - compiled
    """9.2 up to the cut-off for solver ``s`` and one frame: ``w[:K]`` from its raw inputs
    ``x[:n]``; ``xc`` (converted inputs) and ``phi`` are scratch of at least n and K values."""
    h = s * RBF_HEADER
    n = ints[h + RBF_INPUTS]
    k = ints[h + RBF_TARGETS]
    method = ints[h + RBF_DISTANCE]
    function = ints[h + RBF_FUNCTION]
    interpolative = ints[h + RBF_INTERPOLATIVE] != 0
    ta = ints[h + RBF_TARGET_AT]
    radius = floats[ints[h + RBF_PARAMETER_AT]]
    threshold = floats[ints[h + RBF_PARAMETER_AT] + 1]
    zero = np.float32(0)
    one = np.float32(1)
    rbf_convert(x, 0, n, method, ints[h + RBF_AXIS], xc)  # swing / twist parts; a copy for the other methods
    kw = phi if interpolative else w  # kernel weights; two passes, so that targets overlap
    for t in range(k):
        kw[t] = rbf_distance(floats, ta + t * n, xc, 0, n, method)
    for t in range(k):
        kw[t] = rbf_phi(kw[t], radius, function)
    if interpolative:
        # w_i = sum_j C[i][j] phi_j from 0, j ascending (j outside: the rows are independent, and
        # with range indices into a 2-D view the inner loop is a contiguous SIMD loop)
        ca = ints[h + RBF_COEFFICIENT_AT]
        coefficients = floats[ca:ca + k * k].reshape((k, k))  # [j, i] = C[i][j]
        for i in range(k):
            w[i] = zero
        for j in range(k):
            p = phi[j]
            for i in range(k):
                w[i] = w[i] + coefficients[j, i] * p
        for i in range(k):  # clamp to [0, 1]; NaN stays NaN
            v = w[i]
            if v < zero:
                w[i] = zero
            elif v > one:
                w[i] = one
    total = zero
    for t in range(k):
        total = total + w[t]
    ratio = one / total if (total > one or ints[h + RBF_ALWAYS] != 0) else one
    sa = ints[h + RBF_SCALE_AT]
    for t in range(k):
        v = (w[t] * ratio) * floats[sa + t]
        w[t] = v if v > threshold else zero  # NaN fails: 0


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def rbf_solvers(controls, solvers, ints, floats):  # pragma: no cover - compiled
    """The RBF stage on each frame of ``controls (N, C)`` in place: for each solver of
    ``solvers`` in order, zero its outputs, read its inputs, compute its pose weights and, pose
    by pose, add ``omega * w * prod(pose input controls)`` to the pose's outputs (a pose reads
    the live vector, so it sees what earlier poses and solvers wrote)."""
    max_n = 0
    max_k = 0
    for s in solvers:
        max_n = max(max_n, ints[s * RBF_HEADER + RBF_INPUTS])
        max_k = max(max_k, ints[s * RBF_HEADER + RBF_TARGETS])
    x = np.empty(max_n, np.float32)  # per call: the kernel is safe to run from many threads
    xc = np.empty(max_n, np.float32)
    phi = np.empty(max_k, np.float32)
    w = np.empty(max_k, np.float32)
    for f in range(controls.shape[0]):
        for s in solvers:
            h = s * RBF_HEADER
            oa = ints[h + RBF_OUTPUT_AT]
            for j in range(ints[h + RBF_OUTPUT_COUNT]):
                controls[f, ints[oa + j]] = np.float32(0)
            k = ints[h + RBF_TARGETS]
            if k == 0:
                continue
            ia = ints[h + RBF_INPUT_AT]
            for i in range(ints[h + RBF_INPUTS]):
                x[i] = controls[f, ints[ia + i]]
            rbf_pose_weights(ints, floats, s, x, xc, phi, w)
            pin = ints[h + RBF_POSE_INPUT_AT]
            pout = ints[h + RBF_POSE_OUTPUT_AT]
            omega = ints[h + RBF_OMEGA_AT] - ints[pout]  # floats[omega + p]: the weight of entry ints[p]
            for t in range(k):
                iw = np.float32(1)
                for p in range(ints[pin + t], ints[pin + t + 1]):
                    iw = iw * controls[f, ints[p]]
                wt = w[t]
                for p in range(ints[pout + t], ints[pout + t + 1]):
                    c = ints[p]
                    controls[f, c] = controls[f, c] + (floats[omega + p] * wt) * iw


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def rbf_weights(x, solver, ints, floats, out):  # pragma: no cover - compiled
    """``out[f, :K]`` = the final pose weights of ``solver`` for its raw inputs ``x[f, :n]``."""
    n = ints[solver * RBF_HEADER + RBF_INPUTS]
    k = ints[solver * RBF_HEADER + RBF_TARGETS]
    xf = np.empty(n, np.float32)
    xc = np.empty(n, np.float32)
    phi = np.empty(k, np.float32)
    w = np.empty(k, np.float32)
    for f in range(x.shape[0]):
        for i in range(n):
            xf[i] = x[f, i]
        rbf_pose_weights(ints, floats, solver, xf, xc, phi, w)
        for t in range(k):
            out[f, t] = w[t]


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def rbf_distances(targets, x, n, method, out):  # pragma: no cover - compiled
    """``out[f, t]`` = distance of input ``f`` to target ``t``; ``targets`` and ``x`` are the
    flattened ``(K, n)`` and ``(N, n)`` arrays (both already converted)."""
    for f in range(out.shape[0]):
        for t in range(out.shape[1]):
            out[f, t] = rbf_distance(targets, t * n, x, f * n, n, method)


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def rbf_kernel(d, radius, function, out):  # pragma: no cover - compiled
    """``out[i]`` = kernel weight of distance ``d[i]`` (1-D)."""
    for i in range(len(d)):
        out[i] = rbf_phi(d[i], radius, function)


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def rbf_convert_rows(q, n, method, axis, out):  # pragma: no cover - compiled
    """:func:`rbf_convert` on each row of the flattened ``(M, n)`` array ``q`` into ``out (M, n)``."""
    for r in range(out.shape[0]):
        rbf_convert(q, r * n, n, method, axis, out[r])


# ---------------------------------------------------------------- quaternion joint groups
# ``QuaternionGroups.packed`` (riglogic-eval 7.5), built by ``dnarig.rig.stages.joint_groups``:
# ints (int64):
#   [QG_PARTS] P, [QG_LODS] L, [QG_QUATERNION] 1: write
#   quaternions, 0: Euler angles, [QG_DEGREES] 1: Euler angles in degrees, [QG_SEQUENCE] 0..5;
#   then P records of QG_RECORD: [columns of the part's matrix, where its inputs start in ints,
#   where its quaternions start in floats, where its joints' output slots start in ints];
#   then the (P, L) used columns per part and LOD, then the (P, L) evaluated joints per part and
#   LOD (a prefix of the part's joints); then the inputs (one control per column) and the output
#   slots (joint * A + 3, in the part's joint order), part after part.
# floats (float32): the three rotation signs, then per part its (joint, column, xyzw) quaternions.
QG_PARTS, QG_LODS, QG_QUATERNION, QG_DEGREES, QG_SEQUENCE = range(5)
QG_HEAD = 5
QG_RECORD = 4


#: frames from which :func:`quaternion_groups` runs frames innermost (SIMD over frames)
QG_SIMD_FRAMES = 8


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
def _column_rotation(floats, q, w):  # pragma: no cover - compiled
    """The column quaternion ``floats[q:q + 4]`` lerped from identity by its control ``w``
    (shortest arc) and normalised."""
    one = np.float32(1)
    qw = floats[q + 3]
    s = one if qw >= 0 else -one
    tx = floats[q] * w
    ty = floats[q + 1] * w
    tz = floats[q + 2] * w
    tw = qw * w + s * (one - w)
    inv = one / np.sqrt(tx * tx + ty * ty + tz * tz + tw * tw)
    return tx * inv, ty * inv, tz * inv, tw * inv


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
def write_rotation(joints, f, at, x, y, z, w, quaternion, degrees, sequence, s0, s1, s2):  # pragma: no cover
    """Rotation ``(x, y, z, w)`` into ``joints[f, at:at + 4]``, or (not ``quaternion``) as Euler
    angles of ``sequence`` with signs ``s0 s1 s2``, in degrees if ``degrees``, into ``at:at + 3``."""
    if quaternion:
        joints[f, at] = x
        joints[f, at + 1] = y
        joints[f, at + 2] = z
        joints[f, at + 3] = w
        return
    e0, e1, e2 = scalar_quaternion_to_euler(x, y, z, w, sequence, s0, s1, s2)
    if degrees:
        k = np.float32(RAD2DEG)
        e0, e1, e2 = e0 * k, e1 * k, e2 * k
    joints[f, at] = e0
    joints[f, at + 1] = e1
    joints[f, at + 2] = e2


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def quaternion_groups(controls, joints, lod, ints, floats):  # pragma: no cover - compiled
    """Quaternion-represented joints (riglogic-eval 7.5) of each frame, in place: per joint,
    for each used column, the column's quaternion lerped from identity by its control
    (shortest arc), normalised and multiplied onto the accumulator from the left; the result
    overwrites the joint's rotation in ``joints`` (N, J * A), as a quaternion or Euler angles
    (parts in order: a later part wins). ``controls`` (N, C) and ``joints`` may be column views.

    From :data:`QG_SIMD_FRAMES` frames on, the frames are the innermost loop (accumulators in
    a per-call scratch of 5 N floats), so that the square roots and divisions run as SIMD over
    frames; a frame's arithmetic is the same either way."""
    n = controls.shape[0]
    n_parts = ints[QG_PARTS]
    n_lods = ints[QG_LODS]
    quaternion = ints[QG_QUATERNION] != 0
    degrees = ints[QG_DEGREES] != 0
    sequence = ints[QG_SEQUENCE]
    s0 = floats[0]
    s1 = floats[1]
    s2 = floats[2]
    used_cols = QG_HEAD + n_parts * QG_RECORD
    used_joints = used_cols + n_parts * n_lods
    zero = np.float32(0)
    one = np.float32(1)
    simd = n >= QG_SIMD_FRAMES
    acc = np.empty((5, n if simd else 0), np.float32)  # x, y, z, w of each frame, then its control
    for p in range(n_parts):
        h = QG_HEAD + p * QG_RECORD
        n_cols = ints[h]
        ib = ints[h + 1]
        nc = ints[used_cols + p * n_lods + lod]
        for j in range(ints[used_joints + p * n_lods + lod]):
            qj = ints[h + 2] + j * n_cols * 4
            at = ints[ints[h + 3] + j]
            if not simd:
                for f in range(n):
                    ax, ay, az, aw = zero, zero, zero, one
                    for c in range(nc):
                        tx, ty, tz, tw = _column_rotation(floats, qj + c * 4, controls[f, ints[ib + c]])
                        ax, ay, az, aw = scalar_quaternion_multiply(tx, ty, tz, tw, ax, ay, az, aw)
                    write_rotation(joints, f, at, ax, ay, az, aw, quaternion, degrees, sequence, s0, s1, s2)
                continue
            acc[:3] = zero
            acc[3] = one
            for c in range(nc):
                acc[4] = controls[:, ints[ib + c]]
                for f in range(n):
                    tx, ty, tz, tw = _column_rotation(floats, qj + c * 4, acc[4, f])
                    acc[0, f], acc[1, f], acc[2, f], acc[3, f] = scalar_quaternion_multiply(
                        tx, ty, tz, tw, acc[0, f], acc[1, f], acc[2, f], acc[3, f])
            for f in range(n):
                write_rotation(joints, f, at, acc[0, f], acc[1, f], acc[2, f], acc[3, f], quaternion, degrees,
                              sequence, s0, s1, s2)


# ---------------------------------------------------------------- Euler -> quaternion of linear rows
# ``LinearGroups.packed`` (quaternion output, riglogic-eval 7.4), built by ``dnarig.rig.stages.joint_groups``:
# ints (int64): [LQ_PARTS] P, [LQ_LODS] L, [LQ_DEGREES] 1: the Euler rows are in degrees,
#   [LQ_SEQUENCE] 0..5; then P + 1 starts of each part's joints in the slot list (relative to it);
#   then the (P, L) joints converted per part and LOD (a prefix of the part's joints); then the slot
#   list: joint * 10 + 3 of each part's joints, in order of first appearance in its rows.
# floats (float32): the three rotation signs.
LQ_PARTS, LQ_LODS, LQ_DEGREES, LQ_SEQUENCE = range(4)
LQ_HEAD = 4


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def linear_to_quaternions(joints, lod, begin, end, ints, floats):  # pragma: no cover - compiled
    """The Euler angles the linear joint groups left in the rotation slots ``x, y, z`` of the
    joints of parts ``[begin, end)`` at ``lod``, replaced by their quaternion ``x, y, z, w``,
    for each frame of ``joints`` (N, J * 10) (a column view is fine)."""
    n_parts = ints[LQ_PARTS]
    n_lods = ints[LQ_LODS]
    degrees = ints[LQ_DEGREES] != 0
    sequence = ints[LQ_SEQUENCE]
    s0 = floats[0]
    s1 = floats[1]
    s2 = floats[2]
    counts = LQ_HEAD + n_parts + 1
    slots = counts + n_parts * n_lods
    to_radians = np.float32(DEG2RAD)
    for f in range(joints.shape[0]):
        for p in range(begin, end):
            first = slots + ints[LQ_HEAD + p]
            for j in range(ints[counts + p * n_lods + lod]):
                at = ints[first + j]
                e0 = joints[f, at]
                e1 = joints[f, at + 1]
                e2 = joints[f, at + 2]
                if degrees:
                    e0, e1, e2 = e0 * to_radians, e1 * to_radians, e2 * to_radians
                x, y, z, w = scalar_euler_to_quaternion(e0, e1, e2, sequence, s0, s1, s2)
                joints[f, at] = x
                joints[f, at + 1] = y
                joints[f, at + 2] = z
                joints[f, at + 3] = w


@numba.njit(cache=True, boundscheck=False, nogil=True)
def reset_joints(joints, attributes):  # pragma: no cover - compiled
    """The joint stage's starting point in ``joints`` (N, J * attributes): zero deltas, and with
    quaternions (10 attributes) every rotation ``w`` 1."""
    for f in range(joints.shape[0]):
        joints[f, :] = np.float32(0)
        if attributes == 10:
            for at in range(6, joints.shape[1], 10):
                joints[f, at] = np.float32(1)
