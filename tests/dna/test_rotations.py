"""Rotation maths (``dnarig.dna.rotations``) and the C-library reproductions (``dnarig.dna.libm32``).

The neutral-pose checks compare against the reference RigLogic's ``getNeutralJointValues``
(``<rig>.eval.npz``) as float32 bit patterns: e2q of the DNA's neutral rotations has to give
the reference's quaternions exactly, which needs the C library's ``sinf``/``cosf`` (numpy's
differ in the last bit for several percent of the joints).
"""

from __future__ import annotations

import ctypes
import itertools

import numpy as np
import pytest

import dnarig
from dnarig.dna import libm32
from dnarig.dna.rotations import (DEG2RAD, euler_to_matrix, euler_to_quaternion, fastasin, matrix_to_euler,
                              quaternion_inverse, quaternion_multiply, quaternion_normalize,
                              quaternion_to_euler, slerp)
from support.reference_view import corpus_dir
from support.golden import system_glibc_236 as _system_glibc_236

F32 = np.float32
F64 = np.float64

CORPUS = corpus_dir()
RIGS = ["tiny", "small", "medium", "ml_ext", "metahuman_scale_behavior"]
SEQUENCES = range(6)
SIGNS = list(itertools.product((1, -1), repeat=3))
#: index of the middle angle (the one taken from the pivot) per sequence
MIDDLE = {0: 1, 1: 2, 2: 0, 3: 2, 4: 0, 5: 1}


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, F32).view(np.uint32)


def assert_bits(ours, expected, what: str) -> None:
    """float32 arrays equal bit for bit; the message gives the count and the max abs error."""
    a, b = np.ascontiguousarray(ours, F32), np.ascontiguousarray(expected, F32)
    assert a.shape == b.shape, f"{what}: shape {a.shape}, expected {b.shape}"
    bad = bits(a) != bits(b)
    assert not bad.any(), (f"{what}: {int(bad.sum())} of {a.size} values differ, max abs error "
                           f"{np.abs(a.astype(F64) - b.astype(F64)).max():.3g}")


# ------------------------------------------------------------------------------ reference values


def test_spec_case_d_jaw_quaternion():
    """README worked example, case D: jaw Euler (2.2, 0, -1.44) degrees, xyz."""
    e = np.array([2.2, 0.0, -1.44], F32) * DEG2RAD
    q = euler_to_quaternion(e, 0, (1, 1, 1))
    assert_bits(q, np.array([0.0191959273, -0.000241235844, -0.0125637241, 0.999736726], F32), "case D")


_rig_cache: dict = {}


def _rig(name: str):
    if name not in _rig_cache:
        _rig_cache[name] = (dnarig.read(CORPUS / f"{name}.dna"), np.load(CORPUS / f"{name}.eval.npz"))
    return _rig_cache[name]


@pytest.mark.parametrize("rig", RIGS)
def test_neutral_joint_quaternions(rig):
    """``neutral/joints_quaternion`` = tx ty tz + e2q(neutral rotation) + 1 1 1, bit for bit."""
    dna, golden = _rig(rig)
    d = dna.descriptor
    rotations = np.asarray(dna.definition.neutral_joint_rotations, F32)
    translations = np.asarray(dna.definition.neutral_joint_translations, F32)
    radians = rotations * DEG2RAD if int(d.rotation_unit) == 0 else rotations
    q = euler_to_quaternion(radians, int(d.rotation_sequence), d.rotation_sign)
    ref = golden["neutral/joints_quaternion"].reshape(-1, 10)
    assert ref.shape[0] == len(rotations)
    assert_bits(translations, ref[:, 0:3], f"{rig} neutral translations")
    assert_bits(q, ref[:, 3:7], f"{rig} neutral quaternions")
    assert_bits(np.ones((len(q), 3), F32), ref[:, 7:10], f"{rig} neutral scales")


@pytest.mark.parametrize("rig", RIGS)
def test_neutral_joint_euler(rig):
    """``neutral/joints_euler`` = neutral translation, neutral rotation (DNA unit), scale 1."""
    dna, golden = _rig(rig)
    ref = golden["neutral/joints_euler"].reshape(-1, 9)
    assert_bits(dna.definition.neutral_joint_translations, ref[:, 0:3], f"{rig} translations")
    assert_bits(dna.definition.neutral_joint_rotations, ref[:, 3:6], f"{rig} rotations")
    assert_bits(np.ones((len(ref), 3), F32), ref[:, 6:9], f"{rig} scales")


