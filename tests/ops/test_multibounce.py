from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from radarflow.ops.multibounce import (
    Chirp,
    Elements,
    PolarGrid,
    double_bounce,
    matched_filter_numpy,
    path_lengths,
    single_bounce,
    single_bounce_beams,
    triple_bounce,
)
from radarflow.schemas.conventions import element_table, fmcw_model

sys.path.insert(0, os.path.dirname(__file__))
from hydra_scenes import F0, FS, N_SAMPLE, SLOPE, T_ADC, beam_weights, if_signal, polar  # noqa: E402

CHIRP = Chirp(F0, SLOPE, FS, T_ADC, N_SAMPLE)
TAB = element_table("ti-awr2243-cascade")
EL = Elements(TAB.tx_pos, TAB.rx_pos)
C1, C2, C3 = polar(2.5, 0.0), polar(2.0, 50.0), polar(2.0, 150.0)


@pytest.fixture(scope="module")
def scene():
    w = beam_weights(TAB.tx_pos, [0.0])
    y = if_signal([C1, C2, C3], w, TAB.tx_pos, TAB.rx_pos)[0] * np.hanning(N_SAMPLE)
    return y, w[0]


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_golden_single_element_point_target():
    el = Elements(np.zeros((1, 2)), np.zeros((1, 2)))
    ch = Chirp(77e9, 60e12, 10e6, 5e-6, 64)
    y = 0.25 * fmcw_model(np.array([4.0]), ch.sample_times(), 77e9, 60e12)  # target at 2 m, amplitude 0.25
    for method in ("exact", "fast"):
        val = single_bounce(y, np.ones(1), el, ch, np.array([[2.0, 0.0], [0.0, 2.0]]), method=method)
        np.testing.assert_allclose(val, [0.25, 0.25], rtol=3e-4)


def test_exact_twin_equals_the_numpy_sum(scene):
    y, w = scene
    pts = PolarGrid.regular(0.5, 6.0, 0.7, -170, 170, 40).xy().reshape(-1, 2)
    cases = [
        (single_bounce(y, w, EL, CHIRP, pts, method="exact"), path_lengths(pts, EL)),
        (double_bounce(y, w, EL, CHIRP, pts, C1[None], method="exact")[0], path_lengths(pts, EL, tx_anchor=C1)),
        (triple_bounce(y, w, EL, CHIRP, pts, np.array([[C1, C2]]), method="exact")[0],
         path_lengths(pts, EL, tx_anchor=C1, rx_anchor=C2)),
    ]
    for got, lengths in cases:
        assert _rel(got, matched_filter_numpy(y, w, CHIRP, lengths)) < 1e-9


@pytest.mark.parametrize("steer", [0.0, 20.0])
def test_fast_matches_exact_within_1e3_of_peak(steer):
    w = beam_weights(TAB.tx_pos, [steer])
    y = if_signal([C1, C2, C3], w, TAB.tx_pos, TAB.rx_pos)[0]
    half = PolarGrid.regular(0.3, 8.0, 0.18, -90, 90, 3).xy()
    full = PolarGrid.regular(0.3, 8.0, 0.18, -180, 177, 3).xy()
    anchors = np.array([C1, C2])
    pairs = np.array([[C1, C1], [C1, C2]])
    assert _rel(single_bounce(y, w[0], EL, CHIRP, half), single_bounce(y, w[0], EL, CHIRP, half, method="exact")) < 1e-3
    assert _rel(double_bounce(y, w[0], EL, CHIRP, half, anchors),
                double_bounce(y, w[0], EL, CHIRP, half, anchors, method="exact")) < 1e-3
    assert _rel(triple_bounce(y, w[0], EL, CHIRP, full, pairs),
                triple_bounce(y, w[0], EL, CHIRP, full, pairs, method="exact")) < 1e-3
    avg = triple_bounce(y, w[0], EL, CHIRP, full, pairs, average=True)
    each = triple_bounce(y, w[0], EL, CHIRP, full, pairs)
    np.testing.assert_allclose(avg, np.abs(each).mean(0), rtol=1e-12)
    assert avg.shape == full.shape[:2]


def test_multi_beam_single_bounce_equals_beam_by_beam():
    w = beam_weights(TAB.tx_pos, [-30.0, 0.0, 25.0])
    w[2, 4] = 0  # one element silent in one beam only
    ys = if_signal([C1, C2, C3], w, TAB.tx_pos, TAB.rx_pos)
    half = PolarGrid.regular(0.3, 8.0, 0.18, -90, 90, 3).xy()
    got = single_bounce_beams(ys, w, EL, CHIRP, half)
    assert got.shape == (3, *half.shape[:2])
    for b in range(3):
        one = single_bounce(ys[b], w[b], EL, CHIRP, half)
        assert _rel(got[b], one) < 1e-12
        assert _rel(got[b], single_bounce(ys[b], w[b], EL, CHIRP, half, method="exact")) < 1e-3
    ex = single_bounce_beams(ys[:2], w[:2], EL, CHIRP, half[::3, ::3], method="exact")
    np.testing.assert_allclose(ex[1], single_bounce(ys[1], w[1], EL, CHIRP, half[::3, ::3], method="exact"))
    with pytest.raises(ValueError, match="same number of beams"):
        single_bounce_beams(ys, w[:2], EL, CHIRP, half)
    with pytest.raises(ValueError, match="all zero"):
        single_bounce_beams(ys[:2], np.stack([w[0], 0 * w[1]]), EL, CHIRP, half)


