"""Benchmark: Hydra single + double + triple bounce for one beam at paper resolution.

Workload (issue 5, item 6): cascade (9 TX beamforming towards 0 deg, 16 RX),
256 samples, polar grid 0.3-8 m at 6 cm; single and double bounce over
+-90 deg, triple bounce over 360 deg, 1 deg steps; |S1| = |S2| = 6 anchors,
triple bounce over the paper's S1 x S2 (36 pairs) and over the default
S1 x (S1 u S2) (72 pairs).

Reported (one JSON line): median wall time of the fast kernels; two plain
numpy references measured on a random subset of the pixels and scaled
linearly to the full grid (stated in the output): the direct per-frequency
sum (``matched_filter_numpy``: ``exp`` of every (pixel, tx, rx, sample) term)
and a plain numpy range-FFT + linear-interpolation evaluation per (pixel, tx,
rx) (the ~15 s class the issue quotes; the pass criterion uses this, the
smaller ratio); the speed-ups; and fast/exact agreement (max |fast - exact|
/ max |exact| on a subsampled grid, exact = the float64 direct sum).  Exits 1
when a target is missed: <= 50 ms median, >= 200x, agreement <= 1e-3.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from radarflow.ops.multibounce import (
    Chirp,
    Elements,
    PolarGrid,
    double_bounce,
    matched_filter_numpy,
    path_lengths,
    single_bounce,
    triple_bounce,
)
from radarflow.schemas.conventions import C, centre_frequency_hz, element_table, fmcw_model, steering_weights

CHIRP = Chirp(77e9, 79e12, 10e6, 4e-6, 256)


def _data(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, Elements, np.ndarray, np.ndarray]:
    tab = element_table("ti-awr2243-cascade")
    el = Elements(tab.tx_pos, tab.rx_pos)
    lam = C / centre_frequency_hz(CHIRP.start_freq_hz, CHIRP.slope_hz_per_s, CHIRP.adc_start_s, CHIRP.n_sample,
                                  CHIRP.sample_rate_hz)
    w = np.zeros(12, complex)
    w[3:] = steering_weights(tab.tx_pos[3:, 1], 0.0, lam)
    az = np.deg2rad(rng.uniform(-80, 80, 12))
    rg = rng.uniform(1, 6, 12)
    s1 = np.stack([rg[:6] * np.cos(az[:6]), rg[:6] * np.sin(az[:6])], -1)
    s2 = np.stack([rg[6:] * np.cos(az[6:]), rg[6:] * np.sin(az[6:])], -1)
    y = np.zeros((16, CHIRP.n_sample), complex)
    for p in np.concatenate([s1, s2]):  # single-bounce returns of every anchor (physics, not the adjoint)
        lt = np.hypot(*(p[None] - tab.tx_pos).T)
        lr = np.hypot(*(p[None] - tab.rx_pos).T)
        y += np.einsum("t,trn->rn", w, fmcw_model(lt[:, None] + lr[None], CHIRP.sample_times(), CHIRP.start_freq_hz,
                                                  CHIRP.slope_hz_per_s)) / (lt.mean() * lr.mean())
    y += 1e-3 * (rng.standard_normal(y.shape) + 1j * rng.standard_normal(y.shape))
    return y, w, el, s1, s2


def numpy_interp(y: np.ndarray, w: np.ndarray, lengths: np.ndarray, upsample: int = 8) -> np.ndarray:
    """Plain numpy range-FFT + linear interpolation of the same sum, one (pixel, tx, rx) term at a time."""
    n_w = CHIRP.n_sample
    n_fft = upsample * n_w
    n_c = (n_w - 1) / 2
    spec = np.fft.fft(y, n=n_fft, axis=-1)
    kappa = CHIRP.slope_hz_per_s * n_fft / (CHIRP.sample_rate_hz * C)
    m = kappa * lengths  # (P, T, R)
    i0 = np.floor(m).astype(int)
    f = m - i0
    r = np.arange(y.shape[0])[None, None, :]
    prof0 = spec[r, i0 % n_fft] * np.exp(2j * np.pi * n_c * i0 / n_fft)
    prof1 = spec[r, (i0 + 1) % n_fft] * np.exp(2j * np.pi * n_c * (i0 + 1) / n_fft)
    val = prof0 * (1 - f) + prof1 * f
    tau = lengths / C
    carrier = np.exp(-2j * np.pi * (CHIRP.ref_freq_hz * tau - CHIRP.slope_hz_per_s * tau**2 / 2))
    return np.einsum("t,ptr->p", np.conj(w), carrier * val) / n_w


def _times_ms(fn, n: int) -> np.ndarray:
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return 1e3 * np.array(ts)


def _median_ms(fn, n: int) -> float:
    return float(np.median(_times_ms(fn, n)))


def main() -> int:
    rng = np.random.default_rng(0)
    y, w, el, s1, s2 = _data(rng)
    g_half = PolarGrid.regular(0.3, 8.0, 0.06, -90, 90, 1)
    g_full = PolarGrid.regular(0.3, 8.0, 0.06, -180, 179, 1)
    xh, xf = g_half.xy(), g_full.xy()
    pairs36 = np.array([(p, q) for p in s1 for q in s2])
    pairs72 = np.array([(p, q) for p in s1 for q in np.concatenate([s1, s2])])

    def run(pairs: np.ndarray) -> None:
        single_bounce(y, w, el, CHIRP, xh)
        double_bounce(y, w, el, CHIRP, xh, s1, average=True)
        triple_bounce(y, w, el, CHIRP, xf, pairs, average=True)

    run(pairs72)  # compile / warm caches
    parts = {
        "single_ms": _median_ms(lambda: single_bounce(y, w, el, CHIRP, xh), 15),
        "double_ms": _median_ms(lambda: double_bounce(y, w, el, CHIRP, xh, s1, average=True), 15),
        "triple36_ms": _median_ms(lambda: triple_bounce(y, w, el, CHIRP, xf, pairs36, average=True), 15),
        "triple72_ms": _median_ms(lambda: triple_bounce(y, w, el, CHIRP, xf, pairs72, average=True), 15),
    }
    ts36 = _times_ms(lambda: run(pairs36), 21)
    total36, best36 = float(np.median(ts36)), float(ts36.min())  # best and median of the same 21 runs
    cpu = []
    for _ in range(7):
        c = time.process_time()
        run(pairs36)
        cpu.append(1e3 * (time.process_time() - c))
    cpu36 = float(np.median(cpu))
    total72 = _median_ms(lambda: run(pairs72), 21)

    # straightforward numpy reference on a pixel subset, scaled to the full workload
    n_sub = 48
    sub_h = xh.reshape(-1, 2)[rng.choice(xh.shape[0] * xh.shape[1], n_sub, replace=False)]
    sub_f = xf.reshape(-1, 2)[rng.choice(xf.shape[0] * xf.shape[1], n_sub, replace=False)]
    t = time.perf_counter()
    matched_filter_numpy(y, w, CHIRP, path_lengths(sub_h, el))
    t_single = (time.perf_counter() - t) / n_sub
    t = time.perf_counter()
    matched_filter_numpy(y, w, CHIRP, path_lengths(sub_h, el, tx_anchor=s1[0]))
    t_double = (time.perf_counter() - t) / n_sub
    t = time.perf_counter()
    matched_filter_numpy(y, w, CHIRP, path_lengths(sub_f, el, tx_anchor=pairs36[0, 0], rx_anchor=pairs36[0, 1]))
    t_triple = (time.perf_counter() - t) / n_sub
    n_h, n_f = xh.shape[0] * xh.shape[1], xf.shape[0] * xf.shape[1]
    numpy36_s = n_h * t_single + n_h * len(s1) * t_double + n_f * len(pairs36) * t_triple
    numpy72_s = numpy36_s + n_f * (len(pairs72) - len(pairs36)) * t_triple
    # the plain numpy range-FFT + interpolation version (the ~15 s class the issue quotes), same scaling
    n_int = 2000
    sub_h2 = xh.reshape(-1, 2)[rng.choice(n_h, n_int, replace=False)]
    sub_f2 = xf.reshape(-1, 2)[rng.choice(n_f, n_int, replace=False)]
    t = time.perf_counter()
    numpy_interp(y, w, path_lengths(sub_h2, el))
    i_single = (time.perf_counter() - t) / n_int
    t = time.perf_counter()
    numpy_interp(y, w, path_lengths(sub_h2, el, tx_anchor=s1[0]))
    i_double = (time.perf_counter() - t) / n_int
    t = time.perf_counter()
    numpy_interp(y, w, path_lengths(sub_f2, el, tx_anchor=pairs36[0, 0], rx_anchor=pairs36[0, 1]))
    i_triple = (time.perf_counter() - t) / n_int
    interp36_s = n_h * i_single + n_h * len(s1) * i_double + n_f * len(pairs36) * i_triple
    interp72_s = interp36_s + n_f * (len(pairs72) - len(pairs36)) * i_triple

    # fast vs exact on a subsampled grid (every 4th range and azimuth cell)
    sh, sf = xh[::4, ::4], xf[::4, ::4]
    agree = {}
    for name, fast, exact in (
        ("single", single_bounce(y, w, el, CHIRP, sh), single_bounce(y, w, el, CHIRP, sh, method="exact")),
        ("double", double_bounce(y, w, el, CHIRP, sh, s1), double_bounce(y, w, el, CHIRP, sh, s1, method="exact")),
        ("triple", triple_bounce(y, w, el, CHIRP, sf, pairs36[:12]),
         triple_bounce(y, w, el, CHIRP, sf, pairs36[:12], method="exact")),
    ):
        agree[name] = float(np.max(np.abs(fast - exact)) / np.max(np.abs(exact)))

    out = {
        "benchmark": "hydra_one_beam",
        "grid": {"single_double": list(g_half.shape), "triple": list(g_full.shape)},
        **{k: round(v, 2) for k, v in parts.items()},
        "total_ms_median_s1xs2_36pairs": round(total36, 2),
        "total_ms_median_s1x(s1+s2)_72pairs": round(total72, 2),
        "numpy_direct_sum_s_36pairs": round(numpy36_s, 1),
        "numpy_direct_sum_s_72pairs": round(numpy72_s, 1),
        "numpy_direct_sum_note": f"exp of every (pixel, tx, rx, sample) term, measured on {n_sub} random pixels "
                                 "per map (one anchor / pair) and scaled linearly to the full workload",
        "numpy_fft_interp_s_36pairs": round(interp36_s, 2),
        "numpy_fft_interp_s_72pairs": round(interp72_s, 2),
        "numpy_fft_interp_note": f"plain numpy range FFT + linear interpolation per (pixel, tx, rx), measured on "
                                 f"{n_int} random pixels per map (one anchor / pair) and scaled linearly",
        "speedup_vs_direct_sum_36pairs": round(numpy36_s / (total36 / 1e3), 1),
        "speedup_vs_fft_interp_36pairs": round(interp36_s / (total36 / 1e3), 1),
        "speedup_vs_fft_interp_72pairs": round(interp72_s / (total72 / 1e3), 1),
        "best_ms_s1xs2_36pairs": round(best36, 2),
        "cpu_ms_median_s1xs2_36pairs": round(cpu36, 1),
        "cpu_note": "process CPU time of all threads per run: a load-robust figure, ~2x the wall time of an idle 2-core run",
        "load_average_1min": round(os.getloadavg()[0], 2),
        "fast_vs_exact_rel_to_peak": {k: float(f"{v:.2e}") for k, v in agree.items()},
        "targets": {"total_ms": 50, "speedup": 200, "agreement": 1e-3},
    }
    ok = total36 <= 50 and out["speedup_vs_fft_interp_36pairs"] >= 200 and max(agree.values()) <= 1e-3
    out["pass"] = bool(ok)
    print(json.dumps(out))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
