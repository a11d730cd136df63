"""Joint groups (``riglogic-eval.md`` 7.2-7.5): the dense joint-matrix blocks.

Each group is split into a *linear* part (translations, scales, and rotations of Euler
joints: ``out[row] = M[row] . v[inputs]``) and a *quaternion* part (rotation rows of joints
whose rotation representation is quaternion: one quaternion per column, blended by the
column's control and multiplied up). Both parts are pruned, and every LOD uses a prefix of
rows and columns: switching LOD only changes two counts. Quaternion columns are in RigLogic's
LOD order; linear columns sit in lane slots by control index (``compile_kernels._lane_slots``),
so that a value's float32 sum does not depend on how the joint matrix is cut into groups.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from dnarig.rig import joint_kernels, kernels
from dnarig.dna.bulk import stored_array
from dnarig.dna.model import DNA, JointGroup
from dnarig.dna.rotations import DEG2RAD, euler_to_quaternion
from dnarig.rig.stages import compile_kernels
from dnarig.rig.stages.base import F32, Frame, Layout, pack
from dnarig.rig.stages.outputs import check_inputs


_STORED_F32 = np.dtype(">f4")


def lod_column_order(nonzero: np.ndarray, rows_per_lod: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """RigLogic's column reordering (7.3 step 4): swap columns so that each LOD's used
    columns form a prefix. ``nonzero`` is ``(rows, cols)``; returns (column permutation,
    columns used per LOD). The swap order matters for quaternion parts and is reproduced."""
    n_rows, cols = nonzero.shape
    rows = np.asarray(rows_per_lod, np.int64)
    # first row with a non-zero per column; LOD l uses column c iff that row < rows[l]
    first = np.where(nonzero.any(axis=0), nonzero.argmax(axis=0), n_rows) if n_rows else np.zeros(cols, np.int64)
    used_by = (rows[None, :] > first[:, None]).sum(axis=1).astype(np.int64)
    order, counts = kernels.lod_column_order(used_by, len(rows))
    return order.astype(np.intp), counts.astype(np.intp)


@dataclass(frozen=True)
class GroupPart:
    """One pruned, column-ordered part of a joint group."""

    matrix: np.ndarray  # (rows, cols) float32, rows and columns in evaluation order
    inputs: np.ndarray  # (cols,) control indices (-1: a padding column, all zeros)
    outputs: np.ndarray  # (rows,) joint * 9 + attribute
    rows: np.ndarray  # (lods,) rows used per LOD
    cols: np.ndarray  # (lods,) columns used per LOD (padding included)
    used: np.ndarray  # (cols,) how many leading LODs use each column (0: padding)

    def registered_inputs(self, lod: int) -> np.ndarray:
        """The controls LOD ``lod`` reads (its rows have a value in their column)."""
        return self.inputs[self.used > lod]


def split_group(group: JointGroup, quaternion_joint: np.ndarray, lod_count: int,
                thresholds: Sequence[float], first_lod: int = 0) -> tuple[GroupPart, GroupPart]:
    """The (linear, quaternion) parts of a group, pruned by ``thresholds`` (translation,
    rotation, scale) and with columns reordered (7.2, 7.3). Only the rows and columns that
    LODs ``>= first_lod`` use are kept (they are prefixes)."""
    return split_groups([group], quaternion_joint, lod_count, thresholds, first_lod)[0]


def _joined(arrays: list) -> np.ndarray:
    """``arrays`` one after another as one float32 array: a view when they already lie so
    in one array (as the binary reader gives a layer's joint-group values), else a copy."""
    if arrays and all(a.dtype == F32 and a.flags.c_contiguous for a in arrays):
        base = arrays[0].base
        if isinstance(base, np.ndarray) and base.ndim == 1 and base.dtype == F32 and base.flags.c_contiguous \
                and all(a.base is base for a in arrays):
            origin = base.__array_interface__["data"][0]
            at = (arrays[0].__array_interface__["data"][0] - origin) // 4
            end = at
            for a in arrays:
                if a.__array_interface__["data"][0] != origin + 4 * end:
                    break
                end += a.size
            else:
                return base[at:end]
    return np.concatenate(arrays, dtype=F32) if arrays else np.zeros(0, F32)


def _matrices(groups: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every group's values as :func:`compile_kernels.split_groups` takes them: ``(flat, at,
    sizes)``. When all are still held as stored in one buffer (a file read by
    :func:`dnarig.read`, :class:`~dnarig.dna.bulk.MappedFields`), ``flat`` is that buffer's
    bytes and ``at`` byte offsets, so nothing is converted first; otherwise the float32
    values one after another (:func:`_joined`) and element offsets."""
    stored = [stored_array(g, "values") for g in groups]
    base = stored[0].base if stored and stored[0] is not None else None
    if base is not None and all(a is not None and a.base is base and a.dtype == _STORED_F32 for a in stored):
        flat = np.frombuffer(base, np.uint8)
        origin = flat.__array_interface__["data"][0]
        at = np.array([a.__array_interface__["data"][0] - origin for a in stored], np.int64)
        return flat, at, np.array([a.size for a in stored], np.int64)
    values = [np.asarray(g.values).reshape(-1) for g in groups]
    sizes = np.array([v.size for v in values], np.int64)
    return _joined(values), np.concatenate(([0], np.cumsum(sizes))).astype(np.int64), sizes


def split_groups(groups: Sequence[JointGroup], quaternion_joint: np.ndarray, lod_count: int,
                 thresholds: Sequence[float], first_lod: int = 0,
                 packed: Optional[list] = None) -> list[tuple[GroupPart, GroupPart]]:
    """:func:`split_group` of every group, in one compiled pass (:func:`compile_kernels.split_groups`).
    A group's rows are its first ``lods[0]`` (LOD 0's); a rotation row is a quaternion row when
    ``quaternion_joint[joint]``. The parts' arrays are views of a few flat arrays; ``packed``, if
    given, receives the linear parts' matrices one after another, padded as
    :class:`LinearGroups` keeps them (its ``values``)."""
    groups = list(groups)
    n = len(groups)
    n_out = np.array([len(g.output_indices) for g in groups], np.int64)
    n_in = np.array([len(g.input_indices) for g in groups], np.int64)
    flat_values, value_at, sizes = _matrices(groups)
    wrong = np.flatnonzero(sizes != n_out * n_in)
    if len(wrong):
        k = int(wrong[0])
        raise ValueError(f"cannot reshape array of size {sizes[k]} into shape ({n_out[k]},{n_in[k]})")

    def flat(arrays: list, dtype) -> np.ndarray:
        return np.concatenate(arrays, dtype=dtype) if arrays else np.zeros(0, dtype)

    def starts(counts: np.ndarray) -> np.ndarray:
        return np.concatenate(([0], np.cumsum(counts))).astype(np.int64)

    given = [np.asarray(g.lods, np.int64)[:lod_count] for g in groups]
    lods = np.zeros((n, lod_count), np.int64)
    n_lods = np.array([len(x) for x in given], np.int64)
    lods[np.repeat(np.arange(n), n_lods), np.arange(int(n_lods.sum())) - np.repeat(starts(n_lods)[:-1], n_lods)] = \
        flat(given, np.int64)
    if lod_count and not 0 <= first_lod < lod_count and (np.minimum(lods[:, 0], n_out) > 0).any():
        raise IndexError(f"first LOD {first_lod} out of range for {lod_count} LODs")
    quaternion_joint = np.asarray(quaternion_joint, np.bool_)
    (*values, inputs, outputs, used), shape, rows, cols, present, bad = compile_kernels.split_groups(
        flat_values, value_at, n_out,
        flat([g.input_indices for g in groups], np.int64), starts(n_in),
        flat([g.output_indices for g in groups], np.int64), starts(n_out), lods, quaternion_joint,
        np.asarray(thresholds, F32), first_lod, joint_kernels.JOINT_VALUE_PADDING)
    linear_values, quaternion_values = values
    if packed is not None:
        packed.append(linear_values)
    if bad >= 0:
        joints = np.asarray(groups[bad].output_indices, np.int64)[:lods[bad, 0]] // 9
        raise IndexError(f"index {int(joints.max())} is out of bounds for axis 0 with size {len(quaternion_joint)}")
    out = []
    at_v, at_i, at_o = [0, 0], 0, 0
    shape_l, present_l = shape.tolist(), present.tolist()
    for g in range(n):
        pair = []
        for part in (0, 1):
            if not present_l[g][part]:  # nothing of this kind: an empty part
                empty = np.zeros(0, np.intp)
                zeros = np.zeros(lod_count, np.intp)
                pair.append(GroupPart(np.zeros((0, 0), F32), empty, empty, zeros, zeros, empty))
                continue
            r, c = shape_l[g][part]
            v = at_v[part]
            pair.append(GroupPart(values[part][v:v + r * c].reshape(r, c), inputs[at_i:at_i + c],
                                  outputs[at_o:at_o + r], rows[g, part], cols[g, part], used[at_i:at_i + c]))
            at_v[part], at_i, at_o = v + r * c, at_i + c, at_o + r
        out.append((pair[0], pair[1]))
    return out


def _first_appearance(joints: np.ndarray) -> np.ndarray:
    _, first = np.unique(joints, return_index=True)
    return joints[np.sort(first)]


def _joints_up_to(order: np.ndarray, row_joints: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Per LOD: how many of ``order`` are evaluated (up to the joint of the last used row)."""
    out = np.zeros(len(rows), np.intp)
    for lod, n in enumerate(rows):
        if n:
            out[lod] = int(np.nonzero(order == row_joints[n - 1])[0][0]) + 1
    return out


