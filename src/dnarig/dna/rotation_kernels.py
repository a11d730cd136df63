"""Scalar compiled forms of :mod:`dnarig.dna.rotations` and :mod:`dnarig.dna.libm32`, for the
per-frame numba kernels (twist/swing, quaternion joints, ML joints): the same float32
formulas in the same operation order, one value at a time.

The transcendental functions are the C library's, called from compiled code: numba lowers
``math.sin`` & co. of a float32 to ``sinf`` & co., which is what the reference calls. On
glibc 2.36 x86-64 (what the golden data was made with) they are bit for bit the
reproductions of :mod:`dnarig.dna.libm32` (``tests/dna/test_rotations.py`` checks both against
each other); on another C library they are that library's, as the reference's would be.

Callers compile with ``error_model="numpy"`` (IEEE results for x/0, as the numpy code has):
the small functions are inlined and take the caller's error model.

This module imports numba, so :mod:`dnarig.dna` loads it only where a kernel needs it.
Quaternions are ``(x, y, z, w)`` tuples of float32, Euler angles ``(e0, e1, e2)`` in radians
with a sequence 0..5 (``xyz`` .. ``zyx``) and per-axis float32 signs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dnarig.dna.rotations import E2Q_SIGNS, EPS32, Q2E_TERMS

F32 = np.float32
_ONE = F32(1)
_ZERO = F32(0)
_HALF = F32(0.5)

__all__ = ["scalar_sinf", "scalar_cosf", "scalar_sincosf", "scalar_atanf", "scalar_atan2f", "scalar_asinf",
           "scalar_acosf", "scalar_expf", "scalar_tanhf", "scalar_fastasin", "scalar_quaternion_multiply",
           "scalar_quaternion_normalize", "scalar_euler_to_quaternion", "scalar_quaternion_to_euler",
           "scalar_slerp"]

_JIT = dict(cache=True, nogil=True, error_model="numpy")


# ---------------------------------------------------------------------- the C library's float32 functions

@njit(inline="always", **_JIT)
def scalar_sinf(x):  # pragma: no cover - compiled
    """``sinf(x)``."""
    return math.sin(x)


@njit(inline="always", **_JIT)
def scalar_cosf(x):  # pragma: no cover - compiled
    """``cosf(x)``."""
    return math.cos(x)


@njit(inline="always", **_JIT)
def scalar_sincosf(x):  # pragma: no cover - compiled
    """``(sinf(x), cosf(x))``."""
    return math.sin(x), math.cos(x)


@njit(inline="always", **_JIT)
def scalar_atanf(x):  # pragma: no cover - compiled
    """``atanf(x)``."""
    return math.atan(x)


@njit(inline="always", **_JIT)
def scalar_atan2f(y, x):  # pragma: no cover - compiled
    """``atan2f(y, x)``."""
    return math.atan2(y, x)


@njit(inline="always", **_JIT)
def scalar_asinf(x):  # pragma: no cover - compiled
    """``asinf(x)``."""
    return math.asin(x)


@njit(inline="always", **_JIT)
def scalar_acosf(x):  # pragma: no cover - compiled
    """``acosf(x)``."""
    return math.acos(x)


@njit(inline="always", **_JIT)
def scalar_expf(x):  # pragma: no cover - compiled
    """``expf(x)``."""
    return math.exp(x)


@njit(inline="always", **_JIT)
def scalar_tanhf(x):  # pragma: no cover - compiled
    """``tanhf(x)``."""
    return math.tanh(x)


# ---------------------------------------------------------------------- rotations

_FASTASIN = tuple(F32(c) for c in (0.0066700901, -0.0170881256, 0.0308918810, -0.0501743046, 0.0889789874,
                                   -0.2145988016, 1.5707963050))
_FASTASIN_0 = F32(-0.0012624911)
_FASTASIN_H = F32(1.5707963050)


@njit(**_JIT)
def scalar_fastasin(u):  # pragma: no cover - compiled
    """:func:`~dnarig.dna.rotations.fastasin`: RigLogic's polynomial ``asin``."""
    a = abs(u)
    t = _ONE - a
    if t < _ZERO:  # np.maximum(t, 0): NaN stays NaN
        t = _ZERO
    root = math.sqrt(t)
    p = _FASTASIN_0
    for c in _FASTASIN:
        p = p * a + c
    p = p * root
    return _FASTASIN_H - p if u >= _ZERO else p - _FASTASIN_H


@njit(inline="always", **_JIT)
def scalar_quaternion_multiply(ax, ay, az, aw, bx, by, bz, bw):  # pragma: no cover - compiled
    """Hamilton product ``a ⊗ b``."""
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by + ay * bw + az * bx - ax * bz,
            aw * bz + az * bw + ax * by - ay * bx,
            aw * bw - ax * bx - ay * by - az * bz)


@njit(inline="always", **_JIT)
def scalar_quaternion_normalize(x, y, z, w):  # pragma: no cover - compiled
    """``q * (1 / sqrt(|q|^2))``."""
    inv = _ONE / math.sqrt(x * x + y * y + z * z + w * w)
    return x * inv, y * inv, z * inv, w * inv


#: E2Q_SIGNS as a (6, 4) table
_E2Q = np.array(E2Q_SIGNS, np.int64)


