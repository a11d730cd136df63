"""Rotation maths exactly as RigLogic does it, in float32, vectorised over leading axes.

Quaternions are ``(..., 4)`` arrays ``(x, y, z, w)``; Euler angles ``(..., 3)`` arrays
``(ex, ey, ez)`` in radians, applied in one of the six sequences (``0 xyz`` ... ``5 zyx``,
intrinsic, row-vector convention) with per-axis signs; rotation matrices ``(..., 3, 3)``
act on row vectors (``v' = v . R``).

The results agree with the reference bit for bit: formulas and operation order follow
``riglogic-eval.md`` 12 (and the reference's matrix code for :func:`euler_to_matrix` /
:func:`matrix_to_euler`), every operation is a float32 one, and the transcendental functions
are :mod:`dnarig.dna.libm32`'s reproductions of the C library's ``sinf``, ``cosf``, ``atan2f``,
``asinf`` and ``acosf`` instead of numpy's, which differ from them in the last bit.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from dnarig.dna.libm32 import acosf, asinf, atan2f, sincosf, sinf

__all__ = ["DEG2RAD", "RAD2DEG", "EPS32", "SEQUENCE_NAMES", "E2Q_SIGNS", "Q2E_TERMS", "euler_to_quaternion", "quaternion_to_euler", "fastasin",
           "euler_to_matrix", "matrix_to_euler", "matmul3", "quaternion_multiply", "quaternion_normalize",
           "quaternion_inverse", "slerp"]

F32 = np.float32
#: degrees -> radians and back, as the reference does it: the double constant rounded to float32
DEG2RAD = F32(math.pi / 180.0)
RAD2DEG = F32(180.0 / math.pi)
EPS32 = F32(2.0 ** -23)
_HALF_PI = F32(0.5) * F32(math.pi)
_ONE = F32(1)

# The per-sequence tables below are public so that other backends (dnarig.torch) build the
# same formulas from them: sequence names by index, the e2q signs and the q2e terms.
SEQUENCE_NAMES = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")

# e2q: each component is  a  +/-  b ; the sign of b per sequence, for x, y, z, w
E2Q_SIGNS = (
    (-1, +1, -1, +1),  # xyz
    (+1, +1, -1, -1),  # xzy
    (-1, +1, +1, -1),  # yxz
    (-1, -1, +1, +1),  # yzx
    (+1, -1, -1, +1),  # zxy
    (+1, -1, +1, -1),  # zyx
)

# q2e, per sequence (riglogic-eval.md 12.2), in terms of the doubled products xx = x*(x+x),
# xy = x*(y+y), ..., wz = w*(z+z): the pivot s = p1 +/- p2, the axis of the middle angle,
# whether it is fastasin(-s) rather than fastasin(s), and for each outer axis the atan2
# arguments ``(num, den)`` with num = p1 +/- p2 and den = 1 - (p3 + p4), once for
# abs(s) < 1 and once for gimbal lock (None: the angle is 0 there).
Q2E_TERMS = (
    (("xz", -1, "wy"), 1, True,
     {0: (("yz", +1, "wx"), ("xx", "yy")), 2: (("xy", +1, "wz"), ("yy", "zz"))},
     {0: None, 2: (("wz", -1, "xy"), ("xx", "zz"))}),
    (("xy", +1, "wz"), 2, False,
     {0: (("wx", -1, "yz"), ("xx", "zz")), 1: (("wy", -1, "xz"), ("yy", "zz"))},
     {0: None, 1: (("xz", +1, "wy"), ("xx", "yy"))}),
    (("yz", +1, "wx"), 0, False,
     {1: (("wy", -1, "xz"), ("xx", "yy")), 2: (("wz", -1, "xy"), ("xx", "zz"))},
     {1: None, 2: (("xy", +1, "wz"), ("yy", "zz"))}),
    (("xy", -1, "wz"), 2, True,
     {0: (("yz", +1, "wx"), ("xx", "zz")), 1: (("xz", +1, "wy"), ("yy", "zz"))},
     {0: (("wx", -1, "yz"), ("xx", "yy")), 1: None}),
    (("yz", -1, "wx"), 0, True,
     {1: (("xz", +1, "wy"), ("xx", "yy")), 2: (("xy", +1, "wz"), ("xx", "zz"))},
     {1: (("wy", -1, "xz"), ("yy", "zz")), 2: None}),
    (("xz", +1, "wy"), 1, False,
     {0: (("wx", -1, "yz"), ("xx", "yy")), 2: (("wz", -1, "xy"), ("yy", "zz"))},
     {0: (("yz", +1, "wx"), ("xx", "zz")), 2: None}),
)


def _f32(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def _sequence(sequence) -> int:
    """The rotation sequence as an int 0..5, or ValueError."""
    if isinstance(sequence, (bool, np.bool_)) or not isinstance(sequence, (int, np.integer)) \
            or not 0 <= int(sequence) <= 5:
        raise ValueError(f"rotation sequence must be 0..5, got {sequence!r}")
    return int(sequence)


def _signs(signs) -> np.ndarray:
    s = _f32(signs)
    if s.shape != (3,):
        raise ValueError(f"rotation signs must be three values, got shape {s.shape}")
    return s


# ============================================================================ Euler <-> quaternion

def euler_to_quaternion(euler, sequence: int = 0, signs: Sequence[float] = (1, 1, 1)) -> np.ndarray:
    """``e2q``: Euler angles in radians ``(..., 3)`` -> unit quaternions ``(..., 4)``.

    The signs are applied first, then the half-angle sines and cosines are combined as in
    ``riglogic-eval.md`` 12.1 (products left to right)."""
    seq = _sequence(sequence)
    half = (_f32(euler) * _signs(signs)) * F32(0.5)
    s, c = sincosf(np.moveaxis(half, -1, 0))          # axis-major, so each row is contiguous
    sx, sy, sz = s
    cx, cy, cz = c
    sxcy, cxsy, cxcy, sxsy = sx * cy, cx * sy, cx * cy, sx * sy
    a = (sxcy * cz, cxsy * cz, cxcy * sz, cxcy * cz)
    b = (cxsy * sz, sxcy * sz, sxsy * cz, sxsy * sz)
    out = np.empty(half.shape[:-1] + (4,), F32)
    for i, sign in enumerate(E2Q_SIGNS[seq]):
        (np.add if sign > 0 else np.subtract)(a[i], b[i], out=out[..., i])
    return out


def fastasin(u) -> np.ndarray:
    """RigLogic's polynomial ``asin`` (error ~1e-7), used for the middle Euler angle (12.3)."""
    u = _f32(u)
    a = np.abs(u)
    root = np.sqrt(np.maximum(F32(1) - a, F32(0)))
    h = F32(1.5707963050)
    p = np.full_like(a, F32(-0.0012624911))
    for coeff in (0.0066700901, -0.0170881256, 0.0308918810, -0.0501743046, 0.0889789874, -0.2145988016, h):
        p = p * a + F32(coeff)
    p = p * root
    return np.where(u >= 0, h - p, p - h)


