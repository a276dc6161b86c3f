"""Breathing-variance range profiles of IR-UWB captures (TTW paper section III, eqs. 2-3).

All ops take complex baseband ``iq`` with a ``slow_time`` dim on the
frame-counter grid (SPEC section 3): dropped frames are NaN and are skipped, so
``N_f`` is the number of frames actually received.  numpy- and dask-backed
inputs give the same result (reductions along ``slow_time`` only; the band-pass
needs ``slow_time`` in one chunk and rechunks to that).
"""

from __future__ import annotations

from typing import Literal

import numba
import numpy as np
import xarray as xr
from scipy import signal

SLOW = "slow_time"


def _check_dim(x: xr.DataArray, dim: str) -> None:
    if dim not in x.dims:
        raise ValueError(f"iq has dims {x.dims!r}; expected a {dim!r} dim")


def background_subtract(iq: xr.DataArray, *, dim: str = SLOW) -> xr.DataArray:
    """Remove the static background: ``M~(i, j) = M(i, j) - mean_j M(i, j)`` (eq. 2).

    Parameters
    ----------
    iq : DataArray (..., slow_time, range_bin), complex
        Baseband frames; NaN rows (dropped frames) are skipped by the mean and stay NaN.

    Notes
    -----
    TTW paper eq. 2: the mean over the ``N_f`` frames of each range bin is the
    echo of the static surroundings.

    Examples
    --------
    >>> x = xr.DataArray(np.array([[1.0, 2.0], [3.0, 2.0], [np.nan, np.nan]]), dims=("slow_time", "range_bin"))
    >>> background_subtract(x).values.tolist()[:2]
    [[-1.0, 0.0], [1.0, 0.0]]
    """
    _check_dim(iq, dim)
    out = iq - iq.mean(dim, skipna=True)
    out.attrs = {**iq.attrs, "long_name": "background-subtracted baseband (TTW eq. 2)"}
    return out


def slow_time_std(dynamic: xr.DataArray, *, dim: str = SLOW) -> xr.DataArray:
    """``sigma(i) = sqrt(sum_j |M~(i, j)|^2 / (N_f - 1))`` over the received frames (eq. 3).

    Parameters
    ----------
    dynamic : DataArray (..., slow_time, range_bin)
        Background-subtracted baseband (:func:`background_subtract`); NaN frames are skipped.

    Returns
    -------
    DataArray (..., range_bin), float
        Slow-time standard deviation; NaN where fewer than two frames were received.

    Notes
    -----
    TTW paper eq. 3 with ``N_f - 1``.  The paper writes ``M~^2`` for a real
    matrix; on complex baseband we use ``|M~|^2`` (interpretation), i.e. the
    standard deviation of the complex samples.

    Examples
    --------
    >>> x = xr.DataArray(np.array([[1.0], [-1.0], [np.nan]]), dims=("slow_time", "range_bin"))
    >>> float(slow_time_std(x)[0])
    1.4142135623730951
    """
    _check_dim(dynamic, dim)
    p = np.abs(dynamic) ** 2
    n = dynamic.notnull().sum(dim)
    out = np.sqrt(p.sum(dim, skipna=True) / (n - 1).where(n > 1))
    out.attrs = {"units": dynamic.attrs.get("units", "1"),
                 "long_name": "slow-time standard deviation of the dynamic echo (TTW eq. 3)"}
    return out


def _bandpass_1d(x: np.ndarray, sos: np.ndarray) -> np.ndarray:
    """Zero-phase band-pass along the last axis of a complex block with NaN gaps.

    Gaps (dropped frames) are bridged by linear interpolation before filtering
    and set back to NaN afterwards; leading/trailing gaps take the nearest value.
    """
    out = np.full(x.shape, np.nan + 0j, dtype=np.complex128)
    flat = x.reshape(-1, x.shape[-1])
    res = out.reshape(-1, x.shape[-1])
    t = np.arange(x.shape[-1])
    for i, v in enumerate(flat):
        ok = np.isfinite(v)
        if ok.sum() < 2:
            continue
        filled = np.interp(t, t[ok], v[ok].real) + 1j * np.interp(t, t[ok], v[ok].imag)
        pad = min(3 * (2 * sos.shape[0] + 1), x.shape[-1] - 1)
        y = signal.sosfiltfilt(sos, filled, padlen=pad)
        res[i] = np.where(ok, y, np.nan)
    return out


