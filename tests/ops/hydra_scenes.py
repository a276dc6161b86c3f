"""Physics forward model for the Hydra tests (SPEC section 1), independent of the imaging code.

Every propagation path ``TX_t -> s_1 -> ... -> s_k -> RX_r`` (``k <= 3``,
consecutive scatterers distinct) of a set of point scatterers, exact
per-element path lengths, ``1 / length`` spreading per leg, reflectivity
``rho`` per bounce and a ``max(cos theta, 0.05)`` element pattern (-26 dB
behind the board), TX-beamformed with the SPEC steering weights.
"""

from __future__ import annotations

import itertools

import numpy as np
import xarray as xr

from radarflow.schemas.conventions import C, centre_frequency_hz, fmcw_model, steering_weights
from radarflow.schemas.datasets import build_fmcw

F0, SLOPE, FS, T_ADC, N_SAMPLE = 77e9, 79e12, 10e6, 4e-6, 256


def polar(r: float, az_deg: float) -> np.ndarray:
    a = np.deg2rad(az_deg)
    return np.array([r * np.cos(a), r * np.sin(a)])


def beam_weights(tx_pos: np.ndarray, beams_deg: list[float]) -> np.ndarray:
    lam = C / centre_frequency_hz(F0, SLOPE, T_ADC, N_SAMPLE, FS)
    w = np.zeros((len(beams_deg), len(tx_pos)), complex)
    for c, b in enumerate(beams_deg):
        w[c, 3:] = steering_weights(tx_pos[3:, 1], b, lam)  # TX4..TX12, the azimuth array
    return w


def if_signal(scatterers: list[np.ndarray], weights: np.ndarray, tx_pos: np.ndarray, rx_pos: np.ndarray, *,
              rho: float = 0.5, max_order: int = 3) -> np.ndarray:
    """Noise-free IF vectors (tx_config, rx, sample) of every path up to ``max_order`` bounces."""
    t_n = T_ADC + np.arange(N_SAMPLE) / FS
    pts = [np.asarray(p, float) for p in scatterers]
    y = np.zeros((weights.shape[0], len(rx_pos), N_SAMPLE), complex)
    for k in range(1, max_order + 1):
        for chain in itertools.product(range(len(pts)), repeat=k):
            if any(chain[i] == chain[i + 1] for i in range(k - 1)):
                continue
            inner_legs = [np.hypot(*(pts[chain[i + 1]] - pts[chain[i]])) for i in range(k - 1)]
            first, last = pts[chain[0]], pts[chain[-1]]
            dt = np.hypot(first[0] - tx_pos[:, 0], first[1] - tx_pos[:, 1])
            dr = np.hypot(last[0] - rx_pos[:, 0], last[1] - rx_pos[:, 1])
            gt = np.maximum((first[0] - tx_pos[:, 0]) / dt, 0.05)
            gr = np.maximum((last[0] - rx_pos[:, 0]) / dr, 0.05)
            amp = rho**k * (gt / dt)[:, None] * (gr / dr)[None, :] / np.prod(inner_legs)
            length = dt[:, None] + sum(inner_legs) + dr[None, :]
            y += np.einsum("ct,trn->crn", weights, amp[..., None] * fmcw_model(length, t_n, F0, SLOPE))
    return y


def make_cell(scatterers: list[np.ndarray], beams_deg: list[float], *, max_order: int = 3, noise: float = 1e-6,
              n_frame: int = 3, seed: int = 0, pose_xy=(0.0, 0.0), yaw_deg: float = 90.0,
              orientation_deg: float = 0.0, tdm: bool = False) -> xr.Dataset:
    """One SPEC section 3 capture cell (the cascade, TX beamforming, one tx_config per beam; ``tdm``: TDM MIMO
    instead, TX4..TX12 in turn, one tx_config each, ``beams_deg`` ignored)."""
    n_cfg = 9 if tdm else len(beams_deg)
    ds = build_fmcw(model="ti-awr2243-cascade", n_tx_config=n_cfg, n_frame=n_frame, n_chirp=2,
                    n_sample=N_SAMPLE, orientations=(orientation_deg,), seed=seed)
    tx, rx = ds.tx_pos.values[0], ds.rx_pos.values[0]
    w = np.eye(len(tx), dtype=complex)[3:] if tdm else beam_weights(tx, beams_deg)
    y = if_signal(scatterers, w, tx, rx, max_order=max_order)
    rng = np.random.default_rng(seed)
    shape = ds.iq.shape[4:]
    iq = y[:, None, None] + noise * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
    ds["iq"].values[...] = iq.astype(np.complex64)[None, None, None, None]
    ds["tx_weights"].values[...] = w.astype(np.complex64)[None]
    ds["start_freq_hz"].values[...] = F0
    ds["slope_hz_per_s"].values[...] = SLOPE
    ds["sample_rate_hz"].values[...] = FS
    ds["adc_start_s"].values[...] = T_ADC
    ds["pose_xy"].values[...] = np.asarray(pose_xy, float)
    ds["pose_yaw_deg"].values[...] = yaw_deg
    if not tdm:
        ds["beam_azimuth_deg"] = ("tx_config", np.asarray(beams_deg, float), {"units": "degree", "long_name": "TX beam"})
    return ds.isel(radar=0, pose=0, orientation=0, trial=0)