def test_corpus_covers_several_conventions():
    """The neutral-pose checks above exercise more than one sequence, a negative sign and both units."""
    seen = {(int(_rig(r)[0].descriptor.rotation_sequence), tuple(_rig(r)[0].descriptor.rotation_sign),
             int(_rig(r)[0].descriptor.rotation_unit)) for r in RIGS}
    assert len({s for s, _, _ in seen}) >= 3
    assert any(-1 in signs for _, signs, _ in seen)
    assert {u for _, _, u in seen} == {0, 1}


# ------------------------------------------------------------------------------ round trips


def _angles(seed: int, sequence: int, n: int = 400, middle_limit: float = 1.4) -> np.ndarray:
    """Random Euler angles with the middle one kept away from +-pi/2 (gimbal lock)."""
    rng = np.random.default_rng(seed)
    e = rng.uniform(-3.0, 3.0, (n, 3)).astype(F32)
    e[:, MIDDLE[sequence]] = rng.uniform(-middle_limit, middle_limit, n).astype(F32)
    return e


@pytest.mark.parametrize("sequence", SEQUENCES)
@pytest.mark.parametrize("signs", SIGNS, ids=["".join("+" if s > 0 else "-" for s in sg) for sg in SIGNS])
def test_quaternion_round_trip(sequence, signs):
    e = _angles(100 + sequence, sequence)
    q = euler_to_quaternion(e, sequence, signs)
    assert q.dtype == F32 and q.shape == (len(e), 4)
    np.testing.assert_allclose(np.linalg.norm(q.astype(F64), axis=1), 1, atol=1e-6)
    back = quaternion_to_euler(q, sequence, signs)
    assert back.dtype == F32
    np.testing.assert_allclose(back, e, atol=5e-5)


@pytest.mark.parametrize("sequence", SEQUENCES)
def test_matrix_round_trip_and_agreement_with_quaternions(sequence):
    """Euler -> matrix -> Euler recovers the angles, and the matrix is the quaternion's rotation."""
    e = _angles(200 + sequence, sequence)
    for signs in SIGNS:
        m = euler_to_matrix(e, sequence, signs)
        np.testing.assert_allclose(matrix_to_euler(m, sequence, signs), e, atol=2e-5)
        x, y, z, w = euler_to_quaternion(e, sequence, signs).astype(F64).T
        from_q = np.stack([
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1),
            np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], -1),
            np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1)], 1)
        np.testing.assert_allclose(m, from_q, atol=2e-6)


@pytest.mark.parametrize("sequence", SEQUENCES)
def test_gimbal_lock_gives_the_same_rotation(sequence):
    """With a middle angle of +-90 degrees about half the float32 quaternions reach the
    locked branch (abs(pivot) >= 1): the middle angle is then +-fastasin(1), one outer angle
    is 0 (riglogic-eval.md 12.2) and converting back gives the same rotation (q or -q).
    (Just below the lock the outer angles come from atan2 of rounding noise, in the reference
    too, so those rows are not checked.)"""
    rng = np.random.default_rng(300 + sequence)
    e = rng.uniform(-3.0, 3.0, (400, 3)).astype(F32)
    e[:, MIDDLE[sequence]] = np.where(rng.random(400) < 0.5, F32(np.pi / 2), F32(-np.pi / 2))
    for signs in SIGNS:
        q = euler_to_quaternion(e, sequence, signs)
        angles = quaternion_to_euler(q, sequence, signs)
        locked = np.abs(angles[:, MIDDLE[sequence]]) == F32(1.5707963050)
        assert 0.3 < locked.mean() < 0.7
        zero_axis = {0: 0, 1: 0, 2: 1, 3: 1, 4: 2, 5: 2}[sequence]
        assert (angles[locked, zero_axis] == 0).all()
        back = euler_to_quaternion(angles[locked], sequence, signs)
        dot = np.abs(np.sum(q[locked].astype(F64) * back.astype(F64), axis=1))
        np.testing.assert_allclose(dot, 1, atol=1e-6)


