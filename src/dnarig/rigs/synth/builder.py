"""The builder that turns dimensions and a seed into a complete DNA, layer by layer."""

from __future__ import annotations

import math

import numpy as np

from dnarig.dna.codecs import Ragged
from dnarig.dna.model import (DNA, LATEST, Behavior, BlendShapeTarget, ConditionalTable, Definition, Descriptor, Geometry,
                    JointBehaviorMetadata, JointGroup, Mesh, RBFBehavior, RBFPose, RBFPoseControls,
                    RBFSolver, TwistSwingBehavior, TwistSwingSetup)
from dnarig.rigs.synth.common import EUCLIDEAN, F32, TWIST, U16, U32, _METHOD_TAGS, _Streams, _apportion, _covering_choice, _direction, _levels, _lod_mapping, _snake, _unique_names
from dnarig.rigs.synth.controls import _controls, _ml, _psds
from dnarig.rigs.synth.dimensions import Dimensions
from dnarig.rigs.synth.geometry import _Ball, _pose_targets, _skin, _sphere_topology
from dnarig.rigs.synth.skeletons import _BodyShape, _HeadShape, _SWING_SPECS, _TWIST_SPECS, _body_skeleton, _face_skeleton, _sided


# ==================================================================================== the builder

#: RBF pose weights at or below it count as 0: above the float32 residue that an interpolative
#: solver's inverted kernel matrix leaves on the other poses at its rest pose
WEIGHT_THRESHOLD = 0.01


