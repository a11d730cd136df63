"""Machine-learned behaviour (``riglogic-eval.md`` 8) and ML-driven joints (7.7).

:class:`MLNetworks` is the ML operation graph: per ML type, the operation sets that hold MLP
or weighted-sum operations (Gather/Scatter-only sets are dropped after they have defined the
MLPs' inputs and outputs), each with its own per-LOD list of active operations. An MLP
gathers its inputs from the control vector (or from the buffers of the operations it depends
on), runs its dense layers over all N frames at once and scatters its last layer into the
control vector. Legacy files (``mlbh`` without ``mlbe``) arrive here as the synthesised
one-type graph of :func:`dnarig.dna.derived.ml_type_data`.

Compiled: both stages pack everything for every LOD into ``stage.packed = (ints, floats)``
once, and ``run`` is one call of :func:`dnarig.rig.ml_kernels.ml_networks` /
:func:`~dnarig.rig.ml_kernels.ml_joints` over all N frames (layouts in that module).

Exactness: by default each layer's dot products are summed in the reference's block order
(:func:`dense`) and ``tanh`` / ``exp`` are the C library's, which reproduces the reference bit
for bit and makes a frame's result independent of the batch it is evaluated in.
``MLNetworks(..., exact=False)`` is the documented fast-but-not-bit-exact option: numpy with
one BLAS matmul per layer (last-bit differences, about 1e-7 on the golden rigs); such a stage
has no compiled form (``stage.packed is None``).

:class:`MLJoints` applies ML controls to joint outputs after twist/swing: additive
translation/scale (and Euler rotation) deltas, and rotations composed as quaternions.

State: the MLPs' ping-pong layer buffers and the weighted sums' buffers are per-instance
state in the reference (rows an LOD does not compute keep what the buffer held, 8.3). They
are kept on the :class:`~dnarig.rig.stages.base.Frame` as ``frame.ml_work``, an ``(N, W)``
float32 array (``W = MLNetworks.work_width``: all the operations' buffers of a frame in one
row; created, zeroed, on first use), so a fresh frame starts from zeros like a fresh instance
and a :class:`~dnarig.rig.RigInstance` carries them across ``calculate`` calls (``setLOD``
does not reset them, as in the reference).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from dnarig.dna.coordsys import _Conversion, change_of_basis
from dnarig.dna.derived import ml_type_data
from dnarig.dna.model import DNA, MachineLearnedBehavior
from dnarig.rig import ml_kernels
from dnarig.rig.ml_kernels import Pool
from dnarig.rig.stages.base import F32, Frame, Layout

# MLOperationType (dna-format.md 6.18) and MLParameterKey (6.19)
GATHER, SCATTER, MLP, WEIGHTED_SUM = 1, 2, 3, 4
KEY_ROTATION_TYPE = 1
KEY_AXES = (3, 4, 5)
KEY_SIGNS = (6, 7, 8)
KEY_SEQUENCE = 9
# ActivationFunction (6.11)
LINEAR, RELU, LEAKY_RELU, TANH, SIGMOID = 0, 1, 2, 3, 4


def activate(s: np.ndarray, function: int, alpha: F32 = F32(0)) -> np.ndarray:
    """Activation ``function`` applied to float32 pre-activations ``s`` (unknown ids: linear;
    the compiled :func:`dnarig.rig.ml_kernels.activate`, ``tanh`` / ``exp`` glibc's)."""
    s = np.asarray(s, F32)
    out = np.empty(s.size, F32)
    with np.errstate(over="ignore"):
        ml_kernels.activate_all(np.ascontiguousarray(s).reshape(-1), int(function), F32(alpha), out)
    return out.reshape(s.shape)


def dense(x: np.ndarray, w: np.ndarray, rows: int, exact: bool = True) -> np.ndarray:
    """The first ``rows`` dot products of a layer (x (N, cols), w (total, cols)), ``(N, rows)``.

    ``exact``: the reference's summation order (13): rows in blocks of 8 with 4 partial sums,
    a final block of 4 rows (the row count padded to a multiple of 4 leaves one) with 8 partial
    sums; bit-identical to the reference and independent of the batch size. Otherwise one BLAS
    matmul (faster for wide layers, last-bit differences, may depend on the batch size)."""
    if not exact:
        return x @ w[:rows].T
    out = np.empty((x.shape[0], rows), F32)
    ml_kernels.dense_rows(np.asarray(x, F32), np.ascontiguousarray(w, F32).reshape(-1), rows, w.shape[0], out)
    return out


# ====================================================================================== ML joints

def _parameters(ml: MachineLearnedBehavior) -> dict:
    """mlbJoints key -> value (the first entry of a repeated key)."""
    keys, values = np.asarray(ml.joint_parameter_keys), np.asarray(ml.joint_parameter_values)
    out: dict = {}
    for k, v in zip(keys[:len(values)].tolist(), values[:len(keys)].tolist()):
        out.setdefault(int(k), int(v))
    return out


def ml_rotation_is_quaternion(ml: Optional[MachineLearnedBehavior], layout: Layout) -> bool:
    """The ML joints' rotation type: key ``JointRotationType`` (1 = quaternion), else the
    configuration's rotation type."""
    params = _parameters(ml) if ml is not None else {}
    if KEY_ROTATION_TYPE in params:
        return params[KEY_ROTATION_TYPE] == 1
    return layout.quaternion


def _ml_joint_pairs(dna: DNA) -> tuple[np.ndarray, np.ndarray]:
    """(controls, attributes) of mlbJoints, empty unless ``mlbe`` holds ML types (7.7)."""
    ml = dna.ml
    none = np.zeros(0, np.intp)
    if ml is None or not ml.type_data:
        return none, none
    ctl = np.asarray(ml.joint_input_indices, np.intp)
    attr = np.asarray(ml.joint_output_indices, np.intp)
    n = min(len(ctl), len(attr))
    return ctl[:n], attr[:n]


def ml_qw_controls(dna: DNA, layout: Layout) -> np.ndarray:
    """Controls that drive an ML joint's ``qw`` (their ML default is 1, 8.2); empty unless the
    ML rotation type is quaternion."""
    ctl, attr = _ml_joint_pairs(dna)
    if not len(ctl) or not ml_rotation_is_quaternion(dna.ml, layout):
        return np.zeros(0, np.intp)
    return np.unique(ctl[attr % 10 == 6])


@dataclass(frozen=True)
class _JointLOD:
    """ML-joint work at one LOD."""

    add_controls: np.ndarray  # (K,) control indices
    add_outputs: np.ndarray  # (K,) joint output indices in the output layout
    rot_joints: np.ndarray  # (J,) joints with an ML rotation
    rot_controls: np.ndarray  # (J,) first of the rotation's consecutive controls
    translations: np.ndarray  # (T, 3) complete translation control triples (for the conversion)
    scales: np.ndarray  # (S, 3) complete scale control triples


class MLJoints:
    """ML-driven joints (7.7), run after twist/swing.

    ``reference_euler_bug`` (default True) reproduces the reference with Euler ML rotations
    and Euler output: the three Euler controls *and the next control* are read as a
    quaternion, normalised and multiplied onto the output slots ``rx ry rz sx`` read as a
    quaternion, which are overwritten with the product (``sx`` is clobbered). With False the
    evident intent is used instead: ``out[rx:rz] += v[ctl:ctl+3]``.

    Degenerate values follow float32 arithmetic: a zero quaternion normalises to NaN (as in
    the reference). Where the reference would read or write past its buffers, this does
    not: pairs whose control or joint lies outside the rig are ignored, and the consecutive
    controls of a rotation that run past the end of the control vector read as 0.
    """

    def __init__(self, dna: DNA, layout: Layout, reference_euler_bug: bool = True) -> None:
        self.layout = layout
        self.reference_euler_bug = reference_euler_bug
        self.quaternion_ml = ml_rotation_is_quaternion(dna.ml, layout)
        rot = 4 if self.quaternion_ml else 3
        self.rot = rot
        b, a = 6 + rot, layout.attributes
        ctl, attr = _ml_joint_pairs(dna)
        joint, k = attr // b, attr % b
        lod_joints = [np.asarray(dna.definition.lod_joint_mapping.for_lod(l), np.intp)
                      for l in range(layout.lod_count)]
        self.lods: list[_JointLOD] = []
        for l in range(layout.lod_count):
            inside = np.isin(joint, lod_joints[l]) & (joint < layout.joints) & (ctl < layout.controls)
            is_rot = inside & (k >= 3) & (k < 3 + rot)
            add = inside & ~is_rot
            rj, first = np.unique(joint[is_rot], return_index=True)
            order = np.argsort(first)  # keep pair order of first appearance
            rj, rc = rj[order], ctl[is_rot][first[order]]
            out_attr = np.where(k < 6, k, k + a - b)
            triples = []
            for lo in (0, 3 + rot):
                sel = add & (k >= lo) & (k < lo + 3)
                found: dict = {}
                for j, kk, c in zip(joint[sel].tolist(), k[sel].tolist(), ctl[sel].tolist()):
                    found.setdefault(j, {}).setdefault(kk - lo, c)
                full = [[d[0], d[1], d[2]] for d in found.values() if len(d) == 3]
                triples.append(np.asarray(full, np.intp).reshape(-1, 3))
            self.lods.append(_JointLOD(ctl[add], (joint * a + out_attr)[add], rj, rc, triples[0], triples[1]))
        self.conversion = self._conversion(dna, layout)
        self.packed = self._pack()

    @classmethod
    def build(cls, dna: DNA, layout: Layout) -> Optional["MLJoints"]:
        """The stage, or ``None`` when the DNA has no ML-driven joints (they need ``mlbe``
        ML types, 7.7)."""
        if not len(_ml_joint_pairs(dna)[0]) or layout.lod_count == 0:
            return None
        return cls(dna, layout)

    @staticmethod
    def _conversion(dna: DNA, layout: Layout) -> Optional[_Conversion]:
        """The ML -> DNA coordinate conversion when all seven keys are given and differ."""
        params = _parameters(dna.ml) if dna.ml is not None else {}
        keys = KEY_AXES + KEY_SIGNS + (KEY_SEQUENCE,)
        if not all(key in params for key in keys):
            return None
        d = dna.descriptor
        src_axes = tuple(params[key] for key in KEY_AXES)
        src_signs = tuple(1 if params[key] == 1 else -1 for key in KEY_SIGNS)
        src_seq = params[KEY_SEQUENCE]
        dst_axes = tuple(int(x) for x in d.coordinate_system)
        dst_signs, dst_seq = tuple(int(s) for s in d.rotation_sign), int(d.rotation_sequence)
        if (src_axes, src_signs, src_seq) == (dst_axes, dst_signs, dst_seq):
            return None
        try:
            cm = change_of_basis(src_axes, dst_axes)
        except (ValueError, TypeError):
            return None  # not a valid axis direction: nothing to convert with
        return _Conversion(cm, src_seq, src_signs, dst_seq, dst_signs, layout.degrees)

    def registered_inputs(self, lod: int) -> np.ndarray:
        """Controls read at ``lod`` (they count for PSD computation, 6.2)."""
        x = self.lods[lod]
        return np.concatenate([x.add_controls, x.rot_controls])

    def _pack(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ints, floats)`` of :func:`dnarig.rig.ml_kernels.ml_joints` (layout in that module)."""
        K = ml_kernels
        lay, conv = self.layout, self.conversion
        pool = Pool(K.JOINT_HEAD)
        rows, scratch = [], 0
        for x in self.lods:
            rows += [pool.add(np.stack([x.add_controls, x.add_outputs], 1)), len(x.add_controls),
                     pool.add(np.stack([x.rot_joints, x.rot_controls], 1)), len(x.rot_joints),
                     pool.add(x.translations), len(x.translations), pool.add(x.scales), len(x.scales)]
            scratch = max(scratch, 3 * len(x.translations), 3 * len(x.scales), self.rot * len(x.rot_joints))
        lods_at = pool.add(rows)
        floats = np.zeros(K.JOINT_FLOATS, F32)
        floats[K.F_SIGNS:K.F_SIGNS + 3] = lay.rotation_sign
        if conv is not None:
            floats[K.F_SRC_SIGNS:K.F_SRC_SIGNS + 3] = conv.src_signs
            floats[K.F_DST_SIGNS:K.F_DST_SIGNS + 3] = conv.dst_signs
            floats[K.F_CM:K.F_CM + 9] = np.asarray(conv.cm, F32).reshape(-1)
        floats.flags.writeable = False
        ints = pool.array({K.J_A: lay.attributes, K.J_ROT: self.rot, K.J_QOUT: int(lay.quaternion),
                           K.J_DEG: int(lay.degrees), K.J_SEQ: int(lay.rotation_sequence),
                           K.J_BUG: int(self.reference_euler_bug), K.J_CONV: int(conv is not None),
                           K.J_SRC_SEQ: conv.src_sequence if conv is not None else 0,
                           K.J_DST_SEQ: conv.dst_sequence if conv is not None else 0, K.J_SCRATCH: scratch,
                           K.J_LODS_AT: lods_at})
        return ints, floats

    def run(self, frame: Frame, lod: int) -> None:
        """Apply the ML joints of ``lod`` to ``frame.joints`` (converting ``frame.controls`` in
        place first when the ML convention differs from the DNA's)."""
        if not 0 <= lod < len(self.lods):
            raise IndexError(f"LOD {lod} out of range 0..{len(self.lods) - 1}")
        ml_kernels.ml_joints(frame.controls, frame.joints, lod, *self.packed)


# ====================================================================================== networks

@dataclass(frozen=True)
class _Layer:
    weights: np.ndarray  # (rows, cols) float32
    biases: np.ndarray  # (rows,) float32
    function: int
    alpha: F32
    rows: np.ndarray  # (lods,) rows computed per LOD


@dataclass
class _MLPOp:
    """One compiled MLP operation."""

    slot: int  # index of its work buffer
    gather: Optional[np.ndarray]  # control indices of its inputs, or None: read ``deps``
    deps: list  # work slots of the operations whose buffers are its input (when no gather)
    outputs: np.ndarray  # control indices its last layer is scattered to
    layers: list  # of _Layer
    mask: Optional[int]  # index into the flattened mesh-region masks
    defaults: np.ndarray  # (len(outputs),) values written when masked off
    width: int = 0  # ping-pong half size
    offset: int = 0  # of its two halves in a frame's work row

    @property
    def size(self) -> int:
        """Length of its output buffer (the full last layer)."""
        return self.layers[-1].weights.shape[0]


@dataclass
class _SumOp:
    """One compiled weighted-sum operation: ``buf[e] = sum_d w_d * dep_d[e]``."""

    slot: int
    count: int
    weights: np.ndarray  # (D,) float32
    deps: list  # work slots, parallel to ``weights``
    offset: int = 0  # of its buffer in a frame's work row

    @property
    def size(self) -> int:
        return self.count


@dataclass
class _Set:
    kind: int  # MLP or WEIGHTED_SUM
    ops: list  # compiled operations, in the order the LOD lists index
    active: list  # per LOD: positions into ``ops``
    masked: bool  # any op of the set has a mask index


class MLNetworks:
    """The ML operation graph of a rig (8.2, 8.3), evaluated over all frames of a batch."""

    def __init__(self, dna: DNA, layout: Layout, exact: bool = True) -> None:
        """``exact``: sum each layer's dot products in the reference's order (bit-identical
        results, independent of the batch size); False: one BLAS matmul per layer."""
        self.layout = layout
        self.exact = exact
        ml = dna.ml
        self.region_count, net_region = self._regions(ml)
        qw = set(ml_qw_controls(dna, layout).tolist())
        lod_count = layout.lod_count
        self.sets: list[_Set] = []
        self._slots: list = []  # compiled op per work slot
        for t in ml_type_data(ml):
            sets = list(t.operations)
            mappings = list(t.lod_operation_mappings)
            slot_of: dict = {}  # (set, op) in the file's numbering -> compiled op
            pending = []
            for s, ops in enumerate(sets):
                kind = next((int(o.operation_type) for o in ops if int(o.operation_type) in (MLP, WEIGHTED_SUM)), None)
                if kind is None:
                    continue  # Gather / Scatter only: removed
                compiled = []
                for i, o in enumerate(ops):
                    if int(o.operation_type) != kind:
                        continue  # mixed sets mis-index, as in the reference
                    op = self._compile(kind, s, i, o, sets, ml, net_region, qw, lod_count)
                    if op is None:
                        continue
                    op.slot = len(self._slots)
                    self._slots.append(op)
                    slot_of[(s, i)] = op
                    compiled.append(op)
                    pending.append((op, s, o))
                mapping = mappings[s] if s < len(mappings) else None
                active = [np.asarray(mapping.for_lod(l), np.intp) if mapping is not None else np.zeros(0, np.intp)
                          for l in range(lod_count)]
                self.sets.append(_Set(kind, compiled, active,
                                      any(getattr(op, "mask", None) is not None for op in compiled)))
            for op, s, o in pending:  # dependencies as work slots
                deps = list(zip(np.asarray(o.dependency_set_indices).tolist(),
                                np.asarray(o.dependency_operation_indices).tolist()))
                if isinstance(op, _SumOp):
                    keep = [k for k, d in enumerate(deps[:len(op.weights)]) if tuple(d) in slot_of]
                    op.weights = op.weights[keep]
                    op.deps = [slot_of[tuple(deps[k])].slot for k in keep]
                elif op.gather is None:
                    op.deps = [slot_of[tuple(d)].slot for d in deps if tuple(d) in slot_of]
        for op in self._slots:
            if isinstance(op, _MLPOp):
                n_in = len(op.gather) if op.gather is not None else sum(self._slots[d].size for d in op.deps)
                op.width = max([n_in] + [max(ly.weights.shape) for ly in op.layers])
        self.work_width = 0  # W: a frame's work row holds every operation's buffers
        for op in self._slots:
            op.offset = self.work_width
            self.work_width += 2 * op.width if isinstance(op, _MLPOp) else op.count
        self.packed = self._pack() if exact else None

    # ------------------------------------------------------------------ build

    @classmethod
    def build(cls, dna: DNA, layout: Layout, exact: bool = True) -> Optional["MLNetworks"]:
        """The stage, or ``None`` when the DNA has no ML type (2: existence rule)."""
        if dna.ml is None or not ml_type_data(dna.ml):
            return None
        return cls(dna, layout, exact)

    @staticmethod
    def _regions(ml: MachineLearnedBehavior) -> tuple[int, dict]:
        """(number of mesh regions, network -> first region listing it), mesh-major."""
        first: dict = {}
        k = 0
        for mesh in ml.mesh_region_network_indices:
            for nets in mesh:
                for n in np.asarray(nets).tolist():
                    first.setdefault(int(n), k)
                k += 1
        return k, first

    def _compile(self, kind: int, s: int, i: int, o, sets: list, ml: MachineLearnedBehavior, net_region: dict,
                 qw: set, lod_count: int) -> Union[_MLPOp, _SumOp, None]:
        params = np.asarray(o.parameters, np.uint32)
        deps = list(zip(np.asarray(o.dependency_set_indices).tolist(),
                        np.asarray(o.dependency_operation_indices).tolist()))
        if kind == WEIGHTED_SUM:
            count = int(params[0]) if len(params) else 0
            return _SumOp(0, count, params[1:].view(F32).copy(), [])
        if not len(params) or int(params[0]) >= len(ml.neural_networks):
            return None
        net = int(params[0])
        layers_in = ml.neural_networks[net].layers
        if not layers_in:
            return None
        layers = []
        for k, ly in enumerate(layers_in):
            b = np.asarray(ly.biases, F32)
            w = np.asarray(ly.weights, F32)
            rows = len(b)
            w = w.reshape(rows, -1) if rows else w.reshape(0, 0)
            per_lod = np.full(lod_count, rows, np.intp)
            if len(params) > 1:
                for l in range(lod_count):
                    at = 1 + k * lod_count + l
                    if at < len(params):
                        per_lod[l] = min(int(params[at]), rows)
            p = np.asarray(ly.activation_parameters, F32)
            layers.append(_Layer(w, b, int(ly.activation_function), p[0] if len(p) else F32(0), per_lod))
        gathers = [np.asarray(sets[ds][do].parameters, np.intp) for ds, do in deps
                   if ds < len(sets) and do < len(sets[ds]) and int(sets[ds][do].operation_type) == GATHER]
        gather = np.concatenate(gathers) if gathers and sum(map(len, gathers)) else None
        scatters = [np.asarray(sc.parameters, np.intp)
                    for later in sets[s + 1:] for sc in later
                    if int(sc.operation_type) == SCATTER and
                    (s, i) in zip(np.asarray(sc.dependency_set_indices).tolist(),
                                  np.asarray(sc.dependency_operation_indices).tolist())]
        outputs = np.concatenate(scatters) if scatters else np.zeros(0, np.intp)
        outputs = outputs[outputs < self.layout.controls]  # the reference would write past its buffer
        defaults = np.array([1 if c in qw else 0 for c in outputs.tolist()], F32)
        return _MLPOp(0, gather, [], outputs, layers, net_region.get(net), defaults)

    # ------------------------------------------------------------------ evaluation

    def _pack(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ints, floats)`` of :func:`dnarig.rig.ml_kernels.ml_networks` (layout in that module)."""
        K = ml_kernels
        lods = self.layout.lod_count
        pool = Pool(K.NET_HEAD)
        floats: list = []

        def put(values) -> int:
            at = sum(map(len, floats))
            floats.append(np.asarray(values, F32).reshape(-1))
            return at

        slots, layers, scratch = [], [], 0
        for op in self._slots:
            row = np.full(K.SLOT_FIELDS, -1, np.int64)
            row[[K.S_WORK, K.S_SIZE, K.S_NDEPS]] = op.offset, op.size, len(op.deps)
            row[K.S_DEPS] = pool.add(op.deps)
            if isinstance(op, _SumOp):
                row[[K.S_KIND, K.S_WIDTH, K.S_SUMW]] = K.WEIGHTED_SUM, op.count, put(op.weights)
                scratch = max(scratch, op.count)
            else:
                row[[K.S_KIND, K.S_WIDTH, K.S_LAYERS, K.S_LAYER0]] = K.MLP, op.width, len(op.layers), len(layers)
                if op.gather is not None:
                    row[K.S_GATHER], row[K.S_NGATHER] = pool.add(op.gather), len(op.gather)
                else:
                    scratch = max(scratch, sum(self._slots[d].size for d in op.deps))
                row[K.S_OUT], row[K.S_NOUT] = pool.add(op.outputs), len(op.outputs)
                if op.mask is not None and op.mask < self.region_count:
                    row[K.S_MASK] = op.mask
                row[K.S_DEFAULTS] = put(op.defaults)
                for ly in op.layers:
                    layers.append(np.concatenate([[ly.weights.shape[1], ly.weights.shape[0], ly.function,
                                                   put(ly.weights), put(ly.biases), put([ly.alpha])], ly.rows]))
            slots.append(row)
        slots_at = pool.add(slots)
        layers_at = pool.add(layers)
        bounds = []
        for lod in range(lods):
            execute = [st.ops[i].slot for st in self.sets for i in st.active[lod].tolist() if i < len(st.ops)]
            start = pool.add(execute)
            bounds.append(start)
        bounds.append(pool.size)
        exec_at = pool.add(bounds)
        ints = pool.array({K.N_SLOTS: len(self._slots), K.N_LODS: lods, K.N_REGIONS: self.region_count,
                           K.WIDTH: self.work_width, K.SCRATCH: scratch, K.SLOTS_AT: slots_at,
                           K.LAYERS_AT: layers_at, K.EXEC_AT: exec_at})
        flat = np.concatenate(floats + [np.zeros(0, F32)])
        flat.flags.writeable = False
        return ints, flat

    def operation_indices(self, lod: int) -> list[np.ndarray]:
        """Active operation indices per kept set at ``lod`` (``getMLOperationIndicesForLOD``)."""
        return [s.active[lod] for s in self.sets]

    def _work(self, frame: Frame) -> np.ndarray:
        """``frame.ml_work``, the (N, W) float32 work rows (zeros when missing or of another shape)."""
        work = frame.ml_work
        shape = (frame.count, self.work_width)
        if not (isinstance(work, np.ndarray) and work.shape == shape and work.dtype == F32):
            work = frame.ml_work = np.zeros(shape, F32)
        return work

    def run(self, frame: Frame, lod: int, mask: Optional[np.ndarray] = None) -> None:
        """Execute the active operations of every set at ``lod``, in order.

        ``mask``: mesh-region mask values, ``(regions,)`` or ``(N, regions)``; default all 1
        (the reference's initial values). A mask is an on/off switch: 0 writes the masked
        MLP's default outputs instead of evaluating it, any other value evaluates it unscaled.
        """
        if not 0 <= lod < self.layout.lod_count:
            raise IndexError(f"LOD {lod} out of range 0..{self.layout.lod_count - 1}")
        work = self._work(frame)
        masks = None
        if mask is not None:
            masks = np.ascontiguousarray(np.broadcast_to(np.asarray(mask, F32), (frame.count, self.region_count)))
        if self.packed is None:
            self._run_matmul(frame.controls, work, lod, masks)
        elif masks is None:
            ml_kernels.ml_networks(frame.controls, work, lod, *self.packed)
        else:
            ml_kernels.ml_networks_masked(frame.controls, work, lod, *self.packed, masks)

    # ------------------------------------------------------------------ exact=False: numpy + BLAS

    def _half(self, work: np.ndarray, op: _MLPOp, h: int) -> np.ndarray:
        """Half ``h`` of an MLP's ping-pong buffer, (N, width) view of the work rows."""
        at = op.offset + h * op.width
        return work[:, at:at + op.width]

    def _output(self, work: np.ndarray, slot: int) -> np.ndarray:
        """The buffer an operation exposes to its dependants, (N, size) view."""
        op = self._slots[slot]
        if isinstance(op, _SumOp):
            return work[:, op.offset:op.offset + op.count]
        return self._half(work, op, len(op.layers) % 2)[:, :op.size]

    def _run_matmul(self, v: np.ndarray, work: np.ndarray, lod: int, masks: Optional[np.ndarray]) -> None:
        """:func:`dnarig.rig.ml_kernels.ml_networks` with one BLAS matmul per layer."""
        for st in self.sets:
            for i in st.active[lod].tolist():
                if i >= len(st.ops):
                    continue
                op = st.ops[i]
                if st.kind == WEIGHTED_SUM:
                    self._weighted_sum(op, work)
                    continue
                off = None
                if masks is not None and op.mask is not None and op.mask < self.region_count:
                    off = masks[:, op.mask] == 0
                    if not off.any():
                        off = None
                self._mlp(op, v, work, lod, off)

    def _weighted_sum(self, op: _SumOp, work: np.ndarray) -> None:
        if not op.deps:
            return
        acc = np.zeros((work.shape[0], op.count), F32)
        for w, d in zip(op.weights, op.deps):
            src = self._output(work, d)[:, :op.count]
            acc[:, :src.shape[1]] += w * src  # entries a dependency lacks contribute 0
        work[:, op.offset:op.offset + op.count] = acc

    def _mlp(self, op: _MLPOp, v: np.ndarray, work: np.ndarray, lod: int, off: Optional[np.ndarray]) -> None:
        mine = work[:, op.offset:op.offset + 2 * op.width]
        before = mine[off].copy() if off is not None else None
        if op.gather is not None:
            inside = op.gather < v.shape[1]
            x = np.where(inside, v[:, np.where(inside, op.gather, 0)], F32(0))  # past the end: 0
        else:
            parts = [self._output(work, d) for d in op.deps]
            x = np.concatenate(parts, axis=1) if parts else np.zeros((v.shape[0], 0), F32)
        self._half(work, op, 0)[:, :x.shape[1]] = x
        src = 0
        for ly in op.layers:
            rows, cols = ly.rows[lod], ly.weights.shape[1]
            dst = 1 - src
            if rows:
                s = self._half(work, op, src)[:, :cols] @ ly.weights[:rows].T
                s += ly.biases[:rows]
                self._half(work, op, dst)[:, :rows] = activate(s, ly.function, ly.alpha)
            src = dst
        result = self._half(work, op, src)
        n = min(op.layers[-1].rows[lod], len(op.outputs))
        if off is None:
            if n:
                v[:, op.outputs[:n]] = result[:, :n]
            return
        on = ~off
        if n:
            v[np.ix_(on, op.outputs[:n])] = result[np.ix_(on, np.arange(n))]
        mine[off] = before  # a masked-off operation does not run ...
        if len(op.outputs):  # ... it writes its defaults instead
            v[np.ix_(off, op.outputs)] = op.defaults
        else:
            result[off, :op.size] = 0
