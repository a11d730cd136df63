"""The ``.dnaclip`` curve codec against generic compressors, on the real takes of
``../shared/anim`` (every Live Link Face CSV, and the decoded LLV take), and the rig as the
compressor.

    .venv/bin/pip install -e '.[bench-codec]'
    .venv/bin/python benchmarks/bench_codec.py [--anim ../shared/anim] [--repeat 3] [--rig]

Each take is a float32 clip of its 61 numeric channels (face-lost rows hold the last seen
frame). For every method: total float32 bytes over total coded bytes (all takes together),
and single-thread encode and decode speed in MB/s of float32 and million values per second
(best of ``--repeat`` interleaved rounds, all methods side by side in one process, on the
thread's CPU clock so that other load on a shared machine does not count). Baselines: zstd on the raw
floats; delta (integer, along time) + byte shuffle + zstd; quantise to within 1e-3 + zstd;
blosc2 (delta + shuffle + zstd); numcodecs (Delta + Blosc shuffle + zstd).

``--rig`` also measures the rig as the compressor: take S07's 2,028 frames of 61 channels put
on 61 GUI controls of the synthetic MetaHuman-scale head (spread evenly over its GUI controls:
a stand-in for a real ARKit mapping), baked at LOD 0 (joints, blend shapes, animated maps) and
both packed with the same codec at the same error: baked bytes over control bytes, and the
replay of the decoded controls checked bit for bit against the bake.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
import zstandard

from dnarig.anim.codec import decode_curves, encode_curves
from dnarig.exchange.dnaclip import CURVE_BYTES

ANIM = Path(__file__).resolve().parents[2] / "shared" / "anim"


def read_take(path: Path) -> np.ndarray:
    """A Live Link Face CSV as ``(rows, 61)`` float32 (face-lost rows repeat the last frame)."""
    rows, last = [], np.zeros(61, np.float32)
    with open(path, newline="") as f:
        for r in list(csv.reader(f))[1:]:
            if len(r) >= 63 and r[1].strip() != "0":
                last = np.asarray([float(x) for x in r[2:63]], np.float32)
            rows.append(last)
    return np.asarray(rows, np.float32)


def zstd(level: int):
    """Each codec is ``(encode(values) -> blob, decode(blob, values) -> (frames, curves) float32)``."""
    c, d = zstandard.ZstdCompressor(level=level), zstandard.ZstdDecompressor()
    return (lambda v: c.compress(v.tobytes()),
            lambda b, v: np.frombuffer(d.decompress(b), np.float32).reshape(v.shape))


def delta_shuffle_zstd(level: int = 19):
    c, d = zstandard.ZstdCompressor(level=level), zstandard.ZstdDecompressor()

    def enc(v):
        bits = v.T.view(np.int32) if v.T.flags.c_contiguous else np.ascontiguousarray(v.T).view(np.int32)
        delta = np.diff(bits, axis=1, prepend=0).astype(np.int32)
        return c.compress(np.ascontiguousarray(delta.view(np.uint8).reshape(-1, 4).T).tobytes())

    def dec(b, v):
        planes = np.frombuffer(d.decompress(b), np.uint8).reshape(4, -1)
        delta = np.ascontiguousarray(planes.T).view(np.int32).reshape(v.shape[1], v.shape[0])
        return np.cumsum(delta, axis=1, dtype=np.int32).view(np.float32).T
    return enc, dec


def quantise_zstd(error: float, level: int = 19):
    # the step leaves room for float32 rounding of values up to ~2 (an ulp there is 2.4e-7)
    c, d, step = zstandard.ZstdCompressor(level=level), zstandard.ZstdDecompressor(), 2 * (error - 2.4e-7)

    def enc(v):
        return c.compress(np.ascontiguousarray(np.rint(v.T / step).astype(np.int32)).tobytes())

    def dec(b, v):
        return (np.frombuffer(d.decompress(b), np.int32).reshape(v.shape[1], -1).T * step).astype(np.float32)
    return enc, dec


def blosc2_delta():
    import blosc2
    filters = [blosc2.Filter.NOFILTER] * 4 + [blosc2.Filter.DELTA, blosc2.Filter.SHUFFLE]
    return (lambda v: blosc2.compress2(np.ascontiguousarray(v.T).tobytes(), typesize=4, clevel=9,
                                       codec=blosc2.Codec.ZSTD, filters=filters, nthreads=1),
            lambda b, v: np.frombuffer(blosc2.decompress2(b), np.float32).reshape(v.shape[::-1]).T)


def numcodecs_delta():
    import numcodecs
    numcodecs.blosc.set_nthreads(1)
    delta, blosc = numcodecs.Delta(dtype="<i4"), numcodecs.Blosc("zstd", 9, numcodecs.Blosc.SHUFFLE)
    return (lambda v: blosc.encode(delta.encode(np.ascontiguousarray(v.T).view(np.int32))),
            lambda b, v: np.asarray(delta.decode(blosc.decode(b))).view(np.float32).reshape(v.shape[::-1]).T)


def dnaclip(error: float, level: "int | None" = None):
    return (lambda v: encode_curves(v, error, level=level),
            lambda e, v: decode_curves(e))


def coded_bytes(blob) -> int:
    return len(blob) if isinstance(blob, (bytes, bytearray, memoryview)) else \
        sum(map(len, blob.chunks)) + CURVE_BYTES * blob.curve_count


def check(name: str, codec, takes: list[np.ndarray], error: float) -> list:
    """The coded takes, each round trip checked (bit for bit, or within ``error``)."""
    enc, dec = codec
    blobs = [enc(v) for v in takes]
    for v, b in zip(takes, blobs):
        out = dec(b, v)
        if error == 0:
            assert np.array_equal(out.view(np.uint32), v.view(np.uint32)), name
        else:
            assert np.abs(out.astype(np.float64) - v).max() <= error, name
    return blobs


def measure(methods: list, takes: list[np.ndarray], repeat: int) -> dict:
    """Ratio and best-of-``repeat`` encode/decode CPU time of every method, the rounds
    interleaved (every method once per round) so that load on a shared machine hits all alike.
    Every codec runs in this thread, so its CPU time is its single-core time."""
    blobs = {name: check(name, codec, takes, error) for name, codec, error in methods}
    best = {name: [np.inf, np.inf] for name, _, _ in methods}
    for _ in range(repeat):
        for name, (enc, dec), _ in methods:
            best[name][0] = min(best[name][0], _time(lambda: [enc(v) for v in takes]))
            best[name][1] = min(best[name][1], _time(lambda: [dec(b, v) for b, v in zip(blobs[name], takes)]))
    values, nbytes = sum(v.size for v in takes), sum(v.nbytes for v in takes)
    return {name: {"ratio": nbytes / sum(map(coded_bytes, blobs[name])),
                   "encode_MBs": nbytes / t_enc / 1e6, "decode_MBs": nbytes / t_dec / 1e6,
                   "encode_Mvs": values / t_enc / 1e6, "decode_Mvs": values / t_dec / 1e6}
            for name, (t_enc, t_dec) in best.items()}


def _time(fn) -> float:
    t = time.thread_time()
    fn()
    return time.thread_time() - t


def rig_as_compressor(take: np.ndarray, error: float) -> dict:
    from dnarig.anim.bake import bake_clip
    from dnarig.anim.clip import Clip
    from dnarig.exchange.dnaclip import pack_clip, pack_values, unpack
    from dnarig.rig.rig import Rig
    from dnarig.rigs.synth import synthesize
    rig = Rig(synthesize("metahuman-head", seed=0, geometry=False))
    names = [rig.gui_names[i] for i in np.linspace(0, len(rig.gui_names) - 1, take.shape[1]).astype(int)]
    clip = Clip(30.0, names, take, "gui")
    controls = pack_clip(clip, error)
    t = time.perf_counter()
    baked = bake_clip(rig, Clip(30.0, names, unpack(controls).frames(), "gui"), lod=0)
    bake_s = time.perf_counter() - t
    curves = np.concatenate([baked["joints"].reshape(len(take), -1), baked["blend_shapes"], baked["animated_maps"]], 1)
    baked_names = [f"c{i}" for i in range(curves.shape[1])]
    t = time.perf_counter()
    packed_baked = pack_values(baked_names, curves, 30.0, "raw", error)
    pack_s = time.perf_counter() - t
    replay = bake_clip(rig, unpack(controls).to_clip(), lod=0)
    exact = all(np.array_equal(replay[k].view(np.uint32), baked[k].view(np.uint32))
                for k in ("joints", "blend_shapes", "animated_maps"))
    if error == 0:
        exact = exact and np.array_equal(unpack(packed_baked).frames().view(np.uint32), curves.view(np.uint32))
        direct = bake_clip(rig, clip, lod=0)
        exact = exact and all(np.array_equal(direct[k], baked[k]) for k in ("joints", "blend_shapes"))
    return {"frames": len(take), "control_curves": take.shape[1], "baked_curves": curves.shape[1],
            "control_bytes": len(controls), "baked_bytes": len(packed_baked),
            "baked_float32_bytes": curves.nbytes, "ratio": len(packed_baked) / len(controls),
            "replay_bit_exact": exact, "bake_s": bake_s, "pack_baked_s": pack_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--anim", type=Path, default=ANIM)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rig", action="store_true", help="also measure the rig as the compressor")
    args = ap.parse_args()
    paths = sorted(p for p in args.anim.glob("*.csv") if p.name.startswith(("llf_", "llv_")))
    takes = [read_take(p) for p in paths]
    print(f"{len(takes)} takes, {sum(v.shape[0] for v in takes)} frames, {sum(v.size for v in takes):,} values, "
          f"{sum(v.nbytes for v in takes):,} float32 bytes")
    methods = [("zstd-3", zstd(3), 0.0), ("zstd-19", zstd(19), 0.0),
               ("delta+shuffle+zstd-19", delta_shuffle_zstd(), 0.0),
               ("blosc2 delta+shuffle+zstd-9", blosc2_delta(), 0.0),
               ("numcodecs Delta+Blosc shuffle+zstd-9", numcodecs_delta(), 0.0),
               ("dnaclip lossless", dnaclip(0.0), 0.0), ("dnaclip lossless zstd-19", dnaclip(0.0, 19), 0.0),
               ("quantise E=1e-3 + zstd-19", quantise_zstd(1e-3), 1e-3),
               ("dnaclip E=1e-3", dnaclip(1e-3), 1e-3), ("dnaclip E=1e-3 zstd-19", dnaclip(1e-3, 19), 1e-3)]
    rows = measure(methods, takes, args.repeat)
    print(f"{'method':40s} {'ratio':>7s} {'enc MB/s':>9s} {'dec MB/s':>9s} {'enc Mv/s':>9s} {'dec Mv/s':>9s}")
    for name, r in rows.items():
        print(f"{name:40s} {r['ratio']:7.2f} {r['encode_MBs']:9.1f} {r['decode_MBs']:9.1f} "
              f"{r['encode_Mvs']:9.1f} {r['decode_Mvs']:9.1f}")
    lossless, lossy, raw = rows["dnaclip lossless"], rows["dnaclip E=1e-3"], rows["zstd-3"]
    print(f"lossless: dnaclip / delta+shuffle+zstd-19 = {lossless['ratio'] / rows['delta+shuffle+zstd-19']['ratio']:.2f}x "
          f"(goal 2.5x total: {lossless['ratio']:.2f}x); E=1e-3: dnaclip / quantise+zstd-19 = "
          f"{lossy['ratio'] / rows['quantise E=1e-3 + zstd-19']['ratio']:.2f}x (goal 20x total: {lossy['ratio']:.2f}x)")
    for label, r in (("lossless", lossless), ("E=1e-3", lossy)):
        print(f"speed {label}: decode {r['decode_Mvs']:.0f} M values/s (goal 100; {r['decode_MBs'] / raw['decode_MBs']:.2f}x "
              f"zstd-3's decode), encode {r['encode_Mvs']:.1f} M values/s (goal 10; {r['encode_MBs'] / raw['encode_MBs']:.2f}x "
              f"zstd-3's encode), single thread, CPU time")
    if args.rig:
        take = takes[[p.name for p in paths].index("llf_alexdjulin_S07-001.csv")]
        for error in (0.0, 1e-3):
            r = rig_as_compressor(take, error)
            print(f"rig as compressor (E={error:g}): {r['frames']} frames; {r['control_curves']} control curves -> "
                  f"{r['control_bytes']:,} B; {r['baked_curves']} baked curves ({r['baked_float32_bytes']:,} B float32) "
                  f"-> {r['baked_bytes']:,} B; baked/controls = {r['ratio']:.1f}x; replay bit-exact: "
                  f"{r['replay_bit_exact']} (bake {r['bake_s']:.1f} s, pack baked {r['pack_baked_s']:.1f} s)")


if __name__ == "__main__":
    main()
