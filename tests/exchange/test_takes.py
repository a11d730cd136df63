"""Performance-take readers on the 11 real takes of tests/data/anim (facts from their SOURCES.md)
and on small hand-written files of the formats no real take was found for."""

from __future__ import annotations

import gzip
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from dnarig.errors import ClipError, PacketError
from dnarig.exchange import read_take
from dnarig.exchange.takes import FORMATS, sniff
from dnarig.exchange.takes.livelinkface import PACKET_CHANNELS, decode_packet

DATA = Path(__file__).resolve().parents[1] / "data" / "anim"

# file: (format, rows, valid rows, nominal fps, seconds first to last row) from SOURCES.md
TAKES = {
    "llf_alexdjulin_S07-001.csv.gz": ("livelinkface", 2028, 2028, 30.0, 67.6),
    "llf_alexdjulin_S88-001.csv.gz": ("livelinkface", 1939, 1662, 30.0, 64.7),
    "llf_alexdjulin_apfel.csv.gz": ("livelinkface", 1926, 1891, 30.0, 64.2),
    "llf_alexdjulin_facial.csv.gz": ("livelinkface", 1913, 1913, 30.0, 63.8),
    "llf_alexdjulin_alex_rom_3.csv.gz": ("livelinkface", 4030, 4030, 30.0, 134.4),
    "llf_alexdjulin_alex_rom_4.csv.gz": ("livelinkface", 3809, 3809, 30.0, 127.0),
    "llf_jmtechart_MySlate_3_Jason_Millers_iPhone.csv.gz": ("livelinkface", 328, 328, 59.94, 5.5),
    "llv_dao.gesichter": ("llv", 180, 180, 60.0, 3.1),
    "llv_dao_decoded.csv.gz": ("livelinkface", 180, 180, 59.94, 3.1),
    "aus_pyfeat_OpenFace_Test.csv.gz": ("openface", 100, 100, 30.0, 3.3),
    "aus_pyfeat_news_sample.csv.gz": ("pyfeat", 477, 477, 15.0, None),
}


@pytest.fixture(scope="module")
def takes():
    return {name: read_take(DATA / name) for name in TAKES}


@pytest.mark.parametrize("name", sorted(TAKES))
def test_every_real_take_imports(takes, name):
    fmt, rows, valid, fps, seconds = TAKES[name]
    take = takes[name]
    assert take.source == fmt
    assert take.frame_count == rows and int(take.valid.sum()) == valid
    assert take.fps == pytest.approx(fps, abs=0.01)
    if seconds is not None:
        assert take.duration == pytest.approx(seconds, abs=0.05)
    assert np.isnan(take.values[~take.valid]).all() and np.isfinite(take.values[take.valid]).all()
    assert sniff(gzip.decompress((DATA / name).read_bytes())) == fmt  # every file here is gzip


def test_livelinkface_timecodes_count_frames_at_a_60_fps_base(takes):
    s07 = takes["llf_alexdjulin_S07-001.csv.gz"]
    # first rows 12:27:47:47.169, :49.16x ... -> steps of 2/60 s, not 2/30 s nor 2/100 s
    assert np.median(np.diff(s07.times)) == pytest.approx(1 / 30, abs=1e-6)
    assert s07.meta["timecode_start"] == pytest.approx(12 * 3600 + 27 * 60 + 47 + 47.169 / 60, abs=1e-9)
    jm = takes["llf_jmtechart_MySlate_3_Jason_Millers_iPhone.csv.gz"]
    assert np.median(np.diff(jm.times)) == pytest.approx(1.001 / 60, abs=1e-6)


def test_dropouts_are_kept_as_invalid_frames_and_values_above_one_survive(takes):
    s88 = takes["llf_alexdjulin_S88-001.csv.gz"]
    assert int((~s88.valid).sum()) == 277
    apfel = takes["llf_alexdjulin_apfel.csv.gz"]
    assert int((~apfel.valid).sum()) == 35
    assert np.nanmax(apfel.values[:, :52]) == pytest.approx(1.076, abs=5e-4)  # not clamped to 1
    assert np.nanmin(apfel.values[:, :52]) == 0.0


