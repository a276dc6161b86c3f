"""Quick-look transforms of one capture (what ``radarflow plot capture`` draws).

FMCW (SPEC section 1 convention: a positive delay gives a positive beat, so
complex1x bins ``0 .. N-1`` span beats ``0 .. fs``): range profile, range-Doppler
and a delay-and-sum range-azimuth map over the stored element positions.
"""

from __future__ import annotations

import numpy as np

from radarflow.schemas.conventions import C, centre_frequency_hz


def range_axis_m(n_fft: int, sample_rate_hz: float, slope_hz_per_s: float) -> np.ndarray:
    """Round-trip-halved range of each FFT bin: ``r = f_beat c / (2 S)`` with ``f_beat = k fs / n_fft``.

    Examples
    --------
    >>> float(range_axis_m(256, 10e6, 60e12)[1].round(4))
    0.0976
    """
    return np.arange(n_fft) * sample_rate_hz / n_fft * C / (2 * slope_hz_per_s)


def range_fft(iq: np.ndarray, *, n_fft: int | None = None) -> np.ndarray:
    """Hann-windowed FFT along the last axis (samples); ``(..., sample) -> (..., n_fft)`` complex."""
    n = iq.shape[-1]
    w = np.hanning(n).astype(np.float32)
    return np.fft.fft(np.nan_to_num(iq) * w, n=n_fft or n, axis=-1) / w.sum()


def range_doppler(iq: np.ndarray) -> np.ndarray:
    """``(chirp, rx, sample) -> (doppler, range)`` power summed over rx, Doppler centred."""
    rp = range_fft(iq)
    rd = np.fft.fftshift(np.fft.fft(rp * np.hanning(iq.shape[0])[:, None, None], axis=0), axes=0)
    return (np.abs(rd) ** 2).sum(axis=1)


def range_azimuth(
    rp: np.ndarray,
    tx_weights: np.ndarray,
    tx_y: np.ndarray,
    rx_y: np.ndarray,
    wavelength_m: float,
    azimuth_deg: np.ndarray,
) -> np.ndarray:
    """Delay-and-sum over the virtual array: ``(tx_config, rx, range) -> (azimuth, range)`` power.

    Each tx_config's phase centre is the weight-magnitude-weighted mean TX ``y``;
    the far-field path is ``2R - (y_t + y_r) sin(theta)`` so the matched filter
    multiplies by ``exp(+j 2 pi (y_t + y_r) sin(theta) / lambda)``.
    """
    mag = np.abs(tx_weights)
    yt = (mag * tx_y[None, :]).sum(1) / np.maximum(mag.sum(1), 1e-12)
    y = (yt[:, None] + rx_y[None, :]).ravel()
    s = np.sin(np.deg2rad(azimuth_deg))
    steer = np.exp(2j * np.pi * y[None, :] * s[:, None] / wavelength_m)
    x = rp.reshape(len(y), -1)
    return np.abs(steer @ x) ** 2 / len(y) ** 2


def wavelength_m(f0_hz: float, slope_hz_per_s: float, adc_start_s: float, n_samples: int, fs_hz: float) -> float:
    return C / centre_frequency_hz(f0_hz, slope_hz_per_s, adc_start_s, n_samples, fs_hz)


def db(x: np.ndarray, floor_db: float = -80.0) -> np.ndarray:
    x = np.asarray(x, float)
    ref = np.nanmax(x) if np.isfinite(x).any() and np.nanmax(x) > 0 else 1.0
    return np.maximum(10 * np.log10(np.maximum(x / ref, 1e-30)), floor_db)
