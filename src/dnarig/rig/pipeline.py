"""The whole per-frame pipeline as one compiled call (``riglogic-eval.md`` 4, in this order):
GUI -> raw, ML networks, RBF, PSDs, the joint stage (reset, linear joint groups with their
Euler -> quaternion rows, quaternion joint groups, twist/swing, ML joints), blend shapes and
animated maps, over one state buffer.

A :class:`Program` packs a :class:`~dnarig.rig.rig.Rig`'s compiled stages into three flat
arrays (``ints`` int64, ``floats`` float32 and the joint matrix ``values``) so that one numba
call, :func:`run_program`, takes five arrays and a few integers: the per-call Python cost is
one dispatch, whatever the rig. A frame's state is one float32 row
``[controls (C) | joints (J * A) | blend shapes (B) | animated maps (M) | ML work (W)]`` (A = 9
Euler or 10 quaternion values per joint; W: the ML operations' buffers, which carry over
between an instance's calls as the reference's do); a batch is ``(N, S)`` of them, and every
output is a view of it.

The kernels are the stages' own (:mod:`dnarig.rig.kernels`, :mod:`dnarig.rig.joint_kernels`,
:mod:`dnarig.rig.twist_swing_kernels`, :mod:`dnarig.rig.ml_kernels`), so the numbers are those
of the staged path, bit for bit, for one frame or a batch. Only a rig built with
``MLNetworks(exact=False)`` (BLAS matmuls) has no program and is evaluated stage by stage.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional

import numba
import numpy as np

from dnarig.rig import joint_kernels, kernels, ml_kernels, twist_swing_kernels
from dnarig.rig.stages.base import F32, Frame

if TYPE_CHECKING:
    from dnarig.rig.rig import Rig

# header scalars of ``ints``
(H_C, H_JA, H_B, H_A, H_R, H_L, H_PSD_N, H_PSD_W, H_PARTS, H_FLAGS, H_G, H_GUI_ROWS, H_ATTRIBUTES, H_SHARED,
 H_ML_WORK) = range(15)
HEAD = 15
(FLAG_RBF, FLAG_PSD, FLAG_JOINTS, FLAG_BS, FLAG_AM, FLAG_QUATERNION_ROWS, FLAG_QUATERNION_GROUPS, FLAG_TWIST_SWING,
 FLAG_ML_NETWORKS, FLAG_ML_JOINTS) = (1 << k for k in range(10))
# int arrays, in this order (a span [start, end) each after the header)
(I_VOFF, I_NCOL, I_IN, I_INOFF, I_TG, I_TGOFF, I_ROWS, I_COLS, I_PSD_COMP, I_PSD_COMP_AT, I_PSD_COLS, I_PSD_ARITY,
 I_RBF_SOLVERS, I_RBF_SOLVERS_AT, I_RBF_INTS, I_BS_IN, I_BS_OUT, I_BS_ROWS, I_AM_IN, I_AM_OUT, I_AM_SKIP,
 I_AM_ROWS, I_PARALLEL, I_GUI_IN, I_GUI_OUT, I_GUI_SKIP, I_LQ, I_QG, I_TS, I_MLN, I_MLJ, I_FSPANS) = range(32)
N_INTS = 32
# float arrays
(F_PSD_W, F_RBF, F_AM_LO, F_AM_HI, F_AM_SLOPE, F_AM_CUT, F_INIT, F_GUI_LO, F_GUI_HI, F_GUI_SLOPE, F_GUI_CUT, F_LQ,
 F_QG, F_TS, F_MLN, F_MLJ) = range(16)
N_FLOATS = 16
#: what ``run_program``'s input holds: nothing (``state`` holds the controls, as an
#: instance's do), raw controls, or GUI controls (mapped to raw first; raw controls no GUI row
#: writes are 0, as the reference's mapping leaves them)
FROM_STATE, FROM_RAW, FROM_GUI = 0, 1, 2


@numba.njit(cache=True, boundscheck=False, nogil=True, inline="always")
def _ispan(ints, k):  # pragma: no cover - compiled
    """Int array ``k`` of the program."""
    at = HEAD + 2 * k
    return ints[ints[at]:ints[at + 1]]


@numba.njit(cache=True, boundscheck=False, nogil=True, inline="always")
def _fspan(ints, floats, k):  # pragma: no cover - compiled
    """Float array ``k`` of the program (its span is in the int array I_FSPANS)."""
    at = ints[HEAD + 2 * I_FSPANS] + 2 * k
    return floats[ints[at]:ints[at + 1]]


@numba.njit(cache=True, boundscheck=False, nogil=True, inline="always")
def _linear_groups(controls, state, lod, begin, end, ints, values):  # pragma: no cover - compiled
    """The linear joint-group parts ``[begin, end)`` at ``lod`` into ``state``'s joints."""
    args = (values, _ispan(ints, I_VOFF), _ispan(ints, I_NCOL), _ispan(ints, I_IN), _ispan(ints, I_INOFF),
            _ispan(ints, I_TG), _ispan(ints, I_TGOFF), _ispan(ints, I_ROWS), _ispan(ints, I_COLS))
    if _ispan(ints, I_PARALLEL)[lod]:
        joint_kernels.linear_joint_groups_parallel(controls, state, ints[H_C], lod, ints[H_L], begin, end, *args)
    else:
        joint_kernels.linear_joint_groups(controls, state, ints[H_C], lod, ints[H_L], begin, end, *args)


