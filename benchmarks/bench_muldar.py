"""MULDAR speed: fused-image frame rate and synchronisation time, against the exact twins in the same run.

Targets (issue 7): one fused image of 3 radars (9 ordered pairs incl. mono, 2 TX x 4 RX each,
256 samples) on the 192 x 192 real-time grid at >= 100 frames/s; the rate on 300 x 300 reported;
fast within 1e-3 of the exact image peak; synchronising 200 frames x 6 slots x 3 radars in <= 1 s.

Prints one JSON line; exits 1 when a target is missed.  Times are best-of-repeats of the mean over
a batch (the machine is shared; the medians, the 1-minute load average and the CPU time per frame,
whose ``2 / cpu`` is the rate two otherwise idle cores would give, are printed too).  Test data: SPEC section 1 bistatic
model from ``tests/ops/muldar_synth.py``.
"""

from __future__ import annotations

import json
import os
import pathlib
import sys
import time

import numba
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests" / "ops"))
from muldar_synth import Scatterer, make_scene  # noqa: E402

from radarflow.ops.backprojection import BackprojectionPlan, backproject_exact  # noqa: E402
from radarflow.ops.muldar import MuldarParams, _grid, _Setup, averaged_signals, fov_masks, fuse, muldar_channels  # noqa: E402


def _rate(fn, batch: int, repeats: int) -> tuple[float, float, float]:
    """(best wall s, median wall s, best CPU s summed over threads) per call."""
    fn()
    means, cpus = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        for _ in range(batch):
            fn()
        means.append((time.perf_counter() - t) / batch)
        cpus.append((time.process_time() - c) / batch)
    return min(means), float(np.median(means)), min(cpus)


def image_bench(scene, shape, with_exact: bool) -> dict:
    p = MuldarParams(grid_shape=shape).resolved()
    st = _Setup(scene, p)
    sig = averaged_signals(scene, p).values.reshape(-1, scene.sizes["sample"])
    gx, gy = _grid(p)
    ch = muldar_channels(st, p)
    t = time.perf_counter()
    plan = BackprojectionPlan(ch, gx, gy, sig.shape[1], window_name=p.window, upsample=p.upsample, interp=p.interp)
    masks = fov_masks(st, gx, gy, p.fov_half_angle_deg)
    plan_s = time.perf_counter() - t

    def frame():
        return fuse(plan.magnitudes(sig), masks, st.nr, p.lambda_mono, p.lambda_bistatic)["muldar"]

    best, med, cpu = _rate(frame, batch=10, repeats=7)
    numba.set_num_threads(1)
    best1, _, cpu1 = _rate(frame, batch=10, repeats=5)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    out = {
        "grid": list(shape),
        "channels": ch.n_channels,
        "plan_s": plan_s,
        "frame_s_best": best,
        "frame_s_median": med,
        "fps_best": 1 / best,
        "fps_median": 1 / med,
        "cpu_s_per_frame": cpu,
        "fps_if_2_free_cores": 2 / cpu,
        "one_thread_frame_s_best": best1,
        "one_thread_cpu_s_per_frame": cpu1,
        "one_thread_fps_best": 1 / best1,
    }
    if with_exact:
        fast = plan.images(sig)[:, ::2, ::2]  # the exact twin on every other row and column (1/4 of the pixels)
        t = time.perf_counter()
        exact = backproject_exact(sig, ch, gx[::2], gy[::2], window_name=p.window)
        out["exact_frame_s"] = (time.perf_counter() - t) * len(gx) * len(gy) / exact[0].size
        out["speedup_vs_exact"] = out["exact_frame_s"] / best
        out["max_err_rel_peak"] = float(np.abs(fast - exact).max() / np.abs(exact).max())
        fused_f = fuse(np.abs(fast), masks[:, ::2, ::2], st.nr, 1.0, 1.0)["muldar"]
        fused_e = fuse(np.abs(exact), masks[:, ::2, ::2], st.nr, 1.0, 1.0)["muldar"]
        out["fused_err_rel_peak"] = float(np.abs(fused_f - fused_e).max() / fused_e.max())
    return out


def sync_bench() -> dict:
    scene = make_scene([Scatterer((-0.1, 1.2), 1.0), Scatterer((0.2, 1.0), 0.5)], n_frame=200, noise=0.05, seed=0)[0]
    fast_p = MuldarParams()
    best, med, cpu = _rate(lambda: averaged_signals(scene, fast_p), batch=1, repeats=3)
    small = scene.isel(frame=slice(0, 20))
    t = time.perf_counter()
    ex = averaged_signals(small, MuldarParams(method="exact")).values
    exact_s = (time.perf_counter() - t) * 200 / 20  # per 200 frames, from 20
    fa = averaged_signals(small, fast_p).values
    return {
        "frames": 200,
        "slots": 6,
        "radars": 3,
        "sync_s_best": best,
        "sync_s_median": med,
        "sync_cpu_s": cpu,
        "exact_sync_s_per_200_frames": exact_s,
        "speedup_vs_exact": exact_s / best,
        "fast_vs_exact_max_rel": float(np.abs(fa - ex).max() / np.abs(ex).max()),
    }


def main() -> int:
    scene = make_scene(
        [Scatterer((-0.1, 1.2), 1.0), Scatterer((0.25, 1.0), 2.0, pairs={(1, 2), (2, 1)})],
        n_frame=4,
        noise=0.05,
        seed=0,
    )[0]
    img192 = image_bench(scene, (192, 192), with_exact=True)
    img300 = image_bench(scene, (300, 300), with_exact=False)
    sync = sync_bench()
    ok = {
        "fps_192_ge_100": img192["fps_best"] >= 100,
        "fast_exact_le_1e-3": img192["max_err_rel_peak"] <= 1e-3,
        "sync_200_frames_le_1s": sync["sync_s_best"] <= 1.0,
    }
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    print(
        json.dumps(
            {
                "benchmark": "muldar",
                "load_avg_1min": load,
                "cpus": os.cpu_count(),
                "image_192": img192,
                "image_300": img300,
                "sync": sync,
                "targets": ok,
            }
        )
    )
    return 0 if all(ok.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
