"""Lip sync: the viseme table, coarticulation, and real speech against pocketsphinx's reference
alignment (tests/data/speech, the shortest utterance; recogniser results cached per module)."""

from __future__ import annotations

import numpy as np
import pytest

from dnarig.anim.clip import evaluate_clip
from dnarig.anim.lipsync import (PHONE_TO_VISEME, VISEMES, Spans, labels_at, lipsync, lipsync_from_timings,
                                 pose_controls, viseme_clip, visemes_from_phones)
from dnarig.anim.lipsync import recognizer as recognizer_module
from dnarig.anim.lipsync.coarticulation import blend
from dnarig.anim.lipsync.loudness import jaw_gain
from dnarig.anim.lipsync.recognizer import Recognizer
from dnarig.exchange.audio import read_audio
from support.speech import ISSUE_TABLE, SPEECH, reference_frames

NAME = "librivox_0880"
LIPS = ("CTRL_L_mouth_lipsTogetherU.ty", "CTRL_R_mouth_lipsTogetherU.ty",
        "CTRL_L_mouth_lipsTogetherD.ty", "CTRL_R_mouth_lipsTogetherD.ty")


# ------------------------------------------------------------------------------ the table

def test_phone_table_is_the_issue_table() -> None:
    assert {p: v for p, v in PHONE_TO_VISEME.items()} == ISSUE_TABLE
    assert VISEMES == ("sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou")


def test_hh_takes_the_next_viseme_and_gaps_are_silence() -> None:
    phones = Spans.of([("HH", 0.1, 0.15), ("UW1", 0.15, 0.3), ("HH", 0.5, 0.55), ("HH", 0.55, 0.6), ("AE", 0.6, 0.7),
                       ("HH", 0.8, 0.9)])
    v = visemes_from_phones(phones, 1.0)
    assert v.to_list() == [{"viseme": "sil", "start": 0.0, "end": 0.1}, {"viseme": "ou", "start": 0.1, "end": 0.3},
                           {"viseme": "sil", "start": 0.3, "end": 0.5}, {"viseme": "E", "start": 0.5, "end": 0.7},
                           {"viseme": "sil", "start": 0.7, "end": 1.0}]
    assert list(labels_at(v, np.array([0.05, 0.2, 0.65, 0.99]))) == ["sil", "ou", "E", "sil"]


# ------------------------------------------------------------------------------ coarticulation

def _clip(items, duration=1.0, fps=100.0):
    spans = Spans.of(items)
    return viseme_clip(spans, duration, pose_controls(), fps=fps)


def _col(clip, name):
    return clip.values[:, clip.names.index(name)]


def test_bilabial_closes_the_lips_between_open_vowels_and_anticipates() -> None:
    clip = _clip([("sil", 0, 0.2), ("aa", 0.2, 0.45), ("PP", 0.45, 0.49), ("aa", 0.49, 0.8), ("sil", 0.8, 1.0)])
    lips = _col(clip, LIPS[0])
    assert lips[47] >= 0.5  # mid-closure of a 40 ms /p/ between /a/ vowels (frame 47 = 0.47 s)
    assert lips[30] < 0.05 and lips[65] < 0.05  # open during the vowels
    assert 0.1 < lips[42] < lips[47]  # already closing 30 ms before the /p/ starts
    jaw = _col(clip, "CTRL_C_jaw.ty")
    assert jaw[47] < 0.5 * jaw[30]


def test_weak_consonants_take_their_neighbours_lip_shape() -> None:
    clip = _clip([("sil", 0, 0.2), ("kk", 0.2, 0.28), ("ou", 0.28, 0.6), ("sil", 0.6, 1.0)])
    purse = _col(clip, "CTRL_L_mouth_purseU.ty")
    assert purse[24] > 0.4 * purse[45]  # lips already round during the /k/ of "coo"
    tongue = _col(clip, "CTRL_C_tongue.ty")
    assert tongue[24] > 0.5 and tongue[45] < 0.3  # the tongue does the /k/


