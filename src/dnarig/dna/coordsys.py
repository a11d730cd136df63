"""Coordinate-system conversion of a loaded DNA (``dna-format.md`` 12).

A DNA's numbers are expressed in a *convention*: the directions of its x, y, z axes
(descriptor ``coordinateSystem``), the Euler rotation sequence and per-axis rotation signs
(``dsce``) and the face winding order (``dsce``, 2.8). :func:`transform_coordinate_system`
re-expresses a loaded DNA in another convention, in place, the way the reference reader does
with ``CoordinateSystemTransformPolicy::Transform``:

>>> import dnarig
>>> from dnarig.dna.coordsys import CoordinateConvention, transform_coordinate_system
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
``cosf``, ``atan2f`` and ``asinf``, whose results are not always correctly rounded. The
rotation maths comes from :mod:`dnarig.dna.rotations`, which uses :mod:`dnarig.dna.libm32`'s bit-exact
reproductions of those functions, and every float32 operation keeps the reference's order
(sums accumulated from +0, degrees <-> radians by ``float32(pi/180)`` and ``float32(180/pi)``),
so the conversion matches the reference's output exactly, signs of zero included, rather
than to the last ulp.
"""

from __future__ import annotations

from dataclasses import dataclass, fields as dc_fields
from typing import Any, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from dnarig.dna.codecs import Ragged
from dnarig.errors import DNAValidationError
from dnarig.dna.model import DNA, FileVersion, JointGroup
from dnarig.dna.rotations import (DEG2RAD, RAD2DEG, euler_to_matrix, euler_to_quaternion, matmul3, matrix_to_euler,
                        quaternion_to_euler)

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
    return matmul3(_basis(src), _basis(dst).T)


# ============================================================================ the conversion

def _vecmat(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Row vectors ``(n, 3)`` times a 3x3 matrix, float32, accumulated from +0 in index order."""
    v = np.asarray(v, F32)
    out = F32(0) + v[:, 0, None] * m[0]
    out = out + v[:, 1, None] * m[1]
    return (out + v[:, 2, None] * m[2]).astype(F32)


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
        r = euler_to_matrix(np.asarray(e, F32).reshape(-1, 3), self.src_sequence, self.src_signs)
        r = matmul3(matmul3(self.cm.T, r), self.cm)
        return matrix_to_euler(r, self.dst_sequence, self.dst_signs)

    def rotations(self, e: np.ndarray) -> np.ndarray:
        """The same in the DNA's rotation unit."""
        e = np.asarray(e, F32).reshape(-1, 3)
        if not self.degrees:
            return self.rotations_rad(e)
        return (self.rotations_rad(e * DEG2RAD) * RAD2DEG).astype(F32)

    def quaternions(self, q: np.ndarray) -> np.ndarray:
        """Quaternions ``(n, 4)`` via Euler angles (source) and back (target)."""
        e = quaternion_to_euler(np.asarray(q, F32).reshape(-1, 4), self.src_sequence, self.src_signs)
        return euler_to_quaternion(self.rotations_rad(e), self.dst_sequence, self.dst_signs)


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
    cm = matmul3(_basis(src.axes), _basis(dst.axes).T)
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