def breathing_bandpass(
    iq: xr.DataArray,
    *,
    fps_hz: float,
    band_hz: tuple[float, float] = (0.1, 0.8),
    order: int = 2,
    dim: str = SLOW,
) -> xr.DataArray:
    """Zero-phase Butterworth band-pass in slow time on the frame-counter grid.

    Parameters
    ----------
    iq : DataArray (..., slow_time, range_bin), complex
        Frames on the frame-counter grid (NaN where dropped).
    fps_hz : float
        Frame rate (Hz); the grid spacing is ``1 / fps_hz``.
    band_hz : (float, float)
        Pass band (Hz): breathing is 0.15-0.5 Hz; the edges leave room for
        harmonics and rate wander.
    order : int
        Butterworth order of each edge (the filter runs forwards and backwards).

    Notes
    -----
    Not part of the paper's algorithm (which uses eqs. 2-3 on the raw frames);
    an option of :class:`radarflow.ops.mpl.MplParams`.  It removes the noise
    outside the breathing band (at 17 fps about 11 dB of white noise) and slow
    clutter drift.  Dropped frames are bridged by linear interpolation, which is
    harmless for a few isolated frames of a 0.5 Hz signal sampled at 17 fps.

    Examples
    --------
    >>> t = np.arange(340) / 17.0
    >>> x = xr.DataArray((np.sin(2 * np.pi * 0.3 * t) + np.sin(2 * np.pi * 5 * t))[:, None], dims=("slow_time", "range_bin"))
    >>> y = breathing_bandpass(x, fps_hz=17.0)
    >>> spec = lambda v: np.abs(np.fft.fft(np.asarray(v)[:, 0]))   # 0.05 Hz bins: 0.3 Hz = 6, 5 Hz = 100
    >>> bool(spec(y)[100] < 0.01 * spec(x)[100]), bool(abs(spec(y)[6] / spec(x)[6] - 1) < 0.1)
    (True, True)
    """
    _check_dim(iq, dim)
    lo, hi = band_hz
    nyq = fps_hz / 2
    if not (0 < lo < hi < nyq):
        raise ValueError(f"band_hz={band_hz!r} must satisfy 0 < low < high < fps/2 = {nyq!r} Hz")
    if order < 1:
        raise ValueError(f"order={order!r} must be >= 1")
    sos = signal.butter(order, [lo, hi], btype="bandpass", fs=fps_hz, output="sos")
    if iq.chunks is not None:
        iq = iq.chunk({dim: -1})
    out = xr.apply_ufunc(
        _bandpass_1d, iq, kwargs={"sos": sos}, input_core_dims=[[dim]], output_core_dims=[[dim]],
        dask="parallelized", output_dtypes=[np.complex128],
    ).transpose(*iq.dims)
    out.attrs = {**iq.attrs, "long_name": f"breathing band-pass {lo}-{hi} Hz"}
    return out


