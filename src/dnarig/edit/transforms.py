"""``translate``, ``rotate`` and ``scale`` the whole rig: neutral joints, vertices, normals,
blend shape deltas and the translation rows of joint groups.

Points move; deltas, normals and joint-group translation rows are vectors. Neutral joint
translations are relative to the parent, so only the roots' are points.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from dnarig.dna.model import DNA
from dnarig.dna.rotations import euler_to_matrix, matrix_to_euler
from dnarig.errors import EditError
from dnarig.edit.indices import ATTRS, roots


def _vec3(value, what: str) -> np.ndarray:
    v = np.asarray(value, np.float64)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise EditError(f"{what} must be three finite numbers [x, y, z], got {value!r}")
    return v


def _meshes(dna: DNA) -> list:
    return dna.geometry.meshes if dna.geometry is not None else []


def translate(dna: DNA, offset: Sequence[float]) -> DNA:
    """Move the rig by ``offset`` ``[x, y, z]``: the root joints' neutral translations and
    every vertex (in place; returns ``dna``)."""
    o = _vec3(offset, "offset")
    d = dna.definition
    t = np.asarray(d.neutral_joint_translations, np.float32).copy()
    r = roots(dna)
    t[r] = (t[r].astype(np.float64) + o).astype(np.float32)
    d.neutral_joint_translations = t
    for mesh in _meshes(dna):
        mesh.positions = (np.asarray(mesh.positions, np.float64) + o).astype(np.float32)
    return dna


def _translation_rows(dna: DNA, joints: np.ndarray):
    """(group, row positions (k,), attribute (k,)) of the translation rows of ``joints``."""
    for g in dna.behavior.joint_groups if dna.behavior is not None else []:
        out = np.asarray(g.output_indices, np.int64)
        rows = np.nonzero(np.isin(out // ATTRS, joints) & (out % ATTRS < 3))[0]
        if len(rows):
            yield g, rows, out[rows]


def _fixed_axes_rotation(degrees: np.ndarray) -> np.ndarray:
    """The column-vector rotation ``(3, 3)`` float64 about the fixed x, then y, then z axis:
    ``Rz(c) @ Ry(b) @ Rx(a)``."""
    (ca, cb, cc), (sa, sb, sc) = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rz @ ry @ rx


def rotate(dna: DNA, degrees: Sequence[float], origin: Sequence[float] = (0.0, 0.0, 0.0)) -> DNA:
    """Rotate the rig about ``origin`` by ``degrees`` ``[x, y, z]`` (about the fixed x, then
    y, then z axis): root joints (position and orientation), vertices, normals, blend shape
    deltas and the roots' joint-group translation rows (in place; returns ``dna``).
    The roots' joint-group rotation rows are Euler deltas and are kept as they are."""
    R = _fixed_axes_rotation(_vec3(degrees, "degrees"))
    o = _vec3(origin, "origin")
    d, desc = dna.definition, dna.descriptor
    r = roots(dna)
    t = np.asarray(d.neutral_joint_translations, np.float32).copy()
    t[r] = ((t[r].astype(np.float64) - o) @ R.T + o).astype(np.float32)
    d.neutral_joint_translations = t
    rot = np.asarray(d.neutral_joint_rotations, np.float32).copy()
    unit = np.float64(np.pi / 180) if desc.rotation_unit == 0 else np.float64(1)
    row = euler_to_matrix((rot[r] * unit).astype(np.float32), desc.rotation_sequence, desc.rotation_sign)
    new_row = row.astype(np.float64) @ R.T  # row-vector form of R @ R_root
    rot[r] = (matrix_to_euler(new_row, desc.rotation_sequence, desc.rotation_sign) / unit).astype(np.float32)
    d.neutral_joint_rotations = rot
    for mesh in _meshes(dna):
        mesh.positions = ((np.asarray(mesh.positions, np.float64) - o) @ R.T + o).astype(np.float32)
        mesh.normals = (np.asarray(mesh.normals, np.float64) @ R.T).astype(np.float32)
        for tg in mesh.blend_shape_targets:
            tg.deltas = (np.asarray(tg.deltas, np.float64).reshape(-1, 3) @ R.T).astype(np.float32)
    for g, rows, out in _translation_rows(dna, r):
        m = g.matrix.astype(np.float64)
        for j in np.unique(out // ATTRS):
            at = rows[out // ATTRS == j]
            block = np.zeros((3, m.shape[1]))
            block[out[out // ATTRS == j] % ATTRS] = m[at]
            turned = R @ block
            missing = np.setdiff1d(np.arange(3), out[out // ATTRS == j] % ATTRS)
            if np.abs(turned[missing]).max(initial=0) > 0:
                raise EditError(f"root joint {d.joint_names[j]!r} has joint-group rows for only some translation "
                                f"axes; rotating them needs all three")
            m[at] = turned[out[out // ATTRS == j] % ATTRS]
        g.values = m.astype(np.float32).reshape(-1)
    return dna


def scale(dna: DNA, factor: float, origin: Sequence[float] = (0.0, 0.0, 0.0)) -> DNA:
    """Scale the rig by ``factor`` about ``origin``: vertices ``p -> origin + factor (p -
    origin)``, root joints' neutral translations as points, the others' and every blend
    shape delta and joint-group translation row times ``factor`` (in place; returns ``dna``)."""
    f = float(factor) if isinstance(factor, (int, float, np.floating, np.integer)) else None
    if f is None or not np.isfinite(f) or f <= 0:
        raise EditError(f"factor must be a positive number, got {factor!r}")
    o = _vec3(origin, "origin")
    d = dna.definition
    t = np.asarray(d.neutral_joint_translations, np.float64) * f
    r = roots(dna)
    t[r] += o * (1 - f)
    d.neutral_joint_translations = t.astype(np.float32)
    for mesh in _meshes(dna):
        mesh.positions = ((np.asarray(mesh.positions, np.float64) - o) * f + o).astype(np.float32)
        for tg in mesh.blend_shape_targets:
            tg.deltas = (np.asarray(tg.deltas, np.float64) * f).astype(np.float32)
    if dna.behavior is not None:
        for g in dna.behavior.joint_groups:
            rows = np.asarray(g.output_indices, np.int64) % ATTRS < 3
            if rows.any():
                m = g.matrix.copy()
                m[rows] = (m[rows].astype(np.float64) * f).astype(np.float32)
                g.values = m.reshape(-1)
    return dna
