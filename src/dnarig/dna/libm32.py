"""The C library's single-precision maths functions, reproduced bit for bit in numpy.

The reference RigLogic evaluates in float32 and calls ``sinf``, ``cosf``, ``atan2f``,
``asinf`` and ``acosf`` from the C library. Those are not always correctly rounded, and
numpy's ``np.sin`` & co. use other algorithms, so the two disagree in the last bit for a
noticeable share of inputs (about a third of ``acos`` arguments in [-1, 1], for instance).
This module repeats the glibc 2.36 x86-64 algorithms the golden data was made with:

* ``sinf`` / ``cosf`` / ``sincosf``: the argument is widened to double, reduced by
  multiples of pi/2 (with a 192-bit 4/pi table from 120 on) and fed to double-precision
  polynomials, then rounded once to float32;
* ``atanf`` / ``atan2f`` / ``asinf`` / ``acosf``: the single-precision fdlibm algorithms
  (``asinf`` with glibc's minimax polynomial), every step a float32 operation.

Every function takes array-likes, broadcasts like a numpy ufunc, returns float32 arrays of
the input shape and handles zeros (with their sign), subnormals, infinities and NaN as the
C functions do. They are vectorised, but each is a few dozen numpy passes, so they are
tens of times slower than the numpy ufuncs (some 15-30 ns against under 1 ns per value); use
them where agreement with the reference to the bit matters.

For other array backends (:mod:`dnarig.torch`) the pieces of ``sinf``/``cosf`` are public too:
the reduction constants ``SC_HPI`` (pi/2) and ``SC_HPI_INV_2P24`` (2/pi * 2^24) and the
double-precision polynomials :func:`sin_poly` / :func:`cos_poly`, written with operators
only so that they run on any float64 array type, in glibc's order.
"""

from __future__ import annotations

import decimal
from typing import Optional

import numpy as np

__all__ = ["sinf", "cosf", "sincosf", "atanf", "atan2f", "asinf", "acosf", "sin_poly", "cos_poly", "SC_HPI",
           "SC_HPI_INV_2P24"]

F32 = np.float32
F64 = np.float64
_U64 = np.uint64


def _bits_to_f32(bits) -> np.ndarray:
    return np.asarray(bits, np.uint32).view(F32)


def _flat32(x) -> tuple:
    """(shape, contiguous 1-D float32 copy-or-view) of ``x``."""
    a = np.asarray(x, F32)
    return a.shape, np.ascontiguousarray(a).reshape(-1)


#: elements per pass: keeps the temporaries small (cache-resident, no fresh pages per array)
_CHUNK = 8192


def _chunked(fn, *arrays: np.ndarray) -> np.ndarray:
    """``fn`` applied to 1-D arrays ``_CHUNK`` elements at a time, results joined."""
    size = len(arrays[0])
    if size <= _CHUNK:
        return fn(*arrays)
    return np.concatenate([fn(*(a[lo:lo + _CHUNK] for a in arrays)) for lo in range(0, size, _CHUNK)])


# ============================================================================ sinf / cosf

SC_HPI_INV_2P24 = float.fromhex("0x1.45f306dc9c883p+23")  # 2/pi * 2^24
SC_HPI = float.fromhex("0x1.921fb54442d18p+0")            # pi/2
_SC_C0, _SC_C1, _SC_C2, _SC_C3, _SC_C4 = (float.fromhex(h) for h in (
    "0x1p0", "-0x1.ffffffd0c621cp-2", "0x1.55553e1068f19p-5", "-0x1.6c087e89a359dp-10",
    "0x1.99343027bf8c3p-16"))
_SC_S1, _SC_S2, _SC_S3 = (float.fromhex(h) for h in (
    "-0x1.555545995a603p-3", "0x1.1107605230bc4p-7", "-0x1.994eb3774cf24p-13"))
_SC_2PI_2M64 = float.fromhex("0x1.921fb54442d18p-62")     # 2pi * 2^-64
# 4/pi in 192 bits, one 32-bit window per byte offset (glibc's __inv_pio4)
_SC_INV_PIO4 = np.array([
    0xa2, 0xa2f9, 0xa2f983, 0xa2f9836e, 0xf9836e4e, 0x836e4e44, 0x6e4e4415, 0x4e441529,
    0x441529fc, 0x1529fc27, 0x29fc2757, 0xfc2757d1, 0x2757d1f5, 0x57d1f534, 0xd1f534dd, 0xf534ddc0,
    0x34ddc0db, 0xddc0db62, 0xc0db6295, 0xdb629599, 0x6295993c, 0x95993c43, 0x993c4390, 0x3c439041,
], _U64)


