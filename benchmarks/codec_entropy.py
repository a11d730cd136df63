"""What an entropy coder could make of the residuals ``.dnaclip`` codes (format v3), measured on
the takes of ``../shared/anim``: issue #16's decision on replacing zstd by a context-modelled rANS.

    .venv/bin/python benchmarks/codec_entropy.py [--anim ../shared/anim] [--repeat 5] [--chunk-frames 1024]

The exact integer residuals the v3 encoder produces (:func:`dnarig.anim.codec.curves.residual_chunks`,
lossless and at E = 1e-3) become tokens: a zigzag residual below 16 is its own token, a larger one
the token of its bit length and next bit, with the bits below sent raw. Their cost is measured

* with static tables of 12-bit frequencies, one per chunk or one per take, selected by a context:
  none (order 0), the class of the curve's previous token (or of the larger of its last two), of
  the token of the curve decoded just before it in the same frame, of its first reference curve's
  token in the same frame, or a per-curve activity class (3 bits a curve in each chunk); each
  table costs about ``2 log2(f) + 2`` bits per used token;
* with an ideal adaptive coder (counts per context, no tables);
* with fixed-point linear predictors where they beat v3's: the order-1 residual less up to 4
  regressors picked greedily among the order-1 residuals of the curves decoded before it and
  its own last three, least-squares coefficients in 1/64 (16 bits a regressor, 4 bits a curve);
* lossless only: coding sign and exponent (their change) apart from the mantissa.

Projected totals count everything bench_codec.py counts: the coded symbols, raw bits and tables,
each chunk's plan (zstd-9) and framing, and the curve table. A prototype of the coder (4
interleaved rANS lanes of 32-bit state, 10-bit frequencies, the previous-two-tokens context,
per-chunk tables) is round-tripped on every chunk and its decode timed on the thread's CPU clock
against ``decode_curves`` of the same takes (interleaved rounds, best of ``--repeat``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Callable

import numpy as np
import zstandard
from numba import njit

from bench_codec import ANIM, read_take
from dnarig.anim.codec import decode_curves, encode_curves, kernels
from dnarig.anim.codec.curves import CONSTANT, DEFAULT_CHUNK_FRAMES, ResidualChunk, residual_chunks
from dnarig.exchange.dnaclip import CURVE_BYTES

#: zigzag residuals below this are their own token
SPLIT = 16
#: token classes that select a context's table: tokens 0, 1, 2, 3-4, 5-8, 9 and up
EDGES = np.array([0, 1, 2, 3, 5, 9])
TOKENS = 72
CLASS = (np.searchsorted(EDGES, np.arange(TOKENS), side="right") - 1).astype(np.int64)
#: a chunk's layout byte and one u32 frame size, as v3 stores them
FRAMING = 5


def tokens(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Zigzag residuals ``z`` (any shape, uint32) -> their tokens and raw bit counts (int64)."""
    z = z.astype(np.int64)
    nb = np.frexp(z.astype(np.float64))[1].astype(np.int64)          # bit length (exact below 2**53)
    big = z >= SPLIT
    shift = np.maximum(nb - 2, 0)
    tok = np.where(big, SPLIT + 2 * (nb - 5) + ((z >> shift) & 1), z)
    return tok, np.where(big, nb - 2, 0)


def _shifted(a: np.ndarray, along: int, by: int = 1) -> np.ndarray:
    out = np.zeros_like(a)
    if along == 1:
        out[:, by:] = a[:, :-by]
    else:
        out[by:] = a[:-by]
    return out


def _reference_tokens(chunk: ResidualChunk, tok: np.ndarray) -> np.ndarray:
    """Per residual, the token of the same frame of the curve's first reference (0 without one)."""
    position = np.empty(len(chunk.perm), np.int64)
    position[chunk.perm] = np.arange(len(chunk.perm))
    refs = chunk.refs[chunk.perm].astype(np.int64)
    out = np.zeros_like(tok)
    has = refs != kernels.NO_REF
    out[has] = tok[position[refs[has]]]
    return out


