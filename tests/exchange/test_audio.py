"""WAV reading: formats, rates and channels in, mono float32 at 16 kHz out; bad files as AudioError."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.io import wavfile

from dnarig.errors import AudioError
from dnarig.exchange.audio import read_audio
from support.speech import SPEECH


@pytest.mark.parametrize("name", ["awful", "bad", "evil", "null"])
def test_malformed_pocketsphinx_files_give_one_audio_error_naming_the_file(name: str) -> None:
    path = SPEECH / f"malformed_{name}.wav"
    with pytest.raises(AudioError) as e:
        read_audio(path)
    assert e.value.path == str(path) and str(path) in str(e.value)


def test_truncated_non_wav_and_empty_files(tmp_path: Path) -> None:
    good = (SPEECH / "librivox_0880.wav").read_bytes()
    cases = {"truncated.wav": good[:1000], "header_only.wav": good[:30], "text.wav": b"hello, this is no audio\n",
             "empty.wav": b""}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(AudioError, match=name):
            read_audio(tmp_path / name)
    wavfile.write(tmp_path / "zero.wav", 22050, np.zeros((0, 2), np.int16))
    with pytest.raises(AudioError, match="no audio samples"):
        read_audio(tmp_path / "zero.wav")


def _tone(rate: int, seconds: float, freq: float, amp: float) -> np.ndarray:
    t = np.arange(int(rate * seconds)) / rate
    return amp * np.sin(2 * np.pi * freq * t)


@pytest.mark.parametrize("rate,dtype,channels", [(44100, np.int16, 2), (48000, np.int32, 1), (8000, np.uint8, 1),
                                                  (22050, np.float32, 3), (16000, np.float64, 1)])
def test_any_rate_format_and_channel_count_becomes_mono_16k(tmp_path: Path, rate: int, dtype, channels: int) -> None:
    x = _tone(rate, 0.5, 440.0, 0.5)
    if dtype == np.uint8:
        data = np.round(x * 127 + 128).astype(np.uint8)
    elif np.issubdtype(dtype, np.integer):
        data = np.round(x * np.iinfo(dtype).max).astype(dtype)
    else:
        data = x.astype(dtype)
    if channels > 1:
        data = np.repeat(data[:, None], channels, axis=1)
    wavfile.write(tmp_path / "tone.wav", rate, data)
    audio = read_audio(tmp_path / "tone.wav")
    assert audio.rate == 16000 and audio.samples.dtype == np.float32 and audio.samples.ndim == 1
    assert len(audio.samples) == 8000 and audio.duration == pytest.approx(0.5)
    mid = audio.samples[1000:7000]
    assert np.max(np.abs(mid)) == pytest.approx(0.5, abs=0.01)
    spectrum = np.abs(np.fft.rfft(mid * np.hanning(len(mid))))
    assert np.argmax(spectrum) * 16000 / len(mid) == pytest.approx(440.0, abs=16000 / len(mid))


def test_native_rate_kept_when_asked() -> None:
    audio = read_audio(SPEECH / "librivox_0880.wav", rate=None)
    _, raw = wavfile.read(SPEECH / "librivox_0880.wav")
    assert audio.rate == 16000 and np.array_equal(audio.samples, (raw / 32768.0).astype(np.float32))
