"""Semantic validation of a :class:`~dnarig.dna.model.DNA` (``dna-format.md`` 7 and 13).

The reader only checks what it needs to parse bytes safely. This module checks what RigLogic
and the LOD filter *assume*: every index within its index space, parallel arrays of equal
length, per-LOD arrays with ``lodCount`` entries, a joint hierarchy rooted at 0 with parents
before children, nested and ancestor-closed LOD joint sets, joint-group rows in LOD order,
finite numbers where evaluation needs them, and enumeration values in range.

Each problem is one readable line naming the layer, field and element, e.g.
``behavior.joint_groups[3].output_indices[7] = 9000 is not a joint attribute (< 9 * 870)``.
Checks of large arrays are vectorised; at most a few offending elements of one array are
listed individually, followed by a count of the rest.

Layers that are ``None`` are skipped. When a layer is listed in the file's index but was not
loaded (``layers=`` selection), the counts it would contribute are unknown, and upper bounds
that depend on them are not checked.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from dnarig.dna.binary import LAYERS, MAX_LOD_COUNT
from dnarig.errors import DNAValidationError
from dnarig.dna.model import DNA, LODMapping

__all__ = ["validate", "MAX_LOD_COUNT"]

#: the size of every u16 index space (controls, joints, channels ...)
_U16_INDICES = 1 << 16
#: how many offending elements of one array are listed one by one
_SHOWN = 3

# enumeration ranges (``dna-format.md`` 6): field path suffix -> number of values
_ARCHETYPES, _GENDERS, _UNITS, _DIRECTIONS, _SEQUENCES, _WINDINGS = 6, 3, 2, 6, 6, 2
_ACTIVATIONS, _SOLVER_TYPES, _FUNCTION_TYPES, _DISTANCE_METHODS = 5, 2, 5, 4
_NORMALIZE_METHODS, _TWIST_AXES, _AUTO_RADIUS, _ML_OP_TYPES, _ML_KEYS = 2, 3, 2, 5, 10
_GATHER, _SCATTER, _MLP, _WEIGHTED_SUM = 1, 2, 3, 4
_ML_ROTATION_TYPE_KEY = 1
#: RBF distance methods that read their inputs as quaternions (Quaternion, SwingAngle, TwistAngle)
_QUATERNION_DISTANCES = (1, 2, 3)


def validate(dna: DNA, *, raise_on_error: bool = False) -> list[str]:
    """Check the semantic consistency rules of ``dna``; return the problems found (empty if
    none). With ``raise_on_error=True`` a non-empty result raises :class:`DNAValidationError`."""
    checker = _Checker(dna)
    checker.run()
    if raise_on_error and checker.problems:
        raise DNAValidationError(checker.problems)
    return checker.problems


def _ints(a: Any) -> np.ndarray:
    """``a`` as a flat int64 array (empty for ``None``)."""
    if a is None:
        return np.zeros(0, np.int64)
    return np.asarray(a).reshape(-1).astype(np.int64, copy=False)


def _size(a: Any) -> int:
    """The element count of an array-like (0 for ``None``)."""
    return 0 if a is None else int(np.size(a))


class _Checker:
    """Collects the problems of one DNA; one method per layer."""

    def __init__(self, dna: DNA) -> None:
        self.dna = dna
        self.problems: list[str] = []
        loaded_tags = {e.tag for e in dna.layers if e.blob is None}
        # a layer attribute that is None is "absent" (counts 0) unless the file lists it
        self._unloaded = {s.attr for s in LAYERS if s.tag in loaded_tags and getattr(dna, s.attr) is None}
        d, b = dna.definition, dna.behavior
        self.lod_count = dna.descriptor.lod_count if dna.descriptor is not None else None
        self.R = len(d.raw_control_names) if d is not None else None
        self.G = len(d.gui_control_names) if d is not None else None
        self.J = len(d.joint_names) if d is not None else None
        self.BS = len(d.blend_shape_channel_names) if d is not None else None
        self.AM = len(d.animated_map_names) if d is not None else None
        self.MESH = len(d.mesh_names) if d is not None else None
        self.P = int(b.psd_count) if b is not None else self._absent("behavior")
        self.M = len(dna.ml.control_names) if dna.ml is not None else self._absent("ml")
        self.Q = len(dna.rbf.pose_control_names) if dna.rbf is not None else self._absent("rbf")
        parts = (self.R, self.P, self.M, self.Q)
        self.C = None if any(p is None for p in parts) else sum(parts)
        self.control_bound = (None if self.C is None else
                              f"< {self.C} = {self.R} raw + {self.P} psd + {self.M} ml + {self.Q} rbf")
        self.parents: Optional[np.ndarray] = None
        self.lod_joint_sets: list[Optional[np.ndarray]] = []

    def _absent(self, attr: str) -> Optional[int]:
        return None if attr in self._unloaded else 0

    # ------------------------------------------------------------------------------ helpers

    def add(self, message: str) -> None:
        self.problems.append(message)

    def in_range(self, path: str, values: Any, stop: Optional[int], what: str, bound: Optional[str] = None,
                 start: int = 0) -> None:
        """Every element of ``values`` lies in ``[start, stop)`` (``stop=None``: unknown, only
        the lower end is checked)."""
        a = _ints(values)
        if not a.size:
            return
        bad = a < start
        if stop is not None:
            bad |= a >= stop
        if not bad.any():
            return
        if bound is None:
            bound = (f"< {stop}" if start == 0 else f"in [{start}, {stop})") if stop is not None else f">= {start}"
        where = np.flatnonzero(bad)
        for i in where[:_SHOWN]:
            self.add(f"{path}[{i}] = {a[i]} is not {what} ({bound})")
        if len(where) > _SHOWN:
            self.add(f"{path}: {len(where) - _SHOWN} more entries are not {what} ({bound})")

    def controls(self, path: str, values: Any) -> None:
        """Indices into the control vector ``[raw | psd | ml | rbf]``."""
        self.in_range(path, values, self.C, "a control index", self.control_bound)

    def finite(self, path: str, values: Any) -> None:
        """No NaN or infinity (positions of 2-D arrays are printed as ``[row, column]``)."""
        a = np.asarray(values)
        if a.dtype.kind != "f":
            return
        bad = ~np.isfinite(a)
        if bad.any():
            where = np.argwhere(bad)
            for pos in where[:_SHOWN]:
                self.add(f"{path}[{', '.join(map(str, pos))}] = {a[tuple(pos)]} is not a finite number")
            if len(where) > _SHOWN:
                self.add(f"{path}: {len(where) - _SHOWN} more entries are not finite")

    def ragged_in_range(self, path: str, ragged: Any, column: str, stop: Optional[int], what: str) -> None:
        """Like :meth:`in_range` over every element of a :class:`Ragged`, naming the element
        and position (``faces[3].layout_indices[1]``)."""
        a, offsets = _ints(ragged.values), _ints(ragged.offsets)
        if stop is None or not a.size:
            return
        where = np.flatnonzero(a >= stop)
        for i in where[:_SHOWN]:
            e = int(np.searchsorted(offsets, i, side="right")) - 1
            self.add(f"{path}[{e}].{column}[{i - offsets[e]}] = {a[i]} is not {what} (< {stop})")
        if len(where) > _SHOWN:
            self.add(f"{path}: {len(where) - _SHOWN} more {column} are not {what} (< {stop})")

    def enum(self, path: str, value: Any, count: int, name: str) -> None:
        if not 0 <= int(value) < count:
            self.add(f"{path} = {int(value)} is not a valid {name} (0..{count - 1})")

    def same_length(self, path: str, names: Sequence[str], arrays: Sequence[Any]) -> bool:
        lengths = [len(a) if isinstance(a, (list, tuple)) else int(np.size(a)) for a in arrays]
        if len(set(lengths)) > 1:
            shown = ", ".join(f"{n} {k}" for n, k in zip(names, lengths))
            self.add(f"{path}: parallel arrays differ in length ({shown})")
            return False
        return True

    def per_lod(self, path: str, lods: Any, empty_ok: bool) -> bool:
        """A per-LOD array has ``lodCount`` entries (or none, where ``empty_ok``)."""
        n = len(_ints(lods))
        if self.lod_count is None or n == self.lod_count or (n == 0 and empty_ok):
            return True
        self.add(f"{path} has {n} entries, expected one per LOD ({self.lod_count})")
        return False

    def lod_mapping(self, path: str, mapping: LODMapping, count: Optional[int], what: str) -> list:
        """Check a :class:`LODMapping`; return each LOD's element list (``None`` where broken)."""
        if mapping is None:
            return []
        lods = _ints(mapping.lods)
        indices = list(mapping.indices)
        self.per_lod(f"{path}.lods", lods, empty_ok=(not indices and not count))
        self.in_range(f"{path}.lods", lods, len(indices), "an index list", f"< {len(indices)} lists")
        for k, lst in enumerate(indices):
            self.in_range(f"{path}.indices[{k}]", lst, count, what)
        return [_ints(indices[i]) if 0 <= i < len(indices) else None for i in lods]

    def run(self) -> None:
        """Check every layer present, isolating unexpected structure errors per layer."""
        for name, check in (("version", self.check_version), ("descriptor", self.check_descriptor),
                            ("definition", self.check_definition), ("behavior", self.check_behavior),
                            ("geometry", self.check_geometry), ("ml", self.check_ml), ("rbf", self.check_rbf),
                            ("twist_swing", self.check_twist_swing),
                            ("joint_behavior_metadata", self.check_joint_behavior_metadata)):
            try:
                check()
            except (TypeError, ValueError, AttributeError, IndexError, KeyError, OverflowError) as e:
                self.add(f"{name}: cannot be checked, its structure is broken ({type(e).__name__}: {e})")

    # ------------------------------------------------------------------------------ layers

    def check_version(self) -> None:
        v = self.dna.version
        if v.generation != 2:
            self.add(f"version = {v} is not a DNA file format version (generation must be 2)")
        if self.C is not None and self.C > _U16_INDICES:
            self.add(f"the control vector has {self.C} entries ({self.control_bound[2:]}), more than u16 "
                     f"indices can address ({_U16_INDICES})")

    def check_descriptor(self) -> None:
        d = self.dna.descriptor
        if d is None:
            return
        p = "descriptor"
        if not 0 <= d.lod_count <= MAX_LOD_COUNT:
            self.add(f"{p}.lod_count = {d.lod_count} is out of range (0..{MAX_LOD_COUNT})")
        self.enum(f"{p}.archetype", d.archetype, _ARCHETYPES, "archetype")
        self.enum(f"{p}.gender", d.gender, _GENDERS, "gender")
        self.enum(f"{p}.translation_unit", d.translation_unit, _UNITS, "translation unit")
        self.enum(f"{p}.rotation_unit", d.rotation_unit, _UNITS, "rotation unit")
        axes = tuple(int(a) for a in d.coordinate_system)
        for k, a in zip("xyz", axes):
            self.enum(f"{p}.coordinate_system.{k}", a, _DIRECTIONS, "direction")
        if len(axes) == 3 and all(0 <= a < _DIRECTIONS for a in axes) and len({a // 2 for a in axes}) != 3:
            self.add(f"{p}.coordinate_system = {axes} does not name three perpendicular axes")
        self.enum(f"{p}.rotation_sequence", d.rotation_sequence, _SEQUENCES, "rotation sequence")
        for k, s in zip("xyz", d.rotation_sign):
            if int(s) not in (-1, 1):
                self.add(f"{p}.rotation_sign.{k} = {int(s)} is not a rotation sign (-1 or 1)")
        self.enum(f"{p}.face_winding_order", d.face_winding_order, _WINDINGS, "face winding order")

    def check_definition(self) -> None:
        d = self.dna.definition
        if d is None:
            return
        p, J = "definition", self.J
        self.lod_joint_sets = self.lod_mapping(f"{p}.lod_joint_mapping", d.lod_joint_mapping, J, "a joint")
        self.lod_mapping(f"{p}.lod_blend_shape_mapping", d.lod_blend_shape_mapping, self.BS,
                         "a blend shape channel")
        self.lod_mapping(f"{p}.lod_animated_map_mapping", d.lod_animated_map_mapping, self.AM, "an animated map")
        self.lod_mapping(f"{p}.lod_mesh_mapping", d.lod_mesh_mapping, self.MESH, "a mesh")
        if self.same_length(f"{p}.mesh_blend_shape_mapping", ("meshes", "channels"),
                            (d.mesh_blend_shape_mesh_indices, d.mesh_blend_shape_channel_indices)):
            self.in_range(f"{p}.mesh_blend_shape_mesh_indices", d.mesh_blend_shape_mesh_indices, self.MESH,
                          "a mesh")
            self.in_range(f"{p}.mesh_blend_shape_channel_indices", d.mesh_blend_shape_channel_indices, self.BS,
                          "a blend shape channel")
        self.check_hierarchy(p, d.joint_hierarchy)
        for name in ("neutral_joint_translations", "neutral_joint_rotations"):
            a = np.asarray(getattr(d, name))
            if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] != J:
                self.add(f"{p}.{name} has shape {a.shape}, expected ({J}, 3): one vector per joint")
            self.finite(f"{p}.{name}", a)
        self.check_lod_joint_sets(p)

    def check_hierarchy(self, p: str, hierarchy: Any) -> None:
        h, J = _ints(hierarchy), self.J
        if len(h) != J:
            self.add(f"{p}.joint_hierarchy has {len(h)} entries, expected one per joint ({J})")
            return
        if not J:
            return
        self.in_range(f"{p}.joint_hierarchy", h, J, "a joint")
        if h[0] != 0:
            self.add(f"{p}.joint_hierarchy[0] = {h[0]}: the root (joint 0) must be its own parent")
        # parents before children; this also rules out cycles and further roots
        bad = np.flatnonzero(h[1:] >= np.arange(1, J)) + 1
        for j in bad[:_SHOWN]:
            kind = "is its own parent (a second root)" if h[j] == j else "does not precede its child"
            self.add(f"{p}.joint_hierarchy[{j}] = {h[j]}: parent {kind}; parents must have lower indices")
        if len(bad) > _SHOWN:
            self.add(f"{p}.joint_hierarchy: {len(bad) - _SHOWN} more joints whose parent does not precede them")
        if not len(bad) and (h < J).all():
            self.parents = h

    def check_lod_joint_sets(self, p: str) -> None:
        """LOD l's joints are a subset of LOD l-1's, and every joint's parent is in its LOD."""
        J = self.J or 0
        prev: Optional[np.ndarray] = None
        for lod, joints in enumerate(self.lod_joint_sets):
            if joints is None or (joints >= J).any() or (joints < 0).any():
                prev = None
                continue
            mask = np.zeros(J, bool)
            mask[joints] = True
            path = f"{p}.lod_joint_mapping (LOD {lod})"
            if prev is not None:
                extra = np.flatnonzero(mask & ~prev)
                if len(extra):
                    self.add(f"{path}: joints {extra[:8].tolist()} are not in LOD {lod - 1}; "
                             f"each LOD's joints must be a subset of the previous LOD's")
            if self.parents is not None:
                orphans = np.flatnonzero(mask & ~mask[self.parents])
                if len(orphans):
                    shown = ", ".join(f"{j} (parent {self.parents[j]})" for j in orphans[:_SHOWN])
                    self.add(f"{path}: joints {shown} lack their parent; LOD joint sets must be ancestor-closed")
            prev = mask

    def check_conditional(self, path: str, table: Any, inputs: Optional[int], in_what: str, in_bound: Optional[str],
                          outputs: Optional[int], out_what: str) -> int:
        """A conditional table; returns its row count."""
        names = ("input_indices", "output_indices", "from_values", "to_values", "slope_values", "cut_values")
        arrays = [getattr(table, n) for n in names]
        ok = self.same_length(path, names, arrays)
        self.in_range(f"{path}.input_indices", table.input_indices, inputs, in_what, in_bound)
        self.in_range(f"{path}.output_indices", table.output_indices, outputs, out_what)
        for n in names[2:]:
            self.finite(f"{path}.{n}", getattr(table, n))
        return len(_ints(table.input_indices)) if ok else -1

    def check_row_lods(self, path: str, lods: Any, rows: int, exact: bool) -> Optional[np.ndarray]:
        """Per-LOD row counts: one per LOD, non-increasing, within the rows (LOD 0 all of them if
        ``exact``). Returns them when they are sound."""
        lods = _ints(lods)
        ok = self.per_lod(f"{path}.lods", lods, empty_ok=(rows == 0 and not exact))
        if not len(lods):
            return None
        up = np.flatnonzero(np.diff(lods) > 0)
        for i in up[:_SHOWN]:
            self.add(f"{path}.lods[{i + 1}] = {lods[i + 1]} exceeds lods[{i}] = {lods[i]}; "
                     f"row counts per LOD must not increase")
        if exact and lods[0] != rows:
            self.add(f"{path}.lods[0] = {lods[0]}, expected the row count {rows}: every row must be in LOD 0")
            ok = False
        over = np.flatnonzero(lods > rows)
        for i in over[int(exact):][:_SHOWN]:  # with ``exact``, lods[0] was reported above
            self.add(f"{path}.lods[{i}] = {lods[i]} exceeds the row count {rows}")
        return lods if ok and not len(up) and not len(over) else None

    def check_behavior(self) -> None:
        b = self.dna.behavior
        if b is None:
            return
        p, R, P, C = "behavior", self.R, self.P, self.C
        self.check_conditional(f"{p}.gui_to_raw", b.gui_to_raw, self.G, "a GUI control", None, R, "a raw control")
        if self.same_length(f"{p}.psd", ("rows", "columns", "values"), (b.psd_rows, b.psd_columns, b.psd_values)):
            if R is not None:
                self.in_range(f"{p}.psd_rows", b.psd_rows, R + P, "a PSD control", f"in [{R}, {R + P}) = "
                              f"[raw count, raw count + psd count)", start=R)
            self.controls(f"{p}.psd_columns", b.psd_columns)
        self.finite(f"{p}.psd_values", b.psd_values)
        if self.J is not None and int(b.joint_row_count) != 9 * self.J:
            self.add(f"{p}.joint_row_count = {b.joint_row_count}, expected 9 * {self.J} joints = {9 * self.J}")
        for g, group in enumerate(b.joint_groups):
            self.check_joint_group(f"{p}.joint_groups[{g}]", group)
        bp = f"{p}.blend_shapes"
        if self.same_length(bp, ("input_indices", "output_indices"),
                            (b.blend_shape_input_indices, b.blend_shape_output_indices)):
            self.check_row_lods(bp, b.blend_shape_lods, len(_ints(b.blend_shape_input_indices)), exact=False)
        self.controls(f"{bp}.input_indices", b.blend_shape_input_indices)
        self.in_range(f"{bp}.output_indices", b.blend_shape_output_indices, self.BS, "a blend shape channel")
        ap = f"{p}.animated_maps"
        rows = self.check_conditional(ap, b.animated_maps, C, "a control index", self.control_bound, self.AM,
                                      "an animated map")
        if rows >= 0:
            self.check_row_lods(ap, b.animated_map_lods, rows, exact=False)

    def check_joint_group(self, path: str, group: Any) -> None:
        J = self.J
        inputs, outputs = _ints(group.input_indices), _ints(group.output_indices)
        rows, cols = len(outputs), len(inputs)
        n = np.asarray(group.values).size
        if n != rows * cols:
            self.add(f"{path}.values has {n} entries, expected rows * columns = {rows} * {cols} = {rows * cols}")
        self.finite(f"{path}.values", group.values)
        self.controls(f"{path}.input_indices", inputs)
        lods = self.check_row_lods(path, group.lods, rows, exact=True)
        if J is None:
            return
        self.in_range(f"{path}.output_indices", outputs, 9 * J, "a joint attribute", f"< 9 * {J}")
        self.in_range(f"{path}.joint_indices", group.joint_indices, J, "a joint")
        if not rows or (outputs >= 9 * J).any():
            return
        joints = outputs // 9
        values, first, counts = np.unique(outputs, return_index=True, return_counts=True)
        for v, r in zip(values[counts > 1][:_SHOWN], first[counts > 1]):
            again = r + 1 + np.flatnonzero(outputs[r + 1:] == v)[0]
            self.add(f"{path}.output_indices[{again}] = {v} repeats row {r}: each joint attribute has one row")
        # a joint's rows must be consecutive (riglogic-eval.md 7.5); the order of its
        # attributes is free (the specification's own worked example lists 12, 10, 14)
        same = joints[1:] == joints[:-1]
        starts = np.concatenate(([0], np.flatnonzero(~same) + 1))
        run_joints, counts = np.unique(joints[starts], return_counts=True)
        for j in run_joints[counts > 1][:_SHOWN]:
            self.add(f"{path}.output_indices: the rows of joint {j} are not contiguous")
        listed = np.unique(_ints(group.joint_indices))
        if not np.array_equal(listed, np.unique(joints)):
            self.add(f"{path}.joint_indices = {listed[:8].tolist()} differ from the joints of its rows "
                     f"{np.unique(joints)[:8].tolist()}")
        if lods is None:
            return
        for lod, (count, lod_joints) in enumerate(zip(lods, self.lod_joint_sets)):
            if lod_joints is None or (lod_joints >= J).any():
                continue
            mask = np.zeros(J, bool)
            mask[lod_joints] = True
            outside = np.flatnonzero(~mask[joints[:count]])
            if len(outside):
                r = outside[0]
                self.add(f"{path}.output_indices[{r}] = {outputs[r]} (joint {joints[r]}) is one of the first "
                         f"lods[{lod}] = {count} rows but joint {joints[r]} is not in LOD {lod}"
                         + (f" ({len(outside) - 1} more such rows)" if len(outside) > 1 else ""))

    def check_geometry(self) -> None:
        geo = self.dna.geometry
        if geo is None:
            return
        if self.MESH is not None and len(geo.meshes) not in (0, self.MESH):
            self.add(f"geometry.meshes has {len(geo.meshes)} meshes, expected one per mesh name ({self.MESH})")
        for m, mesh in enumerate(geo.meshes):
            self.check_mesh(f"geometry.meshes[{m}]", mesh)

    def check_mesh(self, path: str, mesh: Any) -> None:
        shapes = {"positions": 3, "texture_coordinates": 2, "normals": 3}
        sizes = {}
        for name, k in shapes.items():
            a = np.asarray(getattr(mesh, name))
            if a.ndim != 2 or a.shape[1] != k:
                self.add(f"{path}.{name} has shape {a.shape}, expected (n, {k})")
            sizes[name] = a.shape[0] if a.ndim else 0
        layouts = ("layout_positions", "layout_texture_coordinates", "layout_normals")
        self.same_length(f"{path}.layouts", layouts, [getattr(mesh, n) for n in layouts])
        for name, target, what in zip(layouts, shapes, ("a position", "a texture coordinate", "a normal")):
            self.in_range(f"{path}.{name}", getattr(mesh, name), sizes[target], what)
        n_layouts = len(_ints(mesh.layout_positions))
        self.ragged_in_range(f"{path}.faces", mesh.faces, "layout_indices", n_layouts, "a layout index")
        sw = mesh.skin_weights
        n_vertices = sizes["positions"]
        if len(sw) not in (0, n_vertices):
            self.add(f"{path}.skin_weights has {len(sw)} entries, expected one per vertex ({n_vertices})")
        wc, jc = _ints(sw.weights.offsets), _ints(sw.joint_indices.offsets)
        if not np.array_equal(np.diff(wc), np.diff(jc)):
            bad = (np.flatnonzero(np.diff(wc) != np.diff(jc)) if len(wc) == len(jc) else np.zeros(1, int))
            self.add(f"{path}.skin_weights[{bad[0]}]: weights and joint_indices differ in length")
        self.ragged_in_range(f"{path}.skin_weights", sw.joint_indices, "joint_indices", self.J, "a joint")
        counts = np.diff(jc)
        over = np.flatnonzero(counts > int(mesh.maximum_influence_per_vertex))
        if len(over):
            self.add(f"{path}.skin_weights[{over[0]}] has {counts[over[0]]} influences, more than "
                     f"maximum_influence_per_vertex = {mesh.maximum_influence_per_vertex}"
                     + (f" ({len(over) - 1} more such vertices)" if len(over) > 1 else ""))
        for t, target in enumerate(mesh.blend_shape_targets):
            tp = f"{path}.blend_shape_targets[{t}]"
            deltas = np.asarray(target.deltas)
            if deltas.ndim != 2 or deltas.shape[0] != len(_ints(target.vertex_indices)):
                self.add(f"{tp}: deltas {deltas.shape} and vertex_indices ({len(_ints(target.vertex_indices))}) "
                         f"differ in length")
            self.in_range(f"{tp}.vertex_indices", target.vertex_indices, n_vertices, "a vertex")
            channel = int(target.blend_shape_channel_index)
            if self.BS is not None and not channel < self.BS:
                self.add(f"{tp}.blend_shape_channel_index = {channel} is not a blend shape channel (< {self.BS})")

    def check_ml(self) -> None:
        ml = self.dna.ml
        if ml is None:
            return
        p, N = "ml", len(ml.neural_networks)
        self.lod_mapping(f"{p}.lod_neural_network_mapping", ml.lod_neural_network_mapping, N, "a neural network")
        names, tables = ml.mesh_region_names, ml.mesh_region_network_indices
        if len(names) != len(tables):
            self.add(f"{p}.mesh_region_names ({len(names)} meshes) and mesh_region_network_indices "
                     f"({len(tables)} meshes) differ in length")
        if self.MESH is not None and len(names) > self.MESH:
            self.add(f"{p}.mesh_region_names has {len(names)} meshes, more than the {self.MESH} mesh names")
        for m, (regions, table) in enumerate(zip(names, tables)):
            if len(regions) != len(table):
                self.add(f"{p}.mesh_region_network_indices[{m}] has {len(table)} regions, "
                         f"mesh_region_names[{m}] {len(regions)}")
            for r, nets in enumerate(table):
                self.in_range(f"{p}.mesh_region_network_indices[{m}][{r}]", nets, N, "a neural network")
        for n, net in enumerate(ml.neural_networks):
            self.check_network(f"{p}.neural_networks[{n}]", net)
        for t, td in enumerate(ml.type_data):
            self.check_ml_type(f"{p}.type_data[{t}]", td, ml)
        jp = f"{p}.joints"
        self.same_length(jp, ("parameter_keys", "parameter_values"), (ml.joint_parameter_keys,
                                                                      ml.joint_parameter_values))
        self.same_length(jp, ("input_indices", "output_indices"), (ml.joint_input_indices, ml.joint_output_indices))
        keys = _ints(ml.joint_parameter_keys)
        self.in_range(f"{p}.joint_parameter_keys", keys, _ML_KEYS, "an ML parameter key")
        self.controls(f"{p}.joint_input_indices", ml.joint_input_indices)
        if self.J is not None:
            values = _ints(ml.joint_parameter_values)
            rot = values[: len(keys)][keys[: len(values)] == _ML_ROTATION_TYPE_KEY]
            per_joint = 3 + (4 if (len(rot) and rot[0] == 1) or not len(rot) else 3) + 3
            self.in_range(f"{p}.joint_output_indices", ml.joint_output_indices, per_joint * self.J,
                          "an ML joint attribute", f"< {per_joint} * {self.J}")

    def check_network(self, path: str, net: Any) -> None:
        self.controls(f"{path}.input_indices", net.input_indices)
        self.controls(f"{path}.output_indices", net.output_indices)
        width = len(_ints(net.input_indices))
        for k, layer in enumerate(net.layers):
            lp = f"{path}.layers[{k}]"
            outs, w = _size(layer.biases), _size(layer.weights)
            if w != outs * width:
                self.add(f"{lp}.weights has {w} entries, expected outputs * inputs = {outs} * {width}")
            self.enum(f"{lp}.activation_function", layer.activation_function, _ACTIVATIONS, "activation function")
            width = outs
        n_out = len(_ints(net.output_indices))
        if net.layers and n_out and width != n_out:
            self.add(f"{path}: the last layer has {width} outputs, output_indices {n_out}")

    def check_ml_type(self, path: str, td: Any, ml: Any) -> None:
        sets, maps = td.operations, td.lod_operation_mappings
        if len(sets) != len(maps):
            self.add(f"{path}: {len(sets)} operation sets but {len(maps)} LOD mappings")
        for s, m in enumerate(maps):
            count = len(sets[s]) if s < len(sets) else None
            self.lod_mapping(f"{path}.lod_operation_mappings[{s}]", m, count, "an operation")
        nets = ml.neural_networks
        for s, ops in enumerate(sets):
            for o, op in enumerate(ops):
                op_path = f"{path}.operations[{s}][{o}]"
                self.enum(f"{op_path}.operation_type", op.operation_type, _ML_OP_TYPES, "ML operation type")
                dep_sets, dep_ops = _ints(op.dependency_set_indices), _ints(op.dependency_operation_indices)
                if self.same_length(op_path, ("dependency_set_indices", "dependency_operation_indices"),
                                    (dep_sets, dep_ops)):
                    self.in_range(f"{op_path}.dependency_set_indices", dep_sets, s, "an earlier operation set")
                    for i, (ds, do) in enumerate(zip(dep_sets, dep_ops)):
                        if 0 <= ds < s and not do < len(sets[ds]):
                            self.add(f"{op_path}.dependency_operation_indices[{i}] = {do} is not an operation "
                                     f"of set {ds} (< {len(sets[ds])})")
                params, kind = _ints(op.parameters), int(op.operation_type)
                if kind in (_GATHER, _SCATTER):
                    self.controls(f"{op_path}.parameters", params)
                elif kind == _MLP:
                    if not len(params) or not params[0] < len(nets):
                        self.add(f"{op_path}.parameters must start with a neural network index (< {len(nets)})")
                    elif len(params) > 1 and self.lod_count is not None:
                        layers = nets[params[0]].layers
                        want = 1 + len(layers) * self.lod_count
                        if len(params) != want:
                            self.add(f"{op_path}.parameters has {len(params)} entries, expected 1 or 1 + layers * "
                                     f"lodCount = {want}")
                elif kind == _WEIGHTED_SUM and len(params) != 1 + len(dep_ops):
                    self.add(f"{op_path}.parameters has {len(params)} entries, expected 1 + one weight per "
                             f"dependency = {1 + len(dep_ops)}")

    def check_rbf(self) -> None:
        rbf = self.dna.rbf
        if rbf is None:
            return
        p, S, K = "rbf", len(rbf.solvers), len(rbf.poses)
        self.lod_mapping(f"{p}.lod_solver_mapping", rbf.lod_solver_mapping, S, "an RBF solver")
        for s, solver in enumerate(rbf.solvers):
            sp = f"{p}.solvers[{s}]"
            inputs, poses = len(_ints(solver.raw_control_indices)), len(_ints(solver.pose_indices))
            self.controls(f"{sp}.raw_control_indices", solver.raw_control_indices)
            self.in_range(f"{sp}.pose_indices", solver.pose_indices, K, "a pose", f"< {K} poses")
            n = _size(solver.raw_control_values)
            if n != inputs * poses:
                self.add(f"{sp}.raw_control_values has {n} entries, expected poses * inputs = {poses} * {inputs}")
            for name, count, what in (("solver_type", _SOLVER_TYPES, "RBF solver type"),
                                      ("automatic_radius", _AUTO_RADIUS, "automatic radius setting"),
                                      ("distance_method", _DISTANCE_METHODS, "RBF distance method"),
                                      ("normalize_method", _NORMALIZE_METHODS, "RBF normalize method"),
                                      ("function_type", _FUNCTION_TYPES, "RBF function type"),
                                      ("twist_axis", _TWIST_AXES, "twist axis")):
                self.enum(f"{sp}.{name}", getattr(solver, name), count, what)
            if int(solver.distance_method) in _QUATERNION_DISTANCES and inputs % 4:
                self.add(f"{sp}.raw_control_indices has {inputs} entries; a quaternion distance method "
                         f"({int(solver.distance_method)}) needs a multiple of 4")
        if rbf.pose_controls and len(rbf.pose_controls) != K:
            self.add(f"{p}.pose_controls has {len(rbf.pose_controls)} entries, expected one per pose ({K})")
        for k, pc in enumerate(rbf.pose_controls):
            pp = f"{p}.pose_controls[{k}]"
            self.controls(f"{pp}.input_control_indices", pc.input_control_indices)
            self.controls(f"{pp}.output_control_indices", pc.output_control_indices)
            self.same_length(pp, ("output_control_indices", "output_control_weights"),
                             (pc.output_control_indices, pc.output_control_weights))

    def check_twist_swing(self) -> None:
        ts = self.dna.twist_swing
        if ts is None:
            return
        for kind, setups in (("twists", ts.twists), ("swings", ts.swings)):
            for k, setup in enumerate(setups):
                sp = f"twist_swing.{kind}[{k}]"
                n = len(_ints(setup.input_control_indices))
                if n != 4:
                    self.add(f"{sp}.input_control_indices has {n} entries, expected exactly 4 (one quaternion)")
                self.controls(f"{sp}.input_control_indices", setup.input_control_indices)
                self.in_range(f"{sp}.output_joint_indices", setup.output_joint_indices, self.J, "a joint")
                self.same_length(sp, ("blend_weights", "output_joint_indices"),
                                 (setup.blend_weights, setup.output_joint_indices))
                self.enum(f"{sp}.twist_axis", setup.twist_axis, _TWIST_AXES, "twist axis")

    def check_joint_behavior_metadata(self) -> None:
        jb = self.dna.joint_behavior_metadata
        if jb is None:
            return
        p = "joint_behavior_metadata.representations"
        rep = np.asarray(jb.representations)
        if rep.size == 0:
            return
        if rep.ndim != 2 or rep.shape[1] != 3:
            self.add(f"{p} has shape {rep.shape}, expected (n, 3)")
            return
        if self.J is not None and len(rep) > self.J:
            self.add(f"{p} has {len(rep)} entries, more than the {self.J} joints")
        limits = np.array([1, 2, 1])  # translation: Vector; rotation: EulerAngles, Quaternion; scale: Vector
        bad = np.argwhere(rep.astype(np.int64) >= limits)
        for j, col in bad[:_SHOWN]:
            name = ("translation", "rotation", "scale")[col]
            self.add(f"{p}[{j}].{name} = {rep[j, col]} is not a {name} representation (0..{limits[col] - 1})")
        if len(bad) > _SHOWN:
            self.add(f"{p}: {len(bad) - _SHOWN} more representations out of range")