def contexts(kind: str, chunk: ResidualChunk, tok: np.ndarray) -> tuple[np.ndarray, int]:
    """The context of every token of ``chunk`` ``tok`` ``(n, frames)`` and the side bits it costs."""
    prev, prev2 = CLASS[_shifted(tok, 1)], CLASS[np.maximum(_shifted(tok, 1), _shifted(tok, 1, 2))]
    classes = len(EDGES)
    if kind == "none":
        return np.zeros_like(tok), 0
    if kind == "previous":
        return prev, 0
    if kind == "previous two":
        return prev2, 0
    if kind == "curve before":
        return CLASS[_shifted(tok, 0)], 0
    if kind == "reference":
        return CLASS[_reference_tokens(chunk, tok)], 0
    if kind == "previous two x curve before":
        return prev2 * classes + CLASS[_shifted(tok, 0)], 0
    if kind == "previous two x reference":
        return prev2 * classes + CLASS[_reference_tokens(chunk, tok)], 0
    if kind == "activity x previous":
        activity = np.minimum(CLASS[np.median(tok, axis=1).astype(np.int64)], 4)
        return activity[:, None] * classes + prev, 3 * tok.shape[0]
    raise ValueError(kind)


CONTEXTS = ("none", "previous", "previous two", "curve before", "reference", "previous two x curve before",
            "previous two x reference", "activity x previous")


def static_bits(counts: np.ndarray) -> tuple[float, float]:
    """Bits to code ``counts`` ``(TOKENS,)`` with their 12-bit quantised table, and the table's bits."""
    total = counts.sum()
    if total == 0:
        return 0.0, 0.0
    seen = counts > 0
    q = np.maximum(1.0, np.round(counts[seen] / total * 4096))
    q *= 4096 / q.sum()
    return float(-(counts[seen] * np.log2(q / 4096)).sum()), float(8 + seen.sum() + (2 * np.log2(q + 1) + 1).sum())


