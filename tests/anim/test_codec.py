"""The curve codec: bit-exact lossless round trips (takes and adversarial float32 bits), the
error bound on every value, constant tracks, curves predicted from each other, checked decoding
plans and random access."""

from __future__ import annotations

import dataclasses
import tracemalloc
import struct

import numpy as np
import pytest
import zstandard
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from dnarig.anim.codec import decode_curves, encode_curves
from dnarig.anim.codec.curves import CONSTANT, LATTICE, LOSSLESS, PAIRS, PLANES, residual_chunks
from dnarig.errors import ClipFormatError
from support.mutations import edits, mutated
from support.takes import llf_take

SPECIAL_BITS = np.array([0x00000000, 0x80000000, 0x7F800000, 0xFF800000, 0x7FC00000, 0x7FC00001, 0xFFFFFFFF,
                         0x7F800001, 0x00000001, 0x807FFFFF, 0x7F7FFFFF, 0xFF7FFFFF, 0x3F800000], np.uint32)


def coded_size(enc) -> int:
    return sum(map(len, enc.chunks))


def test_lossless_take_bit_exact_and_smaller() -> None:
    _, take = llf_take()
    enc = encode_curves(take, 0.0, chunk_frames=64)
    assert np.array_equal(decode_curves(enc).view(np.uint32), take.view(np.uint32))
    assert take.nbytes / coded_size(enc) > 1.5     # 180 frames x 61 curves; zstd alone gets ~1.3x


def test_special_values_bit_exact() -> None:
    """-0.0, +-inf, NaNs with payloads (quiet, signalling, all ones), subnormals, extremes."""
    rng = np.random.default_rng(7)
    bits = rng.choice(SPECIAL_BITS, size=(300, 6)).astype(np.uint32)
    bits[:, 5] = 0x80000000                        # a constant -0.0 track is not +0.0
    values = bits.view(np.float32)
    for error in (0.0, 1e-3):
        out = decode_curves(encode_curves(values, error, chunk_frames=32))
        assert np.array_equal(out.view(np.uint32), bits)   # non-finite curves are kept exactly


@settings(max_examples=60, deadline=None)
@given(bits=hnp.arrays(np.uint32, hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=40),
                       elements=st.one_of(st.integers(0, 2**32 - 1), st.sampled_from(SPECIAL_BITS.tolist()))),
       chunk=st.integers(1, 17))
def test_lossless_any_bits(bits: np.ndarray, chunk: int) -> None:
    out = decode_curves(encode_curves(bits.view(np.float32), 0.0, chunk_frames=chunk))
    assert np.array_equal(out.view(np.uint32), bits)


@settings(max_examples=60, deadline=None)
@given(values=hnp.arrays(np.float32, st.tuples(st.integers(1, 50), st.integers(1, 4)),
                         elements=st.floats(-1e4, 1e4, width=32)),
       error=st.sampled_from([1e-6, 1e-3, 0.05, 1.0]))
def test_error_bound_holds_on_every_value(values: np.ndarray, error: float) -> None:
    out = decode_curves(encode_curves(values, error, chunk_frames=16))
    assert np.all(np.abs(out.astype(np.float64) - values.astype(np.float64)) <= error)


@pytest.mark.parametrize("error", [1e-4, 1e-3, 1e-2])
def test_error_bound_on_take_and_ratio_grows(error: float) -> None:
    _, take = llf_take()
    enc = encode_curves(take, error)
    err = np.abs(decode_curves(enc).astype(np.float64) - take.astype(np.float64))
    assert err.max() <= error
    assert err.max() > error / 4                   # the bound is used, not wasted
    assert take.nbytes / coded_size(enc) > {1e-4: 4, 1e-3: 7, 1e-2: 15}[error]
    assert set(np.unique(enc.modes)) <= {CONSTANT, LATTICE}


def test_constant_tracks_cost_nothing() -> None:
    frames = 500
    values = np.zeros((frames, 3), np.float32)
    values[:, 0] = 0.25
    values[:, 1] = np.linspace(0, 1, frames, dtype=np.float32)
    values[:, 2] = 0.5 + 4e-4 * np.sin(np.arange(frames))    # within 2E: constant at E = 1e-3
    lossless, lossy = encode_curves(values, 0.0), encode_curves(values, 1e-3)
    assert list(lossless.modes) == [CONSTANT, LOSSLESS, LOSSLESS]
    assert list(lossy.modes) == [CONSTANT, LATTICE, CONSTANT]
    assert lossy.constants[0] == np.float32(0.25)
    assert coded_size(lossy) < 150                # one linear ramp: order-2 residuals are ~0


