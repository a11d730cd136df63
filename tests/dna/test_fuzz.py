"""Fuzzing the binary reader, and property tests of the writer.

(a) Seeded byte mutations of every small corpus file (bit flips, overwritten counts,
    truncation, splices, index-table edits): reading either succeeds or raises a
    :class:`dnarig.DNAError`; never another exception, never a hang, never a huge
    allocation (checked under ``RLIMIT_AS`` in a child process). A file that reads is also
    validated and written back, and the written bytes read and write back identically.
(b) Hypothesis builds random DNAs straight from the codecs of the data model and checks
    that write -> read -> write is byte-identical at every version 2.1 .. 2.8 that holds
    their layers.

``DNARIG_FUZZ_CASES`` (default 120) sets the mutations per file; ``DNARIG_FUZZ_SEED`` the seed.
"""

from __future__ import annotations

import json
import os
import random
import signal
import struct
import subprocess
import sys
import threading
import time
import traceback
import warnings
import zlib
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import dnarig
from support.reference_view import corpus_dir
from dnarig.dna import codecs
from dnarig.dna.binary import BY_TAG, SELECTIONS, read_binary, synthesize_pose_controls, write_binary
from dnarig.dna.model import (DNA, Behavior, Definition, Descriptor, FileVersion, Geometry, JointBehaviorMetadata,
                          MachineLearnedBehavior, RBFBehavior, RBFPoseControls, TwistSwingBehavior)

CORPUS = corpus_dir()
if not (CORPUS / "manifest.json").exists():
    raise RuntimeError(f"conformance corpus not found at {CORPUS} (set DNARIG_CONFORMANCE)")

CASES = int(os.environ.get("DNARIG_FUZZ_CASES", "120"))
SEED = int(os.environ.get("DNARIG_FUZZ_SEED", "20240611"))
BIG = "metahuman_scale_behavior.dna"
PREFIX = 16 * 1024  # the large file is fuzzed through its first bytes only
#: a single read taking this many CPU seconds counts as a hang (CPU time, so that a loaded machine
#: does not pass for a hang: a loop that never ends burns CPU all the same)
CASE_SECONDS = 5.0


def _small_files() -> list[str]:
    """Every corpus DNA except the large one, without byte-identical duplicates."""
    seen, names = set(), []
    for p in sorted(CORPUS.glob("*.dna")) + sorted(CORPUS.glob("fixtures/*.dna")):
        name = p.relative_to(CORPUS).as_posix()
        digest = zlib.crc32(p.read_bytes()) if name != BIG else None
        if name == BIG or digest in seen:
            continue
        seen.add(digest)
        names.append(name)
    return names


SMALL = _small_files()
SELECTION_NAMES = sorted(SELECTIONS)


# ------------------------------------------------------------------------------------ mutations

_HUGE_U32 = (0xFFFFFFFF, 0xFFFFFFFE, 0x80000000, 0x7FFFFFFF, 0x10000000, 0x00FFFFFF, 0x00010000, 0xDEADBEEF)
_EDGE_U16 = (0xFFFF, 0xFFFE, 0x8000, 0x0100, 34, 33, 9, 1, 0)


def _layer_index(data: bytes) -> list[int]:
    """Positions of the 16-byte index entries of a 2.2+ file (empty for 2.1 or garbage)."""
    if len(data) < 11 or data[5:7] == b"\x00\x01":
        return []
    (n,) = struct.unpack_from(">I", data, 7)
    return [11 + 16 * i for i in range(n) if 11 + 16 * (i + 1) <= len(data)][:64]


