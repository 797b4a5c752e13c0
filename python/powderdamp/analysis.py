"""Time-series analysis: block averaging and steady-state detection.

- :func:`block_average`: mean and its standard error from correlated samples by the blocking
  method of Flyvbjerg & Petersen (J. Chem. Phys. 91, 461, 1989): samples are averaged in
  pairs repeatedly; the standard error of the block means grows with block size until blocks
  are uncorrelated. We take the largest estimate over levels with at least ``MIN_BLOCKS``
  blocks (conservative where the plateau is not reached).
- :func:`steady_state_start`: the earliest start (on a grid of fractions of the series) after
  which the series is stationary: the means of the first and second halves of the remaining
  window agree within ``TREND_SIGMAS`` combined standard errors (no trend), and so do their
  fluctuations (standard deviations within a factor ``SPREAD_RATIO``).
"""

from __future__ import annotations

import numpy as np

MIN_BLOCKS = 8
TREND_SIGMAS = 2.0
SPREAD_RATIO = 1.5
START_GRID = tuple(k / 20 for k in range(15))  # 0 %, 5 %, ..., 70 % of the series
MIN_SAMPLES = 16


def block_average(x) -> tuple[float, float]:
    """Mean of ``x`` and its standard error, accounting for correlation (blocking)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    if n == 0:
        return float("nan"), float("nan")
    mean = float(x.mean())
    if n < 2:
        return mean, float("nan")
    best = float(x.std(ddof=1) / np.sqrt(n))
    blocks = x
    while blocks.size // 2 >= MIN_BLOCKS:
        m = blocks.size // 2
        blocks = 0.5 * (blocks[: 2 * m : 2] + blocks[1 : 2 * m : 2])
        best = max(best, float(blocks.std(ddof=1) / np.sqrt(blocks.size)))
    return mean, best


def steady_state_start(x) -> int | None:
    """Index from which ``x`` is steady (no trend), or None if it never is on the grid."""
    x = np.asarray(x, dtype=float)
    n = x.size
    for f in START_GRID:
        i0 = int(round(f * n))
        w = x[i0:]
        if w.size < MIN_SAMPLES:
            break
        h = w.size // 2
        m1, e1 = block_average(w[:h])
        m2, e2 = block_average(w[h:])
        s1, s2 = w[:h].std(), w[h:].std()
        same_spread = max(s1, s2) <= SPREAD_RATIO * min(s1, s2) or max(s1, s2) == 0.0
        if abs(m1 - m2) <= TREND_SIGMAS * np.hypot(e1, e2) and same_spread:
            return i0
    return None
