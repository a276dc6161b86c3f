"""Summary statistics with bootstrap confidence intervals (for paper-reproduction tables)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def bootstrap_ci(
    values: np.ndarray,
    stat: Callable[[np.ndarray], float] = np.median,
    *,
    n_boot: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(estimate, low, high)``: the statistic and its percentile bootstrap interval.

    Resamples ``values`` with replacement ``n_boot`` times (seeded, and on the
    sorted values, so a table does not depend on the order its rows were
    read in; ``stat`` must not depend on order either).  NaN for an empty input.

    Examples
    --------
    >>> est, lo, hi = bootstrap_ci(np.arange(100.0))
    >>> lo <= est <= hi
    True
    """
    v = np.asarray(values, float)
    v = np.sort(v[np.isfinite(v)])
    if v.size == 0:
        return (float("nan"),) * 3
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, v.size, size=(n_boot, v.size))
    boots = np.array([stat(v[i]) for i in idx])
    a = (1 - level) / 2
    return float(stat(v)), float(np.quantile(boots, a)), float(np.quantile(boots, 1 - a))


def p90(v: np.ndarray) -> float:
    return float(np.quantile(v, 0.9))


def ratio_ci(
    num: np.ndarray, den: np.ndarray, stat: Callable[[np.ndarray], float] = np.median, *, n_boot: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """``stat(num) / stat(den)`` with an interval from resampling both (sorted) sets independently."""
    a, b = np.asarray(num, float), np.asarray(den, float)
    a, b = np.sort(a[np.isfinite(a)]), np.sort(b[np.isfinite(b)])
    if a.size == 0 or b.size == 0:
        return (float("nan"),) * 3
    rng = np.random.default_rng(seed)
    r = [stat(a[rng.integers(0, a.size, a.size)]) / max(stat(b[rng.integers(0, b.size, b.size)]), 1e-12) for _ in range(n_boot)]
    return float(stat(a) / max(stat(b), 1e-12)), float(np.quantile(r, 0.025)), float(np.quantile(r, 0.975))
