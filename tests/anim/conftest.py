"""Fixtures of the mixing tests: the demo head's rig (built once) and a timeline maker."""

from __future__ import annotations

import pytest

import dnarig
from dnarig.anim.mix import Timeline, parse_timeline
from dnarig.rigs.demo_head import demo_head


@pytest.fixture(scope="session")
def demo_rig():
    return dnarig.Rig(demo_head())


@pytest.fixture()
def make_timeline(demo_rig):
    """``make_timeline(doc, clips={name: Clip}, rig=demo_rig)`` → a compiled Timeline."""
    def make(doc: dict, clips: dict = None, rig=None) -> Timeline:
        clips = clips or {}
        spec = parse_timeline(doc, path="test.json", load_clip=lambda ref, where: clips[ref])
        return Timeline(rig or demo_rig, spec)
    return make
