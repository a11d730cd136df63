"""What the benchmark scripts share: where the corpus rig is, and how a figure is timed."""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path
from typing import Callable

CORPUS = Path(os.environ.get("DNARIG_CONFORMANCE", Path(__file__).resolve().parents[1] / ".." / "shared" / "conformance"))
RIG = CORPUS / "metahuman_scale_behavior.dna"


def median_seconds(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``repeat`` calls, after one warm-up call (caches, compilation)."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)