@njit(cache=True)
def adaptive_bits(tok: np.ndarray, ctx: np.ndarray, contexts: int, increment: float, limit: float) -> float:
    """Bits an ideal adaptive coder spends on ``tok`` in contexts ``ctx`` (both ``(T,)`` int64):
    counts start at 1, grow by ``increment``, halve when a context's total passes ``limit``."""
    counts = np.ones((contexts, TOKENS))
    totals = np.full(contexts, float(TOKENS))
    bits = 0.0
    for i in range(tok.size):
        c, t = ctx[i], tok[i]
        bits -= np.log2(counts[c, t] / totals[c])
        counts[c, t] += increment
        totals[c] += increment
        if totals[c] > limit:
            for k in range(TOKENS):
                counts[c, k] = max(1.0, counts[c, k] // 2)
            totals[c] = counts[c].sum()
    return bits


def fixed_costs(chunks: list[tuple[int, ResidualChunk]], curves: int) -> int:
    """Bytes outside the coded residuals: each chunk's plan (zstd-9) and framing, the curve table."""
    z = zstandard.ZstdCompressor(level=9)
    return sum(len(z.compress(c.plan)) + FRAMING for _, c in chunks) + CURVE_BYTES * curves


def project(chunks: list[tuple[int, ResidualChunk]], rows: Callable, kind: str, scope: str) -> float:
    """Bytes of the residuals of ``chunks`` ((take, chunk) pairs; ``rows(chunk)`` the zigzag
    residuals to code) under static tables per ``scope`` ("chunk" or "take") in context ``kind``."""
    tables: dict = {}
    bits = 0.0
    for i, (take, chunk) in enumerate(chunks):
        tok, raw = tokens(rows(chunk))
        ctx, side = contexts(kind, chunk, tok)
        bits += raw.sum() + side
        key = i if scope == "chunk" else take
        for c in np.unique(ctx):
            table = tables.setdefault((key, c), np.zeros(TOKENS))
            table += np.bincount(tok[ctx == c], minlength=TOKENS)
    for counts in tables.values():
        coded, table = static_bits(counts)
        bits += coded + table
    return bits / 8


def project_adaptive(chunks: list[tuple[int, ResidualChunk]], rows: Callable = lambda c: c.z) -> float:
    """Bytes of the residuals of ``chunks`` (``rows(chunk)`` the zigzag residuals to code) under
    an ideal adaptive coder (previous-two context, reset per chunk)."""
    bits = 0.0
    for _, chunk in chunks:
        tok, raw = tokens(rows(chunk))
        ctx, _ = contexts("previous two", chunk, tok)
        bits += raw.sum() + adaptive_bits(tok.ravel(), ctx.ravel(), len(EDGES), 24.0, 8192.0)
    return bits / 8


#: regressors a curve's predictor may combine, and what each costs (its index and its coefficient)
REGRESSORS, REGRESSOR_BITS = 4, 16


def order0_cost(chunks: list[tuple[int, ResidualChunk]]) -> Callable[[np.ndarray], np.ndarray]:
    """Bits per row of zigzag residuals under one order-0 token table of all ``chunks``' residuals
    (what :func:`predictor_rows` minimises)."""
    tok, _ = tokens(np.concatenate([c.z.ravel() for _, c in chunks]))
    bits = -np.log2((np.bincount(tok, minlength=TOKENS) + 0.5) / (tok.size + 0.5 * TOKENS))

    def cost(z: np.ndarray) -> np.ndarray:
        t, raw = tokens(z)
        return (bits[t] + raw).sum(axis=-1)
    return cost


def _zigzag(r: np.ndarray) -> np.ndarray:
    """int64 residuals, taken mod 2**32 as int32 (as the codec's arithmetic is), zigzagged."""
    r = ((r + 2 ** 31) % 2 ** 32) - 2 ** 31
    return np.where(r >= 0, 2 * r, -2 * r - 1)


def predictor_rows(chunk: ResidualChunk, ints: np.ndarray, cost: Callable) -> tuple[np.ndarray, int]:
    """Per curve of ``chunk`` (its integers ``ints`` ``(n, frames)`` uint32, curve order), the
    zigzag residuals of v3's prediction or, where cheaper by ``cost`` with
    :data:`REGRESSOR_BITS` a regressor, of its order-1 residual less a least-squares fixed-point
    (1/64) combination of up to :data:`REGRESSORS` regressors picked greedily among the order-1
    residuals of every curve decoded before it (same frame) and its own last three. Returns the
    rows in decoding order and how many regressors they use."""
    e1 = ((np.diff(ints.view(np.int32).astype(np.int64), axis=1, prepend=0) + 2 ** 31) % 2 ** 32) - 2 ** 31
    rows, used = np.empty_like(chunk.z), 0
    for i, c in enumerate(chunk.perm):
        own = [np.concatenate([np.zeros(lag, np.int64), e1[c, :-lag]]) for lag in (1, 2, 3)]
        candidates = np.array([e1[d] for d in chunk.perm[:i]] + own, np.float64)
        y = e1[c].astype(np.float64)
        best = _zigzag(e1[c])
        best_bits, chosen = cost(best), []
        while len(chosen) < REGRESSORS:
            left = y - (candidates[chosen].T @ np.linalg.lstsq(candidates[chosen].T, y, rcond=None)[0]
                        if chosen else 0)
            score = (candidates @ left) ** 2 / ((candidates ** 2).sum(1) + 1e-9)
            step = None
            for j in [j for j in np.argsort(-score)[:6] if j not in chosen]:
                a = candidates[chosen + [j]].T
                q = np.round(np.linalg.lstsq(a, y, rcond=None)[0] * 64) / 64
                z = _zigzag(e1[c] - np.round(a @ q).astype(np.int64))
                bits = cost(z) + REGRESSOR_BITS * (len(chosen) + 1)
                if bits < best_bits and (step is None or bits < step[0]):
                    step = (bits, j, z)
            if step is None:
                break
            best_bits, best = step[0], step[2]
            chosen.append(step[1])
        if chosen and best_bits < cost(chunk.z[i]):
            rows[i], used = best, used + len(chosen)
        else:
            rows[i] = chunk.z[i]
    return rows, used


def lossless_split(takes: list[np.ndarray], chunk_frames: int = DEFAULT_CHUNK_FRAMES) -> tuple[float, float]:
    """Bytes of the non-constant curves' order-1 residuals under per-take tables (previous-two
    context), coded as ordered integers, and as sign-and-exponent change plus mantissa (the
    mantissa's own order-1 residual when the exponent stays, the ordered integer residual when it
    moves by one, 23 raw bits otherwise)."""
    ordered = split = 0.0
    for bits in takes:
        b = bits.view(np.uint32).T.astype(np.int64)
        b = b[~(b == b[:, :1]).all(1)]
        tables: dict = {}
        raw_o = raw_s = 0
        for s in range(0, b.shape[1], chunk_frames):
            block = b[:, s:s + chunk_frames]
            o = np.where(block & 0x80000000, block ^ 0xFFFFFFFF, block | 0x80000000)
            r = ((np.diff(o, axis=1, prepend=0) + 2 ** 31) % 2 ** 32) - 2 ** 31
            tok, raw = tokens(np.where(r >= 0, 2 * r, -2 * r - 1))
            raw_o += raw.sum()
            _add(tables, "ordered", tok, CLASS[np.maximum(_shifted(tok, 1), _shifted(tok, 1, 2))])
            se, mantissa = block >> 23, block & 0x7FFFFF
            dse = np.diff(se, axis=1, prepend=0)
            dtok, draw = tokens(np.minimum(np.where(dse >= 0, 2 * dse, -2 * dse - 1), 1023))
            raw_s += draw.sum()
            _add(tables, "exponent", dtok, np.minimum(_shifted(dtok, 1), 5))
            dm = np.diff(mantissa, axis=1, prepend=0)
            mtok, mraw = tokens(np.where(dm >= 0, 2 * dm, -2 * dm - 1))
            same, near = dse == 0, np.abs(dse) == 1
            _add(tables, "mantissa", mtok[same], CLASS[_shifted(mtok, 1)][same])
            _add(tables, "adjacent", tok[near], np.zeros(near.sum(), np.int64))
            raw_s += mraw[same].sum() + raw[near].sum() + 23 * (~same & ~near).sum()
        costs = {k: sum(static_bits(c)) for k, c in tables.items()}
        ordered += (sum(v for k, v in costs.items() if k[0] == "ordered") + raw_o) / 8
        split += (sum(v for k, v in costs.items() if k[0] != "ordered") + raw_s) / 8
    return ordered, split


def _add(tables: dict, name: str, tok: np.ndarray, ctx: np.ndarray) -> None:
    for c in np.unique(ctx):
        table = tables.setdefault((name, c), np.zeros(1100))
        table += np.bincount(tok[ctx == c], minlength=1100)[:1100]


# --- the prototype coder: 4 interleaved rANS lanes (4 consecutive curves), 32-bit states renormalised
# by 16-bit words, SCALE-bit frequencies, the previous-two-tokens context, raw bits in their own stream

SCALE = 10


def rans_tables(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per context ``counts`` ``(K, TOKENS)`` -> frequencies summing to ``2**SCALE`` (each seen
    token at least 1), their cumulative starts, and the decoder's slot table ``(K, 2**SCALE)``
    uint32: frequency << (SCALE + 7) | slot - start << 7 | token."""
    M = 1 << SCALE
    freq = np.zeros(counts.shape, np.int64)
    for k, c in enumerate(counts):
        if c.sum():
            q = np.where(c > 0, np.maximum(1, np.round(c * M / c.sum())), 0).astype(np.int64)
            while q.sum() != M:
                j = np.argmax(q)
                q[j] += max(M - q.sum(), 1 - q[j])
            freq[k] = q
    start = np.cumsum(freq, 1) - freq
    slots = np.zeros((len(counts), M), np.uint32)
    for k in range(len(counts)):
        tok = np.repeat(np.arange(TOKENS), freq[k])
        if tok.size:
            slots[k] = (freq[k][tok] << (SCALE + 7)) | ((np.arange(M) - start[k][tok]) << 7) | tok
    return freq, start, slots


@njit(cache=True)
def rans_encode(tok: np.ndarray, ctx: np.ndarray, freq: np.ndarray, start: np.ndarray, words: np.ndarray) -> int:
    """Tokens ``tok`` ``(n, frames)`` (``n`` a multiple of 4) in contexts ``ctx`` -> 16-bit words at
    the end of ``words``, led by the 4 lanes' final states; returns where they start. Decoding
    order: groups of 4 curves, frame by frame, lane by lane (lane ``k`` the group's curve ``k``)."""
    n, m = tok.shape
    pos = words.size
    state = np.full(4, 1 << 16, np.int64)
    for g in range(n // 4 - 1, -1, -1):
        for t in range(m - 1, -1, -1):
            for k in range(3, -1, -1):
                s, c = tok[4 * g + k, t], ctx[4 * g + k, t]
                f, x = freq[c, s], state[k]
                while x >= ((1 << 16) >> SCALE << 16) * f:
                    pos -= 1
                    words[pos] = x & 0xFFFF
                    x >>= 16
                state[k] = ((x // f) << SCALE) + x % f + start[c, s]
    for k in range(3, -1, -1):
        words[pos - 1], words[pos - 2] = state[k] >> 16, state[k] & 0xFFFF
        pos -= 2
    return pos


@njit(cache=True)
def pack_raw(z: np.ndarray, raw: np.ndarray, out: np.ndarray) -> int:
    """The raw bits of ``z`` ``(n, frames)`` (``raw`` of each) in decoding order, LSB first, into
    u32 ``out``; returns the words used."""
    n, m = z.shape
    buf, have, w = 0, 0, 0
    for g in range(n // 4):
        for t in range(m):
            for k in range(4):
                nb = raw[4 * g + k, t]
                if nb:
                    buf |= (np.int64(z[4 * g + k, t]) & ((1 << nb) - 1)) << have
                    have += nb
                    if have >= 32:
                        out[w] = buf & 0xFFFFFFFF
                        w, buf, have = w + 1, buf >> 32, have - 32
    out[w] = buf
    return w + 1


@njit(cache=True)
def rans_decode(words: np.ndarray, raws: np.ndarray, slots: np.ndarray, classes: np.ndarray, n: int,
                m: int, out: np.ndarray) -> None:
    """Inverse of :func:`rans_encode` and :func:`pack_raw`: the residuals, unzigzagged, into ``out``
    ``(n, m)`` uint32. The four lanes are written out by hand: numba keeps their states in
    registers only so (helpers returning tuples made this loop 6 times slower)."""
    mask = (1 << SCALE) - 1
    q = buf = have = 0
    x0 = np.int64(words[0]) | (np.int64(words[1]) << 16)
    x1 = np.int64(words[2]) | (np.int64(words[3]) << 16)
    x2 = np.int64(words[4]) | (np.int64(words[5]) << 16)
    x3 = np.int64(words[6]) | (np.int64(words[7]) << 16)
    p = 8
    for g in range(n // 4):
        a0 = b0 = a1 = b1 = a2 = b2 = a3 = b3 = 0
        for t in range(m):
            e0 = np.int64(slots[max(a0, b0), x0 & mask])
            x0 = (e0 >> (SCALE + 7)) * (x0 >> SCALE) + ((e0 >> 7) & mask)
            if x0 < 65536:
                x0 = (x0 << 16) | np.int64(words[p])
                p += 1
            e1 = np.int64(slots[max(a1, b1), x1 & mask])
            x1 = (e1 >> (SCALE + 7)) * (x1 >> SCALE) + ((e1 >> 7) & mask)
            if x1 < 65536:
                x1 = (x1 << 16) | np.int64(words[p])
                p += 1
            e2 = np.int64(slots[max(a2, b2), x2 & mask])
            x2 = (e2 >> (SCALE + 7)) * (x2 >> SCALE) + ((e2 >> 7) & mask)
            if x2 < 65536:
                x2 = (x2 << 16) | np.int64(words[p])
                p += 1
            e3 = np.int64(slots[max(a3, b3), x3 & mask])
            x3 = (e3 >> (SCALE + 7)) * (x3 >> SCALE) + ((e3 >> 7) & mask)
            if x3 < 65536:
                x3 = (x3 << 16) | np.int64(words[p])
                p += 1
            s0, s1, s2, s3 = e0 & 127, e1 & 127, e2 & 127, e3 & 127
            a0, b0, a1, b1, a2, b2, a3, b3 = classes[s0], a0, classes[s1], a1, classes[s2], a2, classes[s3], a3
            for k in range(4):
                s = s0 if k == 0 else s1 if k == 1 else s2 if k == 2 else s3
                v = s
                if s >= SPLIT:
                    nb = ((s - SPLIT) >> 1) + 3
                    if have < nb:
                        buf |= np.int64(raws[q]) << have
                        q += 1
                        have += 32
                    v = ((2 | (s & 1)) << nb) | (buf & ((1 << nb) - 1))
                    buf >>= nb
                    have -= nb
                out[4 * g + k, t] = (v >> 1) ^ (0 - (v & 1))


def prototype(chunks: list[tuple[int, ResidualChunk]]) -> tuple[list, float]:
    """Each chunk coded by the prototype (its curves padded with rows of zeros to a multiple of
    4) and checked; returns the decoder's inputs per chunk and the coded bytes (words, raw words,
    tables at 1.5 bytes a used token)."""
    inputs, size = [], 0.0
    for _, chunk in chunks:
        z = np.concatenate([chunk.z, np.zeros((-len(chunk.z) % 4, chunk.z.shape[1]), np.uint32)])
        tok, raw = tokens(z)
        ctx, _ = contexts("previous two", chunk, tok)
        counts = np.zeros((len(EDGES), TOKENS), np.int64)
        np.add.at(counts, (ctx, tok), 1)
        freq, start, slots = rans_tables(counts)
        words = np.empty(3 * z.size + 64, np.int64)
        at = rans_encode(tok, ctx, freq, start, words)
        raws = np.empty(z.size + 2, np.int64)
        used = pack_raw(z, raw, raws)
        words, raws = words[at:].astype(np.uint16), raws[:used + 1].astype(np.uint32)
        out = np.empty(z.shape, np.uint32)
        rans_decode(words, raws, slots, CLASS, *z.shape, out)
        assert np.array_equal(out, (z >> 1) ^ (np.uint32(0) - (z & 1))), "prototype round trip"
        size += words.nbytes + 4 * used + 1.5 * (freq > 0).sum()
        inputs.append((words, raws, slots, *z.shape, out))
    return inputs, size


def _row(label: str, total: float, nbytes: int) -> None:
    print(f"  {label:66s} {total:11,.0f} B {nbytes / total:6.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--anim", type=Path, default=ANIM)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--chunk-frames", type=int, default=DEFAULT_CHUNK_FRAMES)
    args = ap.parse_args()
    paths = sorted(p for p in args.anim.glob("*.csv") if p.name.startswith(("llf_", "llv_")))
    takes = [read_take(p) for p in paths]
    nbytes, curves = sum(v.nbytes for v in takes), sum(v.shape[1] for v in takes)
    for error in (1e-3, 0.0):
        chunks, lattice = [], []
        for t, v in enumerate(takes):
            modes, _, steps, residuals = residual_chunks(v, error, chunk_frames=args.chunk_frames)
            ints = np.empty((v.shape[1], v.shape[0]), np.uint32)
            kernels.curve_ints(v, steps, error, ints)
            ints = ints[modes != CONSTANT]
            for i, c in enumerate(residuals):
                if c is not None:
                    chunks.append((t, c))
                    lattice.append(np.ascontiguousarray(ints[:, i * args.chunk_frames:(i + 1) * args.chunk_frames]))
        encoded = [encode_curves(v, error, chunk_frames=args.chunk_frames) for v in takes]
        shipped = sum(sum(map(len, e.chunks)) + CURVE_BYTES * e.curve_count for e in encoded)
        fixed = fixed_costs(chunks, curves)
        print(f"E = {error:g}, chunks of {args.chunk_frames} frames: v3 {shipped:,} B = {nbytes / shipped:.2f}x; "
              f"plans, framing and curve table {fixed:,} B; projected totals:")
        for scope in ("chunk", "take"):
            for kind in CONTEXTS:
                _row(f"tables per {scope}, context {kind}", fixed + project(chunks, lambda c: c.z, kind, scope), nbytes)
        _row("ideal adaptive, context previous two", fixed + project_adaptive(chunks), nbytes)
        cost = order0_cost(chunks)
        predicted = {id(c): predictor_rows(c, x, cost) for (_, c), x in zip(chunks, lattice)}
        side = sum(used * REGRESSOR_BITS / 8 + len(c.perm) / 2 for c, (_, used) in
                   ((c, predicted[id(c)]) for _, c in chunks))     # and 4 bits a curve: how many
        _row("fixed-point cross-curve predictors, tables per take, previous two",
             fixed + side + project(chunks, lambda c: predicted[id(c)][0], "previous two", "take"), nbytes)
        _row("fixed-point cross-curve predictors, ideal adaptive, previous two",
             fixed + side + project_adaptive(chunks, lambda c: predicted[id(c)][0]), nbytes)
        inputs, size = prototype(chunks)
        _row(f"prototype rANS, tables per chunk ({SCALE}-bit), context previous two", fixed + size, nbytes)
        rebuild = [(c, (c.z >> 1) ^ (np.uint32(0) - (c.z & 1)), np.full(len(c.z), error), np.arange(len(c.z)),
                    np.empty((c.z.shape[1], len(c.z)), np.float32)) for _, c in chunks]
        best = [np.inf] * 3
        for _ in range(args.repeat):
            t = time.thread_time()
            for words, raws, slots, n, m, out in inputs:
                rans_decode(words, raws, slots, CLASS, n, m, out)
            best[0] = min(best[0], time.thread_time() - t)
            t = time.thread_time()
            for c, r, steps, columns, out in rebuild:
                kernels.decode_chunk(c.perm, c.orders, c.refs, c.seconds, steps, columns, r, out)
            best[1] = min(best[1], time.thread_time() - t)
            t = time.thread_time()
            for e in encoded:
                decode_curves(e)
            best[2] = min(best[2], time.thread_time() - t)
        symbols, values = sum(i[3] * i[4] for i in inputs), sum(v.size for v in takes)
        print(f"  prototype decode: {symbols / best[0] / 1e6:.0f} M symbols/s; with v3's reconstruction of the "
              f"curves, {values / (best[0] + best[1]) / 1e6:.0f} M values/s (the chunks' tables and calls "
              f"aside); v3 decode_curves {values / best[2] / 1e6:.0f} M values/s (CPU time, one thread)")
    ordered, split = lossless_split(takes, args.chunk_frames)
    print(f"lossless, own order-1 residuals, tables per take: ordered integers {ordered:,.0f} B, sign/exponent and "
          f"mantissa apart {split:,.0f} B ({split / ordered:.3f}x the bytes)")


if __name__ == "__main__":
    main()
