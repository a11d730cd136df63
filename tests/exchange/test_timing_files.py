"""Timing files: pocketsphinx JSON, phone and viseme lists, Azure viseme events."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dnarig.anim.lipsync.visemes import Spans
from dnarig.errors import TimingError
from dnarig.exchange.timing_files import read_timings, write_visemes
from support.speech import SPEECH


def test_pocketsphinx_alignment_json() -> None:
    spans, kind = read_timings(SPEECH / "librivox_0880.phone.json")
    assert kind == "phones" and len(spans) == 28
    # the file's first entries: <sil> 0-0.21, "he" = HH 0.21+0.06, IY 0.27+0.06; last SIL 2.74+0.24
    assert spans.labels[:3] == ("SIL", "HH", "IY") and spans.labels[-1] == "SIL"
    assert np.allclose(spans.start[:3], [0.0, 0.21, 0.27]) and np.allclose(spans.end[:3], [0.21, 0.27, 0.33])
    assert spans.end[-1] == pytest.approx(2.98)


def _write(tmp_path: Path, doc) -> Path:
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    return path


def test_phone_and_viseme_lists(tmp_path: Path) -> None:
    spans, kind = read_timings(_write(tmp_path, [{"phone": "hh", "start": 0.1, "end": 0.2},
                                                 {"phone": "AY1", "start": 0.2, "duration": 0.15}]))
    assert kind == "phones" and spans.labels == ("HH", "AY") and np.allclose(spans.end, [0.2, 0.35])
    spans, kind = read_timings(_write(tmp_path, {"visemes": [{"viseme": "PP", "start": 0, "end": 0.05}]}))
    assert kind == "visemes" and spans.labels == ("PP",)


def test_azure_viseme_events(tmp_path: Path) -> None:
    events = [{"AudioOffset": 0, "VisemeId": 0}, {"AudioOffset": 500_000, "VisemeId": 12},
              {"AudioOffset": 1_000_000, "VisemeId": 2}, {"audio_offset": 2_500_000, "viseme_id": 21},
              {"audio_offset": 3_000_000, "viseme_id": 0}]
    spans, kind = read_timings(_write(tmp_path, events))
    assert kind == "visemes"
    assert spans.labels == ("sil", "aa", "aa", "PP", "sil")  # id 12 (/h/) takes the next viseme
    assert np.allclose(spans.start, [0.0, 0.05, 0.1, 0.25, 0.3]) and np.allclose(spans.end[:4], [0.05, 0.1, 0.25, 0.3])


@pytest.mark.parametrize("doc,item,field", [
    ([{"phone": "QQ", "start": 0, "end": 1}], 0, "phone"),
    ([{"phone": "AA", "start": 0, "end": 1}, {"phone": "B", "start": -1, "end": 1}], 1, "start"),
    ([{"phone": "AA", "start": 0.5, "end": 0.2}], 0, "end"),
    ([{"viseme": "XX", "start": 0, "end": 1}], 0, "viseme"),
    ([{"audio_offset": 0, "viseme_id": 22}], 0, "viseme_id"),
    ([{"foo": 1}], 0, None),
])
def test_bad_entries_name_the_item_and_field(tmp_path: Path, doc, item, field) -> None:
    path = _write(tmp_path, doc)
    with pytest.raises(TimingError) as e:
        read_timings(path)
    assert e.value.path == str(path) and e.value.item == item and e.value.field == field


def test_not_json_and_empty(tmp_path: Path) -> None:
    (tmp_path / "x.json").write_text("{nope")
    with pytest.raises(TimingError, match="not valid JSON"):
        read_timings(tmp_path / "x.json")
    with pytest.raises(TimingError, match="non-empty list"):
        read_timings(_write(tmp_path, []))


def test_visemes_round_trip(tmp_path: Path) -> None:
    spans = Spans.of([("sil", 0.0, 0.21), ("PP", 0.21, 0.3), ("aa", 0.3, 0.5)])
    path = write_visemes(spans, tmp_path / "v.json")
    assert json.loads(path.read_text()) == [{"viseme": "sil", "start": 0.0, "end": 0.21},
                                            {"viseme": "PP", "start": 0.21, "end": 0.3},
                                            {"viseme": "aa", "start": 0.3, "end": 0.5}]
    back, kind = read_timings(path)
    assert kind == "visemes" and back.labels == spans.labels and np.allclose(back.end, spans.end)