def test_random_access_matches_full_decode_forwards_and_backwards() -> None:
    _, take = llf_take()
    enc = encode_curves(take, 0.0, chunk_frames=32)
    full = decode_curves(enc)
    for k in list(range(0, 180, 13)) + [31, 32, 33, 179] + list(range(179, 0, -29)):
        assert np.array_equal(decode_curves(enc, k, k + 1).view(np.uint32), full[k:k + 1].view(np.uint32))
    assert np.array_equal(decode_curves(enc, 30, 100), full[30:100])
    with pytest.raises(Exception, match="outside"):
        decode_curves(enc, 170, 181)


@pytest.mark.parametrize("scale, bound", [(1.0, 1.2), (-1.0, 1.2), (0.5, 1.3), (-2.0, 1.4)])
def test_left_and_right_curves_predict_each_other(scale: float, bound: float) -> None:
    """A curve that moves with another (the same way, mirrored, at half or twice the size) is
    coded as its residual from that one, weighted: the pair costs little more than one curve
    (the more, the more the two lattices' rounding differs: twice the size rounds apart more)."""
    rng = np.random.default_rng(3)
    walk = np.cumsum(rng.normal(0, 0.01, 2000)).astype(np.float32)
    shadow = (scale * walk + rng.normal(0, 1e-5, 2000)).astype(np.float32)
    one = coded_size(encode_curves(walk[:, None], 1e-4))
    pair = encode_curves(np.stack([walk, shadow], 1), 1e-4)
    assert coded_size(pair) < bound * one
    assert np.abs(decode_curves(pair) - np.stack([walk, shadow], 1)).max() <= 1e-4


def frames(blob: bytes, count: int) -> list[bytes]:
    """A chunk payload's zstd frames, as the container documents them: the layout byte, the u32
    sizes of all frames but the last, the frames."""
    sizes = list(struct.unpack_from(f"<{count - 1}I", blob, 1))
    at, out = 1 + 4 * (count - 1), []
    for size in sizes + [len(blob) - 1 - 4 * (count - 1) - sum(sizes)]:
        out.append(blob[at:at + size])
        at += size
    return out


def payload(layout: int, parts: list[bytes]) -> bytes:
    frames = [zstandard.ZstdCompressor().compress(part) for part in parts]
    return bytes([layout]) + b"".join(struct.pack("<I", len(f)) for f in frames[:-1]) + b"".join(frames)


@pytest.mark.parametrize("edit, message", [
    (lambda perm, orders, refs: perm.__setitem__(1, perm[0]), "not a permutation"),
    (lambda perm, orders, refs: orders.__setitem__(0, 1 | 6 << 2), "weight is not one of the 6"),   # 0 to 5
    (lambda perm, orders, refs: orders.__setitem__(0, 1 | 7 << 5), "weight is not one of the 6"),
    (lambda perm, orders, refs: refs.__setitem__(perm[0], perm[1]), "not decoded before"),
])
def test_bad_decoding_plan_is_a_clip_format_error(edit, message) -> None:
    """The plan inside a chunk's first zstd frame (decoding order, orders, references) is checked."""
    _, take = llf_take()
    enc = encode_curves(take, 0.0)
    assert enc.chunks[0][0] == PLANES              # lossless residuals are large: byte planes
    parts = [zstandard.ZstdDecompressor().decompress(f) for f in frames(enc.chunks[0], 4)]
    C, T = len(enc.coded), len(enc.coded) * take.shape[0]
    assert len(parts[0]) == 7 * C + T and all(len(p) == T for p in parts[1:])
    perm = np.frombuffer(parts[0], "<u2", count=C).copy()
    orders = np.frombuffer(parts[0], np.uint8, count=C, offset=2 * C).copy()
    refs = np.frombuffer(parts[0], "<u2", count=C, offset=3 * C).copy()
    edit(perm, orders, refs)
    plan = perm.tobytes() + orders.tobytes() + refs.tobytes() + parts[0][5 * C:]  # + seconds, top plane
    bad = dataclasses.replace(enc, chunks=(payload(PLANES, [plan, *parts[1:]]),))
    with pytest.raises(ClipFormatError, match=f"chunk 0: .*{message}"):
        decode_curves(bad)