def mutate(rng: random.Random, data: bytes, donors: list[bytes]) -> tuple[bytes, str]:
    """One random mutation of ``data``; returns the bytes and a description to reproduce it."""
    b = bytearray(data)
    n = len(b)
    kind = rng.choice(("flip", "byte", "huge_u32", "count", "count", "u16", "truncate", "splice", "delete",
                       "duplicate", "index", "index"))
    if kind == "flip":
        spots = [rng.randrange(n) for _ in range(rng.randint(1, 8))]
        for i in spots:
            b[i] ^= 1 << rng.randrange(8)
        return bytes(b), f"flip bits at {spots}"
    if kind == "byte":
        spots = [(rng.randrange(n), rng.randrange(256)) for _ in range(rng.randint(1, 4))]
        for i, v in spots:
            b[i] = v
        return bytes(b), f"set bytes {spots}"
    if kind == "huge_u32":
        i, v = rng.randrange(n - 3), rng.choice(_HUGE_U32)
        struct.pack_into(">I", b, i, v)
        return bytes(b), f"u32 at {i} = {v:#x}"
    if kind == "count":  # a plausible length prefix, made huge or off by a little
        for _ in range(64):
            i = rng.randrange(7, n - 3)
            (old,) = struct.unpack_from(">I", b, i)
            if 0 < old < 4096:
                break
        v = rng.choice((old + 1, old - 1, old * 2, old + 1000, 0, 0xFFFFFFFF, 0x3FFFFFFF, n))
        struct.pack_into(">I", b, i, v & 0xFFFFFFFF)
        return bytes(b), f"count u32 at {i}: {old} -> {v & 0xFFFFFFFF}"
    if kind == "u16":
        i, v = rng.randrange(n - 1), rng.choice(_EDGE_U16)
        struct.pack_into(">H", b, i, v)
        return bytes(b), f"u16 at {i} = {v}"
    if kind == "truncate":
        cut = rng.randrange(n)
        return bytes(b[:cut]), f"truncate at {cut}"
    if kind in ("splice", "duplicate"):
        donor = rng.choice(donors) if kind == "splice" else data
        i = rng.randrange(len(donor))
        j = min(len(donor), i + rng.randint(1, 256))
        at = rng.randrange(n)
        if rng.random() < 0.5:  # insert
            return bytes(b[:at] + donor[i:j] + b[at:]), f"{kind}: insert [{i}:{j}] at {at}"
        b[at:at + (j - i)] = donor[i:j]  # overwrite, keeping the length
        return bytes(b[:n]), f"{kind}: overwrite at {at} with [{i}:{j}]"
    if kind == "delete":
        i = rng.randrange(n)
        j = min(n, i + rng.randint(1, 64))
        return bytes(b[:i] + b[j:]), f"delete [{i}:{j}]"
    entries = _layer_index(data)
    if not entries:  # 2.1: corrupt a section offset instead
        k = rng.randrange(8)
        v = rng.choice((0, 3, n - 1, n, n + 1, 0xFFFFFFFF, rng.randrange(n)))
        struct.pack_into(">I", b, 7 + 4 * k, v)
        return bytes(b), f"section {k} = {v}"
    e = rng.choice(entries)
    what = rng.choice(("id", "version", "offset", "size", "swap", "copy"))
    if what in ("swap", "copy"):
        f = rng.choice(entries)
        src, dst = bytes(b[f:f + 16]), bytes(b[e:e + 16])
        b[e:e + 16] = src
        if what == "swap":
            b[f:f + 16] = dst
        return bytes(b), f"index {what} entries at {e} and {f}"
    field = ("id", "version", "offset", "size").index(what)
    (old,) = struct.unpack_from(">I", b, e + 4 * field)
    v = rng.choice((0, 1, old + 1, old - 1, n, n - old, 0xFFFFFFFF, 0x00010002, rng.randrange(1 << 32)))
    struct.pack_into(">I", b, e + 4 * field, v & 0xFFFFFFFF)
    return bytes(b), f"index entry at {e}: {what} {old} -> {v & 0xFFFFFFFF}"


# ------------------------------------------------------------------------------------ one fuzz case

class _Hang(Exception):
    pass


def _alarm(signum, frame):  # pragma: no cover - only runs when a case hangs
    raise _Hang(f"no result after {CASE_SECONDS} CPU s")


def check_case(data: bytes, layers: str, unknown: str, via_file: Optional[Path] = None,
               deep: bool = True) -> tuple[bool, Optional[str]]:
    """Read ``data`` with :func:`dnarig.read` (from ``via_file`` when given).
    Return whether it read, and a description of what went wrong (or None). ``deep``: also
    validate a DNA that reads, and write it back."""
    use_alarm = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if use_alarm:
        previous = signal.signal(signal.SIGPROF, _alarm)
        signal.setitimer(signal.ITIMER_PROF, CASE_SECONDS)
    start = time.process_time()
    try:
        if via_file is not None:
            via_file.write_bytes(data)
            dna = dnarig.read(via_file, layers=layers, unknown_layers=unknown)
        else:
            dna = dnarig.read(data, layers=layers, unknown_layers=unknown)
    except dnarig.DNAError as e:
        if isinstance(e, dnarig.DNAFormatError) and e.offset is None and not e.field:
            return False, f"{type(e).__name__} that says neither offset nor field: {e}"
        return False, None
    except _Hang as e:
        return False, f"hang: {e}"
    except BaseException as e:  # noqa: BLE001 - this is what the fuzzer looks for
        return False, f"{type(e).__name__}: {e}\n{''.join(traceback.format_tb(e.__traceback__)[-3:])}"
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_PROF, 0)
            signal.signal(signal.SIGPROF, previous)
    elapsed = time.process_time() - start
    if elapsed > CASE_SECONDS:
        return True, f"slow: {elapsed:.2f} s"
    if not deep:
        return True, None
    try:  # a DNA that reads can be validated, written, and written back identically
        problems = dnarig.validate(dna)
        broken = [p for p in problems if "cannot be checked" in p]
        if broken or not all(isinstance(p, str) for p in problems):
            return True, f"validate: {broken[:2]}"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", dnarig.DNAWarning)
            first = write_binary(dna)
            again = write_binary(read_binary(first))
        if again != first:
            return True, "write -> read -> write is not byte-identical"
    except BaseException as e:  # noqa: BLE001
        trace = "".join(traceback.format_tb(e.__traceback__)[-3:])
        return True, f"after a successful read: {type(e).__name__}: {e}\n{trace}"
    return True, None


