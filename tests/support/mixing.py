"""Helpers of the mixing tests: the demo head's rig (built once), a timeline maker, clips.
Test modules import the fixtures by name (``from support.mixing import demo_rig``)."""

from __future__ import annotations

import numpy as np
import pytest

import dnarig
from dnarig.anim.clip import Clip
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


def ramp_clip(names, frames=30, fps=30.0, lo=0.1, hi=0.9) -> Clip:
    """A GUI clip whose control ``j`` goes linearly from ``lo`` to ``hi`` (offset by ``0.01 j``)."""
    k = np.arange(frames, dtype=np.float64)[:, None] / max(frames - 1, 1)
    values = lo + (hi - lo) * k + 0.01 * np.arange(len(names))[None]
    return Clip(fps, tuple(names), np.clip(values, 0, 1).astype(np.float32))
