"""Speech test data (``tests/data/speech``) and the viseme-agreement measure of the lip-sync issue."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SPEECH = Path(__file__).resolve().parent.parent / "data" / "speech"
#: the issue's phone -> viseme table, written out phone by phone
ISSUE_TABLE = {
    "SIL": "sil", "P": "PP", "B": "PP", "M": "PP", "F": "FF", "V": "FF", "TH": "TH", "DH": "TH", "T": "DD",
    "D": "DD", "K": "kk", "G": "kk", "NG": "kk", "CH": "CH", "JH": "CH", "SH": "CH", "ZH": "CH", "S": "SS",
    "Z": "SS", "N": "nn", "L": "nn", "R": "RR", "ER": "RR", "AA": "aa", "AH": "aa", "AW": "aa", "AY": "aa",
    "EH": "E", "AE": "E", "EY": "E", "IH": "ih", "IY": "ih", "Y": "ih", "AO": "oh", "OW": "oh", "OY": "oh",
    "UH": "ou", "UW": "ou", "W": "ou",
}


def reference_phones(name: str) -> list[tuple[str, float, float]]:
    """``(phone, start, end)`` seconds of a ``*.phone.json``, read here with plain json."""
    doc = json.loads((SPEECH / f"{name}.phone.json").read_text())
    return [(p["t"], p["b"], p["b"] + p["d"]) for w in doc["w"] for p in w["w"]]


def reference_frames(name: str, n_frames: int) -> np.ndarray:
    """The reference viseme of each 10 ms frame (centres), by the issue's table, HH taking the
    next phone's viseme and time outside every phone silence: ``(n_frames,)`` object."""
    phones = reference_phones(name)
    labels = [p for p, _, _ in phones]
    out = np.array(["sil"] * n_frames, dtype=object)
    for i, (p, s, e) in enumerate(phones):
        j = i
        while j < len(labels) and labels[j] == "HH":
            j += 1
        v = ISSUE_TABLE[labels[j]] if j < len(labels) else "sil"
        t = (np.arange(n_frames) + 0.5) / 100.0
        out[(t >= s) & (t < e)] = v
    return out


def frames_of(visemes, n_frames: int) -> np.ndarray:
    """The viseme of each 10 ms frame (centres) in ``[{"viseme","start","end"}, ...]``."""
    out = np.array(["?"] * n_frames, dtype=object)
    t = (np.arange(n_frames) + 0.5) / 100.0
    for v in visemes:
        out[(t >= v["start"]) & (t < v["end"])] = v["viseme"]
    return out