def fuzz_file(name: str, cases: int, seed: int, tmp: Optional[Path] = None,
              prefix: Optional[int] = None) -> tuple[int, list[str]]:
    """Run ``cases`` seeded mutations of one corpus file; return (reads that succeeded, failures).

    Reads go through :func:`dnarig.read` (one in twenty from a file in ``tmp``)."""
    data = (CORPUS / name).read_bytes()
    if prefix is not None:
        data = data[:prefix]
    donors = [data, (CORPUS / "tiny.dna").read_bytes(), (CORPUS / "fixtures" / "fx_v21.dna").read_bytes()]
    rng = random.Random(seed ^ zlib.crc32(name.encode()))
    failures, succeeded = [], 0
    for k in range(cases):
        mutated, how = mutate(rng, data, donors)
        layers = rng.choice(SELECTION_NAMES) if rng.random() < 0.5 else "all"
        unknown = "ignore" if rng.random() < 0.2 else "preserve"
        via = tmp / "case.dna" if tmp is not None and rng.random() < 0.05 else None
        read, problem = check_case(mutated, layers, unknown, via)
        succeeded += read
        if problem is not None:
            failures.append(f"{name} case {k} ({how}; layers={layers}, unknown={unknown}): {problem}")
    return succeeded, failures


# ------------------------------------------------------------------------------------ (a) tests

@pytest.mark.parametrize("name", SMALL)
def test_mutated_corpus_file(name: str, tmp_path: Path) -> None:
    cases = CASES // 3 if name == "medium.dna" else CASES
    succeeded, failures = fuzz_file(name, cases, SEED, tmp_path)
    assert not failures, "\n".join(failures[:5])
    assert 0 < succeeded < cases  # mutations hit parsed bytes, and not only fatally


def test_mutated_prefix_of_large_file(tmp_path: Path) -> None:
    """The 8 MB file through its first bytes: every cut is malformed, and stays an error."""
    succeeded, failures = fuzz_file(BIG, CASES, SEED, tmp_path, prefix=PREFIX)
    assert not failures, "\n".join(failures[:5])
    assert succeeded == 0


def test_every_count_made_huge_in_tiny() -> None:
    """Systematic rather than random: every byte position of tiny.dna overwritten with the
    u32 0xFFFFFFFF (so every length prefix of the file is hit)."""
    data = (CORPUS / "tiny.dna").read_bytes()
    failures = []
    for i in range(7, len(data) - 3):
        b = bytearray(data)
        b[i:i + 4] = b"\xff\xff\xff\xff"
        _, problem = check_case(bytes(b), "all", "preserve", None, deep=False)
        if problem:
            failures.append(f"u32 0xFFFFFFFF at {i}: {problem}")
    assert not failures, "\n".join(failures[:5])


_UNDER_RLIMIT = """
import json, resource, sys
sys.path[:0] = [sys.argv[1], sys.argv[1].rsplit('/', 1)[0]]  # test_fuzz, then support
import test_fuzz as fz
config = json.loads(sys.argv[2])
for name in config["names"]:  # untimed: imports and compiled kernels load before the first timed case
    fz.check_case((fz.CORPUS / name).read_bytes(), "all", "preserve")
with open("/proc/self/status") as fh:
    vm = next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmSize:"))
resource.setrlimit(resource.RLIMIT_AS, (vm + (config["limit_mib"] << 20), resource.RLIM_INFINITY))
report = {"cases": 0, "failures": []}
for name in config["names"]:
    ok, failures = fz.fuzz_file(name, config["cases"], config["seed"])
    report["cases"] += config["cases"]
    report["failures"] += failures
print(json.dumps(report))
"""


