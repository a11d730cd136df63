"""The compiled rig and its cheap per-character instances (as RigLogic's RigLogic/RigInstance).

A :class:`Rig` is built once from a DNA: every stage is compiled into evaluation-ready arrays
and never changes afterwards, so one rig can serve many characters and threads. A
:class:`RigInstance` holds only a character's state (GUI and control values, LOD, output
buffers). :meth:`Rig.evaluate` is the functional, batched form: N frames in, N frames out,
each frame evaluated from a fresh state.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Mapping, Optional, Sequence, Union

import numpy as np

from dnarig.dna.derived import joint_variable_attribute_indices
from dnarig.dna.model import DNA
from dnarig.dna.rotations import DEG2RAD, euler_to_quaternion
from dnarig.rig import kernels
from dnarig.rig.pipeline import FROM_GUI, FROM_RAW, Program, run_program
from dnarig.rig.skeleton import Skeleton
from dnarig.rig.stages.base import F32, Frame, Layout
from dnarig.rig.stages.conditional import CompiledTable
from dnarig.rig.stages.joint_groups import build_joint_groups
from dnarig.rig.stages.ml import MLJoints, MLNetworks
from dnarig.rig.stages.outputs import AnimatedMaps, BlendShapes
from dnarig.rig.stages.psd import PSDs
from dnarig.rig.stages.twist_swing import TwistSwing
from dnarig.rig.stages.rbf import RBFSolvers

if TYPE_CHECKING:
    from dnarig.mesh.deform import DeformableMesh

#: joint-matrix storages (``Rig(dna, storage=...)``)
STORAGES = ("float32", "float16", "bfloat16")

ArrayLike = Union[np.ndarray, Sequence[float], Mapping[str, float]]
_F32 = np.dtype(F32)  # dtype objects of the built-in types are singletons: ``is`` compares them


@dataclass(frozen=True)
class Configuration:
    """What to evaluate and how (the reference's ``Configuration``)."""

    rotation: str = "euler"  # "euler" (9 values per joint) or "quaternion" (10)
    load_joints: bool = True
    load_blend_shapes: bool = True
    load_animated_maps: bool = True
    load_rbf: bool = True
    load_twist_swing: bool = True
    load_ml: bool = True
    translation_pruning_threshold: float = 0.0
    rotation_pruning_threshold: float = 0.0
    scale_pruning_threshold: float = 0.0
    parallel: bool = True  # spread big joint matrices over the cores (same numbers either way)
    #: how the joint matrix is kept: "float32" (the default), or "float16" / "bfloat16": half
    #: the bytes, values widened exactly and summed in float32. Measured against float32 on the
    #: conformance corpus (golden raw frames of tiny, small, medium, ml_ext and
    #: metahuman_scale_behavior, every LOD), the max joint error is 0.028 with float16 (2.4e-4
    #: of the largest joint value) and 0.21 with bfloat16 (1.8e-3), in the rig's units (cm, degrees)
    storage: str = "float32"

    def __post_init__(self) -> None:
        if self.rotation not in ("euler", "quaternion"):
            raise ValueError(f"rotation must be 'euler' or 'quaternion', got {self.rotation!r}")
        if self.storage not in STORAGES:
            raise ValueError(f"storage must be one of {', '.join(STORAGES)}, got {self.storage!r}")


@dataclass(frozen=True)
class Outputs:
    """Results of an evaluation, float32, with the input's leading batch shape."""

    raw: np.ndarray  # (..., R)
    psd: np.ndarray  # (..., P)
    ml: np.ndarray  # (..., M)
    rbf: np.ndarray  # (..., Q)
    joints: np.ndarray  # (..., joints, 9 or 10): deltas from the neutral pose
    blend_shapes: np.ndarray  # (..., channels)
    animated_maps: np.ndarray  # (..., maps)

    def frame(self, index: int) -> "Outputs":
        """One frame of batched outputs (``index`` along the first axis)."""
        return Outputs(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def copy(self) -> "Outputs":
        """The same results in arrays of their own (an instance's outputs are views of its state)."""
        return Outputs(**{f.name: getattr(self, f.name).copy() for f in fields(self)})

    @classmethod
    def of_row(cls, row: np.ndarray, program: Program) -> "Outputs":
        """Views of one frame's state row ``(width,)`` of ``program`` (the per-call path: the
        fields are set as the frozen dataclass's ``__init__`` would, without its per-field cost)."""
        a, b, c, d, e, f = program.cuts
        out = object.__new__(cls)
        out.__dict__.update(raw=row[:a], psd=row[a:b], ml=row[b:c], rbf=row[c:d],
                            joints=row[d:e].reshape(program.joint_shape), blend_shapes=row[e:f],
                            animated_maps=row[f:program.output_width])
        return out


def _is_w(name: str) -> bool:
    return name.endswith(".w") or name.endswith(".qw")


class Rig:
    """A DNA's behavior compiled for evaluation. Immutable; share it freely.

    ``rig = Rig(dna, rotation="euler")``; ``rig.evaluate(raw=x)`` or ``rig.evaluate(gui=g)``
    with ``x`` of shape ``(R,)`` or ``(N, R)``; ``rig.instance()`` for stateful use.
    ``Rig(dna, storage="float16" | "bfloat16")`` keeps the joint matrix in half the bytes
    (accumulation stays float32; errors measured on the corpus: :attr:`Configuration.storage`).
    Where every loaded stage is compiled, one frame or a batch is one compiled call
    (:attr:`program`, :mod:`dnarig.rig.pipeline`).
    """

    def __init__(self, dna: DNA, rotation: str = "euler", max_lod: Optional[int] = None,
                 config: Optional[Configuration] = None, **options) -> None:
        if dna.definition is None or dna.behavior is None:
            raise ValueError("a Rig needs the definition and behavior layers (read with layers='behavior' or more)")
        self.config = config or Configuration(rotation=rotation, **options)
        layout = Layout.of(dna, self.config.rotation == "quaternion")
        self.layout = layout
        self.max_lod = 0 if max_lod is None else min(max(int(max_lod), 0), max(layout.lod_count - 1, 0))
        dfn, bhv = dna.definition, dna.behavior
        self.gui_names = list(dfn.gui_control_names)
        self.raw_names = list(dfn.raw_control_names)
        self.joint_names = list(dfn.joint_names)
        self.blend_shape_names = list(dfn.blend_shape_channel_names)
        self.animated_map_names = list(dfn.animated_map_names)
        self._gui_index = {n: i for i, n in enumerate(self.gui_names)}
        self._raw_index = {n: i for i, n in enumerate(self.raw_names)}
        self._lod_joints = [np.asarray(dfn.lod_joint_mapping.for_lod(l), np.intp) for l in range(layout.lod_count)]

        cfg = self.config
        self.gui_to_raw_table = CompiledTable(bhv.gui_to_raw, layout.raw)
        thresholds = (cfg.translation_pruning_threshold, cfg.rotation_pruning_threshold, cfg.scale_pruning_threshold)
        live = layout.lod_count > 0
        self.linear_groups, self.quaternion_groups = build_joint_groups(dna, layout, thresholds, self.max_lod,
                                                                         cfg.parallel, cfg.storage)
        self.load_joints = cfg.load_joints and live and layout.joints > 0
        self.blend_shapes = BlendShapes(bhv, layout) if cfg.load_blend_shapes and live and len(bhv.blend_shape_lods) else None
        self.animated_maps = AnimatedMaps(bhv, layout) if cfg.load_animated_maps and live and len(bhv.animated_map_lods) else None
        self.ml_networks = MLNetworks.build(dna, layout) if cfg.load_ml and live else None
        self.twist_swing = TwistSwing.build(dna, layout) if cfg.load_twist_swing and self.load_joints else None
        self.ml_joints = MLJoints.build(dna, layout) if self.load_joints else None  # not gated by load_ml (2)
        registered = []
        for lod in range(layout.lod_count):
            regs = []
            if self.load_joints:
                regs += self.linear_groups.registered_inputs(lod) + self.quaternion_groups.registered_inputs(lod)
                if self.ml_joints is not None:
                    regs.append(self.ml_joints.registered_inputs(lod))
            if self.blend_shapes is not None:
                regs.append(self.blend_shapes.registered_inputs(lod))
            if self.animated_maps is not None:
                regs.append(self.animated_maps.registered_inputs(lod))
            registered.append(regs)
        self.psds = PSDs(bhv, layout, registered) if layout.psd > 0 else None
        has_rbf = dna.rbf is not None and len(dna.rbf.solvers) > 0 and dna.rbf_pose_control_count > 0
        self.rbf = RBFSolvers(dna, layout) if cfg.load_rbf and live and has_rbf else None
        self._variable_attributes = joint_variable_attribute_indices(dna)
        self.initial_controls = self._initial_controls(dna)
        self.neutral_joints = self._neutral_joints(dna)
        self.skeleton = Skeleton.from_dna(dna)
        #: ``(k,)`` intp: raw controls no GUI→raw row writes (quaternion inputs fed by the
        #: animation, ...); a GUI evaluation takes them from ``raw`` (or their rest values)
        self.undriven_raw = np.setdiff1d(np.arange(layout.raw), np.asarray(bhv.gui_to_raw.output_indices, np.intp))
        self.undriven_raw.flags.writeable = False
        #: raw controls at rest: 0, and 1 for quaternion ``w`` inputs (a fresh instance's values)
        self.rest_raw = self.initial_controls[:layout.raw].copy()
        self.rest_raw.flags.writeable = False
        #: the whole pipeline as one compiled call (None: stages without a compiled form, staged)
        self.program = Program.of(self)

    # ------------------------------------------------------------------ set-up

    def _initial_controls(self, dna: DNA) -> np.ndarray:
        """The control vector of a fresh instance: 0, except quaternion ``w`` inputs (1)."""
        v = np.zeros(self.layout.controls, F32)
        quat_inputs: set = set()
        if dna.rbf is not None:
            for s in dna.rbf.solvers:
                quat_inputs.update(np.asarray(s.raw_control_indices).tolist())
        if dna.twist_swing is not None:
            for setup in dna.twist_swing.twists + dna.twist_swing.swings:
                quat_inputs.update(np.asarray(setup.input_control_indices).tolist())
        for i in quat_inputs:
            if i < self.layout.raw and _is_w(self.raw_names[i]):
                v[i] = 1
        if dna.ml is not None:
            for k, name in enumerate(dna.ml.control_names):
                if _is_w(name):
                    v[self.layout.ml_offset + k] = 1
        return v

    def _neutral_joints(self, dna: DNA) -> np.ndarray:
        """``(joints, 9 or 10)``: neutral translation, rotation (Euler, or quaternion), scale 1."""
        lay = self.layout
        t = np.asarray(dna.definition.neutral_joint_translations, F32)
        r = np.asarray(dna.definition.neutral_joint_rotations, F32)
        if lay.quaternion:
            rot = euler_to_quaternion(r * DEG2RAD if lay.degrees else r, lay.rotation_sequence, lay.rotation_sign)
        else:
            rot = r
        return np.concatenate([t, rot, np.ones((len(t), 3), F32)], axis=1)

    # ------------------------------------------------------------------ names and LODs

    def gui_index(self, name: str) -> int:
        return self._gui_index[name]

    def raw_index(self, name: str) -> int:
        return self._raw_index[name]

    def gui_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, each ``(G,)`` float32: the range of every GUI control over the GUI->raw
        rows that read it (``0, 0`` for a control no row reads), the face board's slider limits."""
        table, n = self.gui_to_raw_table, len(self.gui_names)
        lo, hi = np.full(n, np.inf, F32), np.full(n, -np.inf, F32)
        np.minimum.at(lo, table.inputs, table.lo)
        np.maximum.at(hi, table.inputs, table.hi)
        unread = ~np.isfinite(lo)
        lo[unread], hi[unread] = 0, 0
        return lo, hi

    def joint_indices(self, lod: int) -> np.ndarray:
        """Joints the DNA lists for ``lod``."""
        return self._lod_joints[lod]

    def blend_shape_channel_indices(self, lod: int) -> np.ndarray:
        """Channels written at ``lod``, in row order (RigLogic's ``getBlendShapeChannelIndicesForLOD``)."""
        return self.blend_shapes.outputs[:self.blend_shapes.rows[lod]] if self.blend_shapes else np.zeros(0, np.intp)

    def animated_map_indices(self, lod: int) -> np.ndarray:
        """Animated map of each row used at ``lod`` (RigLogic's ``getAnimatedMapIndicesForLOD``)."""
        if self.animated_maps is None:
            return np.zeros(0, np.intp)
        return self.animated_maps.table.outputs[:self.animated_maps.rows[lod]]

    def rbf_solver_indices(self, lod: int) -> np.ndarray:
        """RBF solvers evaluated at ``lod`` (none when the RBF stage is not loaded)."""
        return self.rbf.solver_indices(lod) if self.rbf is not None else np.zeros(0, np.intp)

    def joint_variable_attribute_indices(self, lod: int) -> np.ndarray:
        """Joint output slots the rig can change at ``lod`` (RigLogic's
        ``getJointVariableAttributeIndices``): the reader's list, and with quaternion output
        each rotated joint's four slots ``qx qy qz qw`` once, at its first rotation attribute."""
        attrs = np.asarray(self._variable_attributes[lod], np.intp)
        if not self.layout.quaternion:
            return attrs
        joint, a = np.divmod(attrs, 9)
        out, seen = [], set()
        for j, k in zip(joint.tolist(), a.tolist()):
            if k < 3:
                out.append(j * 10 + k)
            elif k < 6:
                if j not in seen:
                    seen.add(j)
                    out.extend(j * 10 + q for q in range(3, 7))
            else:
                out.append(j * 10 + k + 1)
        return np.array(out, np.intp)

    def psd_indices(self, lod: int) -> np.ndarray:
        """PSDs (0-based within the PSD block) computed at ``lod``."""
        return self.psds.computed_at(lod) if self.psds is not None else np.zeros(0, np.intp)

    def effective_lod(self, lod: int) -> int:
        """The LOD an evaluation at ``lod`` runs: clamped to the rig's LODs and to ``max_lod``."""
        return min(max(int(lod), self.max_lod), max(self.layout.lod_count - 1, 0))

    _lod = effective_lod  # the internal spelling the stages use

    # ------------------------------------------------------------------ evaluation

    def _vector(self, values: ArrayLike, names: dict, n: int, what: str,
                default: Optional[np.ndarray] = None) -> np.ndarray:
        """Values as an array ``(..., n)``; a dict sets the named ones over ``default`` (zeros)."""
        if isinstance(values, Mapping):
            out = np.zeros(n, F32) if default is None else default.copy()
            for k, v in values.items():
                if k not in names:
                    raise KeyError(f"unknown {what} control {k!r}")
                out[names[k]] = v
            return out
        arr = np.asarray(values, F32)
        if arr.shape[-1:] != (n,):
            raise ValueError(f"expected {what} values of shape (..., {n}), got {arr.shape}")
        return arr

    def gui_to_raw(self, gui: ArrayLike) -> np.ndarray:
        """Map GUI values ``(..., G)`` to raw controls ``(..., R)`` (5.3)."""
        g = self._vector(gui, self._gui_index, len(self.gui_names), "GUI")
        flat = g.reshape(-1, g.shape[-1])
        return self.gui_to_raw_table.forward(flat).reshape(g.shape[:-1] + (self.layout.raw,))

    def raw_to_gui(self, raw: ArrayLike) -> np.ndarray:
        """The reverse mapping (5.4): GUI values that reproduce raw controls ``(..., R)``."""
        r = self._vector(raw, self._raw_index, self.layout.raw, "raw")
        flat = r.reshape(-1, r.shape[-1])
        return self.gui_to_raw_table.reverse(flat, len(self.gui_names)).reshape(r.shape[:-1] + (len(self.gui_names),))

    def new_frame(self, n: int) -> Frame:
        """Buffers for ``n`` frames in the state of a fresh instance."""
        lay = self.layout
        joints = np.empty((n, lay.joints * lay.attributes if self.load_joints else 0), F32)
        self._reset_joints(joints)  # the reset state already
        return Frame(controls=np.tile(self.initial_controls, (n, 1)), joints=joints,
                     blend_shapes=np.zeros((n, lay.blend_shapes if self.blend_shapes else 0), F32),
                     animated_maps=np.zeros((n, lay.animated_maps if self.animated_maps else 0), F32),
                     joints_at_rest=True)

    def _reset_joints(self, joints: np.ndarray) -> None:
        """The joint stage's starting point: zero deltas (and unit quaternions)."""
        kernels.reset_joints(joints, self.layout.attributes)

    def calculate(self, frame: Frame, lod: int) -> None:
        """RigLogic's ``calculate()`` on a batch of frames, in place (stage order of 4)."""
        lod = self._lod(lod)
        if self.ml_networks is not None:  # first: reads PSD/RBF values of the previous call (4)
            self.ml_networks.run(frame, lod)
        if self.rbf is not None:  # after the ML networks, before the PSDs (4)
            self.rbf.run(frame, lod)
        if self.psds is not None:
            self.psds.run(frame, lod)
        if self.load_joints:
            self.calculate_joints(frame, lod)
        if self.blend_shapes is not None:
            self.blend_shapes.run(frame, lod)
        if self.animated_maps is not None:
            self.animated_maps.run(frame, lod)

    def calculate_joints(self, frame: Frame, lod: int) -> None:
        """The joint stage alone (7.1): reset, joint groups, quaternion joints, twist/swing,
        ML joints, reading ``frame.controls`` as they are."""
        if not frame.joints_at_rest:
            self._reset_joints(frame.joints)
        frame.joints_at_rest = False
        self.linear_groups.run(frame, lod)
        self.quaternion_groups.run(frame, lod)
        if self.twist_swing is not None:
            self.twist_swing.run(frame, lod)
        if self.ml_joints is not None:
            self.ml_joints.run(frame, lod)

    def outputs(self, frame: Frame, batch_shape: tuple = (), copy: bool = True) -> Outputs:
        """A frame's results shaped ``batch_shape + ...``: copies, or (``copy=False``, for a
        frame nobody else holds) views of its buffers where the layout allows."""
        lay = self.layout
        v = frame.controls
        shape = lambda a, *rest: a.reshape(batch_shape + rest).copy() if copy else a.reshape(batch_shape + rest)  # noqa: E731
        n_joints = lay.joints if self.load_joints else 0
        return Outputs(raw=shape(v[:, :lay.raw], lay.raw),
                       psd=shape(v[:, lay.psd_offset:lay.ml_offset], lay.psd),
                       ml=shape(v[:, lay.ml_offset:lay.rbf_offset], lay.ml),
                       rbf=shape(v[:, lay.rbf_offset:], lay.rbf),
                       joints=shape(frame.joints, n_joints, lay.attributes),
                       blend_shapes=shape(frame.blend_shapes, frame.blend_shapes.shape[1]),
                       animated_maps=shape(frame.animated_maps, frame.animated_maps.shape[1]))

    def evaluate(self, raw: Optional[ArrayLike] = None, gui: Optional[ArrayLike] = None, lod: int = 0) -> Outputs:
        """Evaluate frames from a fresh state: ``raw`` (or ``gui``, mapped to raw first) of
        shape ``(n,)`` or ``(..., n)``, or a dict of control name -> value.

        ``gui`` alone maps exactly as the reference does: raw controls no GUI row writes are 0,
        quaternion ``w`` inputs included, so twist/swing and quaternion RBF outputs are NaN on
        rigs that have them. Give both to set those raw controls as the reference's protocol
        does after mapping (``raw`` then only supplies the controls the GUI does not drive),
        e.g. ``evaluate(gui=g, raw=rig.rest_raw)`` for the rest pose of those inputs."""
        program = self.program
        start = FROM_GUI if raw is None else FROM_RAW
        x = gui if raw is None else raw
        if (program is not None and (gui is None or raw is None) and type(x) is np.ndarray and x.dtype is _F32
                and x.shape == program.one_frame[start] and x.flags.c_contiguous):  # one frame: one compiled call
            state = np.empty((1, program.width), F32)
            clamped = program.lod_of.get(lod)
            run_program(state, x[None], start, self._lod(lod) if clamped is None else clamped, program.ints,
                        program.floats, program.values)
            return Outputs.of_row(state[0], program)
        if raw is None and gui is None:
            raise ValueError("give raw=, gui=, or gui= with raw= for the controls the GUI does not drive")
        if gui is not None and raw is None and program is not None:  # GUI -> raw inside the compiled call
            values = self._vector(gui, self._gui_index, len(self.gui_names), "GUI")
        elif gui is not None:
            values = self.gui_to_raw(gui)
            if raw is not None:
                given = self._vector(raw, self._raw_index, self.layout.raw, "raw", self.rest_raw)
                values[..., self.undriven_raw] = np.broadcast_to(given, values.shape)[..., self.undriven_raw]
            start = FROM_RAW
        else:
            values = self._vector(raw, self._raw_index, self.layout.raw, "raw")
        batch_shape = values.shape[:-1]
        flat = values.reshape(-1, values.shape[-1])
        if program is not None:
            state = np.empty((flat.shape[0], program.width), F32)
            program.run(state, self._lod(lod), np.ascontiguousarray(flat, F32), start)
            return self.outputs(program.frame(state), batch_shape, copy=False)
        frame = self.new_frame(flat.shape[0])
        frame.controls[:, :self.layout.raw] = flat
        self.calculate(frame, lod)
        return self.outputs(frame, batch_shape, copy=False)  # the frame is private to this call

    def instance(self, lod: int = 0) -> "RigInstance":
        return RigInstance(self, lod)

    def deform(self, outputs: Outputs, mesh: "DeformableMesh", normals: bool = True):
        """The posed ``(positions, normals)`` ``(..., V, 3)`` of ``mesh`` (a
        :class:`dnarig.mesh.deform.DeformableMesh` of this rig's DNA) for ``outputs`` of this rig:
        blend shapes, then skinning by this rig's skeleton, then normals (``None`` when
        ``normals=False``)."""
        return mesh.deform(outputs.blend_shapes, self.skeleton.outputs_skin_matrices(outputs), normals)


class RigInstance:
    """One character's state on a shared :class:`Rig` (RigLogic's ``RigInstance``)."""

    def __init__(self, rig: Rig, lod: int = 0) -> None:
        self.rig = rig
        self.gui = np.zeros(len(rig.gui_names), F32)
        self._program = rig.program
        self._lod = rig._lod(lod)
        if self._program is not None:
            self._state = np.zeros((1, self._program.width), F32)
            self._state[0, :rig.layout.controls] = rig.initial_controls
            self.frame = self._program.frame(self._state)
            rig._reset_joints(self.frame.joints)
            self._outputs = Outputs.of_row(self._state[0], self._program)
            self._arguments = self._program.arguments(self._state, self._lod)
        else:
            self.frame = rig.new_frame(1)
            self._outputs = rig.outputs(self.frame, (), copy=False)
        self._raw = self.frame.controls[0, :rig.layout.raw]

    @property
    def lod(self) -> int:
        return self._lod

    @property
    def controls(self) -> np.ndarray:
        """The control vector ``[raw | psd | ml | rbf]`` (a view: writes go to the instance)."""
        return self.frame.controls[0]

    def set_lod(self, lod: int) -> None:
        """Switch LOD (no rebuild); a change resets the computed controls and the outputs."""
        if lod != self._lod:  # compared before clamping, as the reference does
            lay, init = self.rig.layout, self.rig.initial_controls
            v = self.controls
            v[lay.raw:] = init[lay.raw:]
            w = np.nonzero(init[:lay.raw])[0]
            v[w] = init[w]
            self.rig._reset_joints(self.frame.joints)
            self.frame.blend_shapes[:] = 0
            self.frame.animated_maps[:] = 0
        self._lod = self.rig._lod(lod)
        if self._program is not None:
            self._arguments = self._program.arguments(self._state, self._lod)

    def set_gui(self, values: ArrayLike) -> None:
        """GUI values: an array of all of them or a dict of name -> value (others kept)."""
        if isinstance(values, Mapping):
            for k, v in values.items():
                self.gui[self.rig.gui_index(k)] = v
        else:
            self.gui[:] = self.rig._vector(values, self.rig._gui_index, len(self.gui), "GUI")

    def set_raw(self, values: ArrayLike) -> None:
        """Raw control values: an array of all of them or a dict of name -> value."""
        if type(values) is np.ndarray and values.shape == self._raw.shape:  # the hot path: one copy
            self._raw[:] = values
        elif isinstance(values, Mapping):
            for k, v in values.items():
                self._raw[self.rig.raw_index(k)] = v
        else:
            self._raw[:] = self.rig._vector(values, self.rig._raw_index, len(self._raw), "raw")

    def map_gui_to_raw(self) -> None:
        self._raw[:] = self.rig.gui_to_raw(self.gui)

    def map_raw_to_gui(self) -> None:
        self.gui[:] = self.rig.raw_to_gui(self._raw)

    def calculate(self) -> Outputs:
        """Evaluate the current state (one compiled call where the rig has a
        :class:`~dnarig.rig.pipeline.Program`) and return its outputs: views of the instance's
        state, overwritten by the next call (``.copy()`` what you keep)."""
        if self._program is not None:
            run_program(*self._arguments)
        else:
            self.rig.calculate(self.frame, self._lod)
        return self._outputs

    @property
    def outputs(self) -> Outputs:
        """The current outputs (views of the instance's state, as :meth:`calculate` returns)."""
        return self._outputs
