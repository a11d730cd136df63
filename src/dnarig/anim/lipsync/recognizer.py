"""Phones from speech with pocketsphinx: forced alignment of a transcript, and recognition
without one.

* **With a transcript**, pocketsphinx aligns the words (a first pass over a linear grammar of
  the words, optional silences between them and every dictionary pronunciation), then the
  phones and their states (a second pass). Words the US-English dictionary lacks get their
  pronunciation from hama's grapheme-to-phoneme model.
* **Without one**, hama's phoneme recogniser (its model ships in its wheel) writes IPA phones
  per word; each word becomes the dictionary word with exactly those phones where there is
  one (so pocketsphinx may pick among its pronunciations), or a new word with those phones;
  pocketsphinx then aligns that pseudo-transcript as above. If every alignment fails, the
  phone loop (pocketsphinx's phone recogniser) gives the phones.

Noise can make an alignment prune away every path ("Failed to set up sub-word alignment"):
the aligner then retries with wider beams before falling back. Audio longer than
:data:`CHUNK_SECONDS` is cut at pauses into pieces of about that length.

Audio goes in as ``(N,)`` int16 PCM at :data:`SAMPLE_RATE`; phones come out as
:class:`~dnarig.anim.lipsync.visemes.Spans` of ARPAbet labels (``SIL`` for silence) in seconds.
"""

from __future__ import annotations

import re
from functools import lru_cache
from typing import Optional, Sequence

import numpy as np

from dnarig.anim.lipsync.ipa import word_to_arpabet
from dnarig.anim.lipsync.visemes import Spans

__all__ = ["SAMPLE_RATE", "FRAME_RATE", "CHUNK_SECONDS", "BEAMS", "Recognizer", "default_recognizer"]

#: the acoustic model's sample rate (Hz) and frame rate (frames per second)
SAMPLE_RATE = 16000
FRAME_RATE = 100
#: longer audio is aligned in pieces of about this many seconds, cut at pauses
CHUNK_SECONDS = 30.0
#: beam ladder for alignment: pocketsphinx's defaults first, then ever wider (beam, wbeam, pbeam)
BEAMS: tuple[Optional[tuple[float, float, float]], ...] = (None, (1e-100, 1e-80, 1e-100), (1e-200, 1e-180, 1e-200))
_HOP = SAMPLE_RATE // FRAME_RATE  # samples per frame
_WORD = re.compile(r"[a-z0-9']+")


