"""Speech timing files: phones or visemes with times, as TTS engines and aligners write them.

Read by :func:`read_timings` (the format is recognised from the content):

* **phones**: ``[{"phone": "AA", "start": 0.41, "end": 0.47}, ...]`` (seconds; ``"duration"``
  may replace ``"end"``), ARPAbet with or without stress digits;
* **visemes**: ``[{"viseme": "PP", "start": 0.41, "end": 0.47}, ...]`` — what
  ``dnarig lipsync --visemes-out`` writes (:func:`write_visemes`);
* **pocketsphinx** JSON (``pocketsphinx align`` with ``-phone_align yes``): objects with
  ``"b"`` begin, ``"d"`` duration and ``"t"`` text, words holding their phones under ``"w"``;
  one object, or one per line;
* **Azure viseme events** (Speech SDK ``VisemeReceived``): ``[{"audio_offset": ticks,
  "viseme_id": n}, ...]`` with 100 ns ticks (``AudioOffset`` / ``VisemeId`` spellings too);
  each viseme lasts until the next event. Azure's 22 ids map onto the 15 visemes.

Bad input raises :class:`~dnarig.errors.TimingError` naming the file, the entry and the field.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Union

import numpy as np

from dnarig.anim.lipsync.visemes import PHONE_TO_VISEME, VISEMES, Spans
from dnarig.dna.io import atomic_write
from dnarig.errors import TimingError

__all__ = ["AZURE_VISEMES", "read_timings", "parse_timings", "write_visemes"]

PathLike = Union[str, os.PathLike]
#: Azure viseme id -> viseme (id 12, /h/, takes the next viseme, like HH)
AZURE_VISEMES: dict[int, str] = {
    0: "sil", 1: "aa", 2: "aa", 3: "oh", 4: "E", 5: "RR", 6: "ih", 7: "ou", 8: "oh", 9: "aa", 10: "oh",
    11: "aa", 12: "HH", 13: "RR", 14: "nn", 15: "SS", 16: "CH", 17: "TH", 18: "FF", 19: "DD", 20: "kk", 21: "PP",
}
_TICKS_PER_SECOND = 10_000_000


def read_timings(path: PathLike) -> tuple[Spans, str]:
    """The timings in the file at ``path``: ``(spans, kind)`` with kind ``"phones"`` or
    ``"visemes"`` (Azure ``HH``-like events are resolved to the next viseme)."""
    text = Path(path).read_text(encoding="utf-8")
    try:
        doc: Any = json.loads(text)
    except json.JSONDecodeError as exc:
        try:  # pocketsphinx writes one JSON object per utterance, one per line
            doc = [json.loads(line) for line in text.splitlines() if line.strip()]
        except json.JSONDecodeError:
            raise TimingError(f"not valid JSON: {exc.msg} (line {exc.lineno})", path=path) from None
    return parse_timings(doc, path)


def parse_timings(doc: Any, path: PathLike | None = None) -> tuple[Spans, str]:
    """:func:`read_timings` on an already parsed JSON document."""
    if isinstance(doc, dict) and isinstance(doc.get("visemes"), list):
        doc = doc["visemes"]
    if isinstance(doc, dict) and "w" in doc:
        doc = [doc]
    if not isinstance(doc, list) or not doc:
        raise TimingError("expected a non-empty list of timed phones or visemes", path=path)
    first = doc[0]
    if not isinstance(first, dict):
        raise TimingError("expected objects", path=path, item=0)
    keys = {k.lower() for k in first}
    if "w" in keys or "b" in keys:
        return _pocketsphinx(doc, path), "phones"
    if "viseme_id" in keys or "visemeid" in keys:
        return _azure(doc, path), "visemes"
    if "viseme" in keys:
        return _labelled(doc, "viseme", set(VISEMES), path), "visemes"
    if "phone" in keys:
        return _labelled(doc, "phone", set(PHONE_TO_VISEME) | {"SIL", "HH"}, path), "phones"
    raise TimingError('entries need "phone" or "viseme" with "start" and "end", pocketsphinx\'s '
                      '"b"/"d"/"t", or Azure\'s "audio_offset"/"viseme_id"', path=path, item=0)


def _number(entry: dict, key: str, path, item: int) -> float:
    value = entry.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise TimingError(f"expected a non-negative number, got {value!r}", path=path, item=item, field=key)
    return float(value)


def _labelled(doc: list, key: str, allowed: set, path) -> Spans:
    out = []
    for i, entry in enumerate(doc):
        if not isinstance(entry, dict):
            raise TimingError("expected an object", path=path, item=i)
        label = entry.get(key)
        norm = label.strip().upper().rstrip("012") if key == "phone" and isinstance(label, str) else label
        if norm not in allowed:
            raise TimingError(f"unknown {key} {label!r}", path=path, item=i, field=key)
        start = _number(entry, "start", path, i)
        end = start + _number(entry, "duration", path, i) if "end" not in entry else _number(entry, "end", path, i)
        if end < start:
            raise TimingError(f"ends ({end}) before it starts ({start})", path=path, item=i, field="end")
        out.append((norm, start, end))
    return Spans.of(out)


def _pocketsphinx(doc: list, path) -> Spans:
    out = []
    item = 0
    for utterance in doc:
        for word in utterance.get("w", []) if isinstance(utterance, dict) else []:
            phones = word.get("w") if isinstance(word, dict) else None
            if not isinstance(phones, list):
                raise TimingError('expected words with their phones under "w" (run the aligner with '
                                  '-phone_align yes)', path=path, item=item, field="w")
            for phone in phones:
                b, d = _number(phone, "b", path, item), _number(phone, "d", path, item)
                label = str(phone.get("t", "")).upper()
                if label not in PHONE_TO_VISEME and label not in ("SIL", "HH"):
                    raise TimingError(f"unknown phone {phone.get('t')!r}", path=path, item=item, field="t")
                out.append((label, b, b + d))
                item += 1
    if not out:
        raise TimingError("no phones in the pocketsphinx output", path=path)
    return Spans.of(out)


def _azure(doc: list, path) -> Spans:
    events = []
    for i, entry in enumerate(doc):
        if not isinstance(entry, dict):
            raise TimingError("expected an object", path=path, item=i)
        lower = {k.lower().replace("_", ""): v for k, v in entry.items()}
        vid = lower.get("visemeid")
        if isinstance(vid, bool) or not isinstance(vid, int) or vid not in AZURE_VISEMES:
            raise TimingError(f"expected a viseme id 0-21, got {vid!r}", path=path, item=i, field="viseme_id")
        events.append((_number(lower, "audiooffset", path, i) / _TICKS_PER_SECOND, AZURE_VISEMES[vid]))
    events.sort(key=lambda e: e[0])
    out = []
    for k, (t, v) in enumerate(events):
        end = events[k + 1][0] if k + 1 < len(events) else t
        out.append((v, t, end))
    # HH-like events take the next viseme
    labels = [v for v, _, _ in out]
    for k in range(len(labels) - 2, -1, -1):
        if labels[k] == "HH":
            labels[k] = labels[k + 1]
    labels = ["sil" if v == "HH" else v for v in labels]
    return Spans(tuple(labels), [s for _, s, _ in out], [e for _, _, e in out])


def write_visemes(visemes: Spans, path: PathLike) -> Path:
    """Write ``[{"viseme": ..., "start": s, "end": e}, ...]`` (seconds) to ``path``, atomically."""
    path = Path(path)
    rows = ",\n".join(" " + json.dumps(row) for row in visemes.to_list())
    atomic_write(path, f"[\n{rows}\n]\n".encode("utf-8"))
    return path
