"""Joint-group preparation: the column reordering of riglogic-eval 7.3 step 4."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from dnarig.stages.joint_groups import lod_column_order


def spec_column_order(nonzero: np.ndarray, rows_per_lod) -> tuple[np.ndarray, np.ndarray]:
    """The specification's pseudo-code, transcribed literally (quadratic, but obviously right)."""
    cols = nonzero.shape[1]
    order, nz = np.arange(cols), nonzero.copy()
    counts = np.zeros(len(rows_per_lod), np.intp)
    start, lod = cols - 1, 0
    while start >= 0 and lod < len(rows_per_lod):
        unused = np.nonzero(~nz[:rows_per_lod[lod], :start + 1].any(axis=0))[0]
        if len(unused):
            c = unused[-1]
            order[[c, start]] = order[[start, c]]
            nz[:, [c, start]] = nz[:, [start, c]]
            start -= 1
        else:
            counts[lod] = start + 1
            lod += 1
    return order, counts


def test_spec_example() -> None:
    """Three columns where only c0 is unused by LOD 1 become [c2, c1, c0], cols = [3, 2]."""
    nz = np.array([[False, True, True], [True, False, False]])
    order, counts = lod_column_order(nz, [2, 1])
    assert order.tolist() == [2, 1, 0] and counts.tolist() == [3, 2]


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 10), st.integers(0, 10), st.integers(1, 5), st.floats(0, 1), st.integers(0, 2**31 - 1))
def test_matches_the_specification(rows: int, cols: int, lods: int, density: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    nz = rng.random((rows, cols)) < density
    per_lod = np.sort(rng.integers(0, rows + 1, lods))[::-1]
    order, counts = lod_column_order(nz, per_lod)
    want_order, want_counts = spec_column_order(nz, per_lod)
    assert order.tolist() == want_order.tolist() and counts.tolist() == want_counts.tolist()