def sin_poly(x: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """sin(x) for |x| <= pi/4 in double: ``(x + x^3 s1) + x^5 (s2 + x^2 s3)``, glibc's order.

    An odd function to the bit (negating x negates every intermediate)."""
    x3 = x * x2
    head = x3 * _SC_S1
    head += x
    tail = x2 * _SC_S3
    tail += _SC_S2
    x3 *= x2
    tail *= x3
    tail += head
    return tail


def cos_poly(x2: np.ndarray) -> np.ndarray:
    """cos(x) for |x| <= pi/4 in double, from x^2: ``((c0 + x^2 c1) + x^4 c2) + x^6 (c3 + x^2 c4)``."""
    x4 = x2 * x2
    head = x2 * _SC_C1
    head += _SC_C0
    mid = x4 * _SC_C2
    head += mid
    tail = x2 * _SC_C4
    tail += _SC_C3
    x4 *= x2
    tail *= x4
    tail += head
    return tail


def _reduce_large(bits: np.ndarray) -> tuple:
    """Exact reduction of finite |x| >= 120 with the 4/pi table: (remainder in double, n)."""
    xi = bits.astype(_U64)
    at = ((xi >> _U64(26)) & _U64(15)).astype(np.int64)
    mant = ((xi & _U64(0xFFFFFF)) | _U64(0x800000)) << ((xi >> _U64(23)) & _U64(7))
    lo = (mant * _SC_INV_PIO4[at]) & _U64(0xFFFFFFFF)
    mid = mant * _SC_INV_PIO4[at + 4]
    hi = mant * _SC_INV_PIO4[at + 8]
    acc = ((hi >> _U64(32)) | (lo << _U64(32))) + mid
    n = (acc + _U64(1 << 61)) >> _U64(62)
    acc = acc - (n << _U64(62))
    return acc.view(np.int64).astype(F64) * _SC_2PI_2M64, n.astype(np.int64)


# Results per quadrant n & 3, from S = sin_poly(r) and C = cos_poly(r) of the remainder r:
# sin = S, C, -S, -C and cos = C, -S, -C, S (glibc's sign table and negated cosine table,
# applied after rounding, which commutes with negation)
_SIN_SIGN = np.array([1, 1, -1, -1], F32)
_COS_SIGN = np.array([1, -1, -1, 1], F32)
_GLIBC_SIGN = np.array([1, -1, -1, 1], F32)        # sign of the reduced argument per quadrant
_GLIBC_COS_NEG = np.array([1, 1, -1, -1], F32)     # the negated cosine table in quadrants 2, 3


def _sincos(y, want_sin: bool, want_cos: bool) -> tuple:
    """(sinf(y) or None, cosf(y) or None), sharing the argument reduction."""
    shape, y = _flat32(y)
    sin = np.empty(y.shape, F32) if want_sin else None
    cos = np.empty(y.shape, F32) if want_cos else None
    for lo in range(0, len(y), _CHUNK):
        part = slice(lo, lo + _CHUNK)
        _sincos_part(y[part], None if sin is None else sin[part], None if cos is None else cos[part])
    return (None if sin is None else sin.reshape(shape)), (None if cos is None else cos.reshape(shape))


def _sincos_part(y: np.ndarray, sin: Optional[np.ndarray], cos: Optional[np.ndarray]) -> None:
    """Fill ``sin`` / ``cos`` (either may be None) for one 1-D chunk ``y``."""
    top = (y.view(np.uint32) >> 20) & 0x7FF                 # exponent and 3 mantissa bits, no sign
    with np.errstate(all="ignore"):
        # |y| < 120: n = nearest multiple of pi/2 (0 below pi/4, so that range needs no
        # branch); larger and non-finite inputs give garbage here and are redone below
        x = y.astype(F64)
        n = np.trunc(x * SC_HPI_INV_2P24).astype(np.int64)
        n += 0x800000
        n >>= 24
        r = n * SC_HPI
        np.subtract(x, r, out=r)
        r2 = r * r
        s_poly = sin_poly(r, r2).astype(F32)
        c_poly = cos_poly(r2).astype(F32)
        q = n & 3
        odd = (q & 1).astype(bool)
        if sin is not None:
            np.multiply(np.where(odd, c_poly, s_poly), _SIN_SIGN[q], out=sin)
        if cos is not None:
            np.multiply(np.where(odd, s_poly, c_poly), _COS_SIGN[q], out=cos)
        tiny = top < 0x398                                   # |y| < 2^-12: sin y = y, cos y = 1
        if tiny.any():
            if sin is not None:
                sin[tiny] = y[tiny]
            if cos is not None:
                cos[tiny] = 1
        far = top >= 0x42F                                   # |y| >= 120, infinities and NaN
        if far.any():
            finite = top[far] < 0x7F8
            bits = y.view(np.uint32)[far][finite]
            rf, nf = _reduce_large(bits)
            # the input's sign enters the quadrant of the signs, not the choice of polynomial
            t = (nf + (bits >> 31).astype(np.int64)) & 3
            rf2 = rf * rf
            sf = sin_poly(rf, rf2).astype(F32) * _GLIBC_SIGN[t]
            cf = cos_poly(rf2).astype(F32) * _GLIBC_COS_NEG[t]
            oddf = (nf & 1).astype(bool)
            sf, cf = np.where(oddf, cf, sf), np.where(oddf, sf, cf)
            for out, value in ((sin, sf), (cos, cf)):
                if out is not None:
                    sub = np.full(len(finite), np.nan, F32)
                    sub[finite] = value
                    out[far] = sub


def sinf(x) -> np.ndarray:
    """glibc's ``sinf``: the float32 sine, bit for bit."""
    return _sincos(x, True, False)[0]


def cosf(x) -> np.ndarray:
    """glibc's ``cosf``: the float32 cosine, bit for bit."""
    return _sincos(x, False, True)[1]


def sincosf(x) -> tuple:
    """``(sinf(x), cosf(x))`` with one shared argument reduction (same bits as the two calls)."""
    return _sincos(x, True, True)


# ============================================================================ atanf / atan2f

# fdlibm reduces |x| >= 7/16 to t = (2|x|-1)/(2+|x|), (|x|-1)/(|x|+1), (|x|-1.5)/(1+1.5|x|) or
# -1/|x| and adds atan(0.5), atan(1), atan(1.5) or atan(inf) (split into float32 high and low
# parts). Segment 0 (|x| < 7/16) is written as t = (1|x| - 0)/(1 + 0|x|) = |x| with a zero
# offset, which reproduces fdlibm's |x| - |x| p(x^2) exactly; the sign is put back at the end
# (atanf is odd to the bit).
_AT_BOUNDS = (0x3EE00000, 0x3F300000, 0x3F980000, 0x401C0000)     # 7/16, 11/16, 19/16, 39/16
_AT_A = np.array([1, 2, 1, 1, 0], F32)
_AT_B = np.array([0, 1, 1, 1.5, 1], F32)
_AT_C = np.array([1, 2, 1, 1, 0], F32)
_AT_D = np.array([0, 1, 1, 1.5, 1], F32)
_AT_HI = np.concatenate([[F32(0)], _bits_to_f32([0x3EED6338, 0x3F490FDA, 0x3F7B985E, 0x3FC90FDA])])
_AT_LO = np.concatenate([[F32(0)], _bits_to_f32([0x31AC3769, 0x33222168, 0x33140FB4, 0x33A22168])])
_AT_POLY = tuple(_bits_to_f32([0x3EAAAAAB, 0xBE4CCCCD, 0x3E124925, 0xBDE38E38, 0x3DBA2E6E, 0xBD9D8795,
                               0x3D886B35, 0xBD6EF16B, 0x3D4BDA59, 0xBD15A221, 0x3C8569D7]))
_AT_HUGE = _AT_HI[4] + _AT_LO[4]                      # atanf(x) for |x| >= 2^25
_PI_4 = _bits_to_f32(0x3F490FDB)
_PI_2 = _bits_to_f32(0x3FC90FDB)
_PI = _bits_to_f32(0x40490FDB)
_PI_LO = _bits_to_f32(0xB3BBBD2E)


def _atanf_flat(x: np.ndarray) -> np.ndarray:
    """fdlibm ``atanf`` on a 1-D float32 array."""
    ix = x.view(np.int32) & 0x7FFFFFFF
    with np.errstate(all="ignore"):
        seg = (ix >= _AT_BOUNDS[0]).astype(np.intp)
        for bound in _AT_BOUNDS[1:]:
            seg += ix >= bound
        a = np.abs(x)
        t = (_AT_A.take(seg) * a - _AT_B.take(seg)) / (_AT_C.take(seg) + _AT_D.take(seg) * a)
        z = t * t
        w = z * z
        c = _AT_POLY
        odd = z * (c[0] + w * (c[2] + w * (c[4] + w * (c[6] + w * (c[8] + w * c[10])))))
        even = w * (c[1] + w * (c[3] + w * (c[5] + w * (c[7] + w * c[9]))))
        tail = t * (odd + even)
        out = _AT_HI.take(seg) - ((tail - _AT_LO.take(seg)) - t)
        out = np.copysign(out, x)
        edge = ix >= 0x4C000000                           # |x| >= 2^25 (infinities, NaN)
        if edge.any():
            out = np.where(edge, np.copysign(_AT_HUGE, x), out)
            out = np.where(ix > 0x7F800000, x + x, out)
    return out


def atanf(x) -> np.ndarray:
    """glibc's ``atanf`` (single-precision fdlibm), bit for bit."""
    shape, x = _flat32(x)
    return _chunked(_atanf_flat, x).reshape(shape)


def atan2f(y, x) -> np.ndarray:
    """glibc's ``atan2f`` (single-precision fdlibm), bit for bit, zeros' signs included."""
    y, x = np.broadcast_arrays(np.asarray(y, F32), np.asarray(x, F32))
    shape = y.shape
    y, x = np.ascontiguousarray(y).reshape(-1), np.ascontiguousarray(x).reshape(-1)
    return _chunked(_atan2f_flat, y, x).reshape(shape)


def _atan2f_flat(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """fdlibm ``atan2f`` on 1-D float32 arrays: atan(|y/x|) moved to the quadrant.

    fdlibm returns ``atanf(y)`` for x == 1; the general path gives the same bits there
    (atanf is odd, and both forms of +-pi/2 round to the same float32)."""
    hx, hy = x.view(np.int32), y.view(np.int32)
    ix, iy = hx & 0x7FFFFFFF, hy & 0x7FFFFFFF
    neg_x = hx < 0
    with np.errstate(all="ignore"):
        z = _atanf_flat(np.abs(y / x))
        exp_gap = iy - ix                                 # binary exponent difference, times 2^23
        steep, shallow = exp_gap > (60 << 23) + 0x7FFFFF, exp_gap < -(60 << 23)
        if steep.any() or shallow.any():                  # |y/x| > 2^60, or tiny with x < 0
            z = np.where(steep, _PI_2 + F32(0.5) * _PI_LO, np.where(shallow & neg_x, F32(0), z))
        # x < 0: pi - (z - pi_lo), negated for y < 0, which is fdlibm's (z - pi_lo) - pi
        out = np.copysign(np.where(neg_x, _PI - (z - _PI_LO), z), y)
        special = (np.minimum(ix, iy) == 0) | (np.maximum(ix, iy) >= 0x7F800000)
        if special.any():
            out[special] = _atan2f_special(y[special], x[special])
    return out


def _atan2f_special(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """atan2f where a zero, an infinity or a NaN is involved."""
    hx, hy = x.view(np.int32), y.view(np.int32)
    ix, iy = hx & 0x7FFFFFFF, hy & 0x7FFFFFFF
    neg_x = hx < 0
    x_inf, y_inf = ix == 0x7F800000, iy == 0x7F800000
    out = np.full(len(x), _PI_2)                          # x == 0, or y infinite and x finite
    out = np.where(x_inf, np.where(y_inf, np.where(neg_x, F32(3) * _PI_4, _PI_4),
                                   np.where(neg_x, _PI, F32(0))), out)
    out = np.where(iy == 0, np.where(neg_x, _PI, F32(0)), out)     # atan2(+-0, x): +-0 or +-pi
    out = np.copysign(out, y).astype(F32)
    return np.where((ix > 0x7F800000) | (iy > 0x7F800000), x + y, out)


# ============================================================================ asinf / acosf

_AS_PIO2_HI = F32(1.57079637050628662109375)
_AS_PIO2_LO = F32(-4.37113900018624283e-8)
_AS_PIO4_HI = F32(0.785398185253143310546875)
_AS_POLY = (F32(1.666675248e-1), F32(7.495297643e-2), F32(4.547037598e-2), F32(2.417951451e-2),
            F32(4.216630880e-2))


def _asin_poly(t: np.ndarray) -> np.ndarray:
    p = _AS_POLY
    return t * (p[0] + t * (p[1] + t * (p[2] + t * (p[3] + t * p[4]))))


def asinf(x) -> np.ndarray:
    """glibc's ``asinf`` (fdlibm with a minimax polynomial), bit for bit; NaN outside [-1, 1]."""
    shape, x = _flat32(x)
    return _chunked(_asinf_flat, x).reshape(shape)


def _asinf_flat(x: np.ndarray) -> np.ndarray:
    hx = x.view(np.int32)
    ix = hx & 0x7FFFFFFF
    one, half, two = F32(1), F32(0.5), F32(2)
    with np.errstate(all="ignore"):
        inner = x + x * _asin_poly(x * x)                                  # |x| < 0.5
        inner = np.where(ix < 0x32000000, x, inner)                        # |x| < 2^-27
        t = (one - np.abs(x)) * half
        p = _asin_poly(t)
        s = np.sqrt(t)
        steep = _AS_PIO2_HI - (two * (s + s * p) - _AS_PIO2_LO)            # |x| >= 0.975
        s_hi = (s.view(np.int32) & np.int32(-4096)).view(F32)
        corr = (t - s_hi * s_hi) / (s + s_hi)
        flat = _AS_PIO4_HI - ((two * s * p - (_AS_PIO2_LO - two * corr)) - (_AS_PIO4_HI - two * s_hi))
        outer = np.where(ix >= 0x3F79999A, steep, flat)
        out = np.where(ix < 0x3F000000, inner, np.where(hx > 0, outer, -outer))
        out = np.where(ix == 0x3F800000, x * _AS_PIO2_HI + x * _AS_PIO2_LO, out)
        out = np.where(ix > 0x3F800000, (x - x) / (x - x), out)
    return out


_AC_PI = _bits_to_f32(0x40490FDA)
_AC_PIO2_HI = _bits_to_f32(0x3FC90FDA)
_AC_PIO2_LO = _bits_to_f32(0x33A22168)
_AC_P = tuple(_bits_to_f32([0x3E2AAAAB, 0xBEA6B090, 0x3E4E0AA8, 0xBD241146, 0x3A4F7F04, 0x3811EF08]))
_AC_Q = tuple(_bits_to_f32([0xC019D139, 0x4001572D, 0xBF303361, 0x3D9DC62E]))


def _acos_ratio(z: np.ndarray) -> np.ndarray:
    """fdlibm's rational approximation p(z)/q(z) shared by the three ranges."""
    p, q = _AC_P, _AC_Q
    num = z * (p[0] + z * (p[1] + z * (p[2] + z * (p[3] + z * (p[4] + z * p[5])))))
    den = F32(1) + z * (q[0] + z * (q[1] + z * (q[2] + z * q[3])))
    return num / den


def acosf(x) -> np.ndarray:
    """glibc's ``acosf`` (single-precision fdlibm), bit for bit; NaN outside [-1, 1]."""
    shape, x = _flat32(x)
    return _chunked(_acosf_flat, x).reshape(shape)


def _acosf_flat(x: np.ndarray) -> np.ndarray:
    hx = x.view(np.int32)
    ix = hx & 0x7FFFFFFF
    one, half, two = F32(1), F32(0.5), F32(2)
    with np.errstate(all="ignore"):
        small = _AC_PIO2_HI - (x - (_AC_PIO2_LO - x * _acos_ratio(x * x)))   # |x| < 0.5
        small = np.where(ix <= 0x32800000, _AC_PIO2_HI + _AC_PIO2_LO, small)  # |x| <= 2^-26
        z = (one - np.abs(x)) * half
        s = np.sqrt(z)
        r = _acos_ratio(z)
        negative = _AC_PI - two * (s + (r * s - _AC_PIO2_LO))                # x <= -0.5
        df = (s.view(np.int32) & np.int32(-4096)).view(F32)
        c = (z - df * df) / (s + df)
        positive = two * (df + (r * s + c))                                  # x >= 0.5
        out = np.where(ix < 0x3F000000, small, np.where(hx < 0, negative, positive))
        out = np.where(ix == 0x3F800000, np.where(hx > 0, F32(0), _AC_PI + two * _AC_PIO2_LO), out)
        out = np.where(ix > 0x3F800000, (x - x) / (x - x), out)
    return out


# ---------------------------------------------------------------------- exp, expm1, tanh
# The reference applies ``std::tanh`` and ``std::exp`` to float32 values, i.e. glibc's
# ``tanhf`` and ``expf``. numpy's float32 versions (and correctly rounded float64 ones) differ
# from those in the last bit for a few percent of the arguments, so the two algorithms of
# glibc 2.36 are repeated here: ``expf`` evaluates in double with a 32-entry table of 2^(i/32),
# ``tanhf`` is the fdlibm one on top of fdlibm's float ``expm1f``. Both agree bit for bit with
# the C library on large random samples (see tests/test_ml.py); RigLogic's ML activations use them.

_U32 = np.uint32
_EXP_N = 32
_EXP_SHIFT = float.fromhex("0x1.8p+52")
_EXP_INVLN2N = float.fromhex("0x1.71547652b82fep+0") * _EXP_N
_EXP_POLY = (float.fromhex("0x1.c6af84b912394p-5") / _EXP_N ** 3, float.fromhex("0x1.ebfce50fac4f3p-3") / _EXP_N ** 2,
             float.fromhex("0x1.62e42ff0c52d6p-1") / _EXP_N)
_EXP_HI = F32(float.fromhex("0x1.62e42ep6"))  # above: overflow to +inf
_EXP_LO = F32(float.fromhex("-0x1.9fe368p6"))  # below: underflow to 0


def _exp_table() -> np.ndarray:
    """``bits(2^(i/32)) - (i << 47)`` with 2^(i/32) correctly rounded to double."""
    ctx = decimal.Context(prec=60)
    ln2 = ctx.ln(decimal.Decimal(2))
    bits = [int(np.float64(float(ctx.exp(ctx.multiply(decimal.Decimal(i) / _EXP_N, ln2)))).view(np.uint64))
            for i in range(_EXP_N)]
    return np.array([(b - (i << 47)) % (1 << 64) for i, b in enumerate(bits)], np.uint64)


_EXP_TABLE = _exp_table()


def expf(x: np.ndarray) -> np.ndarray:
    """glibc's ``expf`` (float32 in and out)."""
    x = np.asarray(x, F32)
    c0, c1, c2 = _EXP_POLY
    with np.errstate(all="ignore"):
        z = _EXP_INVLN2N * x.astype(np.float64)
        kd = z + _EXP_SHIFT  # rounds z to an integer held in the low mantissa bits
        ki = kd.view(np.uint64)
        r = z - (kd - _EXP_SHIFT)
        scale = (_EXP_TABLE[ki % np.uint64(_EXP_N)] + (ki << np.uint64(47))).view(np.float64)
        y = (c0 * r + c1) * (r * r) + (c2 * r + 1.0)
        out = (y * scale).astype(F32)
    out = np.where(x > _EXP_HI, F32(np.inf), out)
    out = np.where(x < _EXP_LO, F32(0), out)
    return np.where(np.isnan(x), x, out)


def _f32_bits(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, F32).view(_U32)


def _bits_f32(b: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(b, np.int64) & 0xFFFFFFFF).astype(_U32).view(F32)


def expm1f(x: np.ndarray) -> np.ndarray:
    """fdlibm's float ``expm1f`` as glibc 2.36 has it (float32 in and out)."""
    x = np.ascontiguousarray(x, F32)
    shape, x = x.shape, x.reshape(-1)
    hx = _f32_bits(x) & _U32(0x7FFFFFFF)
    neg = np.signbit(x)
    one, half = F32(1), F32(0.5)
    ln2_hi, ln2_lo, invln2 = F32(6.9313812256e-01), F32(9.0580006145e-06), F32(1.4426950216e+00)
    q = (F32(-3.3333335072e-02), F32(1.5873016091e-03), F32(-7.9365076090e-05), F32(4.0082177293e-06),
         F32(-2.0109921195e-07))
    with np.errstate(all="ignore"):
        # argument reduction x = k ln2 + r, with r = hi - lo and c its rounding error
        k = np.zeros(x.shape, np.int64)
        red = hx > _U32(0x3EB17218)  # |x| > ln2 / 2
        near = red & (hx < _U32(0x3F851592))  # ... and < 3 ln2 / 2: k = +-1
        far = red & ~near
        k[near] = np.where(neg[near], -1, 1)
        kf = np.trunc(invln2 * x + np.where(neg, -half, half))
        k[far] = np.nan_to_num(kf[far], posinf=0, neginf=0).astype(np.int64)
        t = k.astype(F32)
        hi = np.where(near, np.where(neg, x + ln2_hi, x - ln2_hi), x - t * ln2_hi)
        lo = np.where(near, np.where(neg, -ln2_lo, ln2_lo), t * ln2_lo)
        r = np.where(red, hi - lo, x)
        c = np.where(red, (hi - r) - lo, F32(0))
        # the rational approximation on the reduced range
        hfx = half * r
        hxs = r * hfx
        r1 = one + hxs * (q[0] + hxs * (q[1] + hxs * (q[2] + hxs * (q[3] + hxs * q[4]))))
        t3 = F32(3) - r1 * hfx
        e = hxs * ((r1 - t3) / (F32(6) - r * t3))
        out = r - (r * e - hxs)  # k == 0
        e = (r * (e - c) - c) - hxs
        out = np.where(k == -1, half * (r - e) - half, out)
        out = np.where(k == 1, np.where(r < F32(-0.25), F32(-2) * (e - (r + half)), one + F32(2) * (r - e)), out)
        y = one - (e - r)  # k <= -2 or k > 56: exp(x) - 1 from exp(x)
        ext = np.where(k == 128, y * F32(2) * F32(2.0 ** 127), _bits_f32(_f32_bits(y).astype(np.int64) + (k << 23)))
        out = np.where((k <= -2) | (k > 56), ext - one, out)
        kc = np.clip(k, 0, 63)
        small = _bits_f32(0x3F800000 - (0x1000000 >> np.minimum(kc, 24)))  # 1 - 2^-k (k < 23)
        large = _bits_f32((0x7F - kc) << 23)  # 2^-k
        y = np.where(kc < 23, small - (e - r), (r - (e + large)) + one)
        mid = (k >= 2) & (k <= 56)
        out = np.where(mid, _bits_f32(_f32_bits(y).astype(np.int64) + (k << 23)), out)
        # special arguments
        out = np.where(hx < _U32(0x33000000), x, out)  # |x| < 2^-25: x
        big = hx >= _U32(0x4195B844)  # |x| >= 27 ln2
        out = np.where(big & neg, F32(1e-30) - one, out)
        out = np.where(big & ~neg & (x > F32(8.8721679688e+01)), F32(np.inf), out)
        out = np.where(hx == _U32(0x7F800000), np.where(neg, -one, x), out)
        out = np.where(hx > _U32(0x7F800000), x + x, out)
    return out.reshape(shape)


def tanhf(x: np.ndarray) -> np.ndarray:
    """fdlibm's float ``tanhf`` as glibc 2.36 has it (float32 in and out)."""
    x = np.asarray(x, F32)
    ix = _f32_bits(x) & _U32(0x7FFFFFFF)
    neg = np.signbit(x)
    one, two = F32(1), F32(2)
    with np.errstate(all="ignore"):
        ax = np.abs(x)
        ge1 = ix >= _U32(0x3F800000)
        t = expm1f(np.where(ge1, two * ax, -two * ax))
        z = np.where(ge1, one - two / (t + two), -t / (t + two))
        z = np.where(ix < _U32(0x41B00000), z, one - F32(1e-30))  # |x| >= 22: 1
        z = np.where(neg, -z, z)
        z = np.where(ix < _U32(0x24000000), x * (one + x), z)  # tiny (and +-0)
        z = np.where(ix >= _U32(0x7F800000), np.where(neg, one / x - one, one / x + one), z)
    return z.astype(F32)
