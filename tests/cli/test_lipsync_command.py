"""``dnarig lipsync`` end to end, and the speech part of the demo job."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.io import wavfile
from scipy.signal import resample_poly

from dnarig.cli import main
from dnarig.exchange.clip_files import read_clip
from dnarig.rigs.demo_head import demo_head
from support.speech import SPEECH, frames_of, reference_frames

NAME = "librivox_0880"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_wav_at_44k_stereo_with_transcript(capsys, tmp_path: Path) -> None:
    rate, x = wavfile.read(SPEECH / f"{NAME}.wav")
    stereo = resample_poly(x.astype(np.float64), 441, 160)
    stereo = np.stack([stereo, 0.5 * stereo], axis=1).clip(-32768, 32767).astype(np.int16)
    wavfile.write(tmp_path / "s.wav", 44100, stereo)
    clip_path, vis_path = tmp_path / "c.json", tmp_path / "v.json"
    code, out, _ = run(capsys, "lipsync", str(tmp_path / "s.wav"), "--text-file", str(SPEECH / f"{NAME}.txt"),
                       "--visemes-out", str(vis_path), "-o", str(clip_path), "--json", "--fps", "30")
    summary = json.loads(out)
    assert code == 0 and summary["mode"] == "forced alignment of the transcript"
    clip = read_clip(clip_path)
    assert clip.fps == 30 and clip.frame_count == 90 and set(clip.names) <= set(demo_head().definition.gui_control_names)
    visemes = json.loads(vis_path.read_text())
    assert visemes[0]["start"] == 0 and visemes[-1]["end"] == pytest.approx(2.99, abs=1e-3)
    assert all(a["end"] == b["start"] for a, b in zip(visemes, visemes[1:]))
    n = 299
    assert np.mean(frames_of(visemes, n) == reference_frames(NAME, n)) >= 0.95


def test_phone_timings_instead_of_audio_then_export(capsys, tmp_path: Path) -> None:
    clip_path = tmp_path / "c.csv"
    code, out, _ = run(capsys, "lipsync", "--phones", str(SPEECH / f"{NAME}.phone.json"), "-o", str(clip_path))
    assert code == 0 and "phones from" in out
    clip = read_clip(clip_path)
    assert clip.frame_count == int(2.98 * 60) + 1
    glb = tmp_path / "c.glb"
    code, _, _ = run(capsys, "export", "--anim", str(clip_path), "-o", str(glb), "--lod", "2", "-q")
    assert code == 0 and glb.read_bytes()[:4] == b"glTF"


@pytest.mark.parametrize("name", ["malformed_bad.wav", "malformed_null.wav"])
def test_bad_audio_is_one_line_exit_1(capsys, tmp_path: Path, name: str) -> None:
    code, _, err = run(capsys, "lipsync", str(SPEECH / name), "-o", str(tmp_path / "c.json"))
    assert code == 1 and err.count("\n") == 1 and name in err and not (tmp_path / "c.json").exists()


def test_usage_errors_exit_2(capsys, tmp_path: Path) -> None:
    for argv in (["lipsync", "-o", str(tmp_path / "c.json")],
                 ["lipsync", "a.wav", "--text", "x", "--text-file", "t.txt", "-o", "c.json"],
                 ["lipsync", "--phones", str(SPEECH / f"{NAME}.phone.json"), "-o", str(tmp_path / "c.txt")]):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
    assert "--phones" in capsys.readouterr().err


def test_speech_demo_writes_clip_glb_and_gif(tmp_path: Path) -> None:
    from PIL import Image
    from dnarig.cli.demo import speech_demo
    paths = speech_demo(tmp_path, preview_fps=2.0)
    clip = read_clip(paths["speech_clip"])
    assert clip.fps == 60 and clip.frame_count == 180
    assert paths["speech_wav"].read_bytes() == (SPEECH / f"{NAME}.wav").read_bytes()  # the shipped line
    visemes = json.loads(paths["speech_visemes"].read_text())
    assert "PP" in [v["viseme"] for v in visemes]
    with Image.open(paths["speech_gif"]) as gif:
        assert gif.n_frames == 6 and gif.size == (160, 160)
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), np.int16)
        gif.seek(2)
        assert np.abs(np.asarray(gif.convert("RGB"), np.int16) - first).max() > 30  # the mouth moved
    glb = paths["speech_glb"].read_bytes()
    doc = json.loads(glb[20:20 + int.from_bytes(glb[12:16], "little")])
    times = doc["accessors"][doc["animations"][0]["samplers"][0]["input"]]
    assert times["count"] == 180