class Recognizer:
    """pocketsphinx decoders (one per beam setting, made when first needed) and hama models,
    reused across calls. Not thread-safe: use one per thread."""

    def __init__(self) -> None:
        self._aligners: dict = {}
        self._phone_loop = None
        self._asr = None
        self._g2p = None
        self._by_pronunciation: Optional[dict] = None

    # ------------------------------------------------------------------ models, made lazily

    def _aligner(self, beams: Optional[tuple[float, float, float]]):
        if beams not in self._aligners:
            from pocketsphinx import Decoder
            options = {} if beams is None else dict(zip(("beam", "wbeam", "pbeam"), beams))
            # the settings of `pocketsphinx align` (no language model, no best-path rescoring), with
            # the top 2 Gaussians a frame scored instead of 4: 1.4x faster, agreement with the
            # default alignment 97.2 % of frames (bench_lipsync.py)
            self._aligners[beams] = Decoder(lm=None, bestpath=False, topn=2, loglevel="FATAL", **options)
        return self._aligners[beams]

    def _hama_asr(self):
        if self._asr is None:
            import hama
            self._asr = hama.ASRModel()
        return self._asr

    def _pronunciations(self) -> dict:
        """ARPAbet phone tuple -> a dictionary word with that pronunciation."""
        if self._by_pronunciation is None:
            from pocketsphinx import get_model_path
            table: dict = {}
            with open(get_model_path("en-us/cmudict-en-us.dict"), encoding="utf-8") as fh:
                for line in fh:
                    word, *phones = line.split()
                    table.setdefault(tuple(phones), word.split("(")[0])
            self._by_pronunciation = table
        return self._by_pronunciation

    # ------------------------------------------------------------------ public API

    def align(self, pcm: np.ndarray, text: str, *, progress: bool = False) -> Spans:
        """Phones of ``pcm (N,)`` int16 at 16 kHz saying ``text`` (forced alignment; the phone
        loop if no beam aligns it). Text is lower-cased and stripped of punctuation; an empty
        text gives silence."""
        words = _WORD.findall(text.lower())
        if not words:
            return _silence(len(pcm))
        words = [self._dictionary_word(w) for w in words]
        try:
            if len(pcm) <= CHUNK_SECONDS * SAMPLE_RATE:
                return self._align_words(pcm, words)
            return self._in_chunks(pcm, self._word_chunks(pcm, words), progress)
        except RuntimeError:  # not even the widest beams align it: what the phone loop hears
            return self._phone_loop_phones(pcm)

    def recognize(self, pcm: np.ndarray, *, progress: bool = False) -> Spans:
        """Phones of ``pcm (N,)`` int16 at 16 kHz without a transcript (see the module notes)."""
        pieces = [(a, b, None) for a, b in _pause_cuts(pcm)]
        return self._in_chunks(pcm, pieces, progress)

    # ------------------------------------------------------------------ internals

    def _in_chunks(self, pcm: np.ndarray, pieces: Sequence[tuple[int, int, Optional[list]]],
                   progress: bool) -> Spans:
        """Phones of each ``(first sample, end sample, words or None)`` piece, joined."""
        from tqdm import tqdm
        labels: list = []
        starts: list = []
        ends: list = []
        for a, b, words in tqdm(pieces, desc="lip sync", unit="piece", disable=not progress or len(pieces) < 2):
            piece = pcm[a:b]
            spans = self._align_words(piece, words) if words is not None else self._recognize_piece(piece)
            labels += spans.labels
            starts.append(spans.start + a / SAMPLE_RATE)
            ends.append(spans.end + a / SAMPLE_RATE)
        return Spans(tuple(labels), np.concatenate(starts), np.concatenate(ends))

    def _recognize_piece(self, pcm: np.ndarray) -> Spans:
        result = self._hama_asr().transcribe_waveform(pcm, SAMPLE_RATE)
        words = [self._word_for(word_to_arpabet(w.split())) for w in result.word_phoneme_text.split(" | ")]
        words = [w for w in words if w]
        if not words:
            return _silence(len(pcm))
        try:
            return self._align_words(pcm, words)
        except RuntimeError:
            return self._phone_loop_phones(pcm)

    def _align_words(self, pcm: np.ndarray, words: Sequence[str]) -> Spans:
        """Two-pass alignment of dictionary ``words``, widening the beams until it succeeds;
        raises RuntimeError if even the widest fail."""
        buf = np.ascontiguousarray(pcm, "<i2").tobytes()
        text = " ".join(words)
        for beams in BEAMS:
            decoder = self._aligner(beams)
            decoder.reinit_feat()  # batch CMN and noise estimates start afresh per utterance
            try:
                decoder.set_align_text(text)
                _decode(decoder, buf)
                decoder.set_alignment()
                _decode(decoder, buf)
            except RuntimeError:
                continue
            phones = [(p.name, p.start, p.start + p.duration) for w in decoder.get_alignment() for p in w]
            return Spans.of((n, s / FRAME_RATE, e / FRAME_RATE) for n, s, e in phones)
        raise RuntimeError("pocketsphinx could not align the audio, even with the widest beams")

    def _phone_loop_phones(self, pcm: np.ndarray) -> Spans:
        if self._phone_loop is None:
            from pocketsphinx import Decoder, get_model_path
            self._phone_loop = Decoder(allphone=get_model_path("en-us/en-us-phone.lm.bin"), lm=None,
                                       beam=1e-20, pbeam=1e-20, lw=2.0, loglevel="FATAL")
        self._phone_loop.reinit_feat()
        _decode(self._phone_loop, np.ascontiguousarray(pcm, "<i2").tobytes())
        segs = [(s.word, s.start_frame / FRAME_RATE, (s.end_frame + 1) / FRAME_RATE) for s in self._phone_loop.seg()]
        return Spans.of(segs) if segs else _silence(len(pcm))

    def _dictionary_word(self, word: str) -> str:
        """``word`` if the dictionary has it, else a new word pronounced as hama's G2P says."""
        decoder = self._aligner(None)
        if decoder.lookup_word(word) is not None:
            return word
        if self._g2p is None:
            import hama
            self._g2p = hama.G2PModel()
        phones = word_to_arpabet([a.phoneme for a in self._g2p.predict(word).alignments])
        return self._word_for(phones)

    def _word_for(self, phones: Sequence[str]) -> str:
        """A word pronounced ``phones``: a dictionary word where one matches exactly, else one
        added to every aligner's dictionary; "" for no phones."""
        if not phones:
            return ""
        known = self._pronunciations().get(tuple(phones))
        if known is not None:
            return known
        name = "_".join(("ps",) + tuple(phones)).lower()
        for beams in BEAMS:
            decoder = self._aligner(beams)
            if decoder.lookup_word(name) is None:
                decoder.add_word(name, " ".join(phones), False)
        return name

    def _word_chunks(self, pcm: np.ndarray, words: list) -> list:
        """Long audio with its words: a first word-level alignment over the whole, then pieces
        of about :data:`CHUNK_SECONDS` cut in the pauses (or word boundaries) nearest to each
        multiple of it: ``[(first sample, end sample, words), ...]``."""
        buf = np.ascontiguousarray(pcm, "<i2").tobytes()
        segs = None
        for beams in BEAMS:
            decoder = self._aligner(beams)
            decoder.reinit_feat()
            decoder.set_align_text(" ".join(words))
            _decode(decoder, buf)
            segs = [(s.word, s.start_frame, s.end_frame + 1) for s in decoder.seg()]
            if segs:
                break
        if not segs:
            raise RuntimeError("pocketsphinx could not align the audio, even with the widest beams")
        limit = int(CHUNK_SECONDS * FRAME_RATE)
        pieces, first, current = [], 0, []
        for i, (word, s, e) in enumerate(segs):
            is_pause = word in ("<sil>", "(NULL)") or word.startswith("+") or word.startswith("[")
            if is_pause and e - first >= limit * 0.8 and current:
                cut = (s + e) // 2
                pieces.append((first * _HOP, cut * _HOP, current))
                first, current = cut, []
            elif not is_pause:
                current.append(word.split("(")[0])
        if current:
            pieces.append((first * _HOP, len(pcm), current))
        elif pieces:
            pieces[-1] = (pieces[-1][0], len(pcm), pieces[-1][2])
        return pieces


