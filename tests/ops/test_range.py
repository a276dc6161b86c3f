from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from radarflow.ops.range import apply_window, average_chirps, cell_if_vectors, subtract_background, window_taps
from radarflow.schemas.datasets import build_fmcw

DIMS = ("tx_config", "frame", "chirp", "rx", "sample")


def test_average_skips_invalid_frames_and_is_chunk_independent():
    rng = np.random.default_rng(0)
    data = (rng.standard_normal((2, 5, 3, 4, 16)) + 1j * rng.standard_normal((2, 5, 3, 4, 16))).astype(np.complex64)
    data[:, 2] = np.nan  # a dropped frame
    iq = xr.DataArray(data, dims=DIMS)
    valid = xr.DataArray(np.array([True, True, False, True, True]), dims=("frame",))
    want = np.nanmean(data.astype(complex)[:, [0, 1, 3, 4]], axis=(1, 2))
    got = average_chirps(iq, valid)
    np.testing.assert_allclose(got.values, want, rtol=1e-12)
    lazy = average_chirps(iq.chunk({"frame": 2, "sample": 7}), valid)
    np.testing.assert_allclose(lazy.compute().values, want, rtol=1e-12)
    with pytest.raises(ValueError, match="no valid frame in this cell"):
        average_chirps(iq, valid & False)


def test_window_and_background():
    assert window_taps("hann", 8).max() <= 1.0 and window_taps("none", 4).tolist() == [1.0] * 4
    with pytest.raises(ValueError, match="window 'kaiser' is not known; valid windows: none, hann"):
        window_taps("kaiser", 8)
    y = xr.DataArray(np.ones((1, 2, 8), complex), dims=("tx_config", "rx", "sample"))
    np.testing.assert_allclose(apply_window(y, "hann").values[0, 0], np.hanning(8))
    np.testing.assert_allclose(subtract_background(y, y * 0.25).values, 0.75)
    with pytest.raises(ValueError, match="background has rx=3; the cell has rx=2"):
        subtract_background(y, xr.DataArray(np.ones((1, 3, 8)), dims=("tx_config", "rx", "sample")))


def test_cell_if_vectors_from_a_spec_dataset():
    ds = build_fmcw(model="ti-awr2243-cascade", n_tx_config=2, n_frame=3, n_chirp=2, n_sample=16)
    cell = ds.isel(radar=0, pose=0, orientation=0, trial=0)
    y, y_bg = cell_if_vectors(cell, background=cell)
    assert y.shape == (2, 16, 16) and y_bg is not None
    np.testing.assert_allclose(y, cell.iq.values.astype(complex).mean(axis=(1, 2)), rtol=1e-6)
