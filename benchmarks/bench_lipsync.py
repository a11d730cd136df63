"""Lip-sync quality and speed on the LibriVox utterances of ``../shared/speech``.

    .venv/bin/python benchmarks/bench_lipsync.py [--speech ../shared/speech] [--json-out F]
    .venv/bin/python benchmarks/bench_lipsync.py --decoders [--speech DIR ...]

``--decoders`` instead compares alignment decoder settings side by side (the shipped ones
against faster candidates): CPU seconds of the two pocketsphinx passes (best of interleaved
rounds), agreement with the reference, and whether the phones equal the shipped settings' on
the clean audio and with noise at 20 and 10 dB.

Viseme agreement is measured against the reference alignments (``*.phone.json``, which are
pocketsphinx's own forced alignments — so this is agreement with pocketsphinx, not with hand
labels) mapped through the same phone -> viseme table, every 10 ms. It prints, per utterance:

* agreement with the transcript (forced alignment) and without it, for the shipped recogniser
  (hama phonemes as a pseudo-transcript, aligned by pocketsphinx) beside the two
  pocketsphinx-only alternatives measured side by side: the phone loop, and word recognition
  with the US-English language model followed by an alignment pass over the recognised words;
* lip closure: the share of reference P/B/M phones with viseme ``PP`` and the lip-closing
  controls (``lipsTogether``) at least half way within +-1 clip frame (60 fps), on the
  synthetic MetaHuman head's control set;
* with white noise at 20 dB and 10 dB SNR (seeded), agreement with and without the transcript;
* speed: CPU seconds (``time.process_time``, one core) per utterance, start-up excluded, and
  the factor faster than real time.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

# one core: numba's and BLAS's idle worker threads would otherwise spin on the other one and count
# in the process's CPU time
os.environ.update(NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")

import numpy as np  # noqa: E402

from dnarig.anim.lipsync import lipsync, pose_controls  # noqa: E402
from dnarig.anim.lipsync.recognizer import _WORD, FRAME_RATE, Recognizer  # noqa: E402
from dnarig.anim.lipsync.visemes import Spans, labels_at, visemes_from_phones  # noqa: E402
from dnarig.exchange.audio import read_audio  # noqa: E402
from dnarig.exchange.timing_files import read_timings  # noqa: E402

HERE = Path(__file__).resolve().parent


def agreement(phones: Spans, reference: Spans, duration: float) -> float:
    """Share of 10 ms frames (sampled at their centres) with the same viseme."""
    t = (np.arange(int(duration * 100)) + 0.5) / 100.0
    a = labels_at(visemes_from_phones(phones, duration), t)
    b = labels_at(visemes_from_phones(reference, duration), t)
    return float(np.mean(a == b))


def closure(result, reference: Spans) -> tuple[int, int, int]:
    """(P/B/M phones, of them with a PP viseme within +-1 frame, with lipsTogether >= 0.5 within +-1 frame)."""
    fps = result.clip.fps
    cols = [k for k, n in enumerate(result.clip.names) if "lipsTogether" in n]
    closed = result.clip.values[:, cols].min(axis=1) if cols else np.zeros(result.clip.frame_count)
    n = pp = lips = 0
    for lab, s, e in zip(reference.labels, reference.start, reference.end):
        if lab not in ("P", "B", "M"):
            continue
        n += 1
        lo, hi = s - 1.0 / fps, e + 1.0 / fps
        vis = result.visemes
        pp += any(v == "PP" and vs < hi and ve > lo for v, vs, ve in zip(vis.labels, vis.start, vis.end))
        k0, k1 = max(int(np.floor(lo * fps)), 0), min(int(np.ceil(hi * fps)), result.clip.frame_count - 1)
        lips += bool(np.any(closed[k0:k1 + 1] >= 0.5))
    return n, pp, lips


def noisy(samples: np.ndarray, snr_db: float, seed: int) -> np.ndarray:
    power = float(np.mean(samples.astype(np.float64) ** 2))
    rng = np.random.default_rng(seed)
    return (samples + rng.standard_normal(len(samples)) * np.sqrt(power / 10 ** (snr_db / 10))).astype(np.float32)


def pcm16(samples: np.ndarray) -> np.ndarray:
    return np.clip(np.round(samples * 32768.0), -32768, 32767).astype(np.int16)


class Alternatives:
    """The pocketsphinx-only ways to go without a transcript, for comparison."""

    def __init__(self, rec: Recognizer) -> None:
        from pocketsphinx import Decoder, get_model_path
        self.rec = rec
        self.loop = Decoder(allphone=get_model_path("en-us/en-us-phone.lm.bin"), lm=None, beam=1e-20, pbeam=1e-20,
                            lw=2.0, loglevel="FATAL")
        self.words = Decoder(loglevel="FATAL")

    def phone_loop(self, pcm: np.ndarray) -> Spans:
        self.loop.reinit_feat()
        _run(self.loop, pcm)
        return Spans.of((s.word, s.start_frame / FRAME_RATE, (s.end_frame + 1) / FRAME_RATE) for s in self.loop.seg())

    def word_recognition(self, pcm: np.ndarray) -> Spans:
        self.words.reinit_feat()
        _run(self.words, pcm)
        hyp = self.words.hyp()
        return self.rec.align(pcm, hyp.hypstr if hyp else "")


def _run(decoder, pcm: np.ndarray) -> None:
    decoder.start_utt()
    decoder.process_raw(pcm.tobytes(), full_utt=True)
    decoder.end_utt()


#: alignment decoder settings compared by --decoders; "shipped" is what Recognizer uses
CANDIDATES = {"shipped": {}, "beams 1e-30": {"beam": 1e-30, "pbeam": 1e-30},
              "beams 1e-30, wbeam 1e-20": {"beam": 1e-30, "pbeam": 1e-30, "wbeam": 1e-20},
              "beams 1e-25, wbeam 1e-20": {"beam": 1e-25, "pbeam": 1e-25, "wbeam": 1e-20},
              "no fillers in the word pass": {"fsgusefiller": False},
              "no fillers, beams 1e-30": {"fsgusefiller": False, "beam": 1e-30, "pbeam": 1e-30},
              "topn_beam 1e-10": {"topn_beam": 1e-10},
              "topn 2": {"topn": 2}, "ds 2": {"ds": 2}}


def decoders(folders: list, rounds: int = 3) -> None:
    """Side-by-side CPU time and results of the two alignment passes under each of :data:`CANDIDATES`."""
    from pocketsphinx import Decoder
    rec = Recognizer()
    cases = []
    for folder in folders:
        for wav in sorted(Path(folder).glob("librivox_*.wav")):
            audio = read_audio(wav)
            ref, _ = read_timings(wav.with_suffix("").with_suffix(".phone.json"))
            text = wav.with_suffix(".txt").read_text(encoding="utf-8").lower()
            words = " ".join(rec._dictionary_word(w) for w in _WORD.findall(text))  # as Recognizer.align does
            for snr in (None, 20, 10):
                x = audio.samples if snr is None else noisy(audio.samples, snr, seed=snr)
                cases.append((f"{wav.stem}{'' if snr is None else f' {snr} dB'}", pcm16(x).tobytes(), words, ref,
                              audio.duration, snr))
    decs = {k: Decoder(lm=None, bestpath=False, loglevel="FATAL", **o) for k, o in CANDIDATES.items()}

    def align(d, buf: bytes, words: str):
        d.reinit_feat()
        d.set_align_text(words)
        try:
            _run_bytes(d, buf)
            d.set_alignment()
            _run_bytes(d, buf)
        except RuntimeError:
            return None
        return tuple((p.name, p.start / FRAME_RATE, (p.start + p.duration) / FRAME_RATE)
                     for w in d.get_alignment() for p in w)

    cpu = {k: {c[0]: float("inf") for c in cases} for k in decs}
    out: dict = {}
    for _ in range(rounds):  # interleaved: every setting once per round
        for k, d in decs.items():
            for name, buf, words, *_ in cases:
                t = time.process_time()
                out[k, name] = align(d, buf, words)
                cpu[k][name] = min(cpu[k][name], time.process_time() - t)
    clean = [c for c in cases if c[5] is None]
    total = sum(c[4] for c in clean)
    print(f"alignment decoder settings, {len(clean)} utterances ({total:.1f} s), CPU best of {rounds} interleaved "
          f"rounds, one core; '=' phones identical to the shipped settings, 'x' different, 'F' alignment failed")
    for k in decs:
        marks = " ".join("F" if out[k, c[0]] is None else "=" if out[k, c[0]] == out["shipped", c[0]] else "x"
                         for c in cases)
        agree = [agreement(Spans.of(out[k, c[0]]), c[3], c[4]) for c in clean if out[k, c[0]] is not None]
        secs = sum(cpu[k][c[0]] for c in clean)
        print(f"  {k:26s} {total / secs:5.1f}x real time (two passes only)  agreement {np.mean(agree):6.1%}  {marks}")
    print("  cases: " + ", ".join(c[0] for c in cases))


def _run_bytes(decoder, buf: bytes) -> None:
    decoder.start_utt()
    decoder.process_raw(buf, full_utt=True)
    decoder.end_utt()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--speech", default=str(HERE.parent.parent / "shared" / "speech"),
                    help="folder of librivox_*.wav/.txt/.phone.json (default ../shared/speech)")
    ap.add_argument("--json-out", help="also write the figures as JSON")
    ap.add_argument("--decoders", nargs="*", metavar="DIR",
                    help="compare alignment decoder settings on --speech and these folders instead")
    args = ap.parse_args()
    if args.decoders is not None:
        decoders([args.speech] + args.decoders)
        return
    folder = Path(args.speech)
    names = sorted(p.name[:-len(".phone.json")] for p in folder.glob("*.phone.json"))
    rec = Recognizer()
    alt = Alternatives(rec)
    controls = pose_controls()  # the synthetic MetaHuman head has every one of them
    warm = read_audio(folder / f"{names[0]}.wav")
    t0 = time.process_time()
    lipsync(warm.samples[:16000], warm.rate, "and", controls=controls, recognizer=rec)
    lipsync(warm.samples[:16000], warm.rate, None, controls=controls, recognizer=rec)
    startup = time.process_time() - t0
    rows = []
    print(f"{'utterance':<16}{'s':>6}  {'agree text':>10} {'no text':>8} {'loop':>6} {'words':>6}  "
          f"{'PBM':>4} {'PP':>4} {'lips':>4}  {'20dB t/no':>10} {'10dB t/no':>10}  {'cpu text':>9} {'x rt':>5} "
          f"{'cpu none':>9} {'x rt':>5}")
    for name in names:
        audio = read_audio(folder / f"{name}.wav")
        text = (folder / f"{name}.txt").read_text(encoding="utf-8")
        ref, _ = read_timings(folder / f"{name}.phone.json")
        d = audio.duration
        t = time.process_time()
        with_text = lipsync(audio.samples, audio.rate, text, controls=controls, recognizer=rec)
        cpu_text = time.process_time() - t
        t = time.process_time()
        without = lipsync(audio.samples, audio.rate, None, controls=controls, recognizer=rec)
        cpu_none = time.process_time() - t
        pcm = pcm16(audio.samples)
        row = {"utterance": name, "seconds": d,
               "agree_text": agreement(with_text.phones, ref, d), "agree_no_text": agreement(without.phones, ref, d),
               "agree_phone_loop": agreement(alt.phone_loop(pcm), ref, d),
               "agree_word_recognition": agreement(alt.word_recognition(pcm), ref, d),
               "cpu_text": cpu_text, "cpu_no_text": cpu_none}
        row["pbm"], row["pbm_pp"], row["pbm_lips"] = closure(with_text, ref)
        for snr in (20, 10):
            x = noisy(audio.samples, snr, seed=snr)
            row[f"agree_text_{snr}db"] = agreement(lipsync(x, audio.rate, text, controls=controls,
                                                           recognizer=rec).phones, ref, d)
            row[f"agree_no_text_{snr}db"] = agreement(lipsync(x, audio.rate, None, controls=controls,
                                                              recognizer=rec).phones, ref, d)
        rows.append(row)
        print(f"{name:<16}{d:6.2f}  {row['agree_text']:10.1%} {row['agree_no_text']:8.1%} "
              f"{row['agree_phone_loop']:6.1%} {row['agree_word_recognition']:6.1%}  {row['pbm']:4d} "
              f"{row['pbm_pp']:4d} {row['pbm_lips']:4d}  {row['agree_text_20db']:4.0%}/{row['agree_no_text_20db']:4.0%} "
              f"{row['agree_text_10db']:4.0%}/{row['agree_no_text_10db']:4.0%}  {cpu_text:8.2f}s {d / cpu_text:5.1f} "
              f"{cpu_none:8.2f}s {d / cpu_none:5.1f}", flush=True)
    total = sum(r["seconds"] for r in rows)

    def mean(key: str) -> float:  # weighted by duration, i.e. over all frames
        return sum(r[key] * r["seconds"] for r in rows) / total

    summary = {k: mean(k) for k in rows[0] if k.startswith("agree")}
    summary["lip_closure_pp"] = sum(r["pbm_pp"] for r in rows) / sum(r["pbm"] for r in rows)
    summary["lip_closure_controls"] = sum(r["pbm_lips"] for r in rows) / sum(r["pbm"] for r in rows)
    summary["x_realtime_text"] = total / sum(r["cpu_text"] for r in rows)
    summary["x_realtime_no_text"] = total / sum(r["cpu_no_text"] for r in rows)
    summary["startup_cpu_s"] = startup
    print(f"\nall {total:.1f} s: agreement with the transcript {summary['agree_text']:.1%} (goal >= 95 %), "
          f"without {summary['agree_no_text']:.1%} (goal >= 80 %; phone loop {summary['agree_phone_loop']:.1%}, "
          f"word recognition + alignment {summary['agree_word_recognition']:.1%})")
    print(f"lips close at P/B/M: viseme PP {summary['lip_closure_pp']:.1%}, lipsTogether >= 0.5 "
          f"{summary['lip_closure_controls']:.1%} (goal >= 90 %)")
    print(f"noise, with the transcript: 20 dB {summary['agree_text_20db']:.1%} (goal >= 75 %), 10 dB "
          f"{summary['agree_text_10db']:.1%} (goal >= 60 %); without: 20 dB {summary['agree_no_text_20db']:.1%}, "
          f"10 dB {summary['agree_no_text_10db']:.1%}")
    print(f"speed (CPU time, one core, start-up of {startup:.2f} s aside): {summary['x_realtime_text']:.1f}x real "
          f"time with the transcript (goal >= 20x), {summary['x_realtime_no_text']:.1f}x without (goal >= 2x)")
    if args.json_out:
        Path(args.json_out).write_text(json.dumps({"rows": rows, "summary": summary}, indent=1) + "\n")


if __name__ == "__main__":
    main()
