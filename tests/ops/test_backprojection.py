"""Back-projection (MULDAR eq. 2): exact twin against the SPEC model, fast against exact."""

from __future__ import annotations

import numpy as np
import pytest

from radarflow.ops.backprojection import Channels, backproject, backproject_exact, backproject_reference
from radarflow.schemas.conventions import C, fmcw_model

S, FS, F0, T_ADC, W = 3.8816929e13, 2.15e6, 76.01e9, 7e-6, 256
T_N = T_ADC + np.arange(W) / FS
RNG = np.random.default_rng(3)
TX = RNG.uniform(-0.5, 0.5, (12, 2))
RX = RNG.uniform(-0.5, 0.5, (12, 2))
D0 = np.hypot(*(TX - RX).T) * (np.arange(12) >= 6)  # 6 monostatic-like, 6 direct-path referenced
TARGETS = np.array([[0.1, 1.2], [-0.2, 1.0]])
GX = np.linspace(-0.35, 0.25, 28)
GY = np.linspace(0.85, 1.35, 24)


def _signal(targets=TARGETS, tx=TX, rx=RX, d0=D0):
    """SPEC section 1 model_n(L) of every target, referenced to model_n(d0) (what the sync leaves)."""
    sig = np.zeros((len(tx), W), complex)
    for c in range(len(tx)):
        for p in targets:
            length = np.hypot(*(p - tx[c])) + np.hypot(*(p - rx[c]))
            sig[c] += fmcw_model(np.array(length), T_N, F0, S) / fmcw_model(np.array(d0[c]), T_N, F0, S)
    return sig


def _channels(groups=None, n=12):
    groups = np.repeat([0, 1], n // 2) if groups is None else groups
    return Channels(TX[:n], RX[:n], D0[:n], groups, np.full(n, 1.0 / W), np.full(n, F0 + S * T_ADC), np.zeros(n), S, FS)


SIG = _signal()


def test_exact_twin_is_the_spec_matched_filter():
    img = backproject_exact(SIG, _channels(), GX, GY, window_name="hann")
    w = np.hanning(W)
    for iy, ix in [(0, 0), (7, 19), (23, 27)]:
        p = np.array([GX[ix], GY[iy]])
        want = 0j
        for c in range(6):
            length = np.hypot(*(p - TX[c])) + np.hypot(*(p - RX[c]))
            model = fmcw_model(np.array(length), T_N, F0, S) / fmcw_model(np.array(D0[c]), T_N, F0, S)
            want += (w * SIG[c] * np.conj(model)).sum() / W
        assert img[0, iy, ix] == pytest.approx(want, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize(("interp", "upsample"), [("linear", 16), ("cubic", 4)])
def test_fast_matches_exact_within_1e_3_of_peak(interp, upsample):
    ch = _channels()
    exact = backproject(SIG, ch, GX, GY, method="exact")
    fast = backproject(SIG, ch, GX, GY, method="fast", interp=interp, upsample=upsample)
    err = np.abs(fast - exact).max() / np.abs(exact).max()
    assert err < 1e-3
    assert fast.dtype == np.complex64


def test_coarse_upsampling_misses_the_bound():
    """The error bound is real: 4x linear interpolation is ~2e-2 off (performance.md)."""
    ch = _channels()
    exact = backproject(SIG, ch, GX, GY, method="exact")
    fast = backproject(SIG, ch, GX, GY, method="fast", interp="linear", upsample=4)
    assert np.abs(fast - exact).max() / np.abs(exact).max() > 3e-3


def test_point_target_focuses_at_its_position():
    gx = np.linspace(0.0, 0.2, 41)
    gy = np.linspace(1.1, 1.3, 41)
    img = np.abs(backproject(_signal(TARGETS[:1]), _channels(np.zeros(12, int)), gx, gy)[0])
    iy, ix = np.unravel_index(np.argmax(img), img.shape)
    assert abs(gx[ix] - 0.1) <= 0.006 and abs(gy[iy] - 1.2) <= 0.006


def test_groups_are_coherent_sums():
    ch = _channels()
    both = backproject(SIG, ch, GX, GY, method="exact")
    one = backproject(SIG, _channels(np.zeros(12, int)), GX, GY, method="exact")
    np.testing.assert_allclose(both.sum(0), one[0], atol=1e-9)


def test_reference_bp_agrees_with_its_exact_sum_to_interpolation_error():
    """The public code's BP is a 4x start-referenced linear interpolation of the sum it approximates."""
    tx, rx = TX[6], RX[6:10]
    d0 = np.hypot(*(tx - rx[0]))
    sig = np.zeros((4, W), complex)
    n = np.arange(W)
    for m in range(4):
        for p in TARGETS:
            rho = np.hypot(*(p - tx)) + np.hypot(*(p - rx[m])) - d0
            sig[m] += np.exp(2j * np.pi * ((F0 + S * n / FS) * rho / C + n / 4))  # synced to Fs/4, no RVP
    ref = backproject_reference(sig, tx, rx, GX, GY, f0_hz=F0, fs_hz=FS, slope_hz_per_s=S, ref_idx=256)
    ch = Channels(
        np.repeat(tx[None], 4, 0),
        rx,
        np.full(4, d0),
        np.zeros(4, int),
        np.ones(4),
        np.full(4, F0),
        np.full(4, FS / 4),
        S,
        FS,
        rvp=False,
    )
    exact = backproject_exact(sig, ch, GX, GY)[0]
    rel = np.abs(ref - exact).max() / np.abs(exact).max()
    assert 1e-3 < rel < 0.12
    assert ref.dtype == np.complex64


def test_errors_name_the_problem():
    with pytest.raises(ValueError, match="method 'slow' is not known; valid: fast, exact"):
        backproject(SIG, _channels(), GX, GY, method="slow")
    with pytest.raises(ValueError, match=r"signal has shape \(3, 256\)"):
        backproject(SIG[:3], _channels(), GX, GY)
    with pytest.raises(ValueError, match="interp 'sinc' is not known"):
        backproject(SIG, _channels(), GX, GY, interp="sinc")


def test_plan_magnitudes_equal_abs_images():
    from radarflow.ops.backprojection import BackprojectionPlan

    plan = BackprojectionPlan(_channels(), GX, GY, W)
    np.testing.assert_allclose(plan.magnitudes(SIG), np.abs(plan.images(SIG)), rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match=r"the plan expects \(12, 256\)"):
        plan.images(SIG[:, :100])
