"""Compiled twist/swing (``riglogic-eval.md`` 7.6): every set-up of a rig over all frames, in
place, from one packed pair of arrays (:attr:`dnarig.rig.stages.twist_swing.TwistSwing.packed`).

Packed layout (built by :class:`~dnarig.rig.stages.twist_swing.TwistSwing`):

``ints`` (int64)::

    [TS_SETUPS]      S, the number of set-ups
    [TS_ATTRIBUTES]  A, values per joint in the joint buffer (9 Euler, 10 quaternion)
    [TS_QUATERNION]  1: write quaternions (x, y, z, w), 0: Euler angles
    [TS_DEGREES]     1: Euler angles in degrees (the DNA's unit), 0: radians
    [TS_SEQUENCE]    the rotation sequence 0..5 (Euler output)
    then S records of TS_RECORD values, at TS_HEAD + s * TS_RECORD:
      [0:4]  input controls x, y, z, w
      [4]    swing axis (0 x, 1 y, 2 z), -1: no swing
      [5]    the twist's own axis (used only without a swing), -1: no twist
      [6:9]  output begin, swing end, twist end: the set-up's swing outputs are entries
             [begin, swing end) and its twist outputs [swing end, twist end) of the outputs
    then the outputs: one joint index per entry, at TS_HEAD + S * TS_RECORD

``floats`` (float32): ``[sign x, sign y, sign z, weight of each output entry...]``.

The arithmetic is that of the reference in float32, operation by operation; a later write to
a joint wins, and LOD is ignored (as in the reference).
"""

from __future__ import annotations

import numba
import numpy as np

from dnarig.dna.rotation_kernels import scalar_quaternion_multiply, scalar_slerp
from dnarig.rig.kernels import write_rotation

TS_SETUPS, TS_ATTRIBUTES, TS_QUATERNION, TS_DEGREES, TS_SEQUENCE = range(5)
TS_HEAD = 5
TS_RECORD = 9
TS_SIGNS = 3  # floats: the signs, then the weights


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
def twist_of(x, y, z, w, axis):  # pragma: no cover - compiled
    """The twist of ``(x, y, z, w)`` about ``axis``: the axis component and ``w`` kept, the
    others zeroed, times ``1 / sqrt(squared length)``; the identity where that length is 0."""
    zero = np.float32(0)
    a = x if axis == 0 else (y if axis == 1 else z)
    norm2 = a * a + w * w
    if norm2 == zero:
        return zero, zero, zero, np.float32(1)
    r = np.float32(1) / np.sqrt(norm2)
    tx = (x if axis == 0 else zero) * r
    ty = (y if axis == 1 else zero) * r
    tz = (z if axis == 2 else zero) * r
    return tx, ty, tz, w * r


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy", inline="always")
def inverse(x, y, z, w):  # pragma: no cover - compiled
    """``conjugate(q) * (1 / |q|^2)``: the reciprocal taken once and multiplied in, as the
    reference does (dividing each component differs in the last bit)."""
    r = np.float32(1) / (x * x + y * y + z * z + w * w)
    return -x * r, -y * r, -z * r, w * r


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def twist_swing(controls, joints, ints, floats):  # pragma: no cover - compiled
    """Overwrite the rotation of every twist/swing output joint of each frame of ``joints``
    (N, J * A) from ``controls`` (N, C), set-up by set-up (both may be column views)."""
    n_setups = ints[TS_SETUPS]
    attributes = ints[TS_ATTRIBUTES]
    quaternion = ints[TS_QUATERNION] != 0
    degrees = ints[TS_DEGREES] != 0
    sequence = ints[TS_SEQUENCE]
    s0 = floats[0]
    s1 = floats[1]
    s2 = floats[2]
    outputs = TS_HEAD + n_setups * TS_RECORD
    zero = np.float32(0)
    one = np.float32(1)
    for f in range(controls.shape[0]):
        for s in range(n_setups):
            h = TS_HEAD + s * TS_RECORD
            qx = controls[f, ints[h]]
            qy = controls[f, ints[h + 1]]
            qz = controls[f, ints[h + 2]]
            qw = controls[f, ints[h + 3]]
            swing_axis = ints[h + 4]
            swing_end = ints[h + 7]
            if swing_axis >= 0:
                tx, ty, tz, tw = twist_of(qx, qy, qz, qw, swing_axis)
                tx, ty, tz, tw = inverse(tx, ty, tz, tw)  # T^-1, also the merged twist's part
                px, py, pz, pw = scalar_quaternion_multiply(qx, qy, qz, qw, tx, ty, tz, tw)
                sx, sy, sz, sw = inverse(px, py, pz, pw)  # S^-1
                for k in range(ints[h + 6], swing_end):
                    bx, by, bz, bw = scalar_slerp(sx, sy, sz, sw, zero, zero, zero, one, floats[TS_SIGNS + k])
                    rx, ry, rz, rw = scalar_quaternion_multiply(tx, ty, tz, tw, bx, by, bz, bw)
                    write_rotation(joints, f, ints[outputs + k] * attributes + 3, rx, ry, rz, rw, quaternion, degrees,
                           sequence, s0, s1, s2)
            else:
                tx, ty, tz, tw = twist_of(qx, qy, qz, qw, max(ints[h + 5], 0))
            for k in range(swing_end, ints[h + 8]):
                bx, by, bz, bw = scalar_slerp(tx, ty, tz, tw, zero, zero, zero, one, floats[TS_SIGNS + k])
                write_rotation(joints, f, ints[outputs + k] * attributes + 3, bx, by, bz, bw, quaternion, degrees,
                       sequence, s0, s1, s2)
