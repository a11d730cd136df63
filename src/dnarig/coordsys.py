"""Coordinate-system conversion of a loaded DNA (``dna-format.md`` 12).

A DNA's numbers are expressed in a *convention*: the directions of its x, y, z axes
(descriptor ``coordinateSystem``), the Euler rotation sequence and per-axis rotation signs
(``dsce``) and the face winding order (``dsce``, 2.8). :func:`transform_coordinate_system`
re-expresses a loaded DNA in another convention, in place, the way the reference reader does
with ``CoordinateSystemTransformPolicy::Transform``:

>>> import dnarig
>>> from dnarig.coordsys import CoordinateConvention, transform_coordinate_system
>>> dna = dnarig.read("head.dna")                                   # doctest: +SKIP
>>> transform_coordinate_system(dna, axes=("left", "up", "back"), rotation_sequence="zyx",
...                             rotation_sign=(-1, 1, -1), face_winding_order="cw")  # doctest: +SKIP
>>> dnarig.read("head.dna", coordinate_system=CoordinateConvention(("left", "up", "back"), "zyx",
...                                                                (-1, 1, -1), "cw"))  # doctest: +SKIP

What changes (row-vector convention, ``Cm = B(src) . B(dst)^T`` where ``B`` has the unit
vectors of the axis directions as rows):

* neutral joint translations, vertex positions, normals (not renormalised) and blend shape
  deltas become ``v . Cm``;
* neutral joint rotations are turned into a matrix (source sequence and signs), conjugated
  ``Cm^T R Cm`` and turned back into Euler angles (target sequence and signs);
* joint groups are rebuilt per joint and per column: each joint's rows are expanded to all
  9 attributes (translation ``t . Cm``, rotation as above, scale ``|s . Cm|``), then all-zero
  rows and columns are removed and the LOD row counts recomputed;
* RBF solver targets (every solver whose raw value count is a multiple of 4) are read as
  quaternions, converted to Euler angles (source), converted as above and back (target);
* faces are reversed when the source winding, seen in the target handedness, differs from
  the requested winding;
* the descriptor takes the target convention and the file version is raised to 2.8.

Twist axes, twist/swing blend weights, ML-joint data and skin weights are left as they are,
as ``dna-format.md`` 12 describes the reference (for the conformance data's change of basis a
twist-axis remap would change nothing, so that part is not confirmed by golden data).

Bit-exactness: the reference evaluates all of this in float32 with the C library's ``sinf``,
``cosf``, ``atan2f`` and ``asinf``, whose results are not always correctly rounded. Those four
functions are reproduced here bit for bit (the glibc 2.36 x86-64 implementations the golden
data was made with: double-evaluated polynomials for ``sinf``/``cosf``, the single-precision
fdlibm algorithms for ``atan2f`` and ``asinf``), and every float32 operation keeps the
reference's order (sums accumulated from +0, degrees <-> radians by ``float32(pi/180)`` and
``float32(180/pi)``), so the conversion matches the reference's output exactly, signs of zero
included, rather than to the last ulp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields as dc_fields
from typing import Any, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from .codecs import Ragged
from .errors import DNAValidationError
from .model import DNA, FileVersion, JointGroup

__all__ = ["CoordinateConvention", "transform_coordinate_system", "change_of_basis", "DIRECTIONS",
           "ROTATION_SEQUENCES", "FACE_WINDING_ORDERS"]

F32 = np.float32
F64 = np.float64

#: Direction enum (``dna-format.md`` 6.5)
DIRECTIONS = {"left": 0, "right": 1, "up": 2, "down": 3, "front": 4, "back": 5}
#: RotationSequence enum (6.6)
ROTATION_SEQUENCES = {"xyz": 0, "xzy": 1, "yxz": 2, "yzx": 3, "zxy": 4, "zyx": 5}
#: FaceWindingOrder enum (6.8)
FACE_WINDING_ORDERS = {"ccw": 0, "cw": 1}

# unit vector of each Direction; anything else maps to the zero vector
_AXIS_VECTORS = {0: (-1, 0, 0), 1: (1, 0, 0), 2: (0, 1, 0), 3: (0, -1, 0), 4: (0, 0, 1), 5: (0, 0, -1)}
_SIGN_WORDS = {"+": 1, "-": -1, "positive": 1, "negative": -1, "+1": 1, "-1": -1}

DirectionLike = Union[str, int]


# ============================================================================ the convention

def _enum(value: Any, table: Mapping[str, int], what: str) -> int:
    if isinstance(value, str):
        try:
            return table[value.strip().lower()]
        except KeyError:
            raise ValueError(f"unknown {what} {value!r}; expected one of {sorted(table)}") from None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{what} must be a name or an enum integer, got {value!r}")
    value = int(value)
    if value not in table.values():
        raise ValueError(f"{what} {value} is out of range {min(table.values())}..{max(table.values())}")
    return value


def _sign(value: Any) -> int:
    if isinstance(value, str):
        try:
            return _SIGN_WORDS[value.strip().lower()]
        except KeyError:
            raise ValueError(f"unknown rotation sign {value!r}; expected +1/-1 or '+'/'-'") from None
    if value in (1, -1) and not isinstance(value, (bool, np.bool_)):
        return int(value)
    raise ValueError(f"a rotation sign must be +1 or -1, got {value!r}")


def _triple(value: Any, what: str) -> tuple:
    if isinstance(value, str) or not isinstance(value, Iterable):
        raise TypeError(f"{what} must be a sequence of three values, got {value!r}")
    items = tuple(value)
    if len(items) != 3:
        raise ValueError(f"{what} must have three entries (x, y, z), got {len(items)}")
    return items


@dataclass(frozen=True)
class CoordinateConvention:
    """The conventions a DNA's numbers are expressed in.

    ``axes``: the directions of the x, y, z axes (``"left"``, ``"right"``, ``"up"``,
    ``"down"``, ``"front"``, ``"back"`` or their enum integers 0..5), one per axis line.
    ``rotation_sequence``: ``"xyz"`` ... ``"zyx"`` or 0..5. ``rotation_sign``: +1 / -1 per axis.
    ``face_winding_order``: ``"ccw"`` / ``"cw"`` or 0 / 1. Names are normalised to the enum
    integers the DNA stores, so ``CoordinateConvention(("left", "up", "back")).axes == (0, 2, 5)``.
    """

    axes: tuple
    rotation_sequence: int = 0
    rotation_sign: tuple = (1, 1, 1)
    face_winding_order: int = 0

    def __post_init__(self) -> None:
        axes = tuple(_enum(a, DIRECTIONS, "axis direction") for a in _triple(self.axes, "axes"))
        if sorted(a // 2 for a in axes) != [0, 1, 2]:
            raise ValueError(f"axes {axes} do not form a basis: need one of left/right, one of up/down "
                             "and one of front/back")
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "rotation_sequence",
                           _enum(self.rotation_sequence, ROTATION_SEQUENCES, "rotation sequence"))
        object.__setattr__(self, "rotation_sign",
                           tuple(_sign(s) for s in _triple(self.rotation_sign, "rotation_sign")))
        object.__setattr__(self, "face_winding_order",
                           _enum(self.face_winding_order, FACE_WINDING_ORDERS, "face winding order"))

    @classmethod
    def of(cls, dna: DNA) -> "CoordinateConvention":
        """The convention ``dna`` is stored in (descriptor axes and ``dsce`` fields)."""
        d = _descriptor(dna)
        return cls(tuple(int(a) for a in d.coordinate_system), int(d.rotation_sequence),
                   tuple(int(s) for s in d.rotation_sign), int(d.face_winding_order))

    @classmethod
    def coerce(cls, value: "CoordinateConvention | Mapping[str, Any]",
               base: Optional["CoordinateConvention"] = None) -> "CoordinateConvention":
        """``value`` itself, or a convention built from a mapping of the keyword form
        (``{"axes": ..., "rotation_sequence": ...}``); keys it leaves out come from ``base``."""
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            names = {f.name for f in dc_fields(cls)}
            unknown = set(value) - names
            if unknown:
                raise TypeError(f"unknown coordinate-system key(s) {sorted(unknown)}; "
                                f"expected {sorted(names)}")
            if base is None and "axes" not in value:
                raise TypeError("a coordinate-system mapping needs 'axes'")
            merged = {n: getattr(base, n) for n in names} if base is not None else {}
            merged.update(value)
            return cls(**merged)
        raise TypeError(f"expected a CoordinateConvention or a mapping, got {type(value).__name__}")

    def replace(self, **changes: Any) -> "CoordinateConvention":
        """A copy with some fields changed (``None`` values are ignored)."""
        current = {f.name: getattr(self, f.name) for f in dc_fields(self)}
        current.update({k: v for k, v in changes.items() if v is not None})
        return type(self)(**current)


def _descriptor(dna: DNA):
    if dna.descriptor is None:
        raise ValueError("the DNA has no descriptor: its coordinate system is unknown")
    return dna.descriptor


def _basis(axes: Sequence[int]) -> np.ndarray:
    return np.array([_AXIS_VECTORS.get(int(a), (0, 0, 0)) for a in axes], F32)


def change_of_basis(src_axes: Sequence[DirectionLike], dst_axes: Sequence[DirectionLike]) -> np.ndarray:
    """``Cm = B(src) . B(dst)^T`` (float32, 3x3): a row vector ``v`` in ``src`` axes is
    ``v . Cm`` in ``dst`` axes."""
    src = [_enum(a, DIRECTIONS, "axis direction") for a in src_axes]
    dst = [_enum(a, DIRECTIONS, "axis direction") for a in dst_axes]
    return _matmul(_basis(src), _basis(dst).T)


# ============================================================================ float32 C math
#
# Bit-exact vectorised versions of the C library's single-precision functions the reference
# calls (glibc, x86-64). Each takes and returns float32 arrays.

def _u32_as_f32(bits) -> np.ndarray:
    return np.asarray(bits, np.uint32).view(F32)


# --- sinf / cosf: argument in double, reduced by multiples of pi/2, double polynomials
_SC_QUADRANT_SIGN = np.array([1.0, -1.0, -1.0, 1.0])
_SC_HPI_INV_2P24 = float.fromhex("0x1.45f306dc9c883p+23")   # 2/pi * 2^24
_SC_HPI = float.fromhex("0x1.921fb54442d18p+0")             # pi/2
_SC_COS = tuple(float.fromhex(h) for h in ("0x1p0", "-0x1.ffffffd0c621cp-2", "0x1.55553e1068f19p-5",
                                           "-0x1.6c087e89a359dp-10", "0x1.99343027bf8c3p-16"))
_SC_SIN = tuple(float.fromhex(h) for h in ("-0x1.555545995a603p-3", "0x1.1107605230bc4p-7",
                                           "-0x1.994eb3774cf24p-13"))
_SC_2PI_2M64 = float.fromhex("0x1.921fb54442d18p-62")
# 4/pi in 192 bits, one word per byte offset
_SC_INV_PIO4 = np.array([
    0xa2, 0xa2f9, 0xa2f983, 0xa2f9836e, 0xf9836e4e, 0x836e4e44, 0x6e4e4415, 0x4e441529,
    0x441529fc, 0x1529fc27, 0x29fc2757, 0xfc2757d1, 0x2757d1f5, 0x57d1f534, 0xd1f534dd, 0xf534ddc0,
    0x34ddc0db, 0xddc0db62, 0xc0db6295, 0xdb629599, 0x6295993c, 0x95993c43, 0x993c4390, 0x3c439041,
], np.uint64)


def _sincos_poly(x: np.ndarray, x2: np.ndarray, negate_cos: np.ndarray, use_cos: np.ndarray) -> np.ndarray:
    """The sine polynomial, or the (optionally negated) cosine one, in double."""
    x3 = x * x2
    sin_tail = _SC_SIN[1] + x2 * _SC_SIN[2]
    sin_value = (x + x3 * _SC_SIN[0]) + (x3 * x2) * sin_tail
    k = np.where(negate_cos, -1.0, 1.0)
    x4 = x2 * x2
    cos_tail = k * _SC_COS[3] + x2 * (k * _SC_COS[4])
    cos_head = k * _SC_COS[0] + x2 * (k * _SC_COS[1])
    cos_value = (cos_head + x4 * (k * _SC_COS[2])) + (x4 * x2) * cos_tail
    return np.where(use_cos, cos_value, sin_value)


def _reduce_large(bits: np.ndarray) -> tuple:
    """Exact reduction of |x| >= 120 with the 4/pi table: (remainder in double, quadrant)."""
    xi = bits.astype(np.uint64)
    at = ((xi >> np.uint64(26)) & np.uint64(15)).astype(np.int64)
    mant = ((xi & np.uint64(0xFFFFFF)) | np.uint64(0x800000)) << ((xi >> np.uint64(23)) & np.uint64(7))
    lo = (mant * _SC_INV_PIO4[at]) & np.uint64(0xFFFFFFFF)
    mid = mant * _SC_INV_PIO4[at + 4]
    hi = mant * _SC_INV_PIO4[at + 8]
    acc = ((hi >> np.uint64(32)) | (lo << np.uint64(32))) + mid
    n = (acc + np.uint64(1 << 61)) >> np.uint64(62)
    acc = acc - (n << np.uint64(62))
    return acc.view(np.int64).astype(F64) * _SC_2PI_2M64, n.astype(np.int64)


def _sincosf(y: np.ndarray, want_cos: bool) -> np.ndarray:
    y = np.ascontiguousarray(y, F32)
    shape, y = y.shape, y.ravel()
    bits = y.view(np.uint32)
    top = (bits >> 20) & 0x7FF
    out = np.full(y.shape, np.nan, F32)
    near = top < 0x3F4                                   # |y| < 0.75 (abstop12 of pi/4)
    if near.any():
        x = y[near].astype(F64)
        r = _sincos_poly(x, x * x, np.zeros(x.shape, bool), np.full(x.shape, want_cos)).astype(F32)
        tiny = top[near] < 0x398                         # |y| < 2^-12
        r[tiny] = F32(1) if want_cos else y[near][tiny]
        out[near] = r
    mid = ~near & (top < 0x42F)                           # |y| < 120
    if mid.any():
        x = y[mid].astype(F64)
        n = (np.trunc(x * _SC_HPI_INV_2P24).astype(np.int64) + 0x800000) >> 24
        x = x - n * _SC_HPI
        q = n ^ 1 if want_cos else n
        out[mid] = _sincos_poly(x * _SC_QUADRANT_SIGN[n & 3], x * x, (n & 2) != 0, (q & 1) == 1).astype(F32)
    far = ~near & ~mid & (top < 0x7F8)                    # finite, |y| >= 120
    if far.any():
        x, n = _reduce_large(bits[far])
        turn = n + (bits[far] >> 31).astype(np.int64)
        q = n ^ 1 if want_cos else n
        out[far] = _sincos_poly(x * _SC_QUADRANT_SIGN[turn & 3], x * x, (turn & 2) != 0,
                                (q & 1) == 1).astype(F32)
    return out.reshape(shape)


def _sinf(y) -> np.ndarray:
    return _sincosf(y, False)


def _cosf(y) -> np.ndarray:
    return _sincosf(y, True)


# --- atanf / atan2f: single-precision fdlibm
_AT_HI = _u32_as_f32([0x3EED6338, 0x3F490FDA, 0x3F7B985E, 0x3FC90FDA])   # atan(0.5, 1, 1.5, inf) high
_AT_LO = _u32_as_f32([0x31AC3769, 0x33222168, 0x33140FB4, 0x33A22168])   # ... and low parts
_AT_POLY = _u32_as_f32([0x3EAAAAAB, 0xBE4CCCCD, 0x3E124925, 0xBDE38E38, 0x3DBA2E6E, 0xBD9D8795,
                        0x3D886B35, 0xBD6EF16B, 0x3D4BDA59, 0xBD15A221, 0x3C8569D7])
_PI_4 = _u32_as_f32(0x3F490FDB)
_PI_2 = _u32_as_f32(0x3FC90FDB)
_PI = _u32_as_f32(0x40490FDB)
_PI_LO = _u32_as_f32(0xB3BBBD2E)


def _atanf(x) -> np.ndarray:
    x = np.ascontiguousarray(x, F32)
    shape, x = x.shape, x.ravel()
    hx = x.view(np.int32)
    ix = hx & 0x7FFFFFFF
    one, two, three_halves = F32(1), F32(2), F32(1.5)
    a = np.abs(x)
    with np.errstate(all="ignore"):
        seg = np.full(x.shape, -1, np.int64)             # -1: no offset, else atan(0.5/1/1.5/inf)
        t = x.copy()
        reduced = ix >= 0x3EE00000                       # |x| >= 7/16
        for k, sel, f in (
                (0, reduced & (ix < 0x3F300000), lambda v: (two * v - one) / (two + v)),
                (1, reduced & (ix >= 0x3F300000) & (ix < 0x3F980000), lambda v: (v - one) / (v + one)),
                (2, reduced & (ix >= 0x3F980000) & (ix < 0x401C0000),
                 lambda v: (v - three_halves) / (one + three_halves * v)),
                (3, reduced & (ix >= 0x401C0000), lambda v: -one / v)):
            t[sel] = f(a[sel])
            seg[sel] = k
        z = t * t
        w = z * z
        c = _AT_POLY
        odd = z * (c[0] + w * (c[2] + w * (c[4] + w * (c[6] + w * (c[8] + w * c[10])))))
        even = w * (c[1] + w * (c[3] + w * (c[5] + w * (c[7] + w * c[9]))))
        tail = t * (odd + even)
        k = np.maximum(seg, 0)
        offset = _AT_HI[k] - ((tail - _AT_LO[k]) - t)
        out = np.where(seg < 0, t - tail, np.where(hx < 0, -offset, offset))
        out = np.where(ix < 0x31000000, x, out)          # |x| < 2^-29
        huge = np.where(hx > 0, _AT_HI[3] + _AT_LO[3], -_AT_HI[3] - _AT_LO[3])
        out = np.where(ix >= 0x4C000000, huge, out)      # |x| >= 2^25
        out = np.where(ix > 0x7F800000, x + x, out)      # NaN
    return out.astype(F32).reshape(shape)


def _atan2f(y, x) -> np.ndarray:
    y, x = np.broadcast_arrays(np.asarray(y, F32), np.asarray(x, F32))
    shape = y.shape
    y, x = np.ascontiguousarray(y).ravel(), np.ascontiguousarray(x).ravel()
    hx, hy = x.view(np.int32), y.view(np.int32)
    ix, iy = hx & 0x7FFFFFFF, hy & 0x7FFFFFFF
    quadrant = ((hy >> 31) & 1) | ((hx >> 30) & 2)      # 2*sign(x) + sign(y)
    with np.errstate(all="ignore"):
        exp_gap = (iy - ix) >> 23
        z = _atanf(np.abs(y / x))
        z = np.where((hx < 0) & (exp_gap < -60), F32(0), z)
        z = np.where(exp_gap > 60, _PI_2 + F32(0.5) * _PI_LO, z)
        out = np.select([quadrant == 0, quadrant == 1, quadrant == 2],
                        [z, -z, _PI - (z - _PI_LO)], (z - _PI_LO) - _PI)
        y_inf, x_inf = iy == 0x7F800000, ix == 0x7F800000
        out = np.where(y_inf, np.where(hy < 0, -_PI_2, _PI_2), out)
        both_inf = np.select([quadrant == 0, quadrant == 1, quadrant == 2],
                             [_PI_4, -_PI_4, F32(3) * _PI_4], F32(-3) * _PI_4)
        x_inf_only = np.select([quadrant == 0, quadrant == 1, quadrant == 2], [F32(0), F32(-0.0), _PI], -_PI)
        out = np.where(x_inf, np.where(y_inf, both_inf, x_inf_only), out)
        out = np.where(ix == 0, np.where(hy < 0, -_PI_2, _PI_2), out)
        out = np.where(iy == 0, np.select([quadrant <= 1, quadrant == 2], [y, np.broadcast_to(_PI, y.shape)],
                                          np.broadcast_to(-_PI, y.shape)), out)
        out = np.where(hx == 0x3F800000, _atanf(y), out)     # x == 1
        out = np.where((ix > 0x7F800000) | (iy > 0x7F800000), x + y, out)
    return out.astype(F32).reshape(shape)


# --- asinf: single-precision fdlibm with a minimax polynomial
_AS_PIO2_HI = F32(1.57079637050628662109375)
_AS_PIO2_LO = F32(-4.37113900018624283e-8)
_AS_PIO4_HI = F32(0.785398185253143310546875)
_AS_POLY = (F32(1.666675248e-1), F32(7.495297643e-2), F32(4.547037598e-2), F32(2.417951451e-2),
            F32(4.216630880e-2))


def _asin_poly(t: np.ndarray) -> np.ndarray:
    p = _AS_POLY
    return t * (p[0] + t * (p[1] + t * (p[2] + t * (p[3] + t * p[4]))))


def _asinf(x) -> np.ndarray:
    x = np.ascontiguousarray(x, F32)
    shape, x = x.shape, x.ravel()
    hx = x.view(np.int32)
    ix = hx & 0x7FFFFFFF
    one, half, two = F32(1), F32(0.5), F32(2)
    with np.errstate(all="ignore"):
        inner = x + x * _asin_poly(x * x)                # |x| < 0.5
        inner = np.where(ix < 0x32000000, x, inner)
        t = (one - np.abs(x)) * half
        p = _asin_poly(t)
        s = np.sqrt(t)
        steep = _AS_PIO2_HI - (two * (s + s * p) - _AS_PIO2_LO)          # |x| > 0.975
        s_hi = (s.view(np.int32) & np.int32(-4096)).view(F32)
        corr = (t - s_hi * s_hi) / (s + s_hi)
        flat = _AS_PIO4_HI - ((two * s * p - (_AS_PIO2_LO - two * corr)) - (_AS_PIO4_HI - two * s_hi))
        outer = np.where(ix >= 0x3F79999A, steep, flat)
        out = np.where(ix < 0x3F000000, inner, np.where(hx > 0, outer, -outer))
        out = np.where(ix == 0x3F800000, x * _AS_PIO2_HI + x * _AS_PIO2_LO, out)
        out = np.where(ix > 0x3F800000, (x - x) / (x - x), out)
    return out.astype(F32).reshape(shape)


def _fastasin(u: np.ndarray) -> np.ndarray:
    """The reference's polynomial asin, used for the middle angle of quaternion -> Euler."""
    u = np.asarray(u, F32)
    a = np.abs(u)
    root = np.sqrt(np.maximum(F32(1) - a, F32(0)))
    p = np.full_like(a, F32(-0.0012624911))
    for coeff in (0.0066700901, -0.0170881256, 0.0308918810, -0.0501743046, 0.0889789874, -0.2145988016):
        p = p * a + F32(coeff)
    half_pi = F32(1.5707963050)
    p = (p * a + half_pi) * root
    return np.where(u >= 0, half_pi - p, p - half_pi).astype(F32)


