"""Coarticulation by dominance functions (after Cohen & Massaro, 1993), per articulator channel.

Each viseme span ``i`` pulls every control of a channel towards its target ``T[i]`` with a
dominance that is ``alpha[i]`` inside the span and decays exponentially outside it:
``alpha * exp(-rate_before * (start - t))`` before it (anticipation: a span reaches back in
time, as lips round or close ahead of the sound) and ``alpha * exp(-rate_after * (t - end))``
after it (carry-over). A control's value is the dominance-weighted mean of the targets::

    value(t) = sum_i D_i(t) * T[i] / sum_i D_i(t)

Strong, narrow dominances (bilabial closure, lip-teeth contact) win over their neighbours;
weak ones (the lips during /t/, /k/) let the neighbours' shapes show through, which is how
the lips round already during the /k/ of "coo".
"""

from __future__ import annotations

import numpy as np

__all__ = ["dominance", "blend"]

#: dominance below exp(-30) of its peak is ignored (keeps the work linear in the frames; the
#: result moves by less than 1e-11 of the targets' range)
_CUTOFF = 30.0


def dominance(times: np.ndarray, start: np.ndarray, end: np.ndarray, alpha: np.ndarray,
              rate_before: np.ndarray, rate_after: np.ndarray) -> np.ndarray:
    """Dominance of each of ``S`` spans at each of ``times (F,)`` seconds: ``(F, S)`` float64.
    ``start``, ``end`` (seconds), ``alpha`` and the decay rates (1/s) are ``(S,)``."""
    t = np.asarray(times, np.float64)[:, None]
    before = np.maximum(start[None, :] - t, 0.0) * rate_before[None, :]
    after = np.maximum(t - end[None, :], 0.0) * rate_after[None, :]
    return alpha[None, :] * np.exp(-np.minimum(before + after, 50.0))


def blend(times: np.ndarray, start: np.ndarray, end: np.ndarray, targets: np.ndarray, alpha: np.ndarray,
          rate_before: np.ndarray, rate_after: np.ndarray, chunk: int = 512) -> np.ndarray:
    """Dominance-weighted targets at ``times (F,)``: ``(F, C)`` float64 for ``targets (S, C)``
    and per-span ``start, end, alpha, rate_before, rate_after (S,)`` (see :func:`dominance`).

    Spans must be sorted by start time. Frames are done ``chunk`` at a time against only the
    spans close enough to matter, so long takes cost time linear in their length."""
    times = np.asarray(times, np.float64)
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    targets = np.asarray(targets, np.float64)
    out = np.zeros((len(times), targets.shape[1]))
    if len(start) == 0:
        return out
    reach_before = float(_CUTOFF / np.min(rate_before))
    reach_after = float(_CUTOFF / np.min(rate_after))
    latest_end = np.maximum.accumulate(end)
    for a in range(0, len(times), chunk):
        t = times[a:a + chunk]
        lo = int(np.searchsorted(latest_end, t[0] - reach_after, side="left"))
        hi = int(np.searchsorted(start, t[-1] + reach_before, side="right"))
        lo, hi = min(lo, max(hi - 1, 0)), max(hi, lo + 1)
        d = dominance(t, start[lo:hi], end[lo:hi], alpha[lo:hi], rate_before[lo:hi], rate_after[lo:hi])
        out[a:a + chunk] = (d @ targets[lo:hi]) / np.maximum(d.sum(axis=1, keepdims=True), 1e-300)
    return out