def quaternion_to_euler(q, sequence: int = 0, signs: Sequence[float] = (1, 1, 1)) -> np.ndarray:
    """``q2e``: quaternions ``(..., 4)`` -> Euler angles in radians ``(..., 3)``.

    The input is not normalised. Where ``abs(pivot) >= 1`` (gimbal lock, or a NaN pivot) one
    outer angle is 0 and the other takes the locked formula (12.2)."""
    seq = _sequence(sequence)
    sg = _signs(signs)
    q = _f32(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    x2, y2, z2 = x + x, y + y, z + z
    p = {"xx": x * x2, "xy": x * y2, "xz": x * z2, "yy": y * y2, "yz": y * z2, "zz": z * z2,
         "wx": w * x2, "wy": w * y2, "wz": w * z2}

    def num(term) -> np.ndarray:
        first, sign, second = term
        return p[first] + p[second] if sign > 0 else p[first] - p[second]

    def den(pair) -> np.ndarray:
        return _ONE - (p[pair[0]] + p[pair[1]])

    pivot_term, middle, negate, normal, locked = Q2E_TERMS[seq]
    pivot = num(pivot_term)
    out = np.empty(q.shape[:-1] + (3,), F32)
    out[..., middle] = fastasin(-pivot if negate else pivot)
    (k1, (n1, d1)), (k2, (n2, d2)) = normal.items()
    angles = atan2f(np.stack([num(n1), num(n2)]), np.stack([den(d1), den(d2)]))   # one call for both
    out[..., k1], out[..., k2] = angles[0], angles[1]
    lock = ~(np.abs(pivot) < _ONE)
    if lock.any():
        for k, formula in locked.items():
            view = out[..., k]
            view[lock] = 0 if formula is None else atan2f(num(formula[0])[lock], den(formula[1])[lock])
    out *= sg
    return out


# ============================================================================ Euler <-> matrix

def matmul3(a, b) -> np.ndarray:
    """float32 3x3 matrix product, broadcast over leading axes. Each entry is accumulated from
    +0 over k = 0, 1, 2 as the reference does (the +0 start decides the sign of zero results)."""
    a, b = _f32(a), _f32(b)
    out = F32(0) + a[..., :, 0, None] * b[..., None, 0, :]
    out = out + a[..., :, 1, None] * b[..., None, 1, :]
    return out + a[..., :, 2, None] * b[..., None, 2, :]


def _elementary(axis: int, angle: np.ndarray, sign: float) -> np.ndarray:
    """Row-vector rotation matrices about one axis; the sine is ``sinf(angle) * sign``."""
    s, c = sincosf(angle)
    s = s * F32(sign)
    m = np.zeros(angle.shape + (3, 3), F32)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[..., axis, axis] = 1
    m[..., i, i] = c
    m[..., j, j] = c
    m[..., i, j] = s
    m[..., j, i] = -s
    return m


def euler_to_matrix(euler, sequence: int = 0, signs: Sequence[float] = (1, 1, 1)) -> np.ndarray:
    """Euler angles in radians ``(..., 3)`` -> rotation matrices ``(..., 3, 3)``: the three
    elementary rotations (each axis' sine times its sign) multiplied in sequence order, so
    xyz is ``Rx . Ry . Rz``."""
    seq = _sequence(sequence)
    e = _f32(euler)
    sg = [float(v) for v in _signs(signs)]
    r = [_elementary(k, e[..., k], sg[k]) for k in range(3)]
    first, second, third = (r["xyz".index(ch)] for ch in SEQUENCE_NAMES[seq])
    return matmul3(matmul3(first, second), third)


def matrix_to_euler(m, sequence: int = 0, signs: Sequence[float] = (1, 1, 1)) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` -> Euler angles in radians ``(..., 3)`` of the given
    sequence, times the signs. Uses ``asinf`` for the middle angle; at +-1 the pivot entry
    (gimbal lock) fixes the middle angle at -+pi/2 and folds the rest into one outer angle."""
    seq = _sequence(sequence)
    m = _f32(m)
    g = lambda i, j: m[..., i, j]  # noqa: E731
    zero = np.zeros(m.shape[:-2], F32)
    up, down = np.full_like(zero, _HALF_PI), np.full_like(zero, -_HALF_PI)
    # per sequence: the pivot entry (sine of the middle angle, up to sign) and the three
    # angles when -1 < pivot < 1, when pivot <= -1 and when pivot >= 1
    if seq == 0:    # xyz
        pivot = g(0, 2)
        normal = (atan2f(g(1, 2), g(2, 2)), asinf(-pivot), atan2f(g(0, 1), g(0, 0)))
        low = (atan2f(-g(2, 1), g(1, 1)), up, zero)
        high = (atan2f(-g(2, 1), g(1, 1)), down, zero)
    elif seq == 1:  # xzy
        pivot = g(0, 1)
        normal = (atan2f(-g(2, 1), g(1, 1)), atan2f(-g(0, 2), g(0, 0)), asinf(pivot))
        low = (-atan2f(g(2, 0), g(2, 2)), zero, down)
        high = (atan2f(g(2, 0), g(2, 2)), zero, up)
    elif seq == 2:  # yxz
        pivot = g(1, 2)
        normal = (asinf(pivot), atan2f(-g(0, 2), g(2, 2)), atan2f(-g(1, 0), g(1, 1)))
        low = (down, -atan2f(g(0, 1), g(0, 0)), zero)
        high = (up, atan2f(g(0, 1), g(0, 0)), zero)
    elif seq == 3:  # yzx
        pivot = g(1, 0)
        normal = (atan2f(g(1, 2), g(1, 1)), atan2f(g(2, 0), g(0, 0)), asinf(-pivot))
        low = (zero, atan2f(-g(0, 2), g(2, 2)), up)
        high = (zero, atan2f(-g(0, 2), g(2, 2)), down)
    elif seq == 4:  # zxy
        pivot = g(2, 1)
        normal = (asinf(-pivot), atan2f(g(2, 0), g(2, 2)), atan2f(g(0, 1), g(1, 1)))
        low = (up, zero, -atan2f(-g(0, 2), g(0, 0)))
        high = (down, zero, atan2f(-g(0, 2), g(0, 0)))
    else:           # zyx
        pivot = g(2, 0)
        normal = (atan2f(-g(2, 1), g(2, 2)), asinf(pivot), atan2f(-g(1, 0), g(0, 0)))
        low = (-atan2f(g(0, 1), g(1, 1)), down, zero)
        high = (atan2f(g(0, 1), g(1, 1)), up, zero)
    out = np.empty(m.shape[:-2] + (3,), F32)
    for k in range(3):
        out[..., k] = np.where(pivot < _ONE, np.where(pivot > -_ONE, normal[k], low[k]), high[k])
    out *= _signs(signs)
    return out


# ============================================================================ quaternion helpers

def quaternion_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a ⊗ b``."""
    a, b = _f32(a), _f32(b)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by + ay * bw + az * bx - ax * bz,
                     aw * bz + az * bw + ax * by - ay * bx,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def _norm2(q: np.ndarray) -> np.ndarray:
    return q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3]


def quaternion_normalize(q) -> np.ndarray:
    """``q * (1 / sqrt(|q|^2))``."""
    q = _f32(q)
    return q * (F32(1) / np.sqrt(_norm2(q)))[..., None]


def quaternion_inverse(q) -> np.ndarray:
    """``conjugate(q) / |q|^2``."""
    q = _f32(q)
    return (q * _f32([-1, -1, -1, 1])) / _norm2(q)[..., None]


def slerp(q1, q2, t) -> np.ndarray:
    """RigLogic's slerp (shortest arc, linear near parallel, not re-normalised), with the C
    library's ``acosf`` and ``sinf``."""
    q1, q2, t = _f32(q1), _f32(q2), _f32(t)
    c = q1[..., 0] * q2[..., 0] + q1[..., 1] * q2[..., 1] + q1[..., 2] * q2[..., 2] + q1[..., 3] * q2[..., 3]
    flip = c < 0
    q = np.where(flip[..., None], -q2, q2)
    c = np.where(flip, -c, c)
    near = c > F32(1) - EPS32
    th = acosf(np.minimum(c, F32(1)))
    st = sinf(th)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = F32(1) / st
        t1 = np.where(near, F32(1) - t, sinf((F32(1) - t) * th) * inv)
        t2 = np.where(near, t, sinf(t * th) * inv)
    return q1 * t1[..., None] + q * t2[..., None]