# ============================================================================ rotation maths

_DEG2RAD = F32(math.pi / 180.0)
_RAD2DEG = F32(180.0 / math.pi)
_HALF_PI = F32(0.5) * F32(math.pi)


def _matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """float32 3x3 product (broadcast over leading axes): each entry accumulated from +0 over
    k = 0, 1, 2, as the reference does (the +0 start decides the sign of zero results)."""
    a, b = np.asarray(a, F32), np.asarray(b, F32)
    out = F32(0) + a[..., :, 0, None] * b[..., None, 0, :]
    out = out + a[..., :, 1, None] * b[..., None, 1, :]
    return out + a[..., :, 2, None] * b[..., None, 2, :]


def _vecmat(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Row vectors ``(n, 3)`` times a 3x3 matrix, float32, accumulated from +0 in index order."""
    v = np.asarray(v, F32)
    out = F32(0) + v[:, 0, None] * m[0]
    out = out + v[:, 1, None] * m[1]
    return (out + v[:, 2, None] * m[2]).astype(F32)


def _elementary(axis: int, angle: np.ndarray, sign: float) -> np.ndarray:
    """Row-vector rotation matrices about one axis, ``s = sinf(angle) * sign``."""
    s = _sinf(angle) * F32(sign)
    c = _cosf(angle)
    m = np.zeros(angle.shape + (3, 3), F32)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[..., axis, axis] = 1
    m[..., i, i] = c
    m[..., j, j] = c
    m[..., i, j] = s
    m[..., j, i] = -s
    return m


def _euler_to_matrix(e: np.ndarray, sequence: int, signs: Sequence[float]) -> np.ndarray:
    """Euler angles (radians, ``(n, 3)``) -> matrices, elementary factors in sequence order."""
    r = [_elementary(k, e[:, k], signs[k]) for k in range(3)]
    order = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"][sequence]
    first, second, third = (r["xyz".index(ch)] for ch in order)
    return _matmul(_matmul(first, second), third)


def _matrix_to_euler(m: np.ndarray, sequence: int, signs: Sequence[float]) -> np.ndarray:
    """Rotation matrices -> Euler angles (radians) of the given sequence, times the signs."""
    g = lambda i, j: m[:, i, j]  # noqa: E731
    zero = np.zeros(len(m), F32)
    up, down = _HALF_PI, -_HALF_PI
    # per sequence: the pivot entry (sine of the middle angle, up to sign) and the three
    # angles when -1 < pivot < 1, when pivot <= -1 and when pivot >= 1 (gimbal lock)
    if sequence == 0:    # xyz
        pivot = g(0, 2)
        normal = {0: _atan2f(g(1, 2), g(2, 2)), 1: _asinf(-pivot), 2: _atan2f(g(0, 1), g(0, 0))}
        low = {0: _atan2f(-g(2, 1), g(1, 1)), 1: np.full_like(zero, up), 2: zero}
        high = {0: _atan2f(-g(2, 1), g(1, 1)), 1: np.full_like(zero, down), 2: zero}
    elif sequence == 1:  # xzy
        pivot = g(0, 1)
        normal = {0: _atan2f(-g(2, 1), g(1, 1)), 1: _atan2f(-g(0, 2), g(0, 0)), 2: _asinf(pivot)}
        low = {0: -_atan2f(g(2, 0), g(2, 2)), 1: zero, 2: np.full_like(zero, down)}
        high = {0: _atan2f(g(2, 0), g(2, 2)), 1: zero, 2: np.full_like(zero, up)}
    elif sequence == 2:  # yxz
        pivot = g(1, 2)
        normal = {0: _asinf(pivot), 1: _atan2f(-g(0, 2), g(2, 2)), 2: _atan2f(-g(1, 0), g(1, 1))}
        low = {0: np.full_like(zero, down), 1: -_atan2f(g(0, 1), g(0, 0)), 2: zero}
        high = {0: np.full_like(zero, up), 1: _atan2f(g(0, 1), g(0, 0)), 2: zero}
    elif sequence == 3:  # yzx
        pivot = g(1, 0)
        normal = {0: _atan2f(g(1, 2), g(1, 1)), 1: _atan2f(g(2, 0), g(0, 0)), 2: _asinf(-pivot)}
        low = {0: zero, 1: _atan2f(-g(0, 2), g(2, 2)), 2: np.full_like(zero, up)}
        high = {0: zero, 1: _atan2f(-g(0, 2), g(2, 2)), 2: np.full_like(zero, down)}
    elif sequence == 4:  # zxy
        pivot = g(2, 1)
        normal = {0: _asinf(-pivot), 1: _atan2f(g(2, 0), g(2, 2)), 2: _atan2f(g(0, 1), g(1, 1))}
        low = {0: np.full_like(zero, up), 1: zero, 2: -_atan2f(-g(0, 2), g(0, 0))}
        high = {0: np.full_like(zero, down), 1: zero, 2: _atan2f(-g(0, 2), g(0, 0))}
    elif sequence == 5:  # zyx
        pivot = g(2, 0)
        normal = {0: _atan2f(-g(2, 1), g(2, 2)), 1: _asinf(pivot), 2: _atan2f(-g(1, 0), g(0, 0))}
        low = {0: -_atan2f(g(0, 1), g(1, 1)), 1: np.full_like(zero, down), 2: zero}
        high = {0: _atan2f(g(0, 1), g(1, 1)), 1: np.full_like(zero, up), 2: zero}
    else:
        raise ValueError(f"rotation sequence {sequence} is out of range 0..5")
    one = F32(1)
    out = np.empty((len(m), 3), F32)
    for k in range(3):
        out[:, k] = np.where(pivot < one, np.where(pivot > -one, normal[k], low[k]), high[k])
    return (out * np.asarray(signs, F32)).astype(F32)


def _quaternion_to_euler(q: np.ndarray, sequence: int, signs: Sequence[float]) -> np.ndarray:
    """The reference's quaternion -> Euler (``riglogic-eval.md`` 12.2), radians, times signs."""
    x, y, z, w = (q[:, i] for i in range(4))
    x2, y2, z2 = x + x, y + y, z + z
    xx, xy, xz = x * x2, x * y2, x * z2
    yy, yz, zz = y * y2, y * z2, z * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    one = F32(1)
    zero = np.zeros(len(q), F32)
    # (pivot, middle axis, asin of -pivot?, {axis: normal}, {axis: locked})
    table = {
        0: (xz - wy, 1, True, {0: (yz + wx, one - (xx + yy)), 2: (xy + wz, one - (yy + zz))},
            {0: None, 2: (wz - xy, one - (xx + zz))}),
        1: (xy + wz, 2, False, {0: (wx - yz, one - (xx + zz)), 1: (wy - xz, one - (yy + zz))},
            {0: None, 1: (xz + wy, one - (xx + yy))}),
        2: (yz + wx, 0, False, {1: (wy - xz, one - (xx + yy)), 2: (wz - xy, one - (xx + zz))},
            {1: None, 2: (xy + wz, one - (yy + zz))}),
        3: (xy - wz, 2, True, {0: (yz + wx, one - (xx + zz)), 1: (xz + wy, one - (yy + zz))},
            {0: (wx - yz, one - (xx + yy)), 1: None}),
        4: (yz - wx, 0, True, {1: (xz + wy, one - (xx + yy)), 2: (xy + wz, one - (xx + zz))},
            {1: (wy - xz, one - (yy + zz)), 2: None}),
        5: (xz + wy, 1, False, {0: (wx - yz, one - (xx + yy)), 2: (wz - xy, one - (yy + zz))},
            {0: (yz + wx, one - (xx + zz)), 2: None}),
    }
    if sequence not in table:
        raise ValueError(f"rotation sequence {sequence} is out of range 0..5")
    pivot, middle, negate, normal, locked = table[sequence]
    out = np.empty((len(q), 3), F32)
    out[:, middle] = _fastasin(-pivot if negate else pivot)
    free = np.abs(pivot) < one
    for k in normal:
        a = _atan2f(*normal[k])
        b = zero if locked[k] is None else _atan2f(*locked[k])
        out[:, k] = np.where(free, a, b)
    return (out * np.asarray(signs, F32)).astype(F32)


_E2Q_SIGNS = {0: "-+-+", 1: "++--", 2: "-++-", 3: "--++", 4: "+--+", 5: "+-+-"}


def _euler_to_quaternion(e: np.ndarray, sequence: int, signs: Sequence[float]) -> np.ndarray:
    """The reference's Euler (radians) -> quaternion (``riglogic-eval.md`` 12.1)."""
    half = (e * np.asarray(signs, F32)) * F32(0.5)
    s, c = _sinf(half), _cosf(half)
    sx, sy, sz = s[:, 0], s[:, 1], s[:, 2]
    cx, cy, cz = c[:, 0], c[:, 1], c[:, 2]
    first = (sx * cy * cz, cx * sy * cz, cx * cy * sz, cx * cy * cz)
    second = (cx * sy * sz, sx * cy * sz, sx * sy * cz, sx * sy * sz)
    ops = _E2Q_SIGNS[sequence]
    return np.stack([first[i] + second[i] if ops[i] == "+" else first[i] - second[i] for i in range(4)],
                    axis=1).astype(F32)


@dataclass(frozen=True)
class _Conversion:
    """Everything a conversion needs: change of basis, source/target sequence and signs."""

    cm: np.ndarray
    src_sequence: int
    src_signs: tuple
    dst_sequence: int
    dst_signs: tuple
    degrees: bool

    def positions(self, v: np.ndarray) -> np.ndarray:
        return _vecmat(np.asarray(v, F32).reshape(-1, 3), self.cm)

    def scales(self, v: np.ndarray) -> np.ndarray:
        return np.abs(self.positions(v))

    def rotations_rad(self, e: np.ndarray) -> np.ndarray:
        """Euler angles in radians -> matrix, ``Cm^T R Cm``, -> Euler angles in radians."""
        r = _euler_to_matrix(np.asarray(e, F32).reshape(-1, 3), self.src_sequence, self.src_signs)
        r = _matmul(_matmul(self.cm.T, r), self.cm)
        return _matrix_to_euler(r, self.dst_sequence, self.dst_signs)

    def rotations(self, e: np.ndarray) -> np.ndarray:
        """The same in the DNA's rotation unit."""
        e = np.asarray(e, F32).reshape(-1, 3)
        if not self.degrees:
            return self.rotations_rad(e)
        return (self.rotations_rad(e * _DEG2RAD) * _RAD2DEG).astype(F32)

    def quaternions(self, q: np.ndarray) -> np.ndarray:
        """Quaternions ``(n, 4)`` via Euler angles (source) and back (target)."""
        e = _quaternion_to_euler(np.asarray(q, F32).reshape(-1, 4), self.src_sequence, self.src_signs)
        return _euler_to_quaternion(self.rotations_rad(e), self.dst_sequence, self.dst_signs)


# ============================================================================ the layers

def _convert_joint_group(group: JointGroup, conv: _Conversion) -> None:
    """Expand each joint's rows to 9 converted attributes per column, then drop zero rows and
    columns and recompute the LOD row counts (the reference's order and edge cases)."""
    inputs = np.asarray(group.input_indices, np.uint16)
    outputs = np.asarray(group.output_indices).astype(np.int64)
    values = np.asarray(group.values, F32)
    cols = len(inputs)
    rows = 0 if cols == 0 else min(len(outputs), len(values) // cols)
    outputs = outputs[:rows]
    matrix = values[:rows * cols].reshape(rows, cols)
    joints, attrs = outputs // 9, outputs % 9
    starts = np.ones(rows, bool)
    starts[1:] = joints[1:] != joints[:-1]
    run = np.cumsum(starts) - 1                            # run of consecutive rows per row
    joint_count = len(np.unique(joints))
    # runs past the number of distinct joints have no room left in the new arrays
    kept = run < joint_count
    # later rows overwrite earlier ones for a repeated (run, attribute)
    slot = run * 9 + attrs
    last = np.ones(rows, bool)
    if rows:
        order = np.argsort(slot, kind="stable")
        ordered = slot[order]
        is_last = np.ones(rows, bool)
        is_last[:-1] = ordered[:-1] != ordered[1:]
        last = np.zeros(rows, bool)
        last[order[is_last]] = True
    take = kept & last
    source = np.zeros((joint_count * 9, cols), F32)
    source[slot[take]] = matrix[take]
    blocks = source.reshape(joint_count, 9, cols).transpose(0, 2, 1)       # (joint, col, attr)
    flat = blocks.reshape(-1, 9)
    converted = np.concatenate([conv.positions(flat[:, 0:3]), conv.rotations(flat[:, 3:6]),
                                conv.scales(flat[:, 6:9])], axis=1)
    new_values = converted.reshape(joint_count, cols, 9).transpose(0, 2, 1).reshape(joint_count * 9, cols)
    run_joint = joints[starts][:joint_count] if rows else np.zeros(0, np.int64)
    new_outputs = (run_joint[:, None] * 9 + np.arange(9)).reshape(-1)
    # LOD row counts: all new rows at LOD 0, else up to the last attribute of the LOD's last joint
    old_lods = np.asarray(group.lods).astype(np.int64)
    new_lods = np.zeros(len(old_lods), np.int64)
    if len(old_lods):
        new_lods[0] = len(new_outputs)
    for li in range(1, len(old_lods)):
        upto = min(int(old_lods[li]), rows)
        if upto > 0:
            hits = np.flatnonzero(new_outputs == joints[upto - 1] * 9 + 8)
            new_lods[li] = (hits[0] if len(hits) else len(new_outputs)) + 1
    # defragment: rows first (LOD counts lose the removed rows below them), then columns
    row_used = (new_values != 0).any(axis=1) if cols else np.ones(len(new_values), bool)
    removed_before = np.concatenate([[0], np.cumsum(~row_used)])
    new_lods -= removed_before[np.minimum(new_lods, len(row_used))]
    new_values = new_values[row_used]
    new_outputs = new_outputs[row_used]
    col_used = (new_values != 0).any(axis=0)
    new_values = new_values[:, col_used]
    group.values = np.ascontiguousarray(new_values, F32).reshape(-1)
    group.input_indices = inputs[col_used].copy()
    group.output_indices = new_outputs.astype(np.uint16)
    group.lods = new_lods.astype(np.uint16)


def _reverse_faces(faces: Ragged) -> Ragged:
    """Every face's vertex list reversed."""
    counts = faces.counts
    starts = np.repeat(faces.offsets[:-1], counts)
    ends = np.repeat(faces.offsets[1:], counts)
    position = np.arange(len(faces.values))
    return Ragged(faces.values[starts + ends - 1 - position], faces.offsets.copy())


def _handedness(axes: Sequence[int]) -> float:
    return float(np.sign(np.linalg.det(_basis(axes).astype(F64))))


def _convert(dna: DNA, src: CoordinateConvention, dst: CoordinateConvention) -> None:
    desc = dna.descriptor
    cm = _matmul(_basis(src.axes), _basis(dst.axes).T)
    conv = _Conversion(cm, src.rotation_sequence, tuple(float(s) for s in src.rotation_sign),
                       dst.rotation_sequence, tuple(float(s) for s in dst.rotation_sign),
                       degrees=int(desc.rotation_unit) == 0)
    d = dna.definition
    if d is not None:
        d.neutral_joint_translations = conv.positions(d.neutral_joint_translations)
        d.neutral_joint_rotations = conv.rotations(d.neutral_joint_rotations)
    if dna.behavior is not None:
        for group in dna.behavior.joint_groups:
            _convert_joint_group(group, conv)
    if dna.geometry is not None:
        # the source winding as it looks after the change of basis (a mirror inverts it)
        seen = src.face_winding_order if _handedness(src.axes) == _handedness(dst.axes) else (
            1 if src.face_winding_order == 0 else 0)
        for mesh in dna.geometry.meshes:
            mesh.positions = conv.positions(mesh.positions)
            mesh.normals = conv.positions(mesh.normals)
            for target in mesh.blend_shape_targets:
                target.deltas = conv.positions(target.deltas)
            if seen != dst.face_winding_order:
                mesh.faces = _reverse_faces(mesh.faces)
    if dna.rbf is not None:
        for solver in dna.rbf.solvers:
            raw = np.asarray(solver.raw_control_values, F32)
            if len(raw) % 4 == 0:
                solver.raw_control_values = conv.quaternions(raw).reshape(-1)
    desc.coordinate_system = tuple(dst.axes)
    desc.rotation_sequence = dst.rotation_sequence
    desc.rotation_sign = tuple(dst.rotation_sign)
    desc.face_winding_order = dst.face_winding_order
    if dna.version.generation == 2 and dna.version.version < 8:
        dna.version = FileVersion(2, 8)


def _source_convention(dna: DNA) -> CoordinateConvention:
    """The DNA's own convention; the reference reads whatever is stored, but a conversion
    needs a real basis and sequence, so broken values are reported."""
    d = _descriptor(dna)
    try:
        return CoordinateConvention(tuple(int(a) for a in d.coordinate_system), int(d.rotation_sequence),
                                    tuple(int(s) for s in d.rotation_sign), int(d.face_winding_order))
    except (TypeError, ValueError) as exc:
        raise DNAValidationError([f"cannot convert from the stored coordinate system: {exc}"]) from None


def transform_coordinate_system(dna: DNA,
                                target: "CoordinateConvention | Mapping[str, Any] | None" = None, /, *,
                                axes: Optional[Sequence[DirectionLike]] = None,
                                rotation_sequence: "str | int | None" = None,
                                rotation_sign: Optional[Sequence[Any]] = None,
                                face_winding_order: "str | int | None" = None) -> None:
    """Convert ``dna`` in place to another coordinate system, rotation convention and winding.

    Give the target either as a :class:`CoordinateConvention` (or a mapping of its fields)
    or with the keywords; keywords override the target's fields, and whatever is given by
    neither keeps the DNA's own value. ``axes`` are the directions of x, y, z
    (``"left"``/``"right"``/``"up"``/``"down"``/``"front"``/``"back"`` or 0..5),
    ``rotation_sequence`` ``"xyz"`` ... ``"zyx"`` or 0..5, ``rotation_sign`` three of +1/-1,
    ``face_winding_order`` ``"ccw"``/``"cw"`` or 0/1.

    Nothing happens when the target equals the DNA's convention. Otherwise every layer that is
    loaded is converted as the reference reader does (see the module docstring), the
    descriptor takes the target values and a generation-2 file version below 2.8 becomes 2.8.
    Raises ``ValueError``/``TypeError`` for a malformed target and
    :class:`~dnarig.errors.DNAValidationError` when the stored convention is not convertible.
    """
    src = _source_convention(dna)
    base = src if target is None else CoordinateConvention.coerce(target, base=src)
    dst = base.replace(axes=axes, rotation_sequence=rotation_sequence, rotation_sign=rotation_sign,
                       face_winding_order=face_winding_order)
    if dst == src:
        return
    _convert(dna, src, dst)
