"""The linear joint-group kernel (``riglogic-eval.md`` 7.3): the joint matrix times the controls,
for one frame or a batch, from float32 or compact (float16 / bfloat16) storage.

Parts are stored row-major (a LOD uses a prefix of the rows and of each row) as flat arrays:
``values`` (float32; or the bits of float16 as int16, of bfloat16 as uint16: numba has no
float16 arrays), per-part offsets, and per-(part, LOD) row and column counts, flat
``(parts, lods)``. Values are widened to float32 exactly and every sum is float32.

Every (row, frame) value is summed in one fixed order, whichever path computes it: LANES
partial sums, sum l taking the columns j = l, l + LANES, ... in ascending order, one fused
multiply-add each (``s_l = M[r, j] * v[input j] + s_l``, from s_l = 0), then a pairwise tree
over l: ``s_l + s_(l + LANES/2)``, then halves again down to one value.

The compile pass puts a column reading control x at a position j = x (mod LANES), the columns
of a lane in ascending x (``compile_kernels._lane_slots``), and fills the gaps with padding
columns: zero values, input -1, which reads 0 (never a control, which may not be finite). A
zero term leaves a sum as it is (a -0 becomes +0), so a row's value depends only on its own
non-zero terms: any partition of the joint matrix into parts gives the same float32 outputs.
In a lane the padding comes after the columns; the tile path stops there and adds one zero
term instead, as the frame path's first padding column does.

* Frame by frame it is a vectorised dot product: lane l of one vector holds s_l, the tree is
  the horizontal sum; blocks of FRAME_ROWS rows (8 independent FMA chains) share the frame's
  gathered inputs.
* A tile of TILE_FRAMES frames computes the partial sums one after the other in register
  blocks of TILE_ROWS rows x SUB_FRAMES frames (4 x 3 vectors: 12 accumulators, 3 input
  vectors and one broadcast matrix value fill the 16 AVX2 registers), vectorised over the
  frames of a transposed copy of the tile's controls; the TILE_SUBS register blocks of a tile
  reuse each matrix value from L1, then the partial sums go up the same tree.

Every multiply-add is an explicit ``llvm.fma`` and SIMD lanes never mix, so a frame's numbers
depend neither on the batch around it nor on the path: batches equal single frames bit for
bit. The frame path loads whole vectors past a row's last used column (masked off) and
repeats a block's last row for rows past the part's (discarded); the packed values end with
JOINT_VALUE_PADDING zeros so that no load leaves the array.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic

from dnarig.rig.kernels import _renamed as renamed

LANES = 8  #: partial sums per value (a power of two, at least 4): one 256-bit vector
FRAME_ROWS = 8  #: rows per single-frame block: 8 independent FMA chains
TILE_ROWS = 4
TILE_VECTORS = 3  #: vectors of frames per register block: 4 x 3 accumulators of 16 registers
SUB_FRAMES = TILE_VECTORS * LANES  #: frames per register block
TILE_SUBS = 4  #: register blocks per tile: each matrix value loaded from memory serves them all
TILE_FRAMES = TILE_SUBS * SUB_FRAMES
MIN_TILE_FRAMES = 16  #: fewest frames worth a zero-padded tile; fewer go frame by frame
JOINT_VALUE_PADDING = LANES


def _vec_of(builder, context, array_type, array, at):
    """<LANES x float> loaded from ``array[at:at + LANES]``, widened from the storage type."""
    data = context.make_array(array_type)(context, builder, array).data
    dt = array_type.dtype
    f32 = ir.FloatType()
    if dt == numba.float32:
        ptr = builder.bitcast(builder.gep(data, [at]), ir.VectorType(f32, LANES).as_pointer())
        return builder.load(ptr, align=4)
    if dt == numba.int16:  # IEEE half bits (numba has no float16 arrays)
        half = ir.HalfType()
        ptr = builder.bitcast(builder.gep(data, [at]), ir.VectorType(half, LANES).as_pointer())
        return builder.fpext(builder.load(ptr, align=2), ir.VectorType(f32, LANES))
    i16, i32 = ir.IntType(16), ir.IntType(32)
    ptr = builder.bitcast(builder.gep(data, [at]), ir.VectorType(i16, LANES).as_pointer())
    wide = builder.zext(builder.load(ptr, align=2), ir.VectorType(i32, LANES))
    wide = builder.shl(wide, ir.Constant(ir.VectorType(i32, LANES), [16] * LANES))
    return builder.bitcast(wide, ir.VectorType(f32, LANES))


def _storage_ok(t) -> bool:
    return isinstance(t, numba.types.Array) and t.dtype in (numba.float32, numba.int16, numba.uint16)


@intrinsic
def widen(typingctx, values, index):
    """``values[index]`` as float32 (float16 and bfloat16-as-uint16 widen exactly)."""
    if not _storage_ok(values):
        return None

    def codegen(context, builder, signature, args):
        arr, at = args
        data = context.make_array(signature.args[0])(context, builder, arr).data
        dt = signature.args[0].dtype
        v = builder.load(builder.gep(data, [at]))
        if dt == numba.float32:
            return v
        if dt == numba.int16:
            return builder.fpext(builder.bitcast(v, ir.HalfType()), ir.FloatType())
        w = builder.shl(builder.zext(v, ir.IntType(32)), ir.Constant(ir.IntType(32), 16))
        return builder.bitcast(w, ir.FloatType())

    return numba.float32(values, index), codegen


@intrinsic
def fma_lanes(typingctx, acc, k, a, at, b, bt, n):
    """``acc[k*LANES + l] = a[at + l] * b[bt + l] + acc[k*LANES + l]`` for lanes ``l < n``."""
    if not (isinstance(acc, numba.types.CPointer) and _storage_ok(a) and isinstance(b, numba.types.Array)):
        return None

    def codegen(context, builder, signature, args):
        ptr, chain, a_array, a_at, b_array, b_at, count = args
        i32, vec = ir.IntType(32), ir.VectorType(ir.FloatType(), LANES)
        acc_at = builder.bitcast(builder.gep(ptr, [builder.mul(chain, ir.Constant(chain.type, LANES))]),
                                 vec.as_pointer())
        old = builder.load(acc_at, align=4)
        m = _vec_of(builder, context, signature.args[2], a_array, a_at)
        x = _vec_of(builder, context, signature.args[4], b_array, b_at)
        fma = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vec, [vec] * 3), f"llvm.fma.v{LANES}f32")
        new = builder.call(fma, [m, x, old])
        lane_count = builder.trunc(count, i32) if count.type.width > 32 else count
        ivec = ir.VectorType(i32, LANES)
        splat = builder.shuffle_vector(builder.insert_element(ir.Constant(ivec, ir.Undefined), lane_count,
                                                              ir.Constant(i32, 0)),
                                       ir.Constant(ivec, ir.Undefined), ir.Constant(ivec, [0] * LANES))
        live = builder.icmp_unsigned("<", ir.Constant(ivec, list(range(LANES))), splat)
        builder.store(builder.select(live, new, old), acc_at, align=4)
        return context.get_dummy_value()

    return numba.types.void(acc, k, a, at, b, bt, n), codegen


@intrinsic
def tile_step(typingctx, acc, xt, xat, m0, m1, m2, m3):
    """One column of a tile block: ``acc[i, k] = fma(m_i, xt[xat + k*LANES : +LANES], acc[i, k])``
    for the TILE_ROWS rows i and TILE_VECTORS vectors k (acc: TILE_ROWS*TILE_VECTORS vectors)."""
    if not isinstance(acc, numba.types.CPointer):
        return None

    def codegen(context, builder, signature, args):
        ptr, xt_arr, at, *ms = args
        i32, vec = ir.IntType(32), ir.VectorType(ir.FloatType(), LANES)
        data = context.make_array(signature.args[1])(context, builder, xt_arr).data
        fma = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vec, [vec] * 3), f"llvm.fma.v{LANES}f32")
        vptr = builder.bitcast(ptr, vec.as_pointer())
        ivec = ir.VectorType(i32, LANES)
        xs = [builder.load(builder.bitcast(builder.gep(data, [builder.add(at, ir.Constant(at.type, k * LANES))]),
                                           vec.as_pointer()), align=4) for k in range(TILE_VECTORS)]
        for i, m in enumerate(ms):
            splat = builder.shuffle_vector(builder.insert_element(ir.Constant(vec, ir.Undefined), m, ir.Constant(i32, 0)),
                                           ir.Constant(vec, ir.Undefined), ir.Constant(ivec, [0] * LANES))
            for k in range(TILE_VECTORS):
                slot = builder.gep(vptr, [ir.Constant(i32, i * TILE_VECTORS + k)])
                builder.store(builder.call(fma, [splat, xs[k], builder.load(slot, align=4)]), slot, align=4)
        return context.get_dummy_value()

    return numba.types.void(acc, xt, xat, m0, m1, m2, m3), codegen


@intrinsic
def tile_zero(typingctx, acc):
    """Zero the TILE_ROWS * TILE_VECTORS accumulator vectors (vector stores only, so that the
    block is promoted to registers)."""
    def codegen(context, builder, signature, args):
        vec = ir.VectorType(ir.FloatType(), LANES)
        vptr = builder.bitcast(args[0], vec.as_pointer())
        for s in range(TILE_ROWS * TILE_VECTORS):
            builder.store(ir.Constant(vec, [0.0] * LANES), builder.gep(vptr, [ir.Constant(ir.IntType(32), s)]), align=4)
        return context.get_dummy_value()

    return numba.types.void(acc), codegen


@intrinsic
def tile_fold(typingctx, acc, sums, q, sub, first):
    """``sums[q] = acc`` (``first``) or ``sums[q] + acc``: sums is flat (LANES / 2, TILE_ROWS, TILE_FRAMES)."""
    def codegen(context, builder, signature, args):
        ptr, sums_arr, qi, sub, is_first = args
        i32, vec = ir.IntType(32), ir.VectorType(ir.FloatType(), LANES)
        vptr = builder.bitcast(ptr, vec.as_pointer())
        data = context.make_array(signature.args[1])(context, builder, sums_arr).data
        base = builder.add(builder.mul(qi, ir.Constant(qi.type, TILE_ROWS * TILE_FRAMES)),
                           builder.mul(sub, ir.Constant(qi.type, SUB_FRAMES)))
        first_bit = builder.icmp_unsigned("!=", is_first, ir.Constant(is_first.type, 0))
        for i in range(TILE_ROWS):
            for k in range(TILE_VECTORS):
                a = builder.load(builder.gep(vptr, [ir.Constant(i32, i * TILE_VECTORS + k)]), align=4)
                at = builder.add(base, ir.Constant(qi.type, i * TILE_FRAMES + k * LANES))
                sp = builder.bitcast(builder.gep(data, [at]), vec.as_pointer())
                s = builder.load(sp, align=4)
                builder.store(builder.select(first_bit, a, builder.fadd(s, a)), sp, align=4)
        return context.get_dummy_value()

    return numba.types.void(acc, sums, q, sub, first), codegen


def _register_block(size: int):
    """An intrinsic returning a pointer to ``size`` float32 on the calling function's stack:
    indexed by constants once inlined, LLVM promotes it to vector registers."""

    @intrinsic
    def block(typingctx):
        def codegen(context, builder, signature, args):
            ptr = cgutils.alloca_once(builder, ir.ArrayType(ir.FloatType(), size))
            return builder.bitcast(ptr, ir.PointerType(ir.FloatType()))

        return numba.types.CPointer(numba.float32)(), codegen

    return block


_frame_acc = _register_block(FRAME_ROWS * LANES)
_tile_acc = _register_block(TILE_ROWS * SUB_FRAMES)  # TILE_ROWS x TILE_VECTORS vectors
_J = dict(cache=True, boundscheck=False, nogil=True, inline="always")


@numba.njit(**_J)
def _lane_tree(h, hb):  # pragma: no cover - compiled
    w = LANES // 2
    while w >= 1:
        for l in range(w):
            h[hb + l] = h[hb + l] + h[hb + l + w]
        w //= 2
    return h[hb]


@numba.njit(**_J)
def _frame_columns(ptr, values, o, xs, j, n):  # pragma: no cover - compiled
    fma_lanes(ptr, 0, values, o[0] + j, xs, j, n)
    fma_lanes(ptr, 1, values, o[1] + j, xs, j, n)
    fma_lanes(ptr, 2, values, o[2] + j, xs, j, n)
    fma_lanes(ptr, 3, values, o[3] + j, xs, j, n)
    fma_lanes(ptr, 4, values, o[4] + j, xs, j, n)
    fma_lanes(ptr, 5, values, o[5] + j, xs, j, n)
    fma_lanes(ptr, 6, values, o[6] + j, xs, j, n)
    fma_lanes(ptr, 7, values, o[7] + j, xs, j, n)


@numba.njit(**_J)
def _frame_block(xs, out, f, ob, values, row_at, nc, c, targets, tg, n):  # pragma: no cover - compiled
    ptr = _frame_acc()
    acc = numba.carray(ptr, (FRAME_ROWS, LANES))
    for i in range(FRAME_ROWS):
        for l in range(LANES):
            acc[i, l] = 0
    o = (row_at, row_at + min(1, n - 1) * nc, row_at + min(2, n - 1) * nc, row_at + min(3, n - 1) * nc,
         row_at + min(4, n - 1) * nc, row_at + min(5, n - 1) * nc, row_at + min(6, n - 1) * nc,
         row_at + min(7, n - 1) * nc)
    whole = c - c % LANES
    for j in range(0, whole, LANES):
        _frame_columns(ptr, values, o, xs, j, LANES)
    if whole < c:
        _frame_columns(ptr, values, o, xs, whole, c - whole)
    hb = c + LANES
    for i in range(FRAME_ROWS):
        for l in range(LANES):
            xs[hb + l] = acc[i, l]
        total = _lane_tree(xs, hb)
        if i < n:
            out[f, ob + targets[tg + i]] = total


@numba.njit(**_J)
def _tile_block(xt, part, i0, sums, values, row_at, nc, c, inputs, ib, n, zero_at):  # pragma: no cover - compiled
    ptr = _tile_acc()
    half = LANES // 2
    r1 = row_at + min(1, n - 1) * nc
    r2 = row_at + min(2, n - 1) * nc
    r3 = row_at + min(3, n - 1) * nc
    nothing = np.float32(0)
    for l in range(LANES):
        for sub in range(TILE_SUBS):
            tile_zero(ptr)
            so = np.uint64(sub * SUB_FRAMES)
            for j in range(l, c, LANES):
                x = inputs[np.uint64(ib + j)]
                if x < 0:  # padding from here on in this lane: one zero term, as the frame path adds
                    tile_step(ptr, xt, np.uint64(zero_at) + so, nothing, nothing, nothing, nothing)
                    break
                xat = np.uint64(x) * np.uint64(TILE_FRAMES) + so
                tile_step(ptr, xt, xat, widen(values, np.uint64(row_at + j)), widen(values, np.uint64(r1 + j)),
                          widen(values, np.uint64(r2 + j)), widen(values, np.uint64(r3 + j)))
            tile_fold(ptr, sums, l % half, sub, 1 if l < half else 0)
    block = TILE_ROWS * TILE_FRAMES
    w = half // 2
    while w > 1:
        for q in range(w):
            for e in range(block):
                sums[q * block + e] = sums[q * block + e] + sums[(q + w) * block + e]
        w //= 2
    for i in range(TILE_ROWS):
        for t in range(TILE_FRAMES):
            part[i0 + i, t] = sums[i * TILE_FRAMES + t] + sums[block + i * TILE_FRAMES + t]


def _linear(controls, out, ob, lod, n_lods, part_begin, part_end, values, value_offsets, n_cols, inputs,
            input_offsets, targets, target_offsets, rows, cols):  # pragma: no cover - compiled
    """``out[f, ob + targets[r]] = sum_j M[r, j] * controls[f, inputs[j]]`` over the rows and
    columns of parts ``part_begin:part_end`` at ``lod`` (``rows``/``cols``: flat (parts, n_lods)).
    Whole tiles of frames first, spread over threads when compiled parallel; the frames left
    (fewer than MIN_TILE_FRAMES) then go one by one, the parts spread over threads."""
    n_frames, n_controls = controls.shape
    n_tiles = n_frames // TILE_FRAMES + (1 if n_frames % TILE_FRAMES >= MIN_TILE_FRAMES else 0)
    if n_tiles:
        max_rows = 0
        for p in range(part_begin, part_end):
            max_rows = max(max_rows, rows[p * n_lods + lod] + TILE_ROWS)
        for s in numba.prange(n_tiles):
            f0 = s * TILE_FRAMES
            tile = min(TILE_FRAMES, n_frames - f0)
            xt = np.zeros((n_controls + 1) * TILE_FRAMES + LANES, np.float32)  # + a zero control
            for t in range(tile):
                for x in range(n_controls):
                    xt[x * TILE_FRAMES + t] = controls[f0 + t, x]
            sums = np.empty(LANES // 2 * TILE_ROWS * TILE_FRAMES, np.float32)
            part = np.empty((max_rows, TILE_FRAMES), np.float32)
            for p in range(part_begin, part_end):
                r = rows[p * n_lods + lod]
                for i in range(0, r, TILE_ROWS):
                    _tile_block(xt, part, i, sums, values, value_offsets[p] + i * n_cols[p], n_cols[p],
                                cols[p * n_lods + lod], inputs, input_offsets[p], min(TILE_ROWS, r - i),
                                n_controls * TILE_FRAMES)
                tg = target_offsets[p]
                for t in range(tile):
                    for i in range(r):
                        out[f0 + t, ob + targets[tg + i]] = part[i, t]
    first = min(n_tiles * TILE_FRAMES, n_frames)
    if first < n_frames:
        for p in numba.prange(part_begin, part_end):  # parts outside: a part's values stay in cache
            r = rows[p * n_lods + lod]
            if r == 0:
                continue
            c = cols[p * n_lods + lod]
            xs = np.empty(c + 2 * LANES, np.float32)  # per part: numba's thread ids are not cacheable
            ib = input_offsets[p]
            for f in range(first, n_frames):
                row = controls[f]
                for j in range(c):  # unsigned indices: no negative-index wraparound in the gather
                    x = inputs[ib + j]
                    v = row[np.uint64(max(x, 0))]  # always in bounds, so the choice below is branch-free
                    xs[j] = v if x >= 0 else np.float32(0)  # padding reads 0
                for i in range(0, r, FRAME_ROWS):
                    _frame_block(xs, out, f, ob, values, value_offsets[p] + i * n_cols[p], n_cols[p], c, targets,
                                 target_offsets[p] + i, min(FRAME_ROWS, r - i))


#: the joint-group kernel, one thread
linear_joint_groups = numba.njit(cache=True, boundscheck=False, nogil=True)(_linear)

#: the same source with the tiles (or, frame by frame, the parts) spread over threads: every
#: (row, frame) value is computed by the same code, so the numbers are identical; used only
#: for parts with disjoint outputs
linear_joint_groups_parallel = numba.njit(cache=True, boundscheck=False, nogil=True, parallel=True)(
    renamed(_linear, "_linear_parallel"))


#: storage name -> (numpy dtype of the stored bits, encoder from float32)
def _bfloat16_bits(v: np.ndarray) -> np.ndarray:
    """float32 -> bfloat16 bits (uint16), rounded to nearest even (NaN stays NaN)."""
    u = np.ascontiguousarray(v, np.float32).view(np.uint32).astype(np.uint64)
    rounded = ((u + 0x7FFF + ((u >> 16) & 1)) >> 16).astype(np.uint16)
    nan = np.isnan(v)
    return np.where(nan, (u >> 16).astype(np.uint16) | np.uint16(0x40), rounded)


STORAGE = {
    "float32": lambda v: np.ascontiguousarray(v, np.float32),
    "float16": lambda v: np.asarray(v, np.float32).astype(np.float16).view(np.int16),
    "bfloat16": _bfloat16_bits,
}


def encode_values(values: np.ndarray, storage: str) -> np.ndarray:
    """float32 joint-matrix values in ``storage`` (``float32``, ``float16`` or ``bfloat16``)."""
    if storage not in STORAGE:
        raise ValueError(f"storage must be one of {', '.join(STORAGE)}, got {storage!r}")
    big = float(np.abs(values).max(initial=0))
    if storage == "float16" and big > 65504:
        raise ValueError(f"a joint-matrix value of {big:g} does not fit float16 storage (max 65504); use bfloat16")
    return STORAGE[storage](values)


def decode_values(values: np.ndarray) -> np.ndarray:
    """Stored joint-matrix values back as float32 (exact)."""
    if values.dtype == np.int16:
        return values.view(np.float16).astype(np.float32)
    if values.dtype == np.uint16:
        return (values.astype(np.uint32) << 16).view(np.float32)
    return values