def test_pair_bytes_and_their_escapes_must_agree() -> None:
    """A lattice chunk is pair bytes (two small residuals a byte) and the residuals that escape
    them; pair bytes calling for more or fewer escapes than the chunk holds, a frame declaring
    more bytes than its part can hold, a bad layout byte or frame sizes past the payload are a
    ClipFormatError."""
    _, take = llf_take()
    enc = encode_curves(take, 1e-3)
    blob = enc.chunks[0]
    assert blob[0] == PAIRS
    head, escapes = (zstandard.ZstdDecompressor().decompress(f) for f in frames(blob, 2))
    C, n = len(enc.coded), take.shape[0]
    assert len(head) == 7 * C + (C * n + 1) // 2
    codes = np.frombuffer(head[7 * C:], np.uint8)
    assert np.mean(codes < 225) > 0.8                # both residuals of most pairs are below 15
    assert len(escapes) == 4 * (np.count_nonzero(codes >= 225) + np.count_nonzero(codes == 255))
    more = bytearray(head)
    more[7 * C + int(np.flatnonzero(codes == 0)[0])] = 255      # two more escapes than the chunk holds
    for pairs, held in ((bytes(more), escapes), (head, escapes + bytes(4)), (head, escapes[:-1])):
        with pytest.raises(ClipFormatError, match=rf"chunk 0: its pair bytes do not call for the {len(held)} bytes "
                                                  r"of escapes it holds"):
            decode_curves(dataclasses.replace(enc, chunks=(payload(PAIRS, [pairs, held]),)))
    huge = struct.pack("<IB", 0xFD2FB528, 0xE0) + struct.pack("<Q", 1 << 40) + b"\x01\x00\x00"   # zstd: 1 TiB
    assert zstandard.frame_content_size(huge) == 1 << 40
    with pytest.raises(ClipFormatError, match=r"chunk 0: the escapes do not decompress to at most \d+ bytes \(its "
                                              r"header declares 1099511627776 bytes\)"):
        decode_curves(dataclasses.replace(enc, chunks=(blob[:5 + len(frames(blob, 2)[0])] + huge,)))
    for wrong, message in ((bytes([2]) + blob[1:], "does not start with layout"),
                           (blob[:1] + struct.pack("<I", len(blob)) + blob[5:], "runs past the payload"),
                           (blob[:3], "truncated")):
        with pytest.raises(ClipFormatError, match=f"chunk 0: .*{message}"):
            decode_curves(dataclasses.replace(enc, chunks=(wrong,)))


@pytest.fixture(scope="module")
def coded_take() -> dict:
    _, take = llf_take()
    return {error: encode_curves(take[:96], error, chunk_frames=48) for error in (0.0, 1e-3)}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(error=st.sampled_from([0.0, 1e-3]), chunk=st.integers(0, 1), changes=edits(3))
def test_mutated_payloads_decode_or_raise_clip_format_errors(coded_take, error, chunk, changes) -> None:
    """Below the container's CRCs: a mutated chunk payload (layout byte, frame sizes, zstd
    frames, plan, pair bytes, escapes) decodes to something or raises ClipFormatError naming
    the chunk, never another exception, and allocates little."""
    enc = coded_take[error]
    chunks = list(enc.chunks)
    chunks[chunk] = mutated(enc.chunks[chunk], changes)
    bad = dataclasses.replace(enc, chunks=tuple(chunks))
    tracemalloc.start()
    try:
        assert decode_curves(bad, 48 * chunk, 48 * chunk + 48).shape == (48, 61)
    except ClipFormatError as exc:
        assert f"chunk {chunk}: " in str(exc)
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < (1 << 20)                          # a chunk of 48 x 61 values is 12 kB


def test_residual_chunks_are_the_coded_residuals() -> None:
    """A ramp on its lattice is predicted linearly: its zigzag residuals, worked by hand, are
    those of order 2 from zeros before each chunk (k = 0..3: 0, 1, 0, 0; k = 4..7: 4, -3, 0, 0);
    the constant curve is not coded, and a chunk of constant curves only has no residuals."""
    values = np.stack([np.full(8, 0.5), np.arange(8) * 0.0199], 1).astype(np.float32)
    modes, constants, _, chunks = residual_chunks(values, 0.01, chunk_frames=4)
    assert modes.tolist() == [CONSTANT, LATTICE] and constants[0] == np.float32(0.5)
    assert [c.z.tolist() for c in chunks] == [[[0, 2, 0, 0]], [[8, 5, 0, 0]]]
    assert all(c.orders.tolist() == [2] and c.refs.tolist() == [0xFFFF] and len(c.plan) == 7 for c in chunks)
    assert residual_chunks(np.full((5, 2), 0.25, np.float32), 0.0, chunk_frames=2)[3] == [None, None, None]
