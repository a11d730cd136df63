"""What the benchmark scripts share: where the corpus rig is, and how a figure is timed (the
timer of the package's own suite, :mod:`dnarig.bench`, so both measure the same way)."""

from __future__ import annotations

import os
from pathlib import Path

from dnarig.bench import median_seconds

__all__ = ["CORPUS", "RIG", "median_seconds"]

CORPUS = Path(os.environ.get("DNARIG_CONFORMANCE", Path(__file__).resolve().parents[1] / "tests" / "data" / "conformance"))
RIG = CORPUS / "metahuman_scale_behavior.dna"
