"""The curve codec: float32 curves ``(frames, curves)`` in, independently decodable chunks of
frames out, lossless or with every value within a bound.

How a clip is coded
-------------------
* Each curve gets a **mode**: ``CONSTANT`` (one float32 for every frame: exactly equal values
  when lossless, or a range within ``2 * error``), ``LOSSLESS`` (the float32 bits as ordered
  integers) or ``LATTICE`` (integers ``k`` with value ``float32(k * step)``, ``step`` a float32
  just under ``2 * error``, the nearest lattice point, so that ``|decoded - original| <= error``; bounded
  error only; a curve the lattice cannot hold, such as one with a NaN, falls back to ``LOSSLESS``).
* The frames are cut into **chunks** of ``chunk_frames`` (the last may be shorter). In a chunk,
  every non-constant curve is predicted from its own history (order 0: none, 1: previous
  value, 2: linear extrapolation, 3: the previous value plus half the last step) or, when that
  is cheaper, from **reference curves** decoded before it: its order-1 residual less a
  weighted order-1 residual (weight 1, -1, 2, -2, 1/2 or -1/2: a face's curves move together,
  mirrored or at another scale: left and right sides, jaw and mouth) of one reference, and of
  a second one where that pays. The first references and the decoding order are a minimum
  spanning tree over the curves (:func:`kernels.plan_chunk`). The exact integer residuals
  (mod 2**32) are zigzagged and laid out by what they are: a lattice curve's are mostly
  small, so two below 15 share a **pair byte** and the others escape to their own byte planes
  (zstd level 9); a chunk where more than half escape (lossless curves: large residuals) goes
  as four byte planes instead, the top one with the plan and the others in a zstd frame each
  (level 6). The chunk's plan (decoding order, orders and weights, references) leads its
  first frame. A chunk uses no history from before it, so frame ``k`` decodes from one chunk,
  forwards or backwards alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import zstandard

from dnarig.anim.codec import kernels
from dnarig.errors import ClipError, ClipFormatError

CONSTANT, LOSSLESS, LATTICE = 0, 1, 2
MODES = (CONSTANT, LOSSLESS, LATTICE)
#: frames per chunk: the unit of random access
DEFAULT_CHUNK_FRAMES = 1024
#: frames sampled to plan a chunk's prediction (the costs of its choices)
PLAN_FRAMES = 256
#: bytes of a chunk's plan per coded curve: decoding order u16, orders and weights u8, reference
#: u16, second reference u16
PLAN_BYTES = 7
#: a chunk's layout (its payload's first byte): residuals as four byte planes (lossless curves,
#: most residuals large), or pair bytes and escapes (lattice curves, most residuals small)
PLANES, PAIRS = 0, 1
#: zstd frames of a chunk by layout: the plan and the top byte plane, then the other three
#: planes, high to low, one frame each (each its own Huffman table); or the plan and pair
#: bytes, then the four planes of the escapes
FRAMES = {PLANES: 4, PAIRS: 2}
#: the default zstd level by layout (pair bytes are a quarter of the planes' bytes: a higher
#: level costs the same time)
LEVELS = {PLANES: 6, PAIRS: 9}
#: the encoder lays a chunk out as planes when more than this share of its residuals escape
PLANES_ABOVE = 0.5


def chunk_min_bytes(curves: int, frames: int) -> int:
    """The fewest bytes a chunk of ``curves`` coded curves over ``frames`` decompresses to (a
    pairs chunk without escapes: its plan and pair bytes)."""
    return PLAN_BYTES * curves + (curves * frames + 1) // 2


def _planes(z: np.ndarray) -> list[bytes]:
    """``z`` ``(T,)`` uint32 as four byte planes: all low bytes, all second bytes, ..."""
    planes = np.empty((4, z.size), np.uint8)
    kernels.split_planes(z, planes)
    return [plane.tobytes() for plane in planes]


@dataclass(frozen=True, eq=False)
class EncodedCurves:
    """A coded ``(frames, curves)`` float32 array.

    ``modes`` ``(curves,)`` uint8 (:data:`MODES`), ``constants`` ``(curves,)`` float32 (the
    value of ``CONSTANT`` curves, 0 elsewhere), ``steps`` ``(curves,)`` float64 (the lattice
    step of ``LATTICE`` curves, a float32, 0 elsewhere), ``chunks``: one ``bytes`` per chunk
    (its layout byte, frame sizes and zstd frames: the plan of its coded curves,
    :data:`PLAN_BYTES` each, then their residuals as pair bytes and escapes or as byte planes,
    see :mod:`dnarig.exchange.dnaclip`; empty when every curve is constant);
    ``chunk_offsets`` ``(chunks,)`` int64, where each chunk sits in its file (for errors)."""

    frame_count: int
    chunk_frames: int
    error: float
    modes: np.ndarray
    constants: np.ndarray
    steps: np.ndarray
    chunks: tuple[bytes, ...]
    chunk_offsets: Optional[np.ndarray] = None

    @property
    def curve_count(self) -> int:
        return int(self.modes.size)

    @property
    def coded(self) -> np.ndarray:
        """Indices of the curves stored in the chunks (not ``CONSTANT``), ``(n,)`` int64."""
        return np.flatnonzero(self.modes != CONSTANT)

    def chunk_range(self, index: int) -> tuple[int, int]:
        """First and one-past-last frame of chunk ``index``."""
        start = index * self.chunk_frames
        return start, min(start + self.chunk_frames, self.frame_count)


def _modes(values: np.ndarray, error: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per curve of ``values`` ``(F, C)`` float32: the mode (``CONSTANT`` when every value has
    the same bits, or, with ``error > 0``, when finite values lie within ``error`` of their
    midrange; else ``LATTICE`` candidates and ``LOSSLESS``), the constant ``(C,)`` float32, and
    the lattice step ``(C,)`` float64 of the candidates: ``2 * error`` less room for float32's
    rounding of ``k * step`` (an ulp of the curve's largest magnitude), 0 when there is none."""
    C = values.shape[1]
    same, finite = np.empty(C, np.bool_), np.empty(C, np.bool_)
    lo, hi = np.empty(C, np.float64), np.empty(C, np.float64)
    kernels.curve_ranges(values, same, finite, lo, hi)
    modes = np.where(same, CONSTANT, LOSSLESS).astype(np.uint8)
    constants = np.where(same, values[0], np.float32(0)).astype(np.float32)
    steps = np.zeros(C, np.float64)
    if error > 0:
        finite &= ~same
        with np.errstate(invalid="ignore"):        # inf + -inf on curves that are not finite
            mid = ((lo + hi) / 2).astype(np.float32)
        near = np.empty(C, np.bool_)
        kernels.within(values, mid, error, near)
        near &= finite & (hi - lo <= 2 * error)
        modes[near], constants[near] = CONSTANT, mid[near]
        lattice = finite & ~near
        top = np.maximum(np.abs(lo), np.abs(hi)).astype(np.float32)
        step = np.maximum(0.0, 2 * (error - np.spacing(top[lattice]).astype(np.float64)))
        single = step.astype(np.float32)               # a float32 step (the file stores 4 bytes), rounded down
        single = np.where(single > step, np.nextafter(single, np.float32(0)), single)
        steps[lattice] = single
    return modes, constants, steps