class _Builder:
    """Builds one rig; every part draws from its own stream."""

    def __init__(self, dims: Dimensions, seed: int, geometry: bool) -> None:
        dims.check()
        self.dims, self.seed, self.with_geometry = dims, int(seed), bool(geometry)
        self.rng = _Streams(seed)

    # ------------------------------------------------------------------ the rig

    def build(self) -> DNA:
        """Every layer, in dependency order (controls, RBF, skeleton, joint groups, outputs)."""
        d = self.dims
        L = d.lod_count
        self.ctl = _controls(d, self.rng("controls"))
        self.psd = _psds(d, self.rng("psds"))
        self.R, self.P, self.M = d.raw, d.psds, d.ml_controls
        self.mesh_names, mesh_lods = self._mesh_names()
        self.ml = _ml(d, self.rng("ml"), self.R + self.P, len(self.mesh_names))
        self.rbf = self._rbf(self.rng("rbf"))
        self.Q = len(self.rbf.pose_control_names)
        self.C = self.R + self.P + self.M + self.Q
        self.shape = (_BodyShape if d.style == "body" else _HeadShape)(self.rng("shape"))
        self.skeleton = (_body_skeleton(d, self.rng("skeleton"), self.ctl.drivers) if d.style == "body"
                         else _face_skeleton(d, self.rng("skeleton"), self.shape))
        sk = self.skeleton
        order = np.argsort(sk.importance, kind="stable")
        ranks = np.empty(d.joints, np.int64)
        ranks[order] = np.arange(d.joints)
        self.joint_level = _levels(ranks, d.joints_per_lod)
        lod_joints = [np.flatnonzero(self.joint_level >= l) for l in range(L)]
        twist_swing = self._twist_swing(self.rng("twist_swing"))
        groups, quat_joints = self._joint_groups(self.rng("joint_groups"), twist_swing)
        bs_in, bs_out, bs_lods, bs_names, self.bs_level = self._blend_shapes(self.rng("blend_shapes"))
        am_lods, am_table, am_names, am_lists = self._animated_maps(self.rng("animated_maps"))
        mesh_bs = self._mesh_blend_shapes()

        translations = sk.world - sk.world[sk.parents]
        translations[0] = sk.world[0]
        rotations = np.zeros((d.joints, 3))
        leaf = np.ones(d.joints, bool)
        leaf[sk.parents[1:]] = False
        leaf[0] = False
        rng = self.rng("neutral")
        rotations[leaf] = rng.uniform(-6.0, 6.0, (int(leaf.sum()), 3))
        rotations = np.round(rotations, 3)

        definition = Definition(
            lod_joint_mapping=_lod_mapping(lod_joints),
            lod_blend_shape_mapping=_lod_mapping([np.flatnonzero(self.bs_level >= l) for l in range(L)]),
            lod_animated_map_mapping=_lod_mapping(am_lists),
            lod_mesh_mapping=_lod_mapping(mesh_lods),
            gui_control_names=self.ctl.gui_names, raw_control_names=self.ctl.raw_names, joint_names=sk.names,
            blend_shape_channel_names=bs_names, animated_map_names=am_names, mesh_names=self.mesh_names,
            mesh_blend_shape_mesh_indices=np.asarray([m for m, _ in mesh_bs], U16),
            mesh_blend_shape_channel_indices=np.asarray([c for _, c in mesh_bs], U16),
            joint_hierarchy=sk.parents.astype(U16),
            neutral_joint_translations=np.round(translations, 4).astype(F32),
            neutral_joint_rotations=rotations.astype(F32))
        behavior = Behavior(
            psd_count=self.P, gui_to_raw=self.ctl.gui_to_raw,
            psd_rows=self.psd.rows, psd_columns=self.psd.columns, psd_values=self.psd.values,
            joint_row_count=9 * d.joints, joint_column_count=self.C, joint_groups=groups,
            blend_shape_lods=bs_lods, blend_shape_input_indices=bs_in, blend_shape_output_indices=bs_out,
            animated_map_lods=am_lods, animated_maps=am_table)
        reps = np.zeros((d.joints, 3), U16)
        reps[quat_joints, 1] = 1
        descriptor = Descriptor(
            name=d.preset, archetype=5, gender=2, age=35,
            metadata=[("generator", "dnarig.synth"), ("preset", d.preset), ("seed", str(self.seed))],
            translation_unit=0, rotation_unit=0, coordinate_system=(1, 2, 4), lod_count=L, db_max_lod=0,
            db_complexity="Base", db_name=f"dnarig_synth_{d.preset}")
        geometry = self._geometry(lod_joints, mesh_bs) if self.with_geometry else Geometry()
        return DNA(version=LATEST, descriptor=descriptor, definition=definition, behavior=behavior,
                   geometry=geometry, ml=self.ml, rbf=self.rbf, twist_swing=twist_swing,
                   joint_behavior_metadata=JointBehaviorMetadata(reps))

    # ------------------------------------------------------------------ RBF

    def _rbf(self, rng: np.random.Generator) -> RBFBehavior:
        """Solvers over the quaternion inputs (or expression controls), their poses and pose
        controls (each solver writes its own block of pose controls)."""
        d = self.dims
        S, L = d.rbf_solvers, d.lod_count
        if not S:
            return RBFBehavior(lod_solver_mapping=_lod_mapping([[] for _ in range(L)]))
        Qn = len(self.ctl.drivers)
        methods = np.asarray(d.rbf_distance_weights, np.float64)
        if not Qn:
            methods = np.array([1.0, 0, 0, 0])
        # solvers: one per driver first, then more on the leading drivers with other methods
        drivers = [s % Qn for s in range(S)] if Qn else [-1] * S
        counts = rng.integers(d.rbf_poses[0], d.rbf_poses[1] + 1, S)
        kinds = []
        method_of = _covering_choice(rng, S, methods)
        interpolative_of = _covering_choice(rng, S, (1 - d.rbf_interpolative, d.rbf_interpolative))
        function_of = _covering_choice(rng, S, d.rbf_function_weights)
        automatic_of = _covering_choice(rng, S, (1 - d.rbf_automatic_radius, d.rbf_automatic_radius))
        always_of = _covering_choice(rng, S, (1 - d.rbf_always_normalize, d.rbf_always_normalize))
        for s in range(S):
            method = int(method_of[s])
            on_expressions = drivers[s] < 0 or (method == EUCLIDEAN and d.expressions >= 2 and rng.random() < 0.5)
            if on_expressions:
                method = EUCLIDEAN
            if method == TWIST:  # rotations about one axis: keep them well apart
                counts[s] = min(counts[s], max(d.rbf_poses[0], 12))
            kinds.append((method, on_expressions))
        solvers, poses, pose_controls, control_names = [], [], [], []
        Q_total = d.rbf_pose_controls
        n_controls = (counts if not Q_total else np.maximum(_apportion(Q_total, counts), 1))
        base = self.R + self.P + d.ml_controls
        used_names: set = set()
        for s in range(S):
            method, on_expressions = kinds[s]
            drv = drivers[s]
            n = int(counts[s])
            if on_expressions:
                width = min(d.expressions, int(rng.integers(2, 4)))
                inputs = np.sort(rng.choice(d.expressions, width, replace=False))
                targets, labels = self._grid_targets(n, width, rng)
                stem = "RBF_" + "_".join(self.ctl.raw_labels[i] for i in inputs[:2])
            else:
                inputs = self.ctl.quaternion_raws[drv]
                targets, labels = _pose_targets(n, method, 0, rng)
                stem = f"RBF_{self.ctl.drivers[drv]}" + ("" if s < Qn else f"_{_METHOD_TAGS[method]}")
            name = _unique_names(sorted(used_names) + [stem])[-1]
            used_names.add(name)
            interpolative, automatic = bool(interpolative_of[s]), bool(automatic_of[s])
            first_pose = len(poses)
            for k in range(n):
                scale = 1.0 if rng.random() > 0.15 else float(rng.choice([0.5, 1.5]))
                poses.append(RBFPose(f"{name}_{labels[k]}", scale))
            # pose controls of this solver: pose k writes control k mod m (and sometimes a second one)
            m = int(n_controls[s])
            first_control = base + len(control_names)
            if m == n:
                control_names += [f"{p.name}" for p in poses[first_pose:]]
            else:
                control_names += [f"{name}_pose{c:02d}" for c in range(m)]
            for k in range(n):
                outs, weights = [first_control + k % m], [1.0]
                extra = [first_control + c for c in range(n, m) if c % n == k]
                outs += extra
                weights += [1.0] * len(extra)
                if m > 1 and rng.random() < 0.25:
                    other = first_control + int(rng.integers(m))
                    if other not in outs:
                        outs.append(other)
                        weights.append(float(rng.choice([0.3, 0.5, 0.8])))
                # an additive solver weighs every pose by its kernel alone, so poses near the rest
                # input would fire at rest: gate them by an expression control (0 at rest)
                gated = bool(d.expressions) and (rng.random() < d.rbf_pose_input_chance or not interpolative)
                gate = np.array([int(rng.integers(d.expressions))], U16) if gated else np.zeros(0, U16)
                if k == 0:  # the first target is the rest input: at rest the rig stays neutral
                    outs, weights = [], []
                pose_controls.append(RBFPoseControls(gate, np.asarray(outs, U16), np.asarray(weights, F32)))
            radius = float(rng.choice([30.0, 45.0, 60.0, 90.0]))
            if not interpolative and not d.expressions:
                # no control to gate with: a radius that keeps every other pose's kernel under
                # the weight threshold at rest
                radius, automatic = _rest_quiet_radius(targets, method, int(function_of[s])), False
            solvers.append(RBFSolver(
                name=name, raw_control_indices=np.asarray(inputs, U16),
                pose_indices=np.arange(first_pose, first_pose + n, dtype=U16),
                raw_control_values=targets.astype(F32).reshape(-1),
                radius=radius, weight_threshold=WEIGHT_THRESHOLD,
                solver_type=int(interpolative), automatic_radius=0 if automatic else 1, distance_method=method,
                normalize_method=int(always_of[s]), function_type=int(function_of[s]), twist_axis=0))
        per_lod = d.rbf_solvers_per_lod or (S,) * L
        lists = [list(range(per_lod[l])) for l in range(L)]
        return RBFBehavior(lod_solver_mapping=_lod_mapping(lists), solvers=solvers, poses=poses,
                           pose_control_names=_unique_names(control_names), pose_controls=pose_controls)

    @staticmethod
    def _grid_targets(n: int, width: int, rng: np.random.Generator) -> tuple:
        """``n`` distinct targets in [0, 1]^width (the first at 0) for Euclidean solvers."""
        levels = max(2, math.ceil(n ** (1.0 / width)) + 1)
        grid = np.stack(np.meshgrid(*[np.linspace(0, 1, levels)] * width, indexing="ij"), -1).reshape(-1, width)
        pick = np.concatenate([[0], 1 + rng.permutation(len(grid) - 1)[:n - 1]])
        return grid[pick], [f"p{k:02d}" for k in range(n)]

    # ------------------------------------------------------------------ twist / swing

    def _twist_swing(self, rng: np.random.Generator) -> TwistSwingBehavior:
        d, sk = self.dims, self.skeleton
        index = {n: i for i, n in enumerate(sk.names)}
        drivers = {n: k for k, n in enumerate(self.ctl.drivers)}
        taken: set = set()
        fallback = [j for j in list(np.flatnonzero(sk.structural & ~sk.animated)) + list(np.flatnonzero(~sk.structural))
                    if j != 0]

        def setups(count: int, specs: tuple, weights: tuple) -> list:
            out = []
            planned = [(drv, outs) for drv_t, outs_t in specs for drv, outs in
                       zip(_sided(drv_t), zip(*[_sided(o) for o in outs_t]))]
            for k in range(count):
                drv_name, outs = planned[k] if k < len(planned) else ("", ())
                joints = [index[o] for o in outs if o in index and index[o] not in taken]
                q = drivers.get(drv_name, k % len(self.ctl.drivers))
                if not joints:
                    free = [j for j in fallback if j not in taken] or [j for j in range(1, d.joints)] or [0]
                    joints = [free[int(rng.integers(min(len(free), 4)))]]
                taken.update(joints)
                w = np.asarray(weights[:len(joints)] if len(joints) <= len(weights) else
                               rng.uniform(0.25, 1.0, len(joints)), F32)
                out.append(TwistSwingSetup(w, np.asarray(joints, U16), self.ctl.quaternion_raws[q].astype(U16), 0))
            return out

        return TwistSwingBehavior(twists=setups(d.twists, _TWIST_SPECS, (0.33, 0.66)),
                                  swings=setups(d.swings, _SWING_SPECS, (0.5,)))

    # ------------------------------------------------------------------ joint groups

    def _joint_groups(self, rng: np.random.Generator, ts: TwistSwingBehavior) -> tuple:
        """Dense joint-matrix blocks: rows = attributes of animated LOD 0 joints (per group,
        the joints that stay longest first, attributes ascending), columns = controls."""
        d, sk = self.dims, self.skeleton
        J = d.joints
        in_lod0 = self.joint_level >= 0
        ts_out = set()
        for s in ts.twists + ts.swings:
            ts_out.update(np.asarray(s.output_joint_indices).tolist())
        excluded = np.zeros(J, bool)
        excluded[list(ts_out)] = True
        cand = np.flatnonzero(sk.animated & in_lod0 & ~excluded)
        if not len(cand):
            cand = np.flatnonzero(in_lod0 & ~excluded & (np.arange(J) > 0))
        G = min(d.joint_groups, len(cand))
        if not G:
            return [], np.zeros(0, np.int64)
        n = len(cand)
        target_rows = d.joint_group_rows or 4 * n
        target_rows = int(np.clip(target_rows, n, 9 * n))
        k = np.clip(np.rint(rng.normal(target_rows / n, 1.3, n)), 1, 9).astype(np.int64)
        while k.sum() != target_rows:
            diff = target_rows - int(k.sum())
            ok = np.flatnonzero(k < 9) if diff > 0 else np.flatnonzero(k > 1)
            pick = rng.choice(ok, min(abs(diff), len(ok)), replace=False)
            k[pick] += 1 if diff > 0 else -1
        # quaternion-represented joints: animated joints with all three rotation rows
        eligible = np.flatnonzero(k >= 3)
        nq = min(d.quaternion_joints, len(eligible))
        quat = np.sort(rng.choice(eligible, nq, replace=False)) if nq else np.zeros(0, np.int64)
        attr_weight = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.25, 0.25, 0.25])
        keys = rng.random((n, 9)) ** (1.0 / attr_weight)
        keys[quat, 3:6] = 2.0
        rank = np.argsort(np.argsort(-keys, axis=1), axis=1)
        attrs_mask = rank < k[:, None]
        # partition the candidates (in index order) into G groups along region boundaries
        labels = sk.region[cand]
        bounds = np.flatnonzero(labels[1:] != labels[:-1]) + 1
        if len(bounds) >= G - 1:
            cuts = np.sort(rng.choice(bounds, G - 1, replace=False))
        else:
            rest = np.setdiff1d(np.arange(1, n), bounds)
            cuts = np.sort(np.concatenate([bounds, rng.choice(rest, G - 1 - len(bounds), replace=False)]))
        members = np.split(np.arange(n), cuts)
        # controls each group may read
        pool = np.concatenate([np.arange(d.expressions), np.arange(self.R, self.C)]).astype(np.int64)
        pose_of_driver = self._pose_controls_by_driver()
        rows_of = [int(k[m].sum()) for m in members]
        preferred = []
        for m in members:
            regs = np.unique(sk.region[cand[m]])
            pref = [pose_of_driver.get(int(r), []) for r in regs] if d.style == "body" else []
            preferred.append(np.unique(np.concatenate([np.asarray(p, np.int64) for p in pref]))
                             if pref and sum(map(len, pref)) else np.zeros(0, np.int64))
        if not len(pool):
            return [], np.zeros(0, np.int64)
        cols = self._column_counts(rng, rows_of, preferred, len(pool))
        groups = []
        scale = np.array([0.6, 0.6, 0.6, 6.0, 6.0, 6.0, 0.08, 0.08, 0.08])
        for g, m in enumerate(members):
            joints = cand[m]
            order = np.lexsort((joints, -self.joint_level[joints]))
            joints, mask = joints[order], attrs_mask[m][order]
            row_joint = np.repeat(joints, mask.sum(axis=1))
            row_attr = np.nonzero(mask)[1]
            outputs = row_joint * 9 + row_attr
            pref = preferred[g]
            others = np.setdiff1d(pool, pref)
            extra = max(0, cols[g] - len(pref))
            inputs = np.sort(np.concatenate([pref[:cols[g]], rng.choice(others, min(extra, len(others)),
                                                                         replace=False)]))
            r, c = len(outputs), len(inputs)
            values = rng.standard_normal((r, c)) * scale[row_attr][:, None]
            nonzero = rng.random((r, c)) < d.joint_group_density
            empty = ~nonzero.any(axis=1)
            nonzero[np.flatnonzero(empty), rng.integers(c, size=int(empty.sum()))] = True
            values = np.where(nonzero, np.round(values, 4), 0.0)
            values[nonzero & (values == 0)] = 1e-4
            level = self.joint_level[row_joint]
            lods = np.array([(level >= l).sum() for l in range(d.lod_count)], U16)
            groups.append(JointGroup(lods=lods, input_indices=inputs.astype(U16), output_indices=outputs.astype(U16),
                                     values=values.astype(F32).reshape(-1),
                                     joint_indices=np.unique(joints).astype(U16)))
        return groups, np.sort(cand[quat])

    def _pose_controls_by_driver(self) -> dict:
        """Region label (driver rank of body correctives) -> the pose controls its solvers write."""
        out: dict = {}
        drivers = {tuple(q.tolist()): k for k, q in enumerate(self.ctl.quaternion_raws)}
        for s in self.rbf.solvers:
            k = drivers.get(tuple(np.asarray(s.raw_control_indices).tolist()))
            if k is None:
                continue
            for p in np.asarray(s.pose_indices):
                out.setdefault(k, []).extend(np.asarray(self.rbf.pose_controls[p].output_control_indices).tolist())
        return out

    def _column_counts(self, rng: np.random.Generator, rows: list, preferred: list, pool: int) -> np.ndarray:
        """Columns per group: hit ``joint_group_values`` when given, else about half the pool
        (body: the group's own pose controls)."""
        target = self.dims.joint_group_values
        rows_a = np.asarray(rows, np.float64)
        low = np.array([max(1, min(len(p), pool)) for p in preferred])
        if not target:
            if self.dims.style == "body":
                return np.where(low > 1, low, np.maximum(1, np.rint(pool * rng.uniform(0.05, 0.2, len(rows))))
                                ).astype(np.int64)
            return np.clip(np.rint(pool * rng.uniform(0.3, 0.6, len(rows))), low, pool).astype(np.int64)
        f = rng.uniform(0.6, 1.4, len(rows))

        def total(s: float) -> tuple:
            c = np.clip(np.rint(s * f), low, pool)
            return float((rows_a * c).sum()), c

        lo, hi = 0.0, float(pool) * 4
        for _ in range(60):
            mid = (lo + hi) / 2
            if total(mid)[0] < target:
                lo = mid
            else:
                hi = mid
        v, c = total(hi)
        # fine-tune one column at a time towards the target
        for g in np.argsort(-rows_a):
            while v - rows_a[g] >= target and c[g] > low[g]:
                c[g] -= 1
                v -= rows_a[g]
        return c.astype(np.int64)

    # ------------------------------------------------------------------ blend shapes

    def _blend_shapes(self, rng: np.random.Generator) -> tuple:
        """Channels driven by expression raws, RBF pose controls, ML controls and PSDs (in
        that order of importance for the LODs); rows ordered so each LOD's are a prefix."""
        d = self.dims
        B, E, L = d.blend_shapes, d.expressions, d.lod_count
        sources: list = []  # (input control, name, category)
        for i in range(E):
            sources.append((i, self.ctl.raw_labels[i], 0))
        for q, name in enumerate(self.rbf.pose_control_names):
            sources.append((self.R + self.P + self.M + q, name, 1))
        for m, name in enumerate(self.ml.control_names):
            sources.append((self.R + self.P + m, _snake(name.replace("ML_", "")), 1))
        for p, inputs in enumerate(self.psd.inputs):
            sources.append((self.R + p, "_".join(self.ctl.raw_labels[i] for i in inputs), 2))
        if not B:
            z = np.zeros(0, U16)
            return z, z, np.zeros(L, U16), [], np.zeros(0, np.int64)
        picked = [sources[i] for i in range(min(B, len(sources)))]
        k = 0
        while len(picked) < B:  # more channels than sources: second shapes of the expressions
            src = sources[k % len(sources)]
            picked.append((src[0], src[1] + "_alt", 3))
            k += 1
        # channels numbered by importance, so that every LOD's channels are an index prefix
        # (LOD-filtered loads keep the outputs' numbers, dna-format.md 10.4)
        category = np.array([c for _, _, c in picked])
        picked = [picked[i] for i in np.argsort(category * 10.0 + rng.random(B), kind="stable")]
        level = _levels(np.arange(B), d.blend_shapes_per_lod or (B,) * L)
        rows = np.flatnonzero(level >= 0)
        lods = np.array([(level >= l).sum() for l in range(L)], U16)
        inputs = np.array([picked[c][0] for c in rows], np.int64)
        names = _unique_names([p[1] for p in picked])
        return inputs.astype(U16), rows.astype(U16), lods, names, level

    # ------------------------------------------------------------------ animated maps

    def _animated_maps(self, rng: np.random.Generator) -> tuple:
        """Wrinkle-map style outputs: each map a few ramp rows over expression controls and PSDs."""
        d = self.dims
        A, L = d.animated_maps, d.lod_count
        empty_table = ConditionalTable(np.zeros(0, U16), np.zeros(0, U16), *[np.zeros(0, F32)] * 4)
        if not A:
            return np.zeros(L, U16), empty_table, [], [[] for _ in range(L)]
        maps_per_lod = np.asarray(d.animated_maps_per_lod or (A,) * L, np.int64)
        rows_per_lod = np.asarray(d.animated_map_rows_per_lod or tuple(2 * m for m in maps_per_lod), np.int64)
        level = _levels(np.arange(A), maps_per_lod)  # numbered by importance, as the channels
        # rows of the maps whose last LOD is l: (rows_per_lod[l] - rows_per_lod[l + 1]), at least one each
        row_count = np.zeros(A, np.int64)
        for l in range(L):
            here = np.flatnonzero(level == l)
            rows = int(rows_per_lod[l] - (rows_per_lod[l + 1] if l + 1 < L else 0))
            if len(here):
                row_count[here] = 1 + np.bincount(rng.integers(len(here), size=max(rows - len(here), 0)),
                                                  minlength=len(here))
        pool = np.concatenate([np.arange(d.expressions), np.arange(self.R, self.R + self.P)]).astype(np.int64)
        order = np.flatnonzero(level >= 0)
        cols = {k: [] for k in ("in", "out", "from", "to", "slope", "cut")}
        for m in order:
            n = int(row_count[m])
            inputs = rng.choice(pool, min(n, len(pool)), replace=False) if len(pool) else np.zeros(0, np.int64)
            for i in np.sort(inputs):
                start = float(rng.choice([0.0, 0.0, 0.2, 0.4]))
                slope = float(rng.choice([1.0, 1.25, 1.5, 2.0])) / (1.0 - start)
                cols["in"].append(i)
                cols["out"].append(m)
                cols["from"].append(start)
                cols["to"].append(1.0)
                cols["slope"].append(slope)
                cols["cut"].append(-slope * start)
        table = ConditionalTable(np.asarray(cols["in"], U16), np.asarray(cols["out"], U16),
                                 np.asarray(cols["from"], F32), np.asarray(cols["to"], F32),
                                 np.asarray(cols["slope"], F32), np.asarray(cols["cut"], F32))
        outs = np.asarray(cols["out"], np.int64)
        lods = np.array([np.count_nonzero(level[outs] >= l) for l in range(L)], U16)
        labels = self.ctl.raw_labels or ["map"]
        prefix = "head" if d.style == "face" else "body"
        pick = rng.permutation(max(len(labels), A))
        names = _unique_names([f"{prefix}_wm{1 + m % 3}_{labels[pick[m] % len(labels)]}" for m in range(A)])
        return lods, table, names, [np.flatnonzero(level >= l) for l in range(L)]

    # ------------------------------------------------------------------ meshes

    def _mesh_names(self) -> tuple:
        d = self.dims
        L = d.lod_count
        stem = "head" if d.style == "face" else "body"
        names = [f"{stem}_lod{l}_mesh" for l in range(L)] + [e[0] for e in d.extra_meshes]
        lists = [[l] + [L + k for k, e in enumerate(d.extra_meshes) if l < e[2]] for l in range(L)]
        return names, lists

    def _mesh_blend_shapes(self) -> list:
        """``(mesh, channel)`` pairs: the main mesh of LOD ``l`` has a target for every
        channel of LOD ``l``."""
        pairs = []
        for l in range(self.dims.lod_count):
            pairs += [(l, int(c)) for c in np.flatnonzero(self.bs_level >= l)]
        return pairs

    def _geometry(self, lod_joints: list, mesh_bs: list) -> Geometry:
        d, sk = self.dims, self.skeleton
        L = d.lod_count
        rng = self.rng("geometry")
        channels = d.blend_shapes
        # per channel: a centre direction, an angular radius, amplitudes (shared by all LODs)
        ch_az = rng.uniform(-100, 100, channels)
        ch_el = rng.uniform(-55, 45, channels)
        ch_dir = _direction(ch_az, ch_el)
        ch_radius = np.radians(rng.uniform(8, 30, channels))
        ch_normal = rng.uniform(-0.6, 0.6, channels)
        ch_shift = rng.normal(0, 0.3, (channels, 3))
        meshes = []
        for l in range(L):
            n = int(d.vertices_per_lod[l]) if d.vertices_per_lod else 40
            targets = [c for m, c in mesh_bs if m == l]
            meshes.append(self._surface(n, self.shape, lod_joints[l], targets, ch_dir, ch_radius, ch_normal,
                                        ch_shift, rng))
        index = {n: i for i, n in enumerate(sk.names)}
        for name, n, lods in d.extra_meshes:
            joints = lod_joints[min(lods, L) - 1] if lods else lod_joints[0]
            if "eye" in name.lower():
                side = "R" if "right" in name.lower() else "L"
                j = index.get(f"FACIAL_{side}_Eye")
                center = sk.world[j] if j is not None else self.shape.center + [3.2 * (1 if side == "L" else -1), 1, 6]
                shape = _Ball(center, (1.2, 1.2, 1.2))
            else:
                shape = _Ball(self.shape.center + np.array([0.0, -6.0, 5.5]), (2.6, 1.3, 2.2))
            meshes.append(self._surface(int(n), shape, joints, [], ch_dir, ch_radius, ch_normal, ch_shift, rng))
        return Geometry(meshes)

    def _surface(self, n: int, shape: "_HeadShape", joints: np.ndarray, targets: list, ch_dir: np.ndarray,
                 ch_radius: np.ndarray, ch_normal: np.ndarray, ch_shift: np.ndarray,
                 rng: np.random.Generator) -> Mesh:
        """One closed mesh of ``n`` vertices: UVs, normals, quads and triangles, skin weights
        to the nearest ``joints`` and sparse blend shape targets."""
        dirs, uvs, polys = _sphere_topology(n, rng)
        pos = shape.point(dirs)
        # winding: counter-clockwise seen from outside (normals point away from the centre)
        for poly in polys:
            p = pos[poly[:, :, 0]]
            nrm = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            flip = np.einsum("ij,ij->i", nrm, p[:, 0] - shape.center) < 0
            poly[flip] = poly[flip, ::-1]
        normals = np.zeros_like(pos)
        for poly in polys:
            p = pos[poly[:, :, 0]]
            m = poly.shape[1]
            if m == 4:
                fn = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
            else:
                fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            for c in range(m):
                np.add.at(normals, poly[:, c, 0], fn)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        # layouts: unique (position, uv) corner pairs; normal index = position index
        corners = np.concatenate([poly.reshape(-1, 2) for poly in polys])
        key = corners[:, 0] * len(uvs) + corners[:, 1]
        uniq, inverse = np.unique(key, return_inverse=True)
        offsets = np.concatenate([[0], np.cumsum(np.concatenate([np.full(len(p), p.shape[1]) for p in polys]))])
        faces = Ragged(inverse.astype(U32), offsets.astype(np.int64))
        lay_pos = (uniq // len(uvs)).astype(U32)
        skin = _skin(pos, self.skeleton.world, np.asarray(joints, np.int64), self.dims.max_influences)
        bst = []
        for c in targets:
            cosang = dirs @ ch_dir[c]
            inside = np.flatnonzero(cosang > math.cos(ch_radius[c]))
            if not len(inside):
                inside = np.array([int(np.argmax(cosang))])
            t = np.arccos(np.clip(cosang[inside], -1, 1)) / ch_radius[c]
            fall = np.clip(1 - t * t, 0, 1) ** 2
            delta = fall[:, None] * (ch_normal[c] * normals[inside] + ch_shift[c])
            bst.append(BlendShapeTarget(np.round(delta, 5).astype(F32), inside.astype(U32), int(c)))
        return Mesh(positions=np.round(pos, 4).astype(F32), texture_coordinates=np.round(uvs, 5).astype(F32),
                    normals=normals.astype(F32), layout_positions=lay_pos,
                    layout_texture_coordinates=(uniq % len(uvs)).astype(U32), layout_normals=lay_pos.copy(),
                    faces=faces, maximum_influence_per_vertex=self.dims.max_influences, skin_weights=skin,
                    blend_shape_targets=bst)


def _rest_quiet_radius(targets: np.ndarray, method: int, function: int) -> float:
    """A radius in degrees for which the kernel ``function`` (riglogic-eval.md 9.5) of every
    target ``(K, 4)`` but the first (the rest pose), at its ``method`` distance (9.4) from the
    rest input, stays below :data:`WEIGHT_THRESHOLD`, so an additive solver is quiet at rest."""
    if method == EUCLIDEAN:
        distances = np.linalg.norm(targets[1:] - targets[0], axis=1)
    else:
        dots = np.clip(np.abs(targets[1:] @ targets[0]), 0.0, 1.0)
        distances = np.arccos(2 * dots ** 2 - 1)
    nearest = float(distances.min()) if len(distances) else math.pi
    margin = -math.log(WEIGHT_THRESHOLD) * 1.2  # kernel < exp(-margin) < WEIGHT_THRESHOLD
    radius = {0: math.sqrt(nearest / margin), 1: 2 * nearest / margin}.get(function, 0.9 * nearest)
    return math.degrees(radius)
