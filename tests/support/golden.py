"""Cached access to the golden corpus for the evaluation tests (one load per process)."""

from __future__ import annotations

import copy
import ctypes
import json
import platform
from functools import lru_cache
from typing import Optional

import numpy as np

import dnarig
from dnarig.rig.rig import Rig
from support.reference_view import corpus_dir

CORPUS = corpus_dir()


@lru_cache(maxsize=None)
def dna_of(rig: str) -> dnarig.DNA:
    """The conformance rig ``<rig>.dna`` (shared: do not modify it)."""
    return dnarig.read(CORPUS / f"{rig}.dna")


@lru_cache(maxsize=None)
def golden(rig: str) -> tuple:
    """``(<rig>.eval.npz, <rig>.eval.json)``."""
    return np.load(CORPUS / f"{rig}.eval.npz"), json.loads((CORPUS / f"{rig}.eval.json").read_text())


@lru_cache(maxsize=None)
def compiled(rig: str, rotation: str = "euler", **options) -> Rig:
    return Rig(dna_of(rig), rotation=rotation, **options)


def system_glibc_236() -> Optional[ctypes.CDLL]:
    """The system's libm when it is the glibc 2.36 x86-64 the golden data was made with."""
    if platform.machine() != "x86_64" or platform.libc_ver() != ("glibc", "2.36"):
        return None
    try:
        return ctypes.CDLL("libm.so.6")
    except OSError:
        return None


def ml_joints_dna(keys, values, inputs, outputs, rotation_unit=None):
    """A copy of ml_ext whose ML joints are the given mlbJoints pairs and parameters."""
    dna = copy.deepcopy(dna_of("ml_ext"))
    ml = dna.ml
    ml.joint_parameter_keys = np.array(keys, np.uint16)
    ml.joint_parameter_values = np.array(values, np.uint16)
    ml.joint_input_indices = np.array(inputs, np.uint16)
    ml.joint_output_indices = np.array(outputs, np.uint16)
    if rotation_unit is not None:
        dna.descriptor.rotation_unit = rotation_unit
    return dna
