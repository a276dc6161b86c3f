from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from radarflow.ops.cfar import clutter_map, os_cfar, peaks, tcr_map, threshold_mask


def test_golden_tiny_case():
    img = np.arange(25.0).reshape(5, 5)
    clutter = clutter_map(img, window=3, guard=1)
    # centre: ring 6 7 8 11 13 16 17 18 -> rank 4 -> 13; corner (0, 0): 1 5 6 -> rank 1 -> 5
    assert clutter[2, 2] == 13.0
    assert clutter[0, 0] == 5.0
    # (0, 2) with wrap: ring 1 3 6 7 8 plus nothing above -> 1 3 6 7 8 -> rank 2 -> 6
    assert clutter[0, 2] == 6.0
    wrapped = clutter_map(img, window=3, guard=1, wrap=True)
    # (2, 0) with wrap: columns 4, 0, 1 -> 9 14 19 5 6 11 16 ... ring 9 19 5 15 6 11 16 14 -> sorted rank 4
    ring = sorted([9, 14, 19, 5, 15, 6, 11, 16])
    assert wrapped[2, 0] == ring[4]
    assert np.array_equal(clutter, clutter_map(img, window=3, guard=1, method="exact"))


@pytest.mark.parametrize("wrap", [False, True])
def test_fast_equals_exact(wrap):
    rng = np.random.default_rng(3)
    for shape in [(40, 60), (23, 37)]:
        x = rng.exponential(size=shape) ** 2
        valid = rng.random(shape) > 0.15
        ties = np.round(rng.exponential(size=shape) * 3)  # many equal values
        for img, v in ((x, None), (x, valid), (ties, None)):
            a = clutter_map(img, wrap=wrap, valid=v)
            b = clutter_map(img, wrap=wrap, valid=v, method="exact")
            np.testing.assert_array_equal(a, b)


def test_matches_scipy_rank_filter_in_the_interior():
    x = np.random.default_rng(0).exponential(size=(60, 80))
    ring = np.ones((17, 17), bool)
    ring[5:12, 5:12] = False
    ref = ndimage.rank_filter(x, 120, footprint=ring)
    np.testing.assert_array_equal(clutter_map(x)[8:-8, 8:-8], ref[8:-8, 8:-8])
    ref_wrap = ndimage.rank_filter(x, 120, footprint=ring, mode="wrap")
    np.testing.assert_array_equal(clutter_map(x, wrap=True)[8:-8], ref_wrap[8:-8])


def test_wrap_joins_the_seam():
    x = np.random.default_rng(1).exponential(size=(30, 40))
    x[:, 30:] += 100.0  # strong clutter just left of the seam
    ring = np.ones((17, 17), bool)
    ring[5:12, 5:12] = False
    wrapped = clutter_map(x, wrap=True)
    np.testing.assert_array_equal(wrapped[8:-8], ndimage.rank_filter(x, 120, footprint=ring, mode="wrap")[8:-8])
    # (15, 1): 5 strong columns x 17 rows + 2 x 10 in the guard rows = 105 of 240 -> still weak;
    # (15, 38) without wrap loses the 6 weak columns beyond the seam and its median turns strong
    assert wrapped[15, 1] < 100 and wrapped[15, 38] > 100
    assert clutter_map(x)[15, 35] > 100 and wrapped[15, 33] > 100 and wrapped[15, 2] < 100
    t = np.zeros((3, 6))
    t[1, 0], t[1, 5] = 2.0, 3.0
    assert peaks(t, t > 0, wrap=True) == [(1, 5, 3.0)]
    assert len(peaks(t, t > 0, wrap=False)) == 2


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(1e-6, 1e6), st.integers(0, 39))
def test_tcr_scale_invariant_and_wrap_shift_equivariant(seed, scale, shift):
    x = np.random.default_rng(seed).exponential(size=(20, 40))
    c = clutter_map(x, wrap=True)
    np.testing.assert_allclose(tcr_map(x * scale, clutter_map(x * scale, wrap=True)), tcr_map(x, c), rtol=1e-12)
    rolled = clutter_map(np.roll(x, shift, axis=1), wrap=True)
    np.testing.assert_array_equal(rolled, np.roll(c, shift, axis=1))


