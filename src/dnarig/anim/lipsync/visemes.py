"""Phones to visemes: the fixed ARPAbet -> viseme table and viseme tracks without gaps.

Phones and visemes travel as :class:`Spans`: labels with ``start`` and ``end`` times in seconds
(float64 arrays). The table is exactly the one of the lip-sync issue (ARPAbet without stress;
``HH`` takes the viseme of the phone after it), so results can be compared with other tools.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

__all__ = ["VISEMES", "PHONE_TO_VISEME", "Spans", "phone_viseme", "cover", "visemes_from_phones", "labels_at"]

#: viseme -> the ARPAbet phones it shows
_TABLE = {
    "sil": "SIL", "PP": "P B M", "FF": "F V", "TH": "TH DH", "DD": "T D", "kk": "K G NG",
    "CH": "CH JH SH ZH", "SS": "S Z", "nn": "N L", "RR": "R ER", "aa": "AA AH AW AY",
    "E": "EH AE EY", "ih": "IH IY Y", "oh": "AO OW OY", "ou": "UH UW W",
}
#: the 15 visemes, silence first
VISEMES: tuple[str, ...] = tuple(_TABLE)
#: ARPAbet phone (no stress digits) -> viseme; ``HH`` is resolved by context
PHONE_TO_VISEME: dict[str, str] = {p: v for v, phones in _TABLE.items() for p in phones.split()}
_NOISE = {"+SPN+", "+NSN+", "+BREATH+", "+COUGH+", "+UM+", "+UH+", "+NOISE+", "<SIL>", "SP", ""}


@dataclass(frozen=True, eq=False)
class Spans:
    """Labelled time spans: ``labels`` (n,) and ``start``/``end`` ``(n,)`` float64 seconds."""

    labels: tuple[str, ...]
    start: np.ndarray
    end: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "start", np.asarray(self.start, np.float64).reshape(-1))
        object.__setattr__(self, "end", np.asarray(self.end, np.float64).reshape(-1))
        if not (len(self.labels) == len(self.start) == len(self.end)):
            raise ValueError("labels, start and end must have the same length")

    def __len__(self) -> int:
        return len(self.labels)

    @classmethod
    def of(cls, items: Iterable[tuple[str, float, float]]) -> "Spans":
        """Spans from ``(label, start, end)`` triples."""
        items = list(items)
        return cls(tuple(i[0] for i in items), [i[1] for i in items], [i[2] for i in items])

    def to_list(self, key: str = "viseme") -> list[dict]:
        """``[{key: label, "start": s, "end": e}, ...]`` with times rounded to 0.1 ms."""
        return [{key: lab, "start": round(float(s), 4), "end": round(float(e), 4)}
                for lab, s, e in zip(self.labels, self.start, self.end)]


def phone_viseme(phone: str) -> str:
    """The viseme of one ARPAbet phone (stress digits and ``(2)``-style variants ignored);
    silence and noise fillers are ``sil``. Raises KeyError for ``HH`` (context-dependent) and
    for phones outside the table."""
    p = phone.strip().upper().rstrip("012")
    if p in _NOISE or p == "SIL":
        return "sil"
    if p == "HH":
        raise KeyError("HH takes the viseme of the next phone")
    return PHONE_TO_VISEME[p]


def _resolve(phones: Sequence[str]) -> list[str]:
    """Visemes of a phone sequence, ``HH`` taking the viseme of the next non-HH phone (``sil`` at
    the end)."""
    out = ["sil"] * len(phones)
    following = "sil"
    for i in range(len(phones) - 1, -1, -1):
        p = phones[i].strip().upper().rstrip("012")
        if p != "HH":
            following = phone_viseme(p)
        out[i] = following
    return out


def cover(spans: Spans, duration: float, fill: str = "sil") -> Spans:
    """Labelled spans made to cover ``[0, duration]`` without gaps or overlaps: gaps (and time
    outside the spans) filled with ``fill``, overlaps cut at the later span's start, spans
    past ``duration`` cut there, and neighbours with the same label merged."""
    order = np.argsort(spans.start, kind="stable")
    out: list[list] = []
    t = 0.0
    for i in order:
        lab, s, e = spans.labels[i], max(float(spans.start[i]), t), min(float(spans.end[i]), duration)
        if e <= s:
            continue
        if s > t:
            out.append([fill, t, s])
        out.append([lab, s, e])
        t = e
    if t < duration or not out:
        out.append([fill, t, max(duration, t)])
    merged = [out[0]]
    for lab, s, e in out[1:]:
        if lab == merged[-1][0]:
            merged[-1][2] = e
        else:
            merged.append([lab, s, e])
    return Spans.of(merged)


def visemes_from_phones(phones: Spans, duration: float) -> Spans:
    """Viseme spans covering ``[0, duration]`` without gaps (see :func:`cover`): phones mapped
    through the table in time order, ``HH`` taking the next phone's viseme."""
    order = np.argsort(phones.start, kind="stable")
    labels = _resolve([phones.labels[i] for i in order])
    return cover(Spans(tuple(labels), phones.start[order], phones.end[order]), duration)


def labels_at(spans: Spans, times: np.ndarray, default: str = "sil") -> np.ndarray:
    """The label in force at each of ``times (F,)`` seconds (``default`` outside every span),
    ``(F,)`` object array; spans are taken in start order, a later one winning where they meet."""
    order = np.argsort(spans.start, kind="stable")
    start, end = spans.start[order], spans.end[order]
    labels = np.array([spans.labels[i] for i in order] + [default], dtype=object)
    k = np.searchsorted(start, np.asarray(times, np.float64), side="right") - 1
    inside = (k >= 0) & (np.asarray(times) < end[np.clip(k, 0, None)]) if len(start) else np.zeros(len(times), bool)
    return labels[np.where(inside, k, len(start))]
