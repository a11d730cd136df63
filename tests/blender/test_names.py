"""Blender's 63-byte names: long DNA names shortened one to one."""

from __future__ import annotations

import warnings

import pytest

from dnarig.blender.names import BLENDER_NAME_BYTES, NameMap
from dnarig.errors import DNAWarning


def test_short_names_are_kept_and_long_ones_cut_one_to_one():
    long_a = "CTRL_expressions_" + "a" * 80
    long_b = "CTRL_expressions_" + "a" * 79 + "b"  # same first 63 characters as long_a
    names = ["jaw", "é" * 31, "é" * 32, long_a, long_b]  # 62 bytes fits, 64 bytes does not
    with pytest.warns(DNAWarning, match="3 blend shape names"):
        m = NameMap(names, "blend shape")
    assert m.blender[:2] == names[:2]
    cut = m.blender[2:]
    assert len(set(cut)) == 3
    assert all(len(b.encode("utf-8")) <= BLENDER_NAME_BYTES for b in cut)
    assert cut[1].startswith(long_a[:54]) and cut[1][54] == "~" and len(cut[1]) == 63
    assert [m.dna_name(b) for b in m.blender] == names
    assert m.shortened == dict(zip(cut, names[2:]))
    assert NameMap(names, warn=False).blender == m.blender  # the same on every import


def test_a_clash_with_an_existing_name_takes_the_next_digest():
    long = "x" * 70
    first = NameMap([long], warn=False).blender[0]
    m = NameMap([first, long], warn=False)  # a DNA name equal to the shortened form
    assert m.blender[0] == first and m.blender[1] != first and len(set(m.blender)) == 2


def test_no_warning_when_every_name_fits():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert NameMap(["a", "b"]).shortened == {}
