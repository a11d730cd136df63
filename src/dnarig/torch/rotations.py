"""RigLogic's rotation maths (``riglogic-eval.md`` 12) as differentiable torch functions.

Quaternions are ``(..., 4)`` tensors ``(x, y, z, w)``, Euler angles ``(..., 3)`` in radians;
the formulas, operation order and per-sequence tables are those of :mod:`dnarig.dna.rotations`
(the numpy reference), so float32 results agree with it to the last bits (torch's ``sin``,
``atan2`` and ``acos`` are not glibc's, which moves the last bit now and then).

Gradients: ``fastasin`` is written so that its derivative at 0 is the true one (numpy's form
goes through ``abs``, whose sub-gradient at 0 would be 0); at ``|u| = 1`` (gimbal lock) its
gradient is 0 instead of infinite. ``slerp`` takes the gradient of its linear branch near
parallel quaternions and never evaluates ``acos`` at 1 for the backward pass.
"""

from __future__ import annotations

import math

import torch

from dnarig.dna import libm32
from dnarig.dna.rotations import DEG2RAD, E2Q_SIGNS, EPS32, Q2E_TERMS, RAD2DEG, SEQUENCE_NAMES

from .base import safe_sqrt

__all__ = ["deg2rad", "rad2deg", "euler_to_quaternion", "quaternion_to_euler", "fastasin", "quaternion_multiply",
           "quaternion_normalize", "quaternion_inverse", "slerp_to_identity", "euler_to_matrix",
           "quaternion_matrices"]

_FASTASIN = (0.0066700901, -0.0170881256, 0.0308918810, -0.0501743046, 0.0889789874, -0.2145988016)
_HALF_PI_POLY = 1.5707963050


def deg2rad(x: torch.Tensor) -> torch.Tensor:
    """Degrees to radians with the reference's constant (float32 ``pi/180`` in float32 mode)."""
    return x * (float(DEG2RAD) if x.dtype == torch.float32 else math.pi / 180.0)


def rad2deg(x: torch.Tensor) -> torch.Tensor:
    return x * (float(RAD2DEG) if x.dtype == torch.float32 else 180.0 / math.pi)


def sincos(x: torch.Tensor) -> tuple:
    """``(sin(x), cos(x))``. In float32 the values are those of the C library's ``sinf`` /
    ``cosf`` that the numpy backend reproduces (:mod:`dnarig.dna.libm32`: reduction by pi/2 and
    double polynomials, one rounding), for ``|x| < 120`` (beyond: float64 rounded once); the
    gradients are the exact ``cos(x)`` and ``-sin(x)``."""
    s, c = torch.sin(x), torch.cos(x)
    if x.dtype != torch.float32:
        return s, c
    with torch.no_grad():
        d = x.to(torch.float64)
        n = (torch.trunc(d * libm32.SC_HPI_INV_2P24).to(torch.int64) + 0x800000) >> 24
        r = d - n.to(torch.float64) * libm32.SC_HPI
        r2 = r * r
        sp, cp = libm32.sin_poly(r, r2).to(torch.float32), libm32.cos_poly(r2).to(torch.float32)
        q = n & 3
        odd = (q & 1).bool()
        sin = torch.where(odd, cp, sp) * torch.where(q >= 2, -1.0, 1.0)
        cos = torch.where(odd, sp, cp) * torch.where((q == 1) | (q == 2), -1.0, 1.0)
        tiny = torch.abs(x) < 2.0 ** -12
        sin, cos = torch.where(tiny, x, sin), torch.where(tiny, 1.0, cos)
        far = ~(torch.abs(x) < 120.0)
        sin = torch.where(far, torch.sin(d).to(torch.float32), sin)
        cos = torch.where(far, torch.cos(d).to(torch.float32), cos)
    return s + (sin - s).detach(), c + (cos - c).detach()


def euler_to_quaternion(euler: torch.Tensor, sequence: int = 0, signs=(1, 1, 1)) -> torch.Tensor:
    """``e2q`` (12.1): radians ``(..., 3)`` -> quaternions ``(..., 4)``."""
    half = euler * euler.new_tensor([float(s) for s in signs]) * 0.5
    s, c = sincos(half)
    sx, sy, sz = s.unbind(-1)
    cx, cy, cz = c.unbind(-1)
    sxcy, cxsy, cxcy, sxsy = sx * cy, cx * sy, cx * cy, sx * sy
    a = (sxcy * cz, cxsy * cz, cxcy * sz, cxcy * cz)
    b = (cxsy * sz, sxcy * sz, sxsy * cz, sxsy * sz)
    return torch.stack([a[i] + b[i] if sign > 0 else a[i] - b[i] for i, sign in enumerate(E2Q_SIGNS[sequence])], -1)


def fastasin(u: torch.Tensor) -> torch.Tensor:
    """RigLogic's polynomial ``asin`` (12.3), with a true derivative at 0 (see the module doc)."""
    sign = torch.where(u >= 0, 1.0, -1.0).to(u.dtype)  # a constant: d|u|/du = sign, also at 0
    a = u * sign
    root = safe_sqrt(torch.clamp(1.0 - a, min=0.0))
    p = torch.full_like(a, -0.0012624911)
    for coefficient in _FASTASIN + (_HALF_PI_POLY,):
        p = p * a + coefficient
    p = p * root
    return sign * (_HALF_PI_POLY - p)


