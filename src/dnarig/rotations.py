"""Rotation maths exactly as RigLogic does it, in float32, vectorised over leading axes.

Quaternions are ``(..., 4)`` arrays ``(x, y, z, w)``; Euler angles ``(..., 3)`` arrays
``(ex, ey, ez)`` in radians, applied in one of the six sequences (``0 xyz`` ... ``5 zyx``,
intrinsic, row-vector convention) with per-axis signs. Formulas and operation order follow
``riglogic-eval.md`` 12 so that results agree with the reference to the last bits.
"""

from __future__ import annotations

import math

import numpy as np

F32 = np.float32
DEG2RAD = F32(math.pi / 180.0)
RAD2DEG = F32(180.0 / math.pi)
EPS32 = F32(2.0 ** -23)

# e2q: each component is  a  +/-  b ; the sign of b per sequence, for x, y, z, w
_E2Q_SIGNS = np.array([
    [-1, +1, -1, +1],  # xyz
    [+1, +1, -1, -1],  # xzy
    [-1, +1, +1, -1],  # yxz
    [-1, -1, +1, +1],  # yzx
    [+1, -1, -1, +1],  # zxy
    [+1, -1, +1, -1],  # zyx
], np.int8)


def _f32(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def euler_to_quaternion(euler, sequence: int = 0, signs=(1, 1, 1)) -> np.ndarray:
    """``e2q``: Euler angles in radians -> unit quaternion ``(x, y, z, w)``."""
    e = _f32(euler) * _f32(signs)
    half = e * F32(0.5)
    s, c = np.sin(half), np.cos(half)
    sx, sy, sz = s[..., 0], s[..., 1], s[..., 2]
    cx, cy, cz = c[..., 0], c[..., 1], c[..., 2]
    a = (sx * cy * cz, cx * sy * cz, cx * cy * sz, cx * cy * cz)
    b = (cx * sy * sz, sx * cy * sz, sx * sy * cz, sx * sy * sz)
    sign = _E2Q_SIGNS[sequence]
    return np.stack([a[i] + b[i] if sign[i] > 0 else a[i] - b[i] for i in range(4)], axis=-1)


def fastasin(u) -> np.ndarray:
    """RigLogic's polynomial ``asin`` (error ~1e-7), used for the middle Euler angle."""
    u = _f32(u)
    a = np.abs(u)
    root = np.sqrt(np.maximum(F32(1) - a, F32(0)))
    h = F32(1.5707963050)
    p = np.full_like(a, F32(-0.0012624911))
    for coeff in (0.0066700901, -0.0170881256, 0.0308918810, -0.0501743046, 0.0889789874, -0.2145988016, 1.5707963050):
        p = p * a + F32(coeff)
    p = p * root
    return np.where(u >= 0, h - p, p - h)


def quaternion_to_euler(q, sequence: int = 0, signs=(1, 1, 1)) -> np.ndarray:
    """``q2e``: quaternion -> Euler angles in radians (the input is not normalised)."""
    q = _f32(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    one = F32(1)
    x2, y2, z2 = x + x, y + y, z + z
    xx2, xy2, xz2 = x * x2, x * y2, x * z2
    yy2, yz2, zz2 = y * y2, y * z2, z * z2
    wx2, wy2, wz2 = w * x2, w * y2, w * z2
    zero = np.zeros_like(x)
    if sequence == 0:    # xyz
        s = xz2 - wy2
        mid = fastasin(-s)
        lock = np.abs(s) >= one
        ex = np.where(lock, zero, np.arctan2(yz2 + wx2, one - (xx2 + yy2)))
        ez = np.where(lock, np.arctan2(wz2 - xy2, one - (xx2 + zz2)), np.arctan2(xy2 + wz2, one - (yy2 + zz2)))
        out = (ex, mid, ez)
    elif sequence == 1:  # xzy
        s = xy2 + wz2
        mid = fastasin(s)
        lock = np.abs(s) >= one
        ex = np.where(lock, zero, np.arctan2(wx2 - yz2, one - (xx2 + zz2)))
        ey = np.where(lock, np.arctan2(xz2 + wy2, one - (xx2 + yy2)), np.arctan2(wy2 - xz2, one - (yy2 + zz2)))
        out = (ex, ey, mid)
    elif sequence == 2:  # yxz
        s = yz2 + wx2
        mid = fastasin(s)
        lock = np.abs(s) >= one
        ey = np.where(lock, zero, np.arctan2(wy2 - xz2, one - (xx2 + yy2)))
        ez = np.where(lock, np.arctan2(xy2 + wz2, one - (yy2 + zz2)), np.arctan2(wz2 - xy2, one - (xx2 + zz2)))
        out = (mid, ey, ez)
    elif sequence == 3:  # yzx
        s = xy2 - wz2
        mid = fastasin(-s)
        lock = np.abs(s) >= one
        ex = np.where(lock, np.arctan2(wx2 - yz2, one - (xx2 + yy2)), np.arctan2(yz2 + wx2, one - (xx2 + zz2)))
        ey = np.where(lock, zero, np.arctan2(xz2 + wy2, one - (yy2 + zz2)))
        out = (ex, ey, mid)
    elif sequence == 4:  # zxy
        s = yz2 - wx2
        mid = fastasin(-s)
        lock = np.abs(s) >= one
        ey = np.where(lock, np.arctan2(wy2 - xz2, one - (yy2 + zz2)), np.arctan2(xz2 + wy2, one - (xx2 + yy2)))
        ez = np.where(lock, zero, np.arctan2(xy2 + wz2, one - (xx2 + zz2)))
        out = (mid, ey, ez)
    elif sequence == 5:  # zyx
        s = xz2 + wy2
        mid = fastasin(s)
        lock = np.abs(s) >= one
        ex = np.where(lock, np.arctan2(yz2 + wx2, one - (xx2 + zz2)), np.arctan2(wx2 - yz2, one - (xx2 + yy2)))
        ez = np.where(lock, zero, np.arctan2(wz2 - xy2, one - (yy2 + zz2)))
        out = (ex, mid, ez)
    else:
        raise ValueError(f"rotation sequence must be 0..5, got {sequence}")
    return np.stack(out, axis=-1) * _f32(signs)


def quaternion_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a ⊗ b``."""
    a, b = _f32(a), _f32(b)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by + ay * bw + az * bx - ax * bz,
                     aw * bz + az * bw + ax * by - ay * bx,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def quaternion_normalize(q) -> np.ndarray:
    """``q * (1 / sqrt(|q|^2))``."""
    q = _f32(q)
    n2 = q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3]
    return q * (F32(1) / np.sqrt(n2))[..., None]


def quaternion_inverse(q) -> np.ndarray:
    """``conjugate(q) / |q|^2``."""
    q = _f32(q)
    n2 = q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3]
    conj = q * _f32([-1, -1, -1, 1])
    return conj / n2[..., None]


def slerp(q1, q2, t) -> np.ndarray:
    """RigLogic's slerp (shortest arc, linear near parallel, not re-normalised)."""
    q1, q2, t = _f32(q1), _f32(q2), _f32(t)
    c = q1[..., 0] * q2[..., 0] + q1[..., 1] * q2[..., 1] + q1[..., 2] * q2[..., 2] + q1[..., 3] * q2[..., 3]
    flip = c < 0
    q = np.where(flip[..., None], -q2, q2)
    c = np.where(flip, -c, c)
    near = c > F32(1) - EPS32
    th = np.arccos(np.minimum(c, F32(1)))
    st = np.sin(th)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = F32(1) / st
        t1 = np.where(near, F32(1) - t, np.sin((F32(1) - t) * th) * inv)
        t2 = np.where(near, t, np.sin(t * th) * inv)
    return q1 * t1[..., None] + q * t2[..., None]