def fuzz_under_rlimit(names: list[str], cases: int, seed: int, limit_mib: int = 768) -> dict:
    """:func:`fuzz_file` in a child whose address space is capped ``limit_mib`` above its start,
    so that an allocation sized by a corrupted count raises MemoryError instead of swapping."""
    config = dict(names=names, cases=cases, seed=seed, limit_mib=limit_mib)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    result = subprocess.run([sys.executable, "-c", _UNDER_RLIMIT, str(Path(__file__).parent), json.dumps(config)],
                            capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs /proc and RLIMIT_AS")


@linux_only
def test_no_huge_allocation_under_address_space_limit() -> None:
    """The same fuzzing with another seed, under a 768 MiB address-space cap."""
    names = [n for n in SMALL if n != "medium.dna"]
    report = fuzz_under_rlimit(names, max(CASES // 3, 10), SEED + 1)
    assert report["cases"] >= 10 * len(names)
    assert not report["failures"], "\n".join(report["failures"][:5])


@linux_only
def test_ignore_policy_post_processing_is_bounded() -> None:
    """``dnarig.read(..., unknown_layers="ignore")`` on mutated ML/RBF files, under the cap."""
    names = [n for n in SMALL if n.startswith(("ml_ext", "small"))]
    report = fuzz_under_rlimit(names, max(CASES // 2, 10), SEED + 2)
    assert not report["failures"], "\n".join(report["failures"][:5])


def test_mutate_is_reproducible() -> None:
    data = (CORPUS / "tiny.dna").read_bytes()
    a = [mutate(random.Random(7), data, [data]) for _ in range(3)]
    b = [mutate(random.Random(7), data, [data]) for _ in range(3)]
    assert a == b


# ------------------------------------------------------------------------------------ (b) strategies

#: names: any text (unicode, control characters, empty), or arbitrary bytes (invalid UTF-8)
NAMES = st.one_of(st.text(max_size=12),
                  st.binary(max_size=12).map(lambda raw: raw.decode("utf-8", "surrogateescape")))
_MAX = 5  # elements per array / list


def _float32_bits(n: Any) -> st.SearchStrategy:
    """float32 arrays of arbitrary bit patterns (NaN payloads, infinities, subnormals)."""
    return hnp.arrays(np.uint32, n).map(lambda a: a.view(np.float32))


def _scalar(kind: str) -> st.SearchStrategy:
    if kind == "f32":
        return st.floats(width=32)
    if kind == "i32":
        return st.integers(-(1 << 31), (1 << 31) - 1)
    return st.integers(0, {"u8": 0xFF, "u16": 0xFFFF, "u32": 0xFFFFFFFF}[kind])


def codec_strategy(codec: codecs.Codec) -> st.SearchStrategy:
    """Values of any shape the codec can encode, derived from the data model itself."""
    length = st.integers(0, _MAX)
    if isinstance(codec, codecs.Wrapped):
        return codec_strategy(codec.inner)
    if isinstance(codec, codecs.Scalar):
        return _scalar(codec.kind)
    if isinstance(codec, codecs.Str):
        return NAMES
    if isinstance(codec, codecs.NumArray):
        if codec.native.kind == "f":
            return _float32_bits(length)
        return hnp.arrays(codec.native, length)
    if isinstance(codec, codecs.Columns):
        return length.flatmap(lambda n: _float32_bits((n, len(codec.keys))))
    if isinstance(codec, codecs.StructArray):
        return length.flatmap(lambda n: hnp.arrays(np.uint16, (n, len(codec.keys))))
    if isinstance(codec, codecs.Tuple):
        return st.tuples(*[_scalar(codec.elem.kind)] * len(codec.keys))
    if isinstance(codec, codecs.StrPair):
        return st.tuples(NAMES, NAMES)
    if isinstance(codec, codecs.ListOf):
        return st.lists(codec_strategy(codec.elem), max_size=3)
    if isinstance(codec, codecs.Record):
        return record_strategy(codec.cls)
    if isinstance(codec, codecs.RaggedList):
        dtypes = [d.newbyteorder("=") for d in codec.dtypes]
        element = st.tuples(*[(_float32_bits(length) if d.kind == "f" else hnp.arrays(d, length)) for d in dtypes])
        return st.lists(element, max_size=4).map(
            lambda rows: codec.build(*[codecs.Ragged.from_arrays([r[c] for r in rows], d)
                                       for c, d in enumerate(dtypes)]))
    raise TypeError(f"no strategy for {type(codec).__name__}")  # a new codec: extend this test


def record_strategy(cls: type, allowed: Callable[[codecs.FieldSpec], bool] = lambda f: True,
                    overrides: Optional[dict] = None) -> st.SearchStrategy:
    """Instances of a model dataclass; fields not ``allowed`` keep their defaults."""
    fields = {f.name: codec_strategy(f.codec) for f in codecs.field_specs(cls) if allowed(f)}
    fields.update(overrides or {})
    return st.builds(cls, **fields)


_OWNER = {Descriptor: "desc", Definition: "defn", Behavior: "bhvr", Geometry: "geom",
          MachineLearnedBehavior: "mlbh", RBFBehavior: "rbfb", JointBehaviorMetadata: "jbmd",
          TwistSwingBehavior: "twsw"}
_BASE = {"desc", "defn", "bhvr", "geom"}  # held by 2.1 too, as sections


def first_version(cls: type, f: codecs.FieldSpec) -> int:
    """The first 2.x minor version whose files hold this field."""
    tag = f.layer or _OWNER[cls]
    return max(1 if tag in _BASE else BY_TAG[tag].since, f.since)


@st.composite
def dnas(draw: st.DrawFn) -> tuple[DNA, int]:
    """A random DNA holding only what files of version 2.``v`` can hold; returns (dna, v)."""
    v = draw(st.integers(1, 8))

    def layer(cls: type, **overrides: st.SearchStrategy) -> st.SearchStrategy:
        return record_strategy(cls, lambda f: first_version(cls, f) <= v, overrides)

    dna = DNA(descriptor=draw(layer(Descriptor, lod_count=st.integers(0, 33))))  # > 33 is rejected on read
    for attr, cls in (("definition", Definition), ("behavior", Behavior), ("geometry", Geometry),
                      ("ml", MachineLearnedBehavior), ("rbf", RBFBehavior), ("twist_swing", TwistSwingBehavior),
                      ("joint_behavior_metadata", JointBehaviorMetadata)):
        tag = _OWNER[cls]
        if (1 if tag in _BASE else BY_TAG[tag].since) <= v:
            setattr(dna, attr, draw(st.none() | layer(cls)))
    rbf = dna.rbf
    if rbf is not None and rbf.poses:
        if v == 4:  # what a reader makes of a 2.4 file: one synthesised control per pose
            synthesize_pose_controls(dna)
        elif len(rbf.pose_controls) != len(rbf.poses):  # 2.5+: one pose control per pose
            rbf.pose_controls = draw(st.lists(record_strategy(RBFPoseControls), min_size=len(rbf.poses),
                                              max_size=len(rbf.poses)))
    return dna, v


#: CI runs a fixed sequence of examples; DNARIG_HYPOTHESIS_RANDOM=1 explores new ones
_DERANDOMIZE = not os.environ.get("DNARIG_HYPOTHESIS_RANDOM")


@settings(max_examples=int(os.environ.get("DNARIG_HYPOTHESIS_EXAMPLES", "120")), deadline=None,
          derandomize=_DERANDOMIZE, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(dnas())
def test_random_dna_round_trips_at_every_version(case: tuple[DNA, int]) -> None:
    dna, v = case
    for minor in range(v, 9):
        version = FileVersion(2, minor)
        with warnings.catch_warnings():
            warnings.simplefilter("error", dnarig.DNAWarning)  # the version holds every layer
            first = write_binary(dna, version)
        back = read_binary(first)
        assert back.version == version
        assert write_binary(back) == first, f"not byte-identical at {version}"
    # the validator copes with any structure the format can hold
    problems = dnarig.validate(dna)
    assert all(isinstance(p, str) and "cannot be checked" not in p for p in problems)


@settings(max_examples=40, deadline=None, derandomize=_DERANDOMIZE, suppress_health_check=[HealthCheck.too_slow])
@given(dnas(), st.data())
def test_random_dna_truncated_is_an_error(case: tuple[DNA, int], data: st.DataObject) -> None:
    """Every proper prefix of a written DNA of 2.2+ is rejected as malformed (2.1 only may
    lose its unchecked footer)."""
    dna, v = case
    blob = write_binary(dna, FileVersion(2, max(v, 2)))
    cut = data.draw(st.integers(0, len(blob) - 1))
    with pytest.raises(dnarig.DNAFormatError):
        read_binary(blob[:cut])


def test_codec_strategies_cover_the_model() -> None:
    """Every field of every layer has a strategy (a new codec kind fails here first)."""
    for cls in _OWNER:
        for f in codecs.field_specs(cls):
            codec_strategy(f.codec)
