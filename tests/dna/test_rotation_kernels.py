"""The scalar compiled rotation maths (``dnarig.dna.rotation_kernels``) against the vectorised
numpy functions they serve kernels for, and the C library's functions against the
reproductions in ``dnarig.dna.libm32``: bit for bit, specials included."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from dnarig.dna import libm32, rotation_kernels as rk
from dnarig.dna.rotations import euler_to_quaternion, fastasin, quaternion_multiply, quaternion_normalize, \
    quaternion_to_euler, slerp

F32 = np.float32


def _same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-element bit equality, any NaN equal to any NaN."""
    a, b = np.asarray(a, F32), np.asarray(b, F32)
    return (a.view(np.uint32) == b.view(np.uint32)) | (np.isnan(a) & np.isnan(b))


def _values(rng, n: int) -> np.ndarray:
    """Random float32 of every kind: uniform in [-4, 4] and [-1, 1], random bit patterns, specials."""
    special = np.array([0, -0.0, 1, -1, 0.5, -0.5, np.inf, -np.inf, np.nan, 1e-30, -1e-40, 3.4e38], F32)
    return np.concatenate([rng.uniform(-4, 4, n).astype(F32), rng.uniform(-1, 1, n).astype(F32),
                           rng.integers(0, 2 ** 32, n, dtype=np.uint64).astype(np.uint32).view(F32), special])


@njit(error_model="numpy")
def _libm(x, y, out):
    for i in range(x.size):
        out[0, i] = rk.scalar_sinf(x[i])
        out[1, i] = rk.scalar_cosf(x[i])
        out[2, i], out[3, i] = rk.scalar_sincosf(x[i])
        out[4, i] = rk.scalar_atanf(x[i])
        out[5, i] = rk.scalar_atan2f(y[i], x[i])
        out[6, i] = rk.scalar_asinf(x[i])
        out[7, i] = rk.scalar_acosf(x[i])
        out[8, i] = rk.scalar_expf(x[i])
        out[9, i] = rk.scalar_tanhf(x[i])
        out[10, i] = rk.scalar_fastasin(x[i])


def test_compiled_c_library_functions_match_the_reproductions():
    x = _values(np.random.default_rng(3), 20000)
    y = np.roll(x, 7)
    out = np.empty((11, x.size), F32)
    _libm(x, y, out)
    s, c = libm32.sincosf(x)
    with np.errstate(all="ignore"):
        expected = [libm32.sinf(x), libm32.cosf(x), s, c, libm32.atanf(x), libm32.atan2f(y, x), libm32.asinf(x),
                    libm32.acosf(x), libm32.expf(x), libm32.tanhf(x), fastasin(x)]
    for k, e in enumerate(expected):
        bad = ~_same(out[k], e)
        assert not bad.any(), (k, x[bad][:5])


@njit(error_model="numpy")
def _rotations(q, r, e, t, seq, signs, out):
    s0, s1, s2 = signs[0], signs[1], signs[2]
    for i in range(q.shape[0]):
        a, b = q[i], r[i]
        out[i, 0:4] = rk.scalar_quaternion_multiply(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3])
        out[i, 4:8] = rk.scalar_quaternion_normalize(a[0], a[1], a[2], a[3])
        out[i, 8:12] = rk.scalar_euler_to_quaternion(e[i, 0], e[i, 1], e[i, 2], seq, s0, s1, s2)
        out[i, 12:15] = rk.scalar_quaternion_to_euler(a[0], a[1], a[2], a[3], seq, s0, s1, s2)
        out[i, 15:19] = rk.scalar_slerp(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], t[i])


@pytest.mark.parametrize("seq", range(6))
def test_scalar_rotations_match_the_vectorised_ones(seq):
    rng = np.random.default_rng(seq)
    n = 4000
    q = rng.normal(size=(n, 4)).astype(F32)
    q[: n // 2] = quaternion_normalize(q[: n // 2])
    q[10] = [0, 0, 0, 0]
    q[11] = [np.nan, 0, 0, 1]
    q[12] = [0.5, 0.5, 0.5, 0.5]  # gimbal lock in several sequences
    q[13] = [0.70710677, 0, 0.70710677, 0]
    q[14] = [0, 0.70710677, 0, 0.70710677]
    q[15] = [0, 0, 0.70710677, 0.70710677]
    r = np.roll(q, 3, axis=0)
    r[20] = q[20]  # parallel: slerp's linear branch
    r[21] = -q[21]
    e = rng.uniform(-7, 7, (n, 3)).astype(F32)
    e[5] = [np.inf, 0, np.nan]
    t = rng.uniform(-0.5, 1.5, n).astype(F32)
    signs = np.array([1, -1, 1] if seq % 2 else [-1, 1, 1], F32)
    out = np.empty((n, 19), F32)
    with np.errstate(all="ignore"):
        _rotations(q, r, e, t, seq, signs, out)
        expected = [quaternion_multiply(q, r), quaternion_normalize(q), euler_to_quaternion(e, seq, signs),
                    quaternion_to_euler(q, seq, signs), slerp(q, r, t)]
    for (lo, hi), exp in zip([(0, 4), (4, 8), (8, 12), (12, 15), (15, 19)], expected):
        bad = ~_same(out[:, lo:hi], exp)
        assert not bad.any(), (lo, np.argwhere(bad)[:5])