@numba.njit(cache=True)
def _std_kernel(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Fused eqs. 2-3 over axis -2 of (cells, slow_time, range_bin), skipping invalid/NaN frames."""
    n_cell, n_t, n_b = x.shape
    out = np.empty((n_cell, n_b))
    sr = np.empty(n_b)
    si = np.empty(n_b)
    cnt = np.empty(n_b)
    for c in range(n_cell):
        sr[:] = 0.0
        si[:] = 0.0
        cnt[:] = 0.0
        for t in range(n_t):
            if valid[c, t]:
                for b in range(n_b):
                    v = x[c, t, b]
                    if np.isfinite(v.real) and np.isfinite(v.imag):
                        sr[b] += v.real
                        si[b] += v.imag
                        cnt[b] += 1.0
        for b in range(n_b):
            if cnt[b] > 0:
                sr[b] /= cnt[b]
                si[b] /= cnt[b]
        acc = np.zeros(n_b)
        for t in range(n_t):
            if valid[c, t]:
                for b in range(n_b):
                    v = x[c, t, b]
                    if np.isfinite(v.real) and np.isfinite(v.imag):
                        dr = v.real - sr[b]
                        di = v.imag - si[b]
                        acc[b] += dr * dr + di * di
        for b in range(n_b):
            out[c, b] = np.sqrt(acc[b] / (cnt[b] - 1.0)) if cnt[b] > 1 else np.nan
    return out


def _std_block(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    lead = x.shape[:-2]
    v = np.broadcast_to(valid, x.shape[:-1]).reshape(-1, x.shape[-2])
    out = _std_kernel(np.ascontiguousarray(x.reshape(-1, *x.shape[-2:])), np.ascontiguousarray(v))
    return out.reshape(*lead, x.shape[-1])


def sigma_profile(
    iq: xr.DataArray,
    *,
    valid: xr.DataArray | None = None,
    fps_hz: float | None = None,
    bandpass: bool = False,
    band_hz: tuple[float, float] = (0.1, 0.8),
    order: int = 2,
    dim: str = SLOW,
    bin_dim: str = "range_bin",
    method: Literal["fast", "exact"] = "fast",
) -> xr.DataArray:
    """Eq. 2 then (optionally) the breathing band-pass then eq. 3: the breathing-variance range profile.

    Parameters
    ----------
    iq : DataArray (..., slow_time, range_bin), complex
        Frames on the frame-counter grid; NaN frames are skipped.
    valid : DataArray (..., slow_time) bool, optional
        ``frame_valid``: frames marked false are skipped too.
    method : {"fast", "exact"}
        ``fast``: one fused numba pass per block (eqs. 2-3 without band-pass);
        ``exact``: the composition :func:`background_subtract` ->
        (:func:`breathing_bandpass`) -> :func:`slow_time_std`.  With
        ``bandpass=True`` the exact composition is always used.

    Returns
    -------
    DataArray (..., range_bin), float: ``sigma_{p,s}(i)`` (TTW eq. 3).

    Examples
    --------
    >>> x = xr.DataArray(np.array([[1.0 + 0j], [-1.0], [np.nan]]), dims=("slow_time", "range_bin"))
    >>> float(sigma_profile(x)[0]), float(sigma_profile(x, method="exact")[0])
    (1.4142135623730951, 1.4142135623730951)
    """
    _check_dim(iq, dim)
    if method not in ("fast", "exact"):
        raise ValueError(f"method={method!r}; valid: 'fast', 'exact'")
    if bandpass and fps_hz is None:
        raise ValueError("bandpass=True needs fps_hz (the frame rate of the slow-time grid)")
    if valid is None:
        valid = xr.ones_like(iq.isel({bin_dim: 0}, drop=True), dtype=bool)
    if method == "exact" or bandpass:
        dyn = background_subtract(iq.where(valid), dim=dim)
        if bandpass:
            dyn = breathing_bandpass(dyn, fps_hz=fps_hz, band_hz=band_hz, order=order, dim=dim)
        return slow_time_std(dyn, dim=dim)
    if iq.chunks is not None or valid.chunks is not None:
        iq = iq.chunk({dim: -1, bin_dim: -1})
        valid = valid.chunk({dim: -1})
    out = xr.apply_ufunc(
        _std_block, iq, valid, input_core_dims=[[dim, bin_dim], [dim]], output_core_dims=[[bin_dim]],
        dask="parallelized", dask_gufunc_kwargs={"meta": np.empty((0,) * (iq.ndim - 1), np.float64)},
    )
    out.attrs = {"units": iq.attrs.get("units", "1"),
                 "long_name": "slow-time standard deviation of the dynamic echo (TTW eq. 3)"}
    return out