@njit(**_JIT)
def scalar_euler_to_quaternion(e0, e1, e2, sequence, s0, s1, s2):  # pragma: no cover - compiled
    """:func:`~dnarig.dna.rotations.euler_to_quaternion` of one rotation."""
    sx, cx = scalar_sincosf((e0 * s0) * _HALF)
    sy, cy = scalar_sincosf((e1 * s1) * _HALF)
    sz, cz = scalar_sincosf((e2 * s2) * _HALF)
    sxcy, cxsy, cxcy, sxsy = sx * cy, cx * sy, cx * cy, sx * sy
    a0, a1, a2, a3 = sxcy * cz, cxsy * cz, cxcy * sz, cxcy * cz
    b0, b1, b2, b3 = cxsy * sz, sxcy * sz, sxsy * cz, sxsy * sz
    g = _E2Q[sequence]
    return (a0 + b0 if g[0] > 0 else a0 - b0, a1 + b1 if g[1] > 0 else a1 - b1,
            a2 + b2 if g[2] > 0 else a2 - b2, a3 + b3 if g[3] > 0 else a3 - b3)


_PRODUCTS = ("xx", "xy", "xz", "yy", "yz", "zz", "wx", "wy", "wz")


def _q2e_table() -> np.ndarray:
    """Q2E_TERMS as a (6, 29) int table of product indices (into ``_PRODUCTS``) and signs."""
    rows = []
    for (p1, sign, p2), middle, negate, normal, locked in Q2E_TERMS:
        row = [_PRODUCTS.index(p1), sign, _PRODUCTS.index(p2), middle, int(negate)]
        for k, ((n1, ns, n2), (d1, d2)) in normal.items():
            row += [k, _PRODUCTS.index(n1), ns, _PRODUCTS.index(n2), _PRODUCTS.index(d1), _PRODUCTS.index(d2)]
            lock = locked[k]
            if lock is None:
                row += [0, 0, 1, 0, 0, 0]
            else:
                (m1, ms, m2), (e1, e2) = lock
                row += [1, _PRODUCTS.index(m1), ms, _PRODUCTS.index(m2), _PRODUCTS.index(e1), _PRODUCTS.index(e2)]
        rows.append(row)
    return np.array(rows, np.int64)


#: per sequence: pivot (p, sign, q), middle axis, negate; then per outer axis: the axis, the
#: normal formula (num p, sign, q; den 1 - (d1 + d2)), locked (1 formula / 0 zero; p, sign, q, d1, d2)
_Q2E = _q2e_table()


@njit(inline="always", **_JIT)
def _term(p, first, sign, second):  # pragma: no cover - compiled
    return p[first] + p[second] if sign > 0 else p[first] - p[second]


@njit(inline="always", **_JIT)
def _pick(axis, middle, m, k1, a1, a2):  # pragma: no cover - compiled
    """The angle of ``axis``: ``m`` on the middle axis, ``a1`` on ``k1``, else ``a2``."""
    return m if axis == middle else (a1 if axis == k1 else a2)


@njit(inline="always", **_JIT)
def _outer(p, t, at, lock):  # pragma: no cover - compiled
    """The outer angle described at ``t[at:at + 12]``: its normal formula, or when ``lock`` its
    locked formula (or 0)."""
    if not lock:
        return scalar_atan2f(_term(p, t[at + 1], t[at + 2], t[at + 3]), _ONE - (p[t[at + 4]] + p[t[at + 5]]))
    if t[at + 6]:
        return scalar_atan2f(_term(p, t[at + 7], t[at + 8], t[at + 9]), _ONE - (p[t[at + 10]] + p[t[at + 11]]))
    return _ZERO


@njit(**_JIT)
def scalar_quaternion_to_euler(x, y, z, w, sequence, s0, s1, s2):  # pragma: no cover - compiled
    """:func:`~dnarig.dna.rotations.quaternion_to_euler` of one rotation (not normalised;
    gimbal lock or a NaN pivot takes the locked formulas)."""
    x2, y2, z2 = x + x, y + y, z + z
    p = (x * x2, x * y2, x * z2, y * y2, y * z2, z * z2, w * x2, w * y2, w * z2)
    t = _Q2E[sequence]
    pivot = _term(p, t[0], t[1], t[2])
    middle = scalar_fastasin(-pivot if t[4] else pivot)
    lock = not abs(pivot) < _ONE
    a1, a2 = _outer(p, t, 5, lock), _outer(p, t, 17, lock)
    m, k1 = t[3], t[5]
    return (_pick(0, m, middle, k1, a1, a2) * s0, _pick(1, m, middle, k1, a1, a2) * s1,
            _pick(2, m, middle, k1, a1, a2) * s2)


@njit(**_JIT)
def scalar_slerp(ax, ay, az, aw, bx, by, bz, bw, t):  # pragma: no cover - compiled
    """:func:`~dnarig.dna.rotations.slerp` of one pair: shortest arc, linear near parallel."""
    c = ax * bx + ay * by + az * bz + aw * bw
    if c < _ZERO:
        bx, by, bz, bw, c = -bx, -by, -bz, -bw, -c
    th = scalar_acosf(_ONE if c > _ONE else c)
    if c > _ONE - EPS32:
        t1, t2 = _ONE - t, t
    else:
        inv = _ONE / scalar_sinf(th)
        t1, t2 = scalar_sinf((_ONE - t) * th) * inv, scalar_sinf(t * th) * inv
    return ax * t1 + bx * t2, ay * t1 + by * t2, az * t1 + bz * t2, aw * t1 + bw * t2