#: joint-matrix values a LOD must use before its parts are spread over threads
PARALLEL_WORK = 200_000


class LinearGroups:
    """The linear parts of all joint groups, plus the Euler -> quaternion conversion of their
    joints in quaternion output mode (7.3, 7.4).

    All parts are packed into flat arrays (row-major values, inputs, output slots, per-LOD row
    and column counts) evaluated by one compiled kernel (:mod:`dnarig.rig.joint_kernels`).
    ``storage`` ("float32", "float16", "bfloat16") is how the values are kept; sums are float32.
    """

    def __init__(self, parts: list[GroupPart], layout: Layout, parallel: bool = True,
                 storage: str = "float32", packed: Optional[np.ndarray] = None) -> None:
        """``packed``: the parts' matrices already laid out as :attr:`values` are (float32),
        as :func:`split_groups` gives them, so that they are not copied again."""
        self.layout = layout
        self.storage = storage
        self.parts = [p for p in parts if len(p.outputs)]
        lods = max(layout.lod_count, 1)

        def offsets(sizes) -> np.ndarray:
            return np.concatenate(([0], np.cumsum(sizes, dtype=np.int64))).astype(np.int64)

        ps = self.parts
        # row-major parts, then the zeros that the kernel's vector loads may read past the last row
        values = packed if packed is not None else np.concatenate(
            [p.matrix.reshape(-1) for p in ps] + [np.zeros(joint_kernels.JOINT_VALUE_PADDING, F32)], dtype=F32)
        # float32 is kept as it is (encoding would only check a range that float32 always has)
        self.values = values if storage == "float32" else joint_kernels.encode_values(values, storage)
        self.value_offsets = offsets([p.matrix.size for p in ps])
        self.n_cols = np.array([p.matrix.shape[1] for p in ps], np.int64)
        self.inputs = np.concatenate([p.inputs for p in ps]).astype(np.int64) if ps else np.zeros(0, np.int64)
        self.input_offsets = offsets([len(p.inputs) for p in ps])
        self.targets = (np.concatenate([layout.output_attribute(p.outputs) for p in ps]).astype(np.int64)
                        if ps else np.zeros(0, np.int64))
        self.target_offsets = offsets([len(p.outputs) for p in ps])
        self.rows = np.array([p.rows for p in ps], np.int64).reshape(len(ps), lods)
        self.cols = np.array([p.cols for p in ps], np.int64).reshape(len(ps), lods)
        self.lods = lods
        used = np.concatenate([p.used for p in ps]) if ps else np.zeros(0, np.int64)
        # (L, controls) bool: the controls some part reads at each LOD
        self._registered = compile_kernels.registered_controls(self.inputs, used, lods)
        # spread the parts over threads where a LOD has enough work, if outputs are disjoint
        # (else "the later group wins" needs the serial order) and the machine allows it
        disjoint = len(np.unique(self.targets)) == len(self.targets)
        work = (self.rows * self.cols).sum(axis=0) if ps else np.zeros(lods, np.int64)
        big = work >= PARALLEL_WORK
        usable = bool(disjoint and parallel and big.any() and kernels.parallel_is_safe())
        self.parallel_lods = big & usable
        # quaternion output: joints to convert per part and LOD; one batched conversion per LOD
        # when no joint is written by two parts (else part by part, as the reference re-converts)
        self.convert = []
        if layout.quaternion:
            for p in ps:
                order = _first_appearance(p.outputs // 9)
                self.convert.append((order, _joints_up_to(order, p.outputs // 9, p.rows)))
        all_joints = np.concatenate([o for o, _ in self.convert]) if self.convert else np.zeros(0, np.intp)
        self.shared_joints = len(np.unique(all_joints)) != len(all_joints)
        self.convert_at_lod = [np.concatenate([o[:n[lod]] for o, n in self.convert] or [np.zeros(0, np.intp)])
                               for lod in range(lods)]
        #: ``(ints, floats)`` of :func:`kernels.linear_to_quaternions` (layout: :mod:`dnarig.rig.kernels`)
        self.packed = pack(
            [len(self.convert), lods, layout.degrees, layout.rotation_sequence],
            [np.concatenate(([0], np.cumsum([len(o) for o, _ in self.convert]))),
             np.array([n for _, n in self.convert], np.int64).reshape(-1),
             np.concatenate([o * 10 + 3 for o, _ in self.convert] or [np.zeros(0, np.intp)])],
            [layout.rotation_sign])

    def registered_inputs(self, lod: int) -> list[np.ndarray]:
        """The distinct controls the parts read at ``lod``, ascending (one array; they count
        for the PSDs, 6.2)."""
        return [np.flatnonzero(self._registered[lod])]

    def kernel_arguments(self) -> tuple:
        """The packed arrays the kernel takes after ``(controls, out, out_offset, lod, lods, begin, end)``."""
        return (self.values, self.value_offsets, self.n_cols, self.inputs, self.input_offsets, self.targets,
                self.target_offsets, self.rows.reshape(-1), self.cols.reshape(-1))

    def _kernel(self, frame: Frame, lod: int, begin: int, end: int) -> None:
        kernel = (joint_kernels.linear_joint_groups_parallel if self.parallel_lods[lod]
                  else joint_kernels.linear_joint_groups)
        kernel(frame.controls, frame.joints, 0, lod, self.lods, begin, end, *self.kernel_arguments())

    def run(self, frame: Frame, lod: int) -> None:
        """The linear parts at ``lod``, with quaternion output each part's joints converted to
        quaternions after it; when no joint is written by two parts all parts run first, then one
        conversion (else part by part, as the reference re-converts)."""
        if not self.parts:
            return
        if not self.layout.quaternion:
            self._kernel(frame, lod, 0, len(self.parts))
        elif not self.shared_joints:
            self._kernel(frame, lod, 0, len(self.parts))
            kernels.linear_to_quaternions(frame.joints, lod, 0, len(self.parts), *self.packed)
        else:
            for k in range(len(self.parts)):
                self._kernel(frame, lod, k, k + 1)
                kernels.linear_to_quaternions(frame.joints, lod, k, k + 1, *self.packed)


class QuaternionGroups:
    """Rotation rows of quaternion-represented joints (7.5): per column a quaternion, lerped
    from identity by the column's control, normalised and multiplied onto an accumulator
    (compiled kernel); the results are written as quaternions or converted to Euler angles."""

    def __init__(self, parts: list[GroupPart], layout: Layout) -> None:
        self.layout = layout
        lods = max(layout.lod_count, 1)
        quats, orders, counts, kept = [], [], [], []
        for p in parts:
            if not len(p.outputs):
                continue
            row_joints = p.outputs // 9
            order = _first_appearance(row_joints)
            euler = np.zeros((len(order), p.matrix.shape[1], 3), F32)
            where = np.searchsorted(np.sort(order), row_joints)
            joint_pos = np.argsort(order)[where]
            euler[joint_pos, :, p.outputs % 9 - 3] = p.matrix
            if layout.degrees:
                euler = euler * DEG2RAD
            quats.append(euler_to_quaternion(euler, layout.rotation_sequence, layout.rotation_sign).reshape(-1))
            orders.append(order)
            counts.append(_joints_up_to(order, row_joints, p.rows))
            kept.append(p)
        self.parts = kept
        sizes = [len(q) for q in quats]
        self.quats = np.concatenate(quats).astype(F32) if quats else np.zeros(0, F32)
        self.quat_offsets = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        self.n_cols = np.array([p.matrix.shape[1] for p in kept], np.int64)
        self.inputs = np.concatenate([p.inputs for p in kept]).astype(np.int64) if kept else np.zeros(0, np.int64)
        self.input_offsets = np.concatenate(([0], np.cumsum([len(p.inputs) for p in kept]))).astype(np.int64)
        self.cols = np.array([p.cols for p in kept], np.int64).reshape(len(kept), lods)
        self.joint_counts = np.array(counts, np.int64).reshape(len(kept), lods)
        # output slot of every accumulated joint, per LOD (parts in order: a later part wins)
        self.slots = [np.concatenate([o[:n[lod]] for o, n in zip(orders, counts)] or [np.zeros(0, np.intp)])
                      * layout.attributes + 3 for lod in range(lods)]
        n = len(kept)
        inputs_at = kernels.QG_HEAD + n * kernels.QG_RECORD + 2 * n * lods
        slots_at = inputs_at + len(self.inputs)
        slot_offsets = np.concatenate(([0], np.cumsum([len(o) for o in orders]))).astype(np.int64)
        records = np.stack([self.n_cols, inputs_at + self.input_offsets[:-1], 3 + self.quat_offsets[:-1],
                            slots_at + slot_offsets[:-1]], axis=1) if n else np.zeros((0, kernels.QG_RECORD), np.int64)
        #: ``(ints, floats)`` of :func:`kernels.quaternion_groups` (layout: :mod:`dnarig.rig.kernels`)
        self.packed = pack(
            [n, lods, layout.quaternion, layout.degrees, layout.rotation_sequence],
            [records.reshape(-1), self.cols.reshape(-1), self.joint_counts.reshape(-1), self.inputs,
             np.concatenate(orders or [np.zeros(0, np.intp)]) * layout.attributes + 3],
            [layout.rotation_sign, self.quats])

    def registered_inputs(self, lod: int) -> list[np.ndarray]:
        return [p.registered_inputs(lod) for p in self.parts]

    def run(self, frame: Frame, lod: int) -> None:
        if self.parts:
            kernels.quaternion_groups(frame.controls, frame.joints, lod, *self.packed)


def build_joint_groups(dna: DNA, layout: Layout, thresholds: Sequence[float], first_lod: int = 0,
                       parallel: bool = True, storage: str = "float32") -> tuple[LinearGroups, QuaternionGroups]:
    """Split and compile every joint group of the DNA, keeping what LODs ``>= first_lod`` use."""
    jbmd = dna.joint_behavior_metadata
    quat = (jbmd.rotation_representation(layout.joints) == 1) if jbmd is not None else np.zeros(layout.joints, bool)
    packed: list = []
    parts = split_groups(dna.behavior.joint_groups if dna.behavior else [], quat, layout.lod_count, thresholds,
                         first_lod, packed)
    linear, quaternion = [p[0] for p in parts], [p[1] for p in parts]
    for kind, kept in (("linear", linear), ("quaternion", quaternion)):
        for k, part in enumerate(kept):  # the kernels read controls[input] unchecked
            check_inputs(part.inputs, layout, f"joint group {k} ({kind} rows)")
    return LinearGroups(linear, layout, parallel, storage, packed[0]), QuaternionGroups(quaternion, layout)