@numba.njit(cache=True, boundscheck=False, nogil=True, error_model="numpy")
def run_program(state, x, start, lod, ints, floats, values):  # pragma: no cover - compiled
    """Evaluate every frame of ``state`` (N, S) in place at ``lod``. ``start`` FROM_RAW or
    FROM_GUI: each frame starts from a fresh instance's controls with ``x`` ((N, R) raw or
    (N, G) GUI controls) as its inputs; FROM_STATE: ``state`` holds the controls, as an
    instance's do, and ``x`` is unread. Every caller passes the same array types (2-D
    C-contiguous ``state`` and ``x``), so that there is one compiled signature per storage type:
    numba's on-disk cache is not safe against two processes saving different signatures of
    one function at the same time."""
    n = state.shape[0]
    c = ints[H_C]
    ja = ints[H_JA]
    nb = ints[H_B]
    na = ints[H_A]
    r = ints[H_R]
    flags = ints[H_FLAGS]
    work_at = c + ja + nb + na
    work = state[:, work_at:work_at + ints[H_ML_WORK]]
    if start != FROM_STATE:
        init = _fspan(ints, floats, F_INIT)
        for f in range(n):  # slice copies: numba's element loops over a 2-D row do not vectorise
            state[f, r:c] = init[r:c]
            work[f] = np.float32(0)
        if start == FROM_RAW:
            raw = x.reshape((n, r))
            for f in range(n):
                state[f, :r] = raw[f]
        else:
            kernels.conditional_table(x.reshape((n, ints[H_G])), state[:, :r], ints[H_GUI_ROWS], _ispan(ints, I_GUI_IN),
                                      _ispan(ints, I_GUI_OUT), _fspan(ints, floats, F_GUI_LO),
                                      _fspan(ints, floats, F_GUI_HI), _fspan(ints, floats, F_GUI_SLOPE),
                                      _fspan(ints, floats, F_GUI_CUT), _ispan(ints, I_GUI_SKIP))
    controls = state[:, :c]
    if flags & FLAG_ML_NETWORKS:  # first: reads the PSD and RBF values of the previous call
        ml_kernels.ml_networks(controls, work, lod, _ispan(ints, I_MLN), _fspan(ints, floats, F_MLN))
    if flags & FLAG_RBF:
        at = _ispan(ints, I_RBF_SOLVERS_AT)
        kernels.rbf_solvers(controls, _ispan(ints, I_RBF_SOLVERS)[at[lod]:at[lod + 1]], _ispan(ints, I_RBF_INTS),
                            _fspan(ints, floats, F_RBF))
    if flags & FLAG_PSD:
        at = _ispan(ints, I_PSD_COMP_AT)
        kernels.psd_products(controls, _ispan(ints, I_PSD_COMP)[at[lod]:at[lod + 1]], r,
                             _ispan(ints, I_PSD_COLS).reshape((ints[H_PSD_N], ints[H_PSD_W])),
                             _ispan(ints, I_PSD_ARITY), _fspan(ints, floats, F_PSD_W))
    joints = state[:, c:c + ja]
    kernels.reset_joints(joints, ints[H_ATTRIBUTES])  # the joint stage starts from zero deltas
    if flags & FLAG_JOINTS:
        parts = ints[H_PARTS]
        if flags & FLAG_QUATERNION_ROWS and ints[H_SHARED]:  # a joint in several parts: convert after each
            for p in range(parts):
                _linear_groups(controls, state, lod, p, p + 1, ints, values)
                kernels.linear_to_quaternions(joints, lod, p, p + 1, _ispan(ints, I_LQ), _fspan(ints, floats, F_LQ))
        else:
            _linear_groups(controls, state, lod, 0, parts, ints, values)
            if flags & FLAG_QUATERNION_ROWS:
                kernels.linear_to_quaternions(joints, lod, 0, parts, _ispan(ints, I_LQ), _fspan(ints, floats, F_LQ))
    if flags & FLAG_QUATERNION_GROUPS:
        kernels.quaternion_groups(controls, joints, lod, _ispan(ints, I_QG), _fspan(ints, floats, F_QG))
    if flags & FLAG_TWIST_SWING:
        twist_swing_kernels.twist_swing(controls, joints, _ispan(ints, I_TS), _fspan(ints, floats, F_TS))
    if flags & FLAG_ML_JOINTS:
        ml_kernels.ml_joints(controls, joints, lod, _ispan(ints, I_MLJ), _fspan(ints, floats, F_MLJ))
    if flags & FLAG_BS:
        kernels.copy_columns(controls, _ispan(ints, I_BS_IN), state[:, c + ja:c + ja + nb], _ispan(ints, I_BS_OUT),
                             _ispan(ints, I_BS_ROWS)[lod])
    if flags & FLAG_AM:
        at = c + ja + nb
        kernels.conditional_table(controls, state[:, at:at + na], _ispan(ints, I_AM_ROWS)[lod], _ispan(ints, I_AM_IN),
                                  _ispan(ints, I_AM_OUT), _fspan(ints, floats, F_AM_LO), _fspan(ints, floats, F_AM_HI),
                                  _fspan(ints, floats, F_AM_SLOPE), _fspan(ints, floats, F_AM_CUT),
                                  _ispan(ints, I_AM_SKIP))


