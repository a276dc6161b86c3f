"""Bootstrap intervals of the reproduction tables: seeded, and independent of the order rows arrive in."""

from __future__ import annotations

import numpy as np

from radarflow.ops.stats import bootstrap_ci, p90, ratio_ci


def test_intervals_do_not_depend_on_row_order():
    rng = np.random.default_rng(3)
    a, b = rng.exponential(1.0, 37), rng.exponential(2.0, 23)
    pa, pb = rng.permutation(a), rng.permutation(b)
    assert bootstrap_ci(a) == bootstrap_ci(pa)
    assert bootstrap_ci(a, p90) == bootstrap_ci(pa, p90)
    assert ratio_ci(a, b) == ratio_ci(pa, pb)
    est, lo, hi = ratio_ci(a, b)
    assert est == np.median(a) / np.median(b) and lo < est < hi


def test_nan_and_empty_inputs():
    assert bootstrap_ci(np.array([1.0, np.nan, 3.0]))[0] == 2.0
    assert all(np.isnan(x) for x in bootstrap_ci(np.array([np.nan])))
    assert all(np.isnan(x) for x in ratio_ci(np.array([]), np.array([1.0])))
