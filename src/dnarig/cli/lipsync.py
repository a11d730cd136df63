"""``dnarig lipsync``: speech (a WAV, optionally its transcript) or phone/viseme timings to a
GUI clip of jaw, lip and tongue curves, and optionally the viseme track."""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

from dnarig.cli.common import EVALUATION_LAYERS, dump_json, load_dna, show_progress, usage_error


def cmd_lipsync(args: argparse.Namespace) -> int:
    from dnarig.anim.lipsync import lipsync, lipsync_from_timings
    from dnarig.exchange.audio import read_audio
    from dnarig.exchange.clip_files import write_clip
    from dnarig.exchange.timing_files import read_timings, write_visemes

    if args.audio is None and args.phones is None:
        usage_error("give an AUDIO.wav, or timings with --phones FILE")
    if args.fps <= 0:
        usage_error(f"--fps must be positive, got {args.fps}")
    if Path(args.output).suffix.lower() not in (".json", ".csv"):
        usage_error(f"{args.output}: the clip must end in .json or .csv")
    text = args.text
    if args.text_file is not None:
        text = Path(args.text_file).read_text(encoding="utf-8")
    dna, source = load_dna(args.dna, layers=EVALUATION_LAYERS)
    controls = list(dna.definition.gui_control_names)
    began = time.perf_counter()
    audio = read_audio(args.audio) if args.audio is not None else None
    if args.phones is not None:
        timings, kind = read_timings(args.phones)
        result = lipsync_from_timings(timings, None if audio is None else audio.duration, controls=controls,
                                      fps=args.fps, visemes=kind == "visemes",
                                      samples=None if audio is None else audio.samples,
                                      rate=16000 if audio is None else audio.rate)
        mode = f"{kind} from {args.phones}"
    else:
        result = lipsync(audio.samples, audio.rate, text, controls=controls, fps=args.fps,
                         progress=show_progress(args))
        mode = "forced alignment of the transcript" if text and text.strip() else "phone recognition (no transcript)"
    elapsed = time.perf_counter() - began
    write_clip(result.clip, args.output)
    if args.visemes_out:
        write_visemes(result.visemes, args.visemes_out)
    summary = {
        "clip": str(args.output), "visemes_out": args.visemes_out, "rig": source, "mode": mode,
        "duration_s": round(float(result.visemes.end[-1]), 3), "fps": result.clip.fps,
        "frames": result.clip.frame_count, "controls": list(result.clip.names),
        "visemes": len(result.visemes), "seconds": round(elapsed, 3),
        "viseme_counts": dict(Counter(result.visemes.labels)),
    }
    if args.json:
        dump_json(summary)
    elif not args.quiet:
        print(f"wrote {args.output}: {summary['frames']} frames at {result.clip.fps:g} fps, "
              f"{len(result.clip.names)} controls of {source}, {summary['visemes']} visemes over "
              f"{summary['duration_s']:.2f} s ({mode}, {elapsed:.2f} s)")
        if args.visemes_out:
            print(f"wrote {args.visemes_out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("lipsync", help="speech (WAV + optional transcript) or phone timings to a jaw/lip/tongue clip",
                       description="Find the phones of a WAV (any rate, channels or sample format) with "
                       "pocketsphinx — forced alignment when the transcript is given, phone recognition when "
                       "not — map them to 15 visemes and those to the rig's mouth, jaw and tongue GUI controls "
                       "with coarticulation, the jaw following the loudness. Or take phone / viseme timings "
                       "from a TTS engine (--phones). The clip works with export --anim, view and eval.")
    p.add_argument("audio", nargs="?", metavar="AUDIO.wav", help="speech to lip sync (with --phones: sets the "
                   "length and the jaw's loudness)")
    text = p.add_mutually_exclusive_group()
    text.add_argument("--text", help="what is said (enables forced alignment)")
    text.add_argument("--text-file", metavar="F", help="file holding what is said")
    p.add_argument("--phones", metavar="FILE", help="timings instead of recognition: JSON phones "
                   '[{"phone","start","end"}], visemes [{"viseme","start","end"}], pocketsphinx JSON or Azure '
                   "viseme events")
    p.add_argument("--dna", metavar="FILE", help="rig whose GUI controls to drive (default: the bundled demo head)")
    p.add_argument("--fps", type=float, default=60.0, help="clip frame rate (default 60)")
    p.add_argument("--visemes-out", metavar="V.json", help='also write [{"viseme","start","end"}] in seconds')
    p.add_argument("-o", "--output", required=True, metavar="CLIP.json", help="output clip (.json or .csv)")
    p.add_argument("--json", action="store_true", help="print a summary as JSON")
    p.add_argument("-q", "--quiet", action="store_true")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_lipsync)
