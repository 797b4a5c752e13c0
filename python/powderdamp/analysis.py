"""Time-series analysis: block averaging, trend test and steady-state detection.

- :func:`block_average`: mean and its standard error from correlated samples by the blocking
  method of Flyvbjerg & Petersen (J. Chem. Phys. 91, 461, 1989): samples are averaged in
  pairs repeatedly; the standard error of the block means grows with block size until blocks
  are uncorrelated. We take the largest estimate over levels with at least ``MIN_BLOCKS``
  blocks (conservative where the plateau is not reached).
- :func:`trend`: least-squares slope of a series against its sample index and the slope's
  standard error for correlated samples: ``se_b = se_mean / std(i)``, with ``se_mean`` the
  blocking error of the mean of the detrended series (for independent samples this is the
  textbook ``σ/sqrt(Σ(i − ī)²)``; blocking inflates it by the statistical inefficiency).
- :func:`steady_state_start`: the earliest start (on a grid of fractions of the series) after
  which the window is steady: its slope is consistent with zero (``|b| ≤ TREND_SIGMAS se_b``)
  and its fluctuations do not grow (standard deviations of the two halves within a factor
  ``SPREAD_RATIO``), in each of the series given (a shear run: the wall's stress and the
  powder's kinetic energy). None when no start on the grid passes: the run is not steady.
- :func:`equilibration_start`: the start chosen by pymbar's ``detect_equilibration``
  (Chodera, J. Chem. Theory Comput. 12, 1799, 2016; maximum number of effectively
  uncorrelated samples), reported beside ours as a cross-check.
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


def trend(x) -> tuple[float, float]:
    """Slope of ``x`` per sample and its standard error for correlated samples (module doc)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    if n < 3:
        return float("nan"), float("nan")
    i = np.arange(n, dtype=float)
    i -= i.mean()
    b = float(np.dot(i, x - x.mean()) / np.dot(i, i))
    _, se_mean = block_average(x - b * i)
    return b, float(se_mean / i.std())


def is_steady(x) -> bool:
    """Whether the window ``x`` has no trend and no growing fluctuations. A window without any
    fluctuation (a stress that is still exactly zero, no particle having reached the wall) gives
    nothing to judge by and is not steady."""
    x = np.asarray(x, dtype=float)
    if x.size < MIN_SAMPLES:
        return False
    b, se = trend(x)
    h = x.size // 2
    s1, s2 = x[:h].std(), x[h:].std()
    if max(s1, s2) == 0.0:
        return False
    same_spread = max(s1, s2) <= SPREAD_RATIO * min(s1, s2)
    no_trend = abs(b) <= TREND_SIGMAS * se or b == 0.0
    return bool(no_trend and same_spread)


def steady_state_start(x, *others) -> int | None:
    """Index from which ``x``, and each series of ``others`` (of the same length), is steady
    (no trend), or None if they never are on the grid."""
    series = [np.asarray(s, dtype=float) for s in (x, *others)]
    n = series[0].size
    if any(s.size != n for s in series):
        raise ValueError("steady_state_start: the series differ in length")
    for f in START_GRID:
        i0 = int(round(f * n))
        if n - i0 < MIN_SAMPLES:
            break
        if all(is_steady(s[i0:]) for s in series):
            return i0
    return None


def equilibration_start(x) -> int | None:
    """Start index chosen by pymbar's ``detect_equilibration`` (None for too short a series)."""
    x = np.asarray(x, dtype=float)
    if x.size < MIN_SAMPLES or not np.isfinite(x).all() or x.std() == 0.0:
        return None
    import contextlib
    import io
    import logging

    # pymbar prints a banner on import and logs a caution on every call: keep stdout clean
    # (studies print JSON there).
    with contextlib.redirect_stdout(io.StringIO()):
        logging.getLogger("pymbar").setLevel(logging.ERROR)
        from pymbar.timeseries import detect_equilibration

        t0, _, _ = detect_equilibration(x)
    return int(t0)