def _peak(m, xy, keep):
    m = np.where(keep, np.abs(m), 0)
    return xy[np.unravel_index(np.argmax(m), m.shape)]


def test_double_bounce_finds_target_outside_the_beam(scene):
    y, w = scene
    grid = PolarGrid.regular(0.3, 6.0, 0.06, -90, 90, 1)
    xy = grid.xy()
    keep = (np.abs(grid.azimuth_deg) > 5)[None, :] & (np.hypot(*(xy - C1).transpose(2, 0, 1)) > 0.3)
    # the anchor's own single-bounce return maps onto the segment radar - anchor: leave it out
    keep &= np.hypot(*(xy - C1).transpose(2, 0, 1)) + np.hypot(xy[..., 0], xy[..., 1]) - np.hypot(*C1) > 0.3
    got = _peak(double_bounce(y, w, EL, CHIRP, xy, C1[None])[0], xy, keep)
    assert np.hypot(*(got - C2)) < 0.3
    sb = _peak(single_bounce(y, w, EL, CHIRP, xy), xy, keep)
    assert np.hypot(*(sb - C2)) > 0.3  # single bounce alone does not see it


def test_triple_bounce_finds_target_behind_the_radar(scene):
    y, w = scene
    grid = PolarGrid.regular(0.3, 6.0, 0.06, -180, 179, 1)
    xy = grid.xy()
    keep = np.ones(xy.shape[:2], bool)
    for a in (C1, C2):
        keep &= np.hypot(*(xy - a).transpose(2, 0, 1)) > 0.3
    # iso-delay contours of the known C1, C2 (e.g. the circle radar -> C1 -> C2 -> C1 -> radar) left out
    d1, d2, d12 = np.hypot(*(xy - C1).transpose(2, 0, 1)), np.hypot(*(xy - C2).transpose(2, 0, 1)), np.hypot(*(C1 - C2))
    keep &= (np.abs(2 * d1 - 2 * d12) > 0.3) & (np.abs(d1 + d2 - d12) > 0.3)
    avg = triple_bounce(y, w, EL, CHIRP, xy, np.array([[C1, C1], [C1, C2]]), average=True)
    got = _peak(avg, xy, keep)
    assert got[0] < 0 and np.hypot(*(got - C3)) < 0.3


def test_points_keep_their_shape_and_inputs_are_checked(scene):
    y, w = scene
    pts = np.zeros((2, 3, 2)) + 1.0
    assert single_bounce(y, w, EL, CHIRP, pts).shape == (2, 3)
    assert double_bounce(y, w, EL, CHIRP, pts, np.zeros((0, 2)), average=True).shape == (2, 3)
    with pytest.raises(ValueError, match="method 'slow' is not known; valid methods: fast, exact"):
        single_bounce(y, w, EL, CHIRP, pts, method="slow")
    with pytest.raises(ValueError, match=r"y has shape \(4, 256\)"):
        single_bounce(y[:4], w, EL, CHIRP, pts)
    with pytest.raises(ValueError, match="tx_weights are all zero"):
        single_bounce(y, np.zeros(12), EL, CHIRP, pts)


def test_fast_matches_exact_with_hann_window_and_shared_anchors(scene):
    # Hann-windowed data (hydra's default); pairs share anchors in both roles and repeat, so the triple
    # kernel's per-distinct-anchor distances must map back to the right pair
    y, w = scene
    full = PolarGrid.regular(0.3, 8.0, 0.3, -180, 175, 5).xy()
    pairs = np.array([[C2, C1], [C1, C2], [C1, C1], [C2, C1]])
    fast = triple_bounce(y, w, EL, CHIRP, full, pairs)
    assert _rel(fast, triple_bounce(y, w, EL, CHIRP, full, pairs, method="exact")) < 1e-3
    np.testing.assert_array_equal(fast[0], fast[3])
    half = full[:, ::2]
    assert _rel(single_bounce(y, w, EL, CHIRP, half), single_bounce(y, w, EL, CHIRP, half, method="exact")) < 1e-3


def test_prefilter_phasors_match_the_fmcw_model():
    from radarflow.ops.multibounce import _psi

    lengths = np.random.default_rng(0).uniform(0.0, 20.0, (3, 5))
    ref = np.conj(fmcw_model(lengths, CHIRP.sample_times(), CHIRP.start_freq_hz, CHIRP.slope_hz_per_s))
    np.testing.assert_allclose(_psi(lengths, CHIRP), ref, rtol=0, atol=1e-7)