def quaternion_to_euler(q: torch.Tensor, sequence: int = 0, signs=(1, 1, 1)) -> torch.Tensor:
    """``q2e`` (12.2): quaternions ``(..., 4)`` (not normalised) -> radians ``(..., 3)``;
    gimbal lock (``|pivot| >= 1``) takes the locked formulas."""
    x, y, z, w = q.unbind(-1)
    x2, y2, z2 = x + x, y + y, z + z
    p = {"xx": x * x2, "xy": x * y2, "xz": x * z2, "yy": y * y2, "yz": y * z2, "zz": z * z2,
         "wx": w * x2, "wy": w * y2, "wz": w * z2}

    def num(term):
        first, sign, second = term
        return p[first] + p[second] if sign > 0 else p[first] - p[second]

    def den(pair):
        return 1.0 - (p[pair[0]] + p[pair[1]])

    pivot_term, middle, negate, normal, locked = Q2E_TERMS[sequence]
    pivot = num(pivot_term)
    lock = ~(torch.abs(pivot) < 1.0)
    out = [None, None, None]
    out[middle] = fastasin(-pivot if negate else pivot)
    for k, (n, d) in normal.items():
        angle = torch.atan2(num(n), den(d))
        formula = locked[k]
        alt = torch.zeros_like(angle) if formula is None else torch.atan2(num(formula[0]), den(formula[1]))
        out[k] = torch.where(lock, alt, angle)
    return torch.stack(out, -1) * q.new_tensor([float(s) for s in signs])


def quaternion_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a ⊗ b`` (broadcasting)."""
    ax, ay, az, aw = a.unbind(-1)
    bx, by, bz, bw = b.unbind(-1)
    return torch.stack([aw * bx + ax * bw + ay * bz - az * by,
                        aw * by + ay * bw + az * bx - ax * bz,
                        aw * bz + az * bw + ax * by - ay * bx,
                        aw * bw - ax * bx - ay * by - az * bz], -1)


def norm2(q: torch.Tensor) -> torch.Tensor:
    """``x*x + y*y + z*z + w*w``, summed left to right as the reference does."""
    x, y, z, w = q.unbind(-1)
    return x * x + y * y + z * z + w * w


def quaternion_normalize(q: torch.Tensor) -> torch.Tensor:
    """``q * (1 / sqrt(|q|^2))``."""
    return q * (1.0 / torch.sqrt(norm2(q)))[..., None]


def quaternion_inverse(q: torch.Tensor) -> torch.Tensor:
    """``conjugate(q) * (1 / |q|^2)`` (the reciprocal taken once, as the reference)."""
    return q * q.new_tensor([-1.0, -1.0, -1.0, 1.0]) * (1.0 / norm2(q))[..., None]


def slerp_to_identity(q1: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """RigLogic's ``slerp(q1, identity, t)`` (12.4), broadcasting ``t`` over ``q1[..., 0]``."""
    c = q1[..., 3]
    flip = c < 0
    c = torch.where(flip, -c, c)
    w2 = torch.where(flip, -1.0, 1.0).to(q1.dtype)  # the identity's w, flipped to the shortest arc
    near = c > 1.0 - float(EPS32)
    th = torch.acos(torch.where(near, torch.full_like(c, 0.5), torch.clamp(c, max=1.0)))
    inv = 1.0 / torch.sin(th)
    t1 = torch.where(near, 1.0 - t, torch.sin((1.0 - t) * th) * inv)
    t2 = torch.where(near, t, torch.sin(t * th) * inv)
    out = q1 * t1[..., None]
    return torch.cat([out[..., :3], (out[..., 3] + w2 * t2)[..., None]], -1)


def _elementary(axis: int, angle: torch.Tensor, sign: float) -> torch.Tensor:
    """Row-vector rotation about one axis (``(..., 3, 3)``), the sine times ``sign``."""
    s, c = sincos(angle)
    s = s * sign
    one, zero = torch.ones_like(angle), torch.zeros_like(angle)
    if axis == 0:
        rows = [[one, zero, zero], [zero, c, s], [zero, -s, c]]
    elif axis == 1:
        rows = [[c, zero, -s], [zero, one, zero], [s, zero, c]]
    else:
        rows = [[c, s, zero], [-s, c, zero], [zero, zero, one]]
    return torch.stack([torch.stack(r, -1) for r in rows], -2)


def matmul3(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """3x3 products accumulated over k = 0, 1, 2 from +0 (the reference's order, as
    :func:`dnarig.dna.rotations.matmul3`; a BLAS product may round differently)."""
    out = a[..., :, 0, None] * b[..., None, 0, :]
    out = out + a[..., :, 1, None] * b[..., None, 1, :]
    return out + a[..., :, 2, None] * b[..., None, 2, :]


def euler_to_matrix(euler: torch.Tensor, sequence: int = 0, signs=(1, 1, 1)) -> torch.Tensor:
    """Radians ``(..., 3)`` -> row-vector rotation matrices ``(..., 3, 3)`` (xyz: ``Rx Ry Rz``),
    as :func:`dnarig.dna.rotations.euler_to_matrix`."""
    r = [_elementary(k, euler[..., k], float(signs[k])) for k in range(3)]
    first, second, third = (r["xyz".index(ch)] for ch in SEQUENCE_NAMES[sequence])
    return matmul3(matmul3(first, second), third)


def quaternion_matrices(q: torch.Tensor) -> torch.Tensor:
    """Column-vector rotation matrices ``(..., 3, 3)`` of quaternions (normalised by ``2/|q|^2``),
    as :func:`dnarig.rig.skeleton.quaternion_matrices`."""
    x, y, z, w = q.unbind(-1)
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    m = torch.stack([1 - (yy + zz), xy - wz, xz + wy, xy + wz, 1 - (xx + zz), yz - wx,
                     xz - wy, yz + wx, 1 - (xx + yy)], -1)
    return m.reshape(q.shape[:-1] + (3, 3))