def test_silence_is_a_closed_neutral_mouth() -> None:
    clip = _clip([("sil", 0.0, 1.0)])
    assert np.all(clip.values == 0.0)
    result = lipsync(np.zeros(16000, np.float32), 16000, None)
    assert result.visemes.labels == ("sil",) and np.all(result.clip.values == 0.0)


def test_blend_in_chunks_equals_one_pass() -> None:
    rng = np.random.default_rng(0)
    ends = np.cumsum(rng.uniform(0.03, 0.2, 80))
    starts = np.concatenate([[0.0], ends[:-1]])
    targets = rng.uniform(0, 1, (80, 5))
    a = rng.uniform(0.5, 20, 80)
    rb, ra = rng.uniform(10, 40, 80), rng.uniform(10, 60, 80)
    t = np.arange(0, ends[-1], 1 / 60)
    one = blend(t, starts, ends, targets, a, rb, ra, chunk=100000)
    many = blend(t, starts, ends, targets, a, rb, ra, chunk=7)
    assert np.allclose(one, many, atol=1e-9)
    # the dominance-weighted mean of targets stays in their range
    assert one.min() >= 0 and one.max() <= 1


def test_jaw_follows_loudness() -> None:
    t = np.arange(32000) / 16000
    x = np.sin(2 * np.pi * 200 * t) * np.where(t < 1.0, 0.5, 0.05)  # second half 20 dB quieter
    g = jaw_gain(x, 16000, np.array([0.5, 1.5]))
    assert g[0] == pytest.approx(1.0, abs=0.02) and g[1] == pytest.approx(0.35 + 0.65 * (1 - 20 / 30), abs=0.02)


# ------------------------------------------------------------------------------ real speech

@pytest.fixture(scope="module")
def speech():
    audio = read_audio(SPEECH / f"{NAME}.wav")
    text = (SPEECH / f"{NAME}.txt").read_text()
    rec = Recognizer()
    return audio, text, rec, {}


def _cached(speech, key, make):
    if key not in speech[3]:
        speech[3][key] = make()
    return speech[3][key]


def _agreement(result, duration) -> float:
    n = int(duration * 100)
    t = (np.arange(n) + 0.5) / 100
    return float(np.mean(labels_at(result.visemes, t) == reference_frames(NAME, n)))


def test_forced_alignment_agrees_with_the_reference(speech) -> None:
    audio, text, rec, _ = speech
    result = _cached(speech, "text", lambda: lipsync(audio.samples, audio.rate, text, recognizer=rec))
    assert _agreement(result, audio.duration) >= 0.95
    assert result.visemes.start[0] == 0 and result.visemes.end[-1] == pytest.approx(audio.duration)
    assert np.array_equal(result.visemes.start[1:], result.visemes.end[:-1])  # no gaps
    assert result.clip.fps == 60 and result.clip.frame_count == int(audio.duration * 60) + 1


def test_lips_close_at_every_bilabial(speech) -> None:
    audio, text, rec, _ = speech
    result = _cached(speech, "text", lambda: lipsync(audio.samples, audio.rate, text, recognizer=rec))
    from support.speech import reference_phones
    bilabials = [(s, e) for p, s, e in reference_phones(NAME) if p in ("P", "B", "M")]
    assert len(bilabials) == 2  # disPosed, Man
    closed = result.clip.values[:, [result.clip.names.index(n) for n in LIPS]].min(axis=1)
    for s, e in bilabials:
        k0, k1 = int(np.floor((s - 1 / 60) * 60)), int(np.ceil((e + 1 / 60) * 60))
        assert closed[k0:k1 + 1].max() >= 0.5
        assert any(v == "PP" and vs < e + 1 / 60 and ve > s - 1 / 60
                   for v, vs, ve in zip(result.visemes.labels, result.visemes.start, result.visemes.end))


def test_recognition_without_transcript(speech) -> None:
    audio, _, rec, _ = speech
    result = _cached(speech, "none", lambda: lipsync(audio.samples, audio.rate, None, recognizer=rec))
    assert _agreement(result, audio.duration) >= 0.80