@dataclass(frozen=True, eq=False)
class ResidualChunk:
    """One chunk as the entropy stage sees it: the plan (``perm``, ``orders``, ``refs``,
    ``seconds``, each ``(n,)`` as :func:`kernels.plan_chunk` writes them) and the zigzag
    residuals ``z`` ``(n, frames)`` uint32 of its ``n`` coded curves, rows in decoding order."""

    perm: np.ndarray
    orders: np.ndarray
    refs: np.ndarray
    seconds: np.ndarray
    z: np.ndarray

    @property
    def plan(self) -> bytes:
        """The plan as the chunk stores it, :data:`PLAN_BYTES` a curve."""
        return self.perm.tobytes() + self.orders.tobytes() + self.refs.tobytes() + self.seconds.tobytes()


def _check_input(values: np.ndarray, error: float, chunk_frames: int) -> np.ndarray:
    """``values`` as a C-contiguous ``(frames, curves)`` float32 array, or a :class:`ClipError`
    naming what is wrong with it, the bound or the chunk length."""
    values = np.ascontiguousarray(values, np.float32)
    if values.ndim != 2 or values.shape[0] == 0:
        raise ClipError(f"expected a (frames, curves) array with at least one frame, got shape {values.shape}")
    if not (error == 0 or (np.isfinite(error) and error > 0)):
        raise ClipError(f"the error bound must be 0 (lossless) or a positive number, got {error}")
    if chunk_frames < 1:
        raise ClipError(f"chunk_frames must be at least 1, got {chunk_frames}")
    return values


