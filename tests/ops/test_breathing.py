"""Breathing-variance profiles (TTW eqs. 2-3) and the slow-time band-pass."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from radarflow.ops.breathing import background_subtract, breathing_bandpass, sigma_profile, slow_time_std

FPS = 17.0


def _cube(seed: int = 0, shape=(2, 3, 170, 11), gaps: bool = True) -> tuple[xr.DataArray, xr.DataArray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=shape) + 1j * rng.normal(size=shape) + 5.0
    valid = np.ones(shape[:-1], bool)
    if gaps:
        valid[..., [3, 50, 51, 120]] = False
        x[~valid] = np.nan
        valid[0, 1, 77] = False  # marked invalid but holds numbers: must be skipped too
    dims = ("pose", "orientation", "slow_time", "range_bin")
    return (xr.DataArray(x.astype(np.complex64), dims=dims),
            xr.DataArray(valid, dims=dims[:-1]))


def test_eq2_eq3_golden():
    """sigma = sqrt(sum |M - mean|^2 / (N_f - 1)) over received frames: numpy's std with ddof=1."""
    x, valid = _cube()
    got = sigma_profile(x, valid=valid, method="exact").values
    xv = np.where(valid.values[..., None], x.values, np.nan)
    want = np.nanstd(xv.astype(np.complex128), axis=2, ddof=1)
    np.testing.assert_allclose(got, want, rtol=1e-5)
    dyn = background_subtract(x.where(valid))
    assert abs(complex(dyn.mean("slow_time").max())) < 1e-5
    assert bool(dyn.isel(slow_time=3).isnull().all())


def test_std_uses_nf_minus_one():
    x = xr.DataArray(np.array([[1.0], [3.0], [np.nan], [2.0]]), dims=("slow_time", "range_bin"))
    assert float(slow_time_std(background_subtract(x))[0]) == pytest.approx(1.0)
    one = xr.DataArray(np.array([[1.0], [np.nan]]), dims=("slow_time", "range_bin"))
    assert np.isnan(float(slow_time_std(background_subtract(one))[0]))


def test_fast_equals_exact():
    x, valid = _cube(1)
    np.testing.assert_allclose(sigma_profile(x, valid=valid).values,
                               sigma_profile(x, valid=valid, method="exact").values, rtol=1e-5)


@pytest.mark.parametrize("method", ["fast", "exact"])
@pytest.mark.parametrize("bandpass", [False, True])
def test_numpy_and_dask_agree(method, bandpass):
    x, valid = _cube(2)
    a = sigma_profile(x, valid=valid, method=method, bandpass=bandpass, fps_hz=FPS)
    xd = x.chunk({"pose": 1, "orientation": 2, "slow_time": 47, "range_bin": 4})
    b = sigma_profile(xd, valid=valid.chunk({"orientation": 2, "slow_time": 47}), method=method,
                      bandpass=bandpass, fps_hz=FPS)
    assert b.chunks is not None
    np.testing.assert_allclose(a.values, b.compute().values, rtol=1e-6)


def test_bandpass_keeps_breathing_and_rejects_fast_motion():
    t = np.arange(510) / FPS
    br = np.exp(1j * 1.2 * np.sin(2 * np.pi * 0.3 * t))  # phase-modulated breathing echo
    fast = 0.5 * np.exp(2j * np.pi * 4.0 * t)
    x = xr.DataArray(np.stack([br, br + fast], -1), dims=("slow_time", "range_bin"))
    x[[100, 101, 300]] = np.nan
    y = breathing_bandpass(background_subtract(x), fps_hz=FPS)
    assert bool(y[[100, 101, 300]].isnull().all())
    a, b = y.values[150:-150, 0], y.values[150:-150, 1]  # away from the filter's edge transients
    ok = np.isfinite(a)
    assert np.abs(a[ok] - b[ok]).max() < 0.05  # the 4 Hz tone (amplitude 0.5) is gone
    s = sigma_profile(x, fps_hz=FPS, bandpass=True).values
    assert s[1] == pytest.approx(s[0], rel=0.02)
    assert sigma_profile(x).values[1] > 1.05 * sigma_profile(x).values[0]


def test_errors_name_the_problem():
    x = xr.DataArray(np.zeros((4, 3), complex), dims=("time", "range_bin"))
    with pytest.raises(ValueError, match="iq has dims .*'time'.*expected a 'slow_time' dim"):
        sigma_profile(x)
    y = xr.DataArray(np.zeros((40, 3), complex), dims=("slow_time", "range_bin"))
    with pytest.raises(ValueError, match=r"band_hz=\(0.1, 9.0\).*fps/2 = 8.5"):
        breathing_bandpass(y, fps_hz=17.0, band_hz=(0.1, 9.0))
    with pytest.raises(ValueError, match="bandpass=True needs fps_hz"):
        sigma_profile(y, bandpass=True)
    with pytest.raises(ValueError, match="method='quick'"):
        sigma_profile(y, method="quick")


def test_docstring_examples():
    import doctest

    import radarflow.ops.breathing as mod

    res = doctest.testmod(mod)
    assert res.attempted > 3 and res.failed == 0