def test_noise_at_10_db_still_gives_a_clip(speech) -> None:
    audio, text, rec, _ = speech
    x = audio.samples.astype(np.float64)
    noise = np.random.default_rng(10).standard_normal(len(x)) * np.sqrt(np.mean(x ** 2) / 10)
    result = lipsync((x + noise).astype(np.float32), audio.rate, text, recognizer=rec)
    assert _agreement(result, audio.duration) >= 0.60


def test_long_audio_is_aligned_in_pieces(speech, monkeypatch) -> None:
    audio, text, rec, _ = speech
    monkeypatch.setattr(recognizer_module, "CHUNK_SECONDS", 1.2)
    pcm = np.clip(np.round(audio.samples * 32768), -32768, 32767).astype(np.int16)
    pieces = rec._word_chunks(pcm, text.split())
    assert len(pieces) >= 2 and pieces[0][0] == 0 and pieces[-1][1] == len(pcm)
    assert [w for p in pieces for w in p[2]] == text.split()
    result = lipsync(audio.samples, audio.rate, text, recognizer=rec)
    assert _agreement(result, audio.duration) >= 0.90


def test_timings_drive_the_synthetic_metahuman_head_and_the_demo_head(speech) -> None:
    from dnarig.rig.rig import Rig
    from dnarig.rigs.demo_head import demo_head
    from dnarig.rigs.synth import synthesize
    from support.speech import reference_phones
    phones = Spans.of(reference_phones(NAME))
    metahuman = Rig(synthesize("metahuman-head", seed=0))
    result = lipsync_from_timings(phones, controls=metahuman.gui_names)
    assert set(result.clip.names) == set(pose_controls())  # the synthetic head has every control
    out = evaluate_clip(metahuman, result.clip)
    assert out.raw.shape[0] == result.clip.frame_count and np.ptp(out.raw, axis=0).max() > 0.3
    demo = Rig(demo_head())
    small = lipsync_from_timings(phones, controls=demo.gui_names)
    assert "CTRL_C_jaw.ty" in small.clip.names and set(small.clip.names) <= set(demo.gui_names)
    jaw = evaluate_clip(demo, small.clip).raw[:, list(demo.raw_names).index("CTRL_expressions.jawOpen")]
    assert jaw.max() > 0.3 and jaw[0] < 0.05  # nearly shut in the leading 0.21 s pause


def test_ipa_tokens_map_to_arpabet() -> None:
    from dnarig.anim.lipsync.ipa import ipa_to_arpabet, word_to_arpabet
    assert [ipa_to_arpabet(t) for t in ("kʰ", "t͡ʃ", "oʊ", "ɝ", "d̪", "ː", "ja")] == [
        ["K"], ["CH"], ["OW"], ["ER"], ["D"], [], ["Y", "AA"]]
    assert word_to_arpabet("d æ ʃ w ʊ d".split()) == ["D", "AE", "SH", "W", "UH", "D"]


def test_words_outside_the_dictionary_get_a_pronunciation(speech) -> None:
    _, _, rec, _ = speech
    assert rec._dictionary_word("disposed") == "disposed"
    word = rec._dictionary_word("blorptastic")
    assert word.startswith("ps_") and word.split("_")[1:3] == ["b", "l"]


def test_long_audio_without_transcript_is_cut_in_pauses(monkeypatch) -> None:
    from dnarig.anim.lipsync.recognizer import _pause_cuts
    monkeypatch.setattr(recognizer_module, "CHUNK_SECONDS", 2.0)
    rng = np.random.default_rng(1)
    pcm = (rng.standard_normal(16000 * 5) * 3000).astype(np.int16)
    pcm[int(1.50 * 16000):int(1.62 * 16000)] = 0  # pauses at 1.50-1.62 s and 3.30-3.40 s
    pcm[int(3.30 * 16000):int(3.40 * 16000)] = 0
    cuts = _pause_cuts(pcm)
    assert cuts[0][0] == 0 and cuts[-1][1] == len(pcm) and all(a[1] == b[0] for a, b in zip(cuts, cuts[1:]))
    assert 1.50 * 16000 < cuts[0][1] < 1.62 * 16000 and 3.30 * 16000 < cuts[1][1] < 3.40 * 16000