def residual_chunks(values: np.ndarray, error: float = 0.0, *, chunk_frames: int = DEFAULT_CHUNK_FRAMES
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[Optional[ResidualChunk]]]:
    """The curve modes, constants and lattice steps of ``values`` ``(frames, curves)`` float32
    (see :class:`EncodedCurves`) and, per chunk, the exact integer residuals
    :func:`encode_curves` codes (``None`` for a chunk when every curve is constant)."""
    values = _check_input(values, error, chunk_frames)
    F, C = values.shape
    modes, constants, steps = _modes(values, error)
    ints = np.empty((C, F), np.uint32)
    on_lattice = kernels.curve_ints(values, steps, error, ints)
    modes[(modes != CONSTANT) & on_lattice] = LATTICE
    steps[modes != LATTICE] = 0.0
    coded = np.flatnonzero(modes != CONSTANT)
    ints = ints[coded]
    n = len(coded)
    weighted = bool(np.any(modes == LATTICE))     # weights other than 1 only pay on lattice curves
    chunks: list[Optional[ResidualChunk]] = []
    for start in range(0, F, chunk_frames):
        if n == 0:
            chunks.append(None)
            continue
        block = np.ascontiguousarray(ints[:, start:start + chunk_frames])
        perm, orders, refs, seconds = (np.empty(n, "<u2"), np.empty(n, np.uint8), np.empty(n, "<u2"),
                                       np.empty(n, "<u2"))
        kernels.plan_chunk(block, max(1, block.shape[1] // PLAN_FRAMES), weighted, perm, orders, refs, seconds)
        z = np.empty(block.size, np.uint32)
        kernels.encode_chunk(block, perm, orders, refs, seconds, z)
        chunks.append(ResidualChunk(perm, orders, refs, seconds, z.reshape(n, block.shape[1])))
    return modes, constants, steps, chunks


def encode_curves(values: np.ndarray, error: float = 0.0, *, chunk_frames: int = DEFAULT_CHUNK_FRAMES,
                  level: Optional[int] = None) -> EncodedCurves:
    """Code ``values`` ``(frames, curves)`` float32 (any bits when ``error`` is 0; with
    ``error > 0`` every decoded value is within ``error`` of the original, and non-finite values
    are kept exactly). ``level`` is zstd's compression level (default: :data:`LEVELS` by layout)."""
    modes, constants, steps, residuals = residual_chunks(values, error, chunk_frames=chunk_frames)
    compressors = {layout: zstandard.ZstdCompressor(level=LEVELS[layout] if level is None else level)
                   for layout in LEVELS}
    chunks = []
    for chunk in residuals:
        if chunk is None:
            chunks.append(b"")
            continue
        z = chunk.z.reshape(-1)
        codes, escapes = np.empty((z.size + 1) // 2, np.uint8), np.empty(z.size, np.uint32)
        e = kernels.pack_pairs(z, codes, escapes)
        if e > PLANES_ABOVE * z.size:
            low, second, third, top = _planes(z)
            layout, parts = PLANES, [chunk.plan + top, third, second, low]
        else:
            layout, parts = PAIRS, [chunk.plan + codes.tobytes(), b"".join(_planes(escapes[:e]))]
        frames = [compressors[layout].compress(part) for part in parts]
        chunks.append(bytes([layout]) + np.array([len(f) for f in frames[:-1]], "<u4").tobytes() + b"".join(frames))
    return EncodedCurves(np.shape(values)[0], chunk_frames, float(error), modes, constants, steps, tuple(chunks))


def _decode_chunk(enc: EncodedCurves, index: int, coded: np.ndarray, steps: np.ndarray, out: np.ndarray,
                  dctx: zstandard.ZstdDecompressor) -> None:
    """Chunk ``index`` into the columns ``coded`` of ``out`` ``(its frames, curves)`` float32
    (the constant columns are the caller's); a bad payload raises
    :class:`ClipFormatError` at its byte offset (in the file, when ``chunk_offsets`` says)."""
    start, stop = enc.chunk_range(index)
    n = stop - start
    blob = enc.chunks[index]
    base = 0 if enc.chunk_offsets is None else int(enc.chunk_offsets[index])
    C = len(coded)
    if C == 0:
        return
    layout = blob[0] if blob else -1
    if layout not in FRAMES:
        raise ClipFormatError(f"chunk {index}: the payload does not start with layout {PLANES} (planes) or "
                              f"{PAIRS} (pairs)", offset=base)
    frames = _frames(blob, FRAMES[layout], index, base)
    T = C * n
    if layout == PLANES:
        body = _decompress(dctx, frames[0], PLAN_BYTES * C + T, index, "plan and top byte plane")
    else:
        body = _decompress(dctx, frames[0], PLAN_BYTES * C + (T + 1) // 2, index, "plan and pair bytes")
    perm = np.frombuffer(body, "<u2", count=C)
    orders = np.frombuffer(body, np.uint8, count=C, offset=2 * C)
    refs = np.frombuffer(body, "<u2", count=C, offset=3 * C)
    seconds = np.frombuffer(body, "<u2", count=C, offset=5 * C)
    problem = kernels.plan_problem(perm, orders, refs, seconds)
    if problem:       # the plan sits inside the zstd frame: the frame's offset is the nearest
        raise ClipFormatError(f"chunk {index}: {kernels.PLAN_PROBLEMS[problem]}", offset=frames[0][1])
    if layout == PLANES:
        planes = [np.frombuffer(_decompress(dctx, frames[3 - k], T, index, f"residual plane {k}"), np.uint8)
                  for k in range(3)]
        z = np.empty(T, np.uint32)
        kernels.unpack_planes(*planes, np.frombuffer(body, np.uint8, offset=PLAN_BYTES * C), z)
    else:
        codes = np.frombuffer(body, np.uint8, offset=PLAN_BYTES * C)
        escapes = _decompress(dctx, frames[1], 4 * T, index, "escapes", exact=False)
        e = len(escapes) // 4
        z = np.empty(2 * codes.size, np.uint32)
        if len(escapes) % 4 or kernels.unpack_pairs(codes, np.frombuffer(escapes, np.uint8).reshape(4, e), z) != e:
            raise ClipFormatError(f"chunk {index}: its pair bytes do not call for the {len(escapes)} bytes of "
                                  f"escapes it holds (4 a residual)", offset=frames[1][1])
    kernels.decode_chunk(perm, orders, refs, seconds, steps, coded, z[:T].reshape(C, n), out)


def _frames(blob: bytes, count: int, index: int, base: int) -> list[tuple[memoryview, int]]:
    """The ``count`` zstd frames of chunk ``index``'s payload ``blob`` (the layout byte, the
    u32 sizes of every frame but the last, the frames), each with its offset (``base`` that of
    the payload); a :class:`ClipFormatError` when the sizes do not fit."""
    at = 1 + 4 * (count - 1)
    if len(blob) < at:
        raise ClipFormatError(f"chunk {index}: truncated: the sizes of its frames need {at} bytes, the payload has "
                              f"{len(blob)}", offset=base)
    frames, view = [], memoryview(blob)
    for k, size in enumerate(np.frombuffer(blob, "<u4", count=count - 1, offset=1).tolist() + [None]):
        end = len(blob) if size is None else at + size
        if end > len(blob):
            raise ClipFormatError(f"chunk {index}: frame {k} of {size} bytes at {at} runs past the payload's "
                                  f"{len(blob)} bytes", offset=base + 1 + 4 * k)
        frames.append((view[at:end], base + at))
        at = end
    return frames


def _decompress(dctx: zstandard.ZstdDecompressor, frame: tuple[memoryview, int], expected: int, index: int,
                what: str, exact: bool = True) -> bytes:
    """The ``expected`` bytes (at most, unless ``exact``) one zstd ``frame`` (bytes, offset) of
    chunk ``index`` must hold, or a :class:`ClipFormatError` at its offset."""
    frame, offset = frame
    try:        # zstd allocates what a frame header declares, whatever max_output_size says
        declared = zstandard.frame_content_size(frame)
        body = f"its header declares {declared} bytes" if declared > expected else \
            dctx.decompress(frame, max_output_size=max(expected, 1))
    except zstandard.ZstdError as exc:
        body = str(exc)
    if isinstance(body, str) or len(body) > expected or (exact and len(body) != expected):
        found = body if isinstance(body, str) else f"{len(body)} bytes"
        raise ClipFormatError(f"chunk {index}: the {what} do not decompress to {'' if exact else 'at most '}"
                              f"{expected} bytes ({found})", offset=offset)
    return body


def decode_curves(enc: EncodedCurves, start: int = 0, stop: "int | None" = None) -> np.ndarray:
    """Frames ``start:stop`` (default all) as ``(stop - start, curves)`` float32, decoding only
    the chunks they fall in."""
    stop = enc.frame_count if stop is None else stop
    if not 0 <= start < stop <= enc.frame_count:
        raise ClipError(f"frames {start}:{stop} outside the clip's {enc.frame_count} frames")
    first, last = start // enc.chunk_frames, (stop - 1) // enc.chunk_frames
    lo = first * enc.chunk_frames
    out = np.empty((min(last * enc.chunk_frames + enc.chunk_frames, enc.frame_count) - lo, enc.curve_count),
                   np.float32)
    dctx = zstandard.ZstdDecompressor()
    coded = enc.coded
    steps = enc.steps[coded]
    constant = np.flatnonzero(enc.modes == CONSTANT)
    out[:, constant] = enc.constants[constant]
    for index in range(first, last + 1):
        a, b = enc.chunk_range(index)
        _decode_chunk(enc, index, coded, steps, out[a - lo:b - lo], dctx)
    return out[start - lo:stop - lo]