def test_shapes_dtypes_and_validation():
    e = _angles(7, 0, n=24)
    q = euler_to_quaternion(e.reshape(2, 12, 3), 4, (1, -1, 1))
    assert q.shape == (2, 12, 4) and q.dtype == F32
    assert_bits(q.reshape(-1, 4), euler_to_quaternion(e, 4, (1, -1, 1)), "leading axes")
    assert_bits(euler_to_quaternion(e[3], 4, (1, -1, 1)), euler_to_quaternion(e, 4, (1, -1, 1))[3], "single")
    assert quaternion_to_euler(q, 4, (1, -1, 1)).shape == (2, 12, 3)
    assert quaternion_to_euler(q[0, 0]).shape == (3,)
    assert euler_to_matrix(e[0]).shape == (3, 3) and matrix_to_euler(euler_to_matrix(e)).shape == (24, 3)
    assert_bits(euler_to_quaternion(np.zeros(3, F32)), [0, 0, 0, 1], "identity")
    for bad in (6, -1, 1.0, True):
        with pytest.raises(ValueError):
            euler_to_quaternion(e, bad)
        with pytest.raises(ValueError):
            quaternion_to_euler(q, bad)


def test_fastasin_is_close_to_asin():
    u = np.linspace(-1, 1, 20001, dtype=F32)
    np.testing.assert_allclose(fastasin(u), np.arcsin(u.astype(F64)), atol=3e-7)
    assert fastasin(F32(1)) == F32(1.5707963050) and fastasin(F32(-1)) == -F32(1.5707963050)


def test_quaternion_helpers_and_slerp():
    rng = np.random.default_rng(9)
    a = quaternion_normalize(rng.normal(size=(50, 4)).astype(F32))
    b = quaternion_normalize(rng.normal(size=(50, 4)).astype(F32))
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1, atol=1e-6)
    ident = quaternion_multiply(a, quaternion_inverse(a))
    np.testing.assert_allclose(ident, np.tile([0, 0, 0, 1], (50, 1)), atol=1e-6)
    np.testing.assert_allclose(slerp(a, b, np.zeros(50, F32)), a, atol=1e-6)
    end = slerp(a, b, np.ones(50, F32))
    np.testing.assert_allclose(np.abs(np.sum(end * b, axis=1)), 1, atol=1e-5)
    # halfway between the identity and 90 degrees about x is 45 degrees about x
    half = slerp(np.array([0, 0, 0, 1], F32), euler_to_quaternion(np.array([np.pi / 2, 0, 0], F32)), F32(0.5))
    assert half.shape == (4,)
    np.testing.assert_allclose(half, [np.sin(np.pi / 8), 0, 0, np.cos(np.pi / 8)], atol=1e-6)


# ------------------------------------------------------------------------------ libm32


def _ulps(ours: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """Error of float32 results against a float64 reference, in float32 ulps at the reference."""
    return np.abs(ours.astype(F64) - exact) / np.spacing(np.abs(exact).astype(F32)).astype(F64)


def test_libm32_within_one_ulp_of_numpy():
    """A sweep against numpy's double-precision functions. glibc's sinf/cosf/atanf/asinf/acosf
    are within 1 ulp of the exact result; fdlibm's atan2f goes a little beyond (about 1.3 ulp
    at worst), so it gets 2."""
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.uniform(-10, 10, 40000), rng.uniform(-1e4, 1e4, 10000),
                        rng.uniform(-1e-3, 1e-3, 5000)]).astype(F32)
    y = rng.uniform(-10, 10, len(x)).astype(F32)
    u = np.concatenate([rng.uniform(-1, 1, 40000), 1 - rng.uniform(0, 1e-3, 5000)]).astype(F32)
    u[::2] *= -1
    xd, yd, ud = x.astype(F64), y.astype(F64), u.astype(F64)
    assert _ulps(libm32.sinf(x), np.sin(xd)).max() < 1
    assert _ulps(libm32.cosf(x), np.cos(xd)).max() < 1
    assert _ulps(libm32.atanf(x), np.arctan(xd)).max() < 1
    assert _ulps(libm32.asinf(u), np.arcsin(ud)).max() < 1
    assert _ulps(libm32.acosf(u), np.arccos(ud)).max() < 1
    assert _ulps(libm32.atan2f(y, x), np.arctan2(yd, xd)).max() < 2
    s, c = libm32.sincosf(x)
    assert_bits(s, libm32.sinf(x), "sincosf sine")
    assert_bits(c, libm32.cosf(x), "sincosf cosine")