def test_head_rotation_is_off_in_the_csv_takes_and_animated_in_the_packets(takes):
    for name in ("llf_alexdjulin_S07-001.csv.gz", "llf_alexdjulin_alex_rom_3.csv.gz"):
        take = takes[name]
        for c in ("headYaw", "headPitch", "headRoll"):
            assert np.nanmax(np.abs(take.curve(c))) == 0.0
        assert np.nanmax(np.abs(take.curve("leftEyeYaw"))) > 0.1
    dao = takes["llv_dao.gesichter"]
    assert np.ptp(dao.curve("headRoll")) > 0.5 and np.ptp(dao.curve("headYaw")) > 0.3


def test_packets_and_their_decoded_csv_agree_by_name_despite_the_column_order(takes):
    packets, csv = takes["llv_dao.gesichter"], takes["llv_dao_decoded.csv.gz"]
    assert PACKET_CHANNELS.index("JawLeft") < PACKET_CHANNELS.index("JawRight")
    header = gzip.decompress((DATA / "llv_dao_decoded.csv.gz").read_bytes()).split(b"\n", 1)[0].decode()
    assert header.index("JawRight") < header.index("JawLeft")  # the CSV order is the other way round
    assert set(packets.names) == set(csv.names)
    for name in packets.names:
        np.testing.assert_allclose(packets.curve(name), csv.curve(name), atol=1e-7, err_msg=name)
    assert np.ptp(packets.curve("mouthLeft")) > 0.5  # a curve that moves, so the check has teeth


def test_resampling_fills_dropouts_and_gaps_never_with_zeros(takes):
    s88 = takes["llf_alexdjulin_S88-001.csv.gz"]
    out = s88.resample(30.0)
    assert out.frame_count == int(np.floor(s88.duration * 30 + 1e-6)) + 1 == 1941
    np.testing.assert_allclose(out.times, np.arange(out.frame_count) / 30)
    k = int(np.argmax(~s88.valid))  # the first dropout row, and the valid rows around it
    before, after = k - 1, k + int(np.argmax(s88.valid[k:]))
    t = (out.times > s88.times[before]) & (out.times < s88.times[after])
    assert t.sum() >= 5 and out.meta["filled"][t].all()
    a, b = s88.values[before].astype(np.float64), s88.values[after].astype(np.float64)
    w = (out.times[t] - s88.times[before]) / (s88.times[after] - s88.times[before])
    np.testing.assert_allclose(out.values[t], a + w[:, None] * (b - a), atol=1e-6)
    held = s88.resample(30.0, fill="hold")
    np.testing.assert_array_equal(held.values[t], np.broadcast_to(s88.values[before], held.values[t].shape))
    assert np.isfinite(out.values).all() and np.isfinite(held.values).all()


def test_openface_intensities_are_scaled_to_unit_range_and_its_millisecond_stamps_replaced(takes):
    of = takes["aus_pyfeat_OpenFace_Test.csv.gz"]
    assert of.names[:3] == ("AU01", "AU02", "AU04") and len(of.names) == 17
    assert of.curve("AU01")[0] == pytest.approx(0.6773 / 5)
    assert "1 ms" in of.meta["time"] or "0.001" in of.meta["time"]
    assert of.fps == 30.0


def test_pyfeat_clips_are_read_end_to_end(takes):
    pf = takes["aus_pyfeat_news_sample.csv.gz"]
    assert len(pf.meta["clips"]) == 20 and pf.meta["clips"][0] == ("001", 0)
    assert "AU01" in pf.names and "jawOpen" in pf.names and len(pf.names) == 20 + 51
    assert (np.diff(pf.times) > 0).all()


# ------------------------------------------------------------------ hand-written formats

def _a2f(frames=3):
    names = ["eyeBlinkLeft", "jawOpen", "mouthSmile_L"]
    return {"exportFps": 30, "numPoses": 3, "numFrames": frames, "facsNames": names,
            "weightMat": [[0.1 * k, 0.2 * k, 0.05] for k in range(frames)]}


def test_audio2face_json(tmp_path):
    path = tmp_path / "a2f.json"
    path.write_text(json.dumps(_a2f()))
    take = read_take(path)
    assert take.source == "a2f" and take.names == ("eyeBlinkLeft", "jawOpen", "mouthSmileLeft")
    np.testing.assert_allclose(take.times, [0, 1 / 30, 2 / 30])
    np.testing.assert_allclose(take.curve("jawOpen"), [0, 0.2, 0.4], atol=1e-7)
    bad = dict(_a2f(), numFrames=7)
    path.write_text(json.dumps(bad))
    with pytest.raises(ClipError, match="numFrames"):
        read_take(path)


