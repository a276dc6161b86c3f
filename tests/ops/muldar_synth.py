"""Test data for the MULDAR ops straight from SPEC section 1's bistatic FMCW model.

Independent of the imaging code: every path is evaluated with its exact per-element length,
per-chirp clock offsets ``delta`` / ``df`` / ``phi`` and the direct path between the radars.
Loaded by the tests with ``sys.path`` (not a test module itself).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from radarflow.schemas.conventions import C, element_table, local_to_global
from radarflow.schemas.datasets import build_fmcw

F0 = 76.01e9
SLOPE = 3.8816929e13
FS = 2.15e6
T_ADC = 7e-6
N_SAMPLE = 256
# the three table poses of the public configs, re-based so radar r0 is the reference at the origin
POSES = ((0.0, 0.0, 90.0), (0.7285, 0.3531, 135.3847), (-0.6939, 0.2795, 44.5802))
# receiving x transmitting radar start-frequency offsets (muldar-code.md section 1.3), Hz
RX_OFFSETS = np.array([[0.0, 0.6e6, 0.4e6], [0.9e6, 0.0, 0.5e6], [1.2e6, 1.0e6, 0.0]])


@dataclass
class Scatterer:
    """A point path: ``xy`` global, amplitude ``amp``; ``pairs`` = ordered (tx_radar, rx_radar) it shows in (None: all)."""

    xy: tuple[float, float]
    amp: float = 1.0
    pairs: set | None = None


@dataclass
class Truth:
    delta_s: np.ndarray  # (radar, tx_config, frame, chirp)
    df_hz: np.ndarray
    phi_rad: np.ndarray
    elements: dict = field(default_factory=dict)


def element_positions(poses=POSES):
    table = element_table("ti-awr2243boost")
    tx = np.stack([local_to_global(table.tx_pos, p[:2], p[2]) for p in poses])
    rx = np.stack([local_to_global(table.rx_pos, p[:2], p[2]) for p in poses])
    return tx, rx


def make_scene(
    scatterers: list[Scatterer],
    *,
    poses=POSES,
    n_frame: int = 4,
    n_chirp: int = 1,
    noise: float = 0.01,
    direct_amp: float = 5.0,
    delta_max_s: float = 30e-9,
    offsets_hz: np.ndarray = RX_OFFSETS,
    store_offsets: bool = True,
    seed: int = 0,
) -> tuple[xr.Dataset, Truth]:
    """One MulDar scene ``(radar, tx_config, frame, chirp, rx, sample)`` as ``ds.sel(trial, pose, orientation)``."""
    rng = np.random.default_rng(seed)
    nr = len(poses)
    ds = build_fmcw(
        radars=tuple(f"r{i}" for i in range(nr)),
        model="ti-awr2243boost",
        n_tx_config=2 * nr,
        n_frame=n_frame,
        n_chirp=n_chirp,
        n_sample=N_SAMPLE,
        seed=seed,
    )
    tcr = np.repeat(np.arange(nr), 2)
    weights = np.zeros((nr, 2 * nr, 2), np.complex64)
    for k in range(nr):
        weights[k, 2 * k, 0] = 1.0
        weights[k, 2 * k + 1, 1] = 1.0
    start = np.full((nr, 2 * nr), F0)
    for r in range(nr):
        for c in range(2 * nr):
            start[r, c] += offsets_hz[r, tcr[c]] if r != tcr[c] else 0.0
    tx, rx = element_positions(poses)
    t_n = T_ADC + np.arange(N_SAMPLE) / FS
    iq = np.zeros((nr, 2 * nr, n_frame, n_chirp, 4, N_SAMPLE), np.complex128)
    shp = (nr, 2 * nr, n_frame, n_chirp)
    delta = rng.uniform(-delta_max_s, delta_max_s, shp)
    phi = rng.uniform(0, 2 * np.pi, shp)
    df = np.zeros(shp)
    for r in range(nr):
        for c in range(2 * nr):
            t_r = tcr[c]
            e = tx[t_r, c % 2]
            lengths, amps = [], []
            for s in scatterers:
                if s.pairs is None or (t_r, r) in s.pairs:
                    p = np.asarray(s.xy, float)
                    lengths.append(np.hypot(*(p - e)) + np.hypot(*(rx[r] - p).T))
                    amps.append(s.amp)
            if t_r != r:
                lengths.append(np.hypot(*(rx[r] - e).T))
                amps.append(direct_amp)
            if not lengths:
                continue
            tau = np.array(lengths)[:, :, None] / C  # (path, rx, 1)
            a = np.array(amps)[:, None, None]
            if t_r == r:
                ph = 2 * np.pi * ((F0 + SLOPE * t_n) * tau - SLOPE * tau**2 / 2)
                iq[r, c] = (a * np.exp(1j * ph)).sum(0)[None, None]
                delta[r, c] = 0.0
                phi[r, c] = 0.0
            else:
                f0_tx, f0_rx = start[t_r, c], start[r, c]
                d = delta[r, c][..., None, None, None]
                dfc = f0_rx - f0_tx - SLOPE * delta[r, c]
                df[r, c] = dfc
                ph = 2 * np.pi * (f0_tx * tau + SLOPE * tau * (t_n + d) - SLOPE * tau**2 / 2)
                ph = ph + (2 * np.pi * dfc[..., None, None, None] * t_n + phi[r, c][..., None, None, None])
                iq[r, c] = (a * np.exp(1j * ph)).sum(-3)
    iq += noise * (rng.standard_normal(iq.shape) + 1j * rng.standard_normal(iq.shape)) / np.sqrt(2)
    ds["iq"].values[:, 0, 0, 0] = iq.astype(np.complex64)
    ds["tx_weights"].values[:] = weights
    ds["tx_config_radar"].values[:] = tcr
    ds["start_freq_hz"].values[:] = start
    ds["slope_hz_per_s"].values[:] = SLOPE
    ds["sample_rate_hz"].values[:] = FS
    ds["adc_start_s"].values[:] = T_ADC
    ds["ramp_end_s"].values[:] = T_ADC + N_SAMPLE / FS + 1e-6
    ds["pose_xy"].values[:, 0] = np.array([p[:2] for p in poses])
    ds["pose_yaw_deg"].values[:, 0] = np.array([p[2] for p in poses])
    scene = ds.isel(trial=0, pose=0, orientation=0)
    if not store_offsets:
        scene["start_freq_hz"].values[:] = F0
    return scene, Truth(delta, df, phi, {"tx": tx, "rx": rx})
