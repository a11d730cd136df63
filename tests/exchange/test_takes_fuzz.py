"""Property tests: whatever bytes a take reader gets, it returns a Take or raises ClipError, never
anything else (truncations, byte flips, insertions of real takes of every format, and made-up
CSV and JSON)."""

from __future__ import annotations

import gzip
import json
import os
import struct
import tempfile

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dnarig.anim.take import Take
from dnarig.errors import ClipError
from dnarig.exchange import read_take
from test_takes import DATA, _a2f, _packet

_DIR = tempfile.mkdtemp(prefix="dnarig-take-fuzz-")


def _head(name: str, lines: int) -> bytes:
    text = gzip.decompress((DATA / name).read_bytes())
    return b"\n".join(text.split(b"\n")[:lines]) + b"\n"


def _capture() -> bytes:
    values = np.linspace(0, 1, 61, dtype=np.float32)
    body = [_packet(values, frame=f) for f in (10, 11, 13)]
    return struct.pack(">BI", 6, len(body)) + b"".join(struct.pack(">I", len(b)) + b for b in body)


# one small valid file per reader
SEEDS = {
    "livelinkface": _head("llf_alexdjulin_S88-001.csv.gz", 12) + b"16:48:52:29.134,0\n16:48:52:31.134,0\n",
    "llv": _capture(),
    "arkit": b"time,jawOpen,eyeBlink_L\n0,0.1,0.2\n0.033,0.2,\n0.066,0.3,0.1\n",
    "a2f": json.dumps(_a2f()).encode(),
    "openface": _head("aus_pyfeat_OpenFace_Test.csv.gz", 6),
    "pyfeat": _head("aus_pyfeat_news_sample.csv.gz", 8),
}
SEEDS["arkit.json"] = json.dumps({"fps": 30, "curves": {"jawOpen": [0, 0.5, None], "mouthSmileLeft": [1, 0, 0]}}
                                 ).encode()


def _read(data: bytes, fmt: str, gz: bool = False) -> None:
    path = os.path.join(_DIR, "take.gz" if gz else "take.dat")
    with open(path, "wb") as f:
        f.write(gzip.compress(data) if gz else data)
    try:
        take = read_take(path, fmt)
    except ClipError as exc:
        assert str(exc)
        return
    assert isinstance(take, Take) and take.frame_count >= 1
    take.resample()  # a take that reads also resamples


def test_the_seeds_read():
    for fmt, data in SEEDS.items():
        take = read_take(_write(data), fmt.split(".")[0])
        assert take.frame_count >= 3


def _write(data: bytes) -> str:
    path = os.path.join(_DIR, "seed.dat")
    with open(path, "wb") as f:
        f.write(data)
    return path


mutation = st.one_of(
    st.tuples(st.just("cut"), st.floats(0, 1)),
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(0, 255)),
    st.tuples(st.just("insert"), st.floats(0, 1), st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("insert"), st.floats(0, 1), st.sampled_from([b",", b"\n", b":", b"-", b"nan", b"1e999", b'"'])),
)


def _mutate(data: bytes, steps: list) -> bytes:
    for step in steps:
        at = int(step[1] * len(data))
        if step[0] == "cut":
            data = data[:at]
        elif step[0] == "flip":
            data = data[:at] + bytes([step[2]]) + data[at + 1:]
        else:
            data = data[:at] + step[2] + data[at:]
    return data


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(SEEDS)), st.lists(mutation, min_size=1, max_size=4), st.booleans(), st.booleans())
def test_mutated_takes_raise_only_clip_errors(name, steps, gz, auto):
    _read(_mutate(SEEDS[name], steps), "auto" if auto else name.split(".")[0], gz)


cell = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=6),
                 st.sampled_from(["", "0", "1", "-0.5", "00:00:01:02.5"]))


@settings(max_examples=120, deadline=None)
@given(st.sampled_from(["Timecode,BlendShapeCount,JawOpen,EyeBlinkLeft", "time,jawOpen,browInnerUp",
                        "frame,timestamp,confidence,success,AU01_r,AU12_r", "frame,AU01,AU12,jawOpen"]),
       st.lists(st.lists(cell, min_size=0, max_size=6), min_size=0, max_size=6),
       st.sampled_from(["auto", "livelinkface", "arkit", "openface", "pyfeat"]))
def test_made_up_csv_raises_only_clip_errors(header, rows, fmt):
    text = header + "\n" + "\n".join(",".join(r) for r in rows)
    _read(text.encode("utf-8", "surrogatepass"), fmt)


json_value = st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
                          lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
                              st.sampled_from(["fps", "jawOpen", "facsNames", "weightMat", "frames", "curves",
                                               "numFrames", "exportFps", "time"]), inner, max_size=4),
                          max_leaves=12)


@settings(max_examples=120, deadline=None)
@given(json_value, st.sampled_from(["auto", "arkit", "a2f"]))
def test_made_up_json_raises_only_clip_errors(doc, fmt):
    _read(json.dumps(doc).encode(), fmt)
