"""Benchmark: 2-D OS-CFAR clutter (17 x 17 window, 7 x 7 guard, median) on a 200 x 360 map.

Compares, in the same run, :func:`radarflow.ops.cfar.clutter_map` (numba
sliding median over a bitset of the cells' global ranks, exact) with ``scipy.ndimage.rank_filter`` on the
240-cell ring footprint (the same statistic) and, for scale,
``scipy.ndimage.median_filter(size=17)`` (no guard).  Prints one JSON line;
exits 1 when the fast median exceeds 10 ms or is less than 20x faster than
``rank_filter``, or when the results differ in the interior.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
from scipy import ndimage

from radarflow.ops.cfar import clutter_map


def _times(fn, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(1e3 * (time.perf_counter() - t))
    return out


def main() -> int:
    rng = np.random.default_rng(0)
    img = rng.exponential(size=(200, 360)) * (1 + 50 * (rng.random((200, 360)) < 0.01))
    ring = np.ones((17, 17), bool)
    ring[5:12, 5:12] = False
    clutter_map(img)  # compile
    fast = _times(lambda: clutter_map(img), 31)
    cpu = []
    for _ in range(11):
        c = time.process_time()
        clutter_map(img)
        cpu.append(1e3 * (time.process_time() - c))
    c = time.process_time()
    ndimage.rank_filter(img, 120, footprint=ring)
    cpu_rank = 1e3 * (time.process_time() - c)
    fast_wrap = _times(lambda: clutter_map(img, wrap=True), 11)
    rank = _times(lambda: ndimage.rank_filter(img, 120, footprint=ring), 5)
    median17 = _times(lambda: ndimage.median_filter(img, size=17), 3)
    exact = _times(lambda: clutter_map(img, method="exact"), 3)
    same = bool(np.array_equal(clutter_map(img)[8:-8, 8:-8], ndimage.rank_filter(img, 120, footprint=ring)[8:-8, 8:-8]))
    fm, rm = float(np.median(fast)), float(np.median(rank))
    out = {
        "benchmark": "os_cfar_200x360",
        "fast_ms_median": round(fm, 2),
        "fast_ms_best": round(min(fast), 2),
        "fast_wrap_ms_median": round(float(np.median(fast_wrap)), 2),
        "scipy_rank_filter_ring_ms_median": round(rm, 1),
        "scipy_median_filter_17_ms_median": round(float(np.median(median17)), 1),
        "exact_twin_ms_median": round(float(np.median(exact)), 1),
        "speedup_vs_rank_filter": round(rm / fm, 1),
        "fast_cpu_ms_median": round(float(np.median(cpu)), 2),
        "rank_filter_cpu_ms": round(cpu_rank, 1),
        "cpu_note": "process CPU time of all threads: load-robust; the fast kernel runs on 2 threads",
        "load_average_1min": round(os.getloadavg()[0], 2),
        "identical_to_rank_filter_interior": same,
        "targets": {"fast_ms": 10, "speedup": 20},
    }
    ok = fm <= 10 and rm / fm >= 20 and same
    out["pass"] = bool(ok)
    print(json.dumps(out))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
