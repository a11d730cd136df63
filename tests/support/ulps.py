"""How far the numpy backend's own results move when its inputs move by a few float32 ulps:
the yardstick for elements of an ill-conditioned computation (issue 20's tolerance rule)."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np


def nudge(a: np.ndarray, rng: np.random.Generator, ulps: int = 3) -> np.ndarray:
    """``a`` (float32) with every element moved by a random whole number of ulps in ``[-ulps, ulps]``."""
    out = np.array(a, np.float32)
    steps = rng.integers(-ulps, ulps + 1, out.shape)
    for s in range(1, ulps + 1):
        toward = np.where(steps > 0, np.float32(np.inf), np.float32(-np.inf))
        out = np.where(np.abs(steps) >= s, np.nextafter(out, toward), out)
    return out


def spread(evaluate: Callable[..., Sequence[np.ndarray]], inputs: Sequence[np.ndarray], samples: int = 4,
           ulps: int = 3, seed: int = 0) -> list[np.ndarray]:
    """Per output of ``evaluate(*inputs)``, the largest change over ``samples`` evaluations
    with all inputs nudged by up to ``ulps`` ulps."""
    rng = np.random.default_rng(seed)
    base = [np.asarray(o, np.float64) for o in evaluate(*inputs)]
    worst = [np.zeros_like(b) for b in base]
    for _ in range(samples):
        moved = evaluate(*[nudge(x, rng, ulps) for x in inputs])
        worst = [np.fmax(w, np.abs(np.asarray(m, np.float64) - b)) for w, m, b in zip(worst, moved, base)]
    return worst


def check_close(name: str, expected: np.ndarray, actual: np.ndarray, atol: float, rtol: float,
                moves: Callable[[], np.ndarray], factor: float = 10.0) -> int:
    """Assert ``|actual - expected| <= atol + rtol |expected|`` per element, or for elements
    that miss it ``<= factor x`` the measured ``moves()`` (numpy's own movement, computed only
    when needed). NaN must match NaN. Returns how many elements needed the second rule."""
    expected, actual = np.asarray(expected, np.float64), np.asarray(actual, np.float64)
    assert expected.shape == actual.shape, f"{name}: shape {actual.shape}, expected {expected.shape}"
    both_nan = np.isnan(expected) & np.isnan(actual)
    err = np.where(both_nan, 0.0, np.abs(actual - expected))
    miss = ~(err <= atol + rtol * np.abs(expected))
    if not miss.any():
        return 0
    bound = factor * moves()
    bad = miss & ~(err <= bound)
    if bad.any():
        at = tuple(int(i) for i in np.argwhere(bad)[0])
        raise AssertionError(f"{name}: {int(bad.sum())} element(s) off, e.g. at {at}: {actual[at]!r} vs numpy "
                             f"{expected[at]!r} (|diff| {err[at]:.3g}; numpy moves {bound[at] / factor:.3g} "
                             f"when its inputs move by a few ulps)")
    return int(miss.sum())