def _pack(arrays: list, dtype, head: int) -> tuple[np.ndarray, np.ndarray]:
    """``(flat array with ``head`` leading slots, spans (2 per array, absolute))``."""
    sizes = [len(a) for a in arrays]
    starts = head + np.concatenate(([0], np.cumsum(sizes, dtype=np.int64)))
    spans = np.stack([starts[:-1], starts[1:]], axis=1).reshape(-1).astype(np.int64)
    flat = np.concatenate([np.zeros(head, dtype)] + [np.asarray(a, dtype).reshape(-1) for a in arrays])
    return flat, spans


class Program:
    """A rig's compiled stages packed for :func:`run_program` (build with :meth:`of`)."""

    def __init__(self, rig: "Rig") -> None:
        lay = rig.layout
        lods = max(lay.lod_count, 1)
        empty = np.zeros(0, np.int64)
        per_lod = np.zeros(lods, np.int64)
        flags = 0
        lg = rig.linear_groups
        joints = rig.load_joints and len(lg.parts) > 0
        self.joint_width = lay.joints * lay.attributes if rig.load_joints else 0
        ints: list = [empty] * N_INTS
        floats: list = [np.zeros(0, F32)] * N_FLOATS
        if joints:
            flags |= FLAG_JOINTS
            ints[I_VOFF:I_COLS + 1] = [lg.value_offsets, lg.n_cols, lg.inputs, lg.input_offsets, lg.targets,
                                       lg.target_offsets, lg.rows.reshape(-1), lg.cols.reshape(-1)]
        ints[I_PARALLEL] = lg.parallel_lods.astype(np.int64) if joints else per_lod
        if joints and lay.quaternion:
            flags |= FLAG_QUATERNION_ROWS
            ints[I_LQ], floats[F_LQ] = lg.packed
        if rig.load_joints and rig.quaternion_groups.parts:
            flags |= FLAG_QUATERNION_GROUPS
            ints[I_QG], floats[F_QG] = rig.quaternion_groups.packed
        if rig.load_joints and rig.twist_swing is not None:
            flags |= FLAG_TWIST_SWING
            ints[I_TS], floats[F_TS] = rig.twist_swing.packed
        if rig.load_joints and rig.ml_joints is not None:
            flags |= FLAG_ML_JOINTS
            ints[I_MLJ], floats[F_MLJ] = rig.ml_joints.packed
        self.ml_work_width = 0
        if rig.ml_networks is not None:
            flags |= FLAG_ML_NETWORKS
            ints[I_MLN], floats[F_MLN] = rig.ml_networks.packed
            self.ml_work_width = rig.ml_networks.work_width
        self.values = lg.values
        psd_n = psd_w = 0
        if rig.psds is not None:
            flags |= FLAG_PSD
            ps = rig.psds
            psd_n, psd_w = ps.columns.shape
            ints[I_PSD_COMP] = np.concatenate([ps.evaluation_order[lod] for lod in range(lods)] + [empty])
            ints[I_PSD_COMP_AT] = np.concatenate(([0], np.cumsum([len(ps.computed_at(lod)) for lod in range(lods)])))
            ints[I_PSD_COLS], ints[I_PSD_ARITY] = ps.columns.reshape(-1), ps.arity
            floats[F_PSD_W] = ps.weights
        else:
            ints[I_PSD_COMP_AT] = np.zeros(lods + 1, np.int64)
        if rig.rbf is not None:
            flags |= FLAG_RBF
            idx = [np.asarray(rig.rbf.solver_indices(lod), np.int64) for lod in range(lods)]
            ints[I_RBF_SOLVERS] = np.concatenate(idx + [empty])
            ints[I_RBF_SOLVERS_AT] = np.concatenate(([0], np.cumsum([len(i) for i in idx])))
            ints[I_RBF_INTS], floats[F_RBF] = rig.rbf.packed
        else:
            ints[I_RBF_SOLVERS_AT] = np.zeros(lods + 1, np.int64)
        self.blend_shape_width = lay.blend_shapes if rig.blend_shapes is not None else 0
        if rig.blend_shapes is not None:
            flags |= FLAG_BS
            bs = rig.blend_shapes
            ints[I_BS_IN], ints[I_BS_OUT], ints[I_BS_ROWS] = bs.inputs, bs.outputs, bs.rows
        self.animated_map_width = lay.animated_maps if rig.animated_maps is not None else 0
        if rig.animated_maps is not None:
            flags |= FLAG_AM
            t = rig.animated_maps.table
            ints[I_AM_IN], ints[I_AM_OUT], ints[I_AM_SKIP] = t.inputs, t.outputs, t.skip
            ints[I_AM_ROWS] = rig.animated_maps.rows
            floats[F_AM_LO:F_AM_CUT + 1] = [t.lo, t.hi, t.slope, t.cut]
        floats[F_INIT] = rig.initial_controls
        gui = rig.gui_to_raw_table
        ints[I_GUI_IN], ints[I_GUI_OUT], ints[I_GUI_SKIP] = gui.inputs, gui.outputs, gui.skip
        floats[F_GUI_LO:F_GUI_CUT + 1] = [gui.lo, gui.hi, gui.slope, gui.cut]
        self.floats, ints[I_FSPANS] = _pack(floats, F32, 0)
        self.ints, spans = _pack(ints, np.int64, HEAD + 2 * N_INTS)
        self.ints[HEAD:HEAD + 2 * N_INTS] = spans
        self.ints[:HEAD] = (lay.controls, self.joint_width, self.blend_shape_width, self.animated_map_width, lay.raw,
                            lods, psd_n, psd_w, len(lg.parts), flags, len(rig.gui_names), len(gui), lay.attributes,
                            int(joints and lg.shared_joints), self.ml_work_width)
        self.controls, self.raw = lay.controls, lay.raw
        #: the shapes of one frame's inputs, by ``start``
        self.one_frame = {FROM_RAW: (lay.raw,), FROM_GUI: (len(rig.gui_names),)}
        #: LOD asked for -> LOD evaluated (clamped as ``Rig._lod`` does), for the per-call path
        self.lod_of = {lod: rig._lod(lod) for lod in range(lods)}
        self.output_width = lay.controls + self.joint_width + self.blend_shape_width + self.animated_map_width
        #: a state row: the outputs, then the ML operations' buffers (stateful)
        self.width = self.output_width + self.ml_work_width
        c, j = lay.controls, self.joint_width
        #: where each output ends in a state row: raw, psd, ml, rbf, joints, blend shapes
        self.cuts = (lay.raw, lay.ml_offset, lay.rbf_offset, c, c + j, c + j + self.blend_shape_width)
        self.joint_shape = (lay.joints if rig.load_joints else 0, lay.attributes)
        for a in (self.ints, self.floats):
            a.flags.writeable = False
        self._no_raw = np.zeros((0, lay.raw), F32)

    @classmethod
    def of(cls, rig: "Rig") -> Optional["Program"]:
        """The rig's program, or None when a stage it loads has no compiled form here."""
        staged = rig.ml_networks is not None and rig.ml_networks.packed is None  # exact=False: BLAS matmuls
        return None if staged else cls(rig)

    def arguments(self, state: np.ndarray, lod: int) -> tuple:
        """``run_program(*arguments)`` evaluates ``state`` in place, as an instance does (no
        fresh start): built once per instance and LOD, so a call costs one dispatch."""
        return (state, self._no_raw, FROM_STATE, lod, self.ints, self.floats, self.values)

    def run(self, state: np.ndarray, lod: int, x: Optional[np.ndarray] = None, start: int = FROM_RAW) -> None:
        """Evaluate ``state`` (N, width) in place; with ``x`` ((N, R) raw, or (N, G) GUI
        controls with ``start=FROM_GUI``) each frame starts fresh."""
        if x is None:
            x, start = self._no_raw, FROM_STATE
        run_program(state, x, start, lod, self.ints, self.floats, self.values)

    def frame(self, state: np.ndarray) -> Frame:
        """A :class:`Frame` of views into ``state`` (for the staged calls that share it)."""
        c, j, b = self.controls, self.joint_width, self.blend_shape_width
        return Frame(controls=state[:, :c], joints=state[:, c:c + j], blend_shapes=state[:, c + j:c + j + b],
                     animated_maps=state[:, c + j + b:self.output_width], ml_work=state[:, self.output_width:])