def test_os_cfar_dataset_and_threshold():
    img = xr.DataArray(np.ones((30, 50)), dims=("range", "azimuth"), attrs={"units": "1"})
    img[10, 10], img[20, 40] = 100.0, 40.0
    out = os_cfar(img)
    assert out.tcr.attrs["units"] == "1" and out.clutter.attrs["long_name"]
    assert np.argwhere(out.detected.values).tolist() == [[10, 10]]  # 40 < 0.5 x 100
    out_db = os_cfar(img, scale="db", threshold=0.5)
    assert out_db.tcr.attrs["units"] == "dB"
    assert np.argwhere(out_db.detected.values).tolist() == [[10, 10], [20, 40]]  # 16 dB >= 0.5 x 20 dB
    assert not threshold_mask(np.zeros((3, 3))).any()
    t = np.array([[1.0, 2.0], [3.0, np.nan]])
    assert threshold_mask(t, 0.5, top=8.0).tolist() == [[False, False], [False, False]]
    assert threshold_mask(t, 0.5, top=4.0).tolist() == [[False, True], [True, False]]


def test_errors_name_the_problem():
    with pytest.raises(ValueError, match="window=16, guard=7: both must be odd"):
        clutter_map(np.ones((20, 20)), window=16)
    with pytest.raises(ValueError, match="wrap needs at least window=17 azimuth cells; the map has 10"):
        clutter_map(np.ones((20, 10)), wrap=True)
    with pytest.raises(ValueError, match="scale 'log' is not known; valid scales: linear, db"):
        tcr_map(np.ones((2, 2)), np.ones((2, 2)), scale="log")


def test_fast_equals_exact_on_random_maps_with_masks_ties_and_negative_values():
    """The rank-bitset kernel is exact: ties, negative values, masks, wrap, odd sizes."""
    rng = np.random.default_rng(11)
    for case in range(40):
        nr, na = int(rng.integers(17, 45)), int(rng.integers(17, 70))
        x = rng.exponential(size=(nr, na)) * (1e-6 if case % 4 == 1 else 1.0)
        if case % 3 == 0:
            x = np.round(x, 1)  # many equal values
        if case % 5 == 0:
            x = x - 0.5  # negative values sort before zero
        valid = rng.random((nr, na)) > 0.4 * rng.random()
        wrap = bool(case % 2)
        fast = clutter_map(x, valid=valid, wrap=wrap)
        exact = clutter_map(x, valid=valid, wrap=wrap, method="exact")
        np.testing.assert_array_equal(fast, exact, err_msg=f"case {case}")


def test_radix_rank_sort_equals_numpy_sort():
    """The ranks' radix sort is the full sort: negative values, -0.0, ties, invalid cells, tiny maps."""
    from radarflow.ops.cfar import _keys, _radix_sort_high

    rng = np.random.default_rng(5)
    for shape in [(1, 1), (2, 3), (17, 17), (60, 70), (200, 360)]:
        x = np.round(rng.normal(size=shape) * 10.0 ** rng.integers(-8, 8, size=shape), 2)
        x.flat[0] = -0.0
        ok = rng.random(shape) > 0.2
        ibits = max(1, int(x.size - 1).bit_length())
        keys, _ = _keys(x.ravel(), ok.ravel(), ibits)
        np.testing.assert_array_equal(_radix_sort_high(keys, ibits), np.sort(keys), err_msg=str(shape))


def test_peaks_at_puts_each_region_where_another_image_peaks():
    """``at``: the region's location from another image (the power), its value still the region's top TCR."""
    tcr = np.zeros((4, 8))
    tcr[1, 1:4] = [3.0, 2.0, 1.5]  # one region, TCR peak at column 1
    tcr[3, 6] = 1.0  # a second region
    power = np.zeros_like(tcr)
    power[1, 3] = 9.0  # the region's power peaks at column 3
    assert peaks(tcr, tcr > 0) == [(1, 1, 3.0), (3, 6, 1.0)]
    assert peaks(tcr, tcr > 0, at=power) == [(1, 3, 3.0), (3, 6, 1.0)]
    wrapped = np.zeros((3, 6))
    wrapped[1, 0], wrapped[1, 5] = 2.0, 3.0  # one region across the seam
    p = np.zeros_like(wrapped)
    p[1, 0] = 5.0
    assert peaks(wrapped, wrapped > 0, wrap=True, at=p) == [(1, 0, 3.0)]
