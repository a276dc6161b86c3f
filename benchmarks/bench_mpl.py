"""Speed of the MPL pipeline and of the TTW simulator (issue 6 item 5, issue 4 item 4).

Workload: the largest TTW experiment, 5 positions x 12 orientations x 30 s at
17 fps (510 frames x 188 bins per capture), 5 people behind the wall.

Measured in the same run:
* ``simulate_s``: building that experiment with the X4 forward model (target <= 30 s);
* ``pipeline_s``: :func:`radarflow.ops.mpl.mpl_localize` with the defaults onto a
  10 m x 10 m grid at 1 cm (1001 x 1001 pixels), both variants (target <= 0.5 s);
* ``rings_fast_s``: eqs. 6-7 alone (``ring_maps``, fast) for the rings the
  pipeline found;
* ``rings_numpy_s``: the straightforward numpy reference: eq. 6 evaluated over
  the whole grid for every ring (one ``exp`` per pixel and ring, distances computed
  once per position), then eq. 7 by enumerating the subsets.  If it would take
  long it is measured on a band of grid rows and scaled by the row count (the
  cost is linear in the rows); ``rings_numpy_scaled`` says so.
* ``pipeline_exact_s``: the whole pipeline with ``method="exact"`` (numpy
  everywhere), on a 2 cm grid (scaled x4 to 1 cm) for a second ratio.

Prints one JSON line; exits 1 when a target is missed (pipeline <= 0.5 s,
rings >= 10x faster than numpy, simulation <= 30 s).
"""

from __future__ import annotations

import itertools
import json
import sys
import time

import numpy as np

from radarflow.ops.mpl import MplParams, default_min_subset, mpl_localize, ring_maps
from radarflow.ops.scenarios_ttw import build_ttw, simulated_dataset


def best_of(fn, n: int = 3) -> float:
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def numpy_rings(x, y, centres, rings, sigma, n_p):
    maps = []
    for c, radii in zip(centres, rings):
        rho = np.sqrt((x[None, :] - c[0]) ** 2 + (y[:, None] - c[1]) ** 2)
        m = np.zeros_like(rho)
        for r in radii:
            m += np.exp(-((rho - r) ** 2) / (2 * sigma**2)) / np.sqrt(2 * np.pi * sigma**2)
        maps.append(m)
    out = np.zeros_like(maps[0])
    for k in range(n_p, len(maps) + 1):
        for sub in itertools.combinations(range(len(maps)), k):
            out += np.prod([maps[i] for i in sub], axis=0)
    return out


def main() -> int:
    t0 = time.perf_counter()
    exp = build_ttw(0, {"positions": "5", "rotation": "true", "people": "5", "duration_s": "30"}, wall=True)
    simulate_s = time.perf_counter() - t0
    ds = simulated_dataset(exp)
    trial = ds.sel(trial="t000")
    params = MplParams(extent_m=(-5.0, 5.0, 0.0, 10.0), resolution_m=0.01)
    res = mpl_localize(trial, params)  # warm-up (numba cache / compile)
    pipeline_s = best_of(lambda: mpl_localize(trial, params))

    x = np.asarray(res.maps.x.values, float)
    y = np.asarray(res.maps.y.values, float)
    centres = np.asarray(res.maps.radar_xy.values, float)
    rings = [np.asarray(v, float) for v in res.extra["ranges_m"].values()]
    n_p = default_min_subset(len(centres))
    rings_fast_s = best_of(lambda: ring_maps(x, y, centres, rings, sigma=params.sigma_i_m, min_subset=n_p))

    rows = len(y)
    band = rows if sum(len(r) for r in rings) * rows * len(x) < 2e8 else 100
    yb = y[:band]
    rings_numpy_s = best_of(lambda: numpy_rings(x, yb, centres, rings, params.sigma_i_m, n_p), n=1) * rows / band
    ref = numpy_rings(x, yb, centres, rings, params.sigma_i_m, n_p)
    fast_band, _ = ring_maps(x, yb, centres, rings, sigma=params.sigma_i_m, min_subset=n_p)
    max_rel_err = float(np.abs(fast_band - ref).max() / max(np.abs(ref).max(), 1e-300))

    p2 = MplParams(extent_m=(-5.0, 5.0, 0.0, 10.0), resolution_m=0.02, method="exact")
    pipeline_exact_s = best_of(lambda: mpl_localize(trial, p2), n=1) * 4

    out = {
        "benchmark": "mpl",
        "workload": "5 positions x 12 orientations x 510 frames x 188 bins, 5 people, wall; grid 10 m x 10 m at 1 cm",
        "simulate_s": round(simulate_s, 3),
        "pipeline_s": round(pipeline_s, 4),
        "rings_fast_s": round(rings_fast_s, 4),
        "rings_numpy_s": round(rings_numpy_s, 3),
        "rings_numpy_scaled": band != rows,
        "rings_speedup": round(rings_numpy_s / rings_fast_s, 1),
        "pipeline_exact_s_scaled_from_2cm": round(pipeline_exact_s, 3),
        "pipeline_speedup_vs_exact": round(pipeline_exact_s / pipeline_s, 1),
        "n_rings": int(sum(len(r) for r in rings)),
        "ring_max_rel_err": max_rel_err,
        "targets": {"pipeline_s": 0.5, "rings_speedup": 10.0, "simulate_s": 30.0},
    }
    ok = pipeline_s <= 0.5 and out["rings_speedup"] >= 10 and simulate_s <= 30
    out["ok"] = bool(ok)
    print(json.dumps(out))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
