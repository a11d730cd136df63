"""IPA phonemes (as the ``hama`` phoneme recogniser writes them) to ARPAbet phones.

hama emits one token per phoneme, some with diacritics or length marks and some from other
languages' inventories; each maps to the nearest US-English ARPAbet phone (or two, for
diphthong-like glide + vowel tokens), and tokens with no speech sound map to nothing.
"""

from __future__ import annotations

import unicodedata
from typing import Sequence

__all__ = ["IPA_TO_ARPABET", "ipa_to_arpabet", "word_to_arpabet"]

IPA_TO_ARPABET: dict[str, str] = {
    # vowels and diphthongs
    "a": "AA", "ɑ": "AA", "ɒ": "AA", "æ": "AE", "ʌ": "AH", "ə": "AH", "ɐ": "AH", "ᵊ": "AH", "ɤ": "AH",
    "ɘ": "AH", "ɵ": "AH", "aʊ": "AW", "aɪ": "AY", "ɛ": "EH", "eə": "EH", "ø": "EH", "œ": "EH",
    "e": "EY", "eɪ": "EY", "ɝ": "ER", "ɚ": "ER", "ɜ": "ER", "ɪ": "IH", "ɨ": "IH", "ʏ": "IH", "ɪə": "IH",
    "i": "IY", "y": "IY", "o": "OW", "oʊ": "OW", "ɔ": "AO", "ɔɪ": "OY", "ʊ": "UH", "u": "UW",
    "ʉ": "UW", "ɯ": "UW", "ɯi": "UW IY",
    "ja": "Y AA", "je": "Y EH", "jo": "Y OW", "ju": "Y UW", "jʌ": "Y AH",
    "wa": "W AA", "we": "W EH", "wi": "W IY", "wʌ": "W AH",
    # consonants
    "b": "B", "ɓ": "B", "ʙ": "B", "p": "P", "m": "M", "ɱ": "M", "f": "F", "ɸ": "F", "v": "V", "β": "V",
    "ʋ": "V", "θ": "TH", "ð": "DH", "t": "T", "ʈ": "T", "ʔ": "T", "d": "D", "ɖ": "D", "ɗ": "D", "ɾ": "D",
    "k": "K", "c": "K", "q": "K", "g": "G", "ɡ": "G", "ɣ": "G", "ŋ": "NG", "ɴ": "NG",
    "t͡ʃ": "CH", "t͡ɕ": "CH", "d͡ʒ": "JH", "ɟ": "JH", "ʃ": "SH", "ʂ": "SH", "ɕ": "SH", "ʒ": "ZH",
    "ʐ": "ZH", "ʑ": "ZH", "s": "S", "z": "Z", "n": "N", "ɲ": "N", "ñ": "N", "l": "L", "ɫ": "L",
    "ʎ": "L", "ɮ": "L", "ɹ": "R", "r": "R", "ɻ": "R", "ʀ": "R", "ʁ": "R", "ɽ": "R",
    "h": "HH", "ɦ": "HH", "ħ": "HH", "x": "HH", "χ": "HH", "ç": "HH",
    "w": "W", "ʍ": "W", "ɰ": "W", "j": "Y", "ʝ": "Y", "ɥ": "Y",
}
#: marks that change a phone's quality but not its ARPAbet class (aspiration, length, tension)
_MODIFIERS = set("ʰʱʲʷˀːˑ˞ˤ͈͜͡")
_TIE = "\u0361"


def _strip(token: str, keep_tie: bool) -> str:
    """``token`` without combining diacritics and modifier letters (optionally keeping the tie bar)."""
    return "".join(ch for ch in unicodedata.normalize("NFD", token)
                   if (keep_tie and ch == _TIE) or not (unicodedata.combining(ch) or ch in _MODIFIERS))


def ipa_to_arpabet(token: str) -> list[str]:
    """ARPAbet phones of one IPA token: the token itself, else the token without its diacritics
    and modifier letters (the tie bar kept for affricates); ``[]`` for anything else."""
    if token in IPA_TO_ARPABET:
        return IPA_TO_ARPABET[token].split()
    for keep_tie in (True, False):
        base = _strip(token, keep_tie)
        if base in IPA_TO_ARPABET:
            return IPA_TO_ARPABET[base].split()
    return []


def word_to_arpabet(tokens: Sequence[str]) -> list[str]:
    """ARPAbet phones of one word's IPA tokens, in order."""
    return [p for t in tokens for p in ipa_to_arpabet(t)]