def _decode(decoder, buf: bytes) -> None:
    decoder.start_utt()
    decoder.process_raw(buf, full_utt=True)
    decoder.end_utt()


def _silence(n_samples: int) -> Spans:
    return Spans(("SIL",), [0.0], [n_samples / SAMPLE_RATE])


def _pause_cuts(pcm: np.ndarray) -> list:
    """``[(first, end), ...]`` sample ranges of about :data:`CHUNK_SECONDS` each, cut at the
    quietest 10 ms within 5 s (or half a piece) before each multiple of it (one piece for short audio)."""
    n = len(pcm)
    size = int(CHUNK_SECONDS * SAMPLE_RATE)
    if n <= size:
        return [(0, n)]
    hop = _HOP
    energy = np.square(pcm[: n // hop * hop].astype(np.float64)).reshape(-1, hop).sum(axis=1)
    cuts, first = [], 0
    search = min(5 * SAMPLE_RATE, size // 2)
    while n - first > size:
        lo, hi = (first + size - search) // hop, (first + size) // hop
        cut = (lo + int(np.argmin(energy[lo:hi]))) * hop + hop // 2
        cuts.append((first, cut))
        first = cut
    return cuts + [(first, n)]


@lru_cache(maxsize=1)
def default_recognizer() -> Recognizer:
    """One shared :class:`Recognizer` (decoders cost about a second to load)."""
    return Recognizer()