def test_arkit_csv_and_json(tmp_path):
    csv = tmp_path / "mediapipe.csv"
    csv.write_text("time,JawOpen,eyeBlink_R,score\n0.0,0.1,0.2,9\n0.05,0.3,,9\n0.1,0.5,0.6,9\n")
    take = read_take(csv)
    assert take.source == "arkit" and take.names == ("jawOpen", "eyeBlinkRight")
    assert take.fps == 20.0 and take.valid.tolist() == [True, False, True]
    frames = tmp_path / "frames.json"
    frames.write_text(json.dumps({"fps": 60, "frames": [{"jawOpen": 0.1}, {"jawOpen": None}, {"jawOpen": 0.3}]}))
    t2 = read_take(frames)
    assert t2.fps == 60 and t2.valid.tolist() == [True, False, True]
    curves = tmp_path / "curves.json"
    curves.write_text(json.dumps({"fps": 24, "blendshapes": {"jawOpen": [0, 0.5], "browInnerUp": [1, 0]}}))
    t3 = read_take(curves)
    assert t3.names == ("jawOpen", "browInnerUp") and t3.duration == pytest.approx(1 / 24)


def _packet(values, frame=100, version=6, rate=(60, 1)):
    dev, subj = b"DEV", b"me"
    return (struct.pack(">B", version) + struct.pack(">i", len(dev)) + dev + struct.pack(">i", len(subj)) + subj
            + struct.pack(">ifii", frame, 0.0, *rate) + struct.pack(">B", len(values))
            + struct.pack(f">{len(values)}f", *values))


def test_packet_decoding_and_packet_errors(tmp_path):
    values = np.linspace(0, 1, 61, dtype=np.float32)
    p = decode_packet(_packet(values))
    assert p.frame == 100 and p.rate == 60 and p.names[15] == "jawLeft"
    np.testing.assert_array_equal(p.values, values)
    with pytest.raises(ValueError, match="truncated"):
        decode_packet(_packet(values)[:-3])
    body = [_packet(values, frame=10), _packet(values, frame=9)]
    data = struct.pack(">BI", 6, 2) + b"".join(struct.pack(">I", len(b)) + b for b in body)
    path = tmp_path / "bad.gesichter"
    path.write_bytes(gzip.compress(data))
    with pytest.raises(PacketError, match="packet 1") as err:
        read_take(path)
    assert err.value.packet == 1 and err.value.column == "frame time"


BAD_CSV = [
    ("Timecode,Count,JawOpen\n", "expected a header"),
    ("Timecode,BlendShapeCount,JawOpen,EyeBlinkLeft\n00:00:00:00.000,61,0.1\n", "row 2.*column 'EyeBlinkLeft'"),
    ("Timecode,BlendShapeCount,JawOpen\n00:00:00:00.000,61,abc\n", "row 2.*column 'JawOpen'"),
    ("Timecode,BlendShapeCount,JawOpen\n00:00:00:02.000,61,0.1\n00:00:00:01.000,61,0.1\n", "row 3.*Timecode"),
    ("Timecode,BlendShapeCount,JawOpen\n00:00:0x:00.000,61,0.1\n", "row 2.*Timecode"),
    ("Timecode,BlendShapeCount,JawOpen\n", "no frames"),
    ("", "zero-length"),
]


@pytest.mark.parametrize("text,message", BAD_CSV)
def test_malformed_livelinkface_csv_names_row_and_column(tmp_path, text, message):
    path = tmp_path / "take.csv"
    path.write_text(text)
    with pytest.raises(ClipError, match=message):
        read_take(path, "livelinkface" if text else "auto")


def test_truncated_gzip_is_a_clip_error(tmp_path):
    data = (DATA / "llf_alexdjulin_S07-001.csv.gz").read_bytes()
    path = tmp_path / "cut.csv.gz"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ClipError, match="gzip"):
        read_take(path)


def test_format_names_are_the_issues():
    assert FORMATS == ("auto", "livelinkface", "llv", "arkit", "a2f", "openface", "pyfeat")