def test_libm32_special_values():
    nan, inf = F32(np.nan), F32(np.inf)
    assert bits(libm32.sinf(F32(-0.0))) == 0x80000000 and libm32.cosf(F32(-0.0)) == 1
    assert np.isnan(libm32.sinf(np.array([inf, -inf, nan], F32))).all()
    assert np.isnan(libm32.asinf(F32(1.5))) and np.isnan(libm32.acosf(F32(-1.5)))
    assert libm32.acosf(F32(1)) == 0 and libm32.acosf(F32(-1)) == F32(np.pi)
    assert libm32.atanf(inf) == F32(np.pi / 2) and bits(libm32.atanf(F32(-0.0))) == 0x80000000
    y = np.array([0.0, -0.0, 0.0, -0.0, 1.0, -1.0, inf, -inf, 1.0], F32)
    x = np.array([1.0, 1.0, -1.0, -1.0, 0.0, 0.0, inf, -inf, -inf], F32)
    expected = np.array([0.0, -0.0, np.pi, -np.pi, np.pi / 2, -np.pi / 2, np.pi / 4, -3 * np.pi / 4, np.pi], F32)
    assert_bits(libm32.atan2f(y, x), expected, "atan2f special cases")
    assert libm32.sinf(np.zeros((2, 0, 3), F32)).shape == (2, 0, 3)
    assert libm32.sinf(F32(1)).shape == () and libm32.atan2f(F32(1), F32(2)).shape == ()
    assert slerp(np.array([0, 0, 0, 1], F32), np.array([0, 0, 0, 1], F32), F32(0.5)).shape == (4,)
    assert libm32.atan2f(np.ones((3, 1), F32), np.ones(4, F32)).shape == (3, 4)


# glibc 2.36 results that are not the correctly rounded value (and not numpy's), as
# (input bits, result bits); sinf/cosf/asinf/atan2f have their own in test_coordsys.py
LIBM_VECTORS = {
    "acosf": [(0xBF174A89, 0x400CFF1C), (0xBEA48920, 0x3FF2F05C), (0x3F1C3AC9, 0x3F6A159F),
              (0x3EE88FFB, 0x3F8CB5BA)],
    "atanf": [(0xC0F0902B, 0xBFB82274), (0x400CD9A2, 0x3F927884), (0xBE897C99, 0xBE86516E),
              (0xC08AFC35, 0xBFAC1890)],
}


@pytest.mark.parametrize("name", sorted(LIBM_VECTORS))
def test_libm32_known_c_library_results(name):
    fn = getattr(libm32, name)
    for arg, expected in LIBM_VECTORS[name]:
        got = fn(np.array([arg], np.uint32).view(F32))
        assert int(bits(got)[0]) == expected, (name, hex(arg))


@pytest.mark.skipif(_system_glibc_236() is None, reason="needs the system C library to be glibc 2.36 x86-64")
def test_libm32_matches_the_system_glibc_bit_for_bit():
    libm = _system_glibc_236()
    rng = np.random.default_rng(17)
    random_bits = rng.integers(0, 2 ** 32, 4000, dtype=np.uint64).astype(np.uint32).view(F32)
    x = np.concatenate([random_bits, rng.uniform(-8, 8, 4000).astype(F32), rng.uniform(-1, 1, 4000).astype(F32)])
    y = np.roll(x, 5)

    def c_call(name: str, *args: np.ndarray) -> np.ndarray:
        fn = getattr(libm, name)
        fn.restype, fn.argtypes = ctypes.c_float, [ctypes.c_float] * len(args)
        return np.array([fn(*v) for v in zip(*(a.tolist() for a in args))], F32)

    def same(a: np.ndarray, b: np.ndarray) -> bool:
        return bool(((bits(a) == bits(b)) | (np.isnan(a) & np.isnan(b))).all())

    for name in ("sinf", "cosf", "atanf", "asinf", "acosf"):
        assert same(getattr(libm32, name)(x), c_call(name, x)), name
    assert same(libm32.atan2f(y, x), c_call("atan2f", y, x)), "atan2f"
