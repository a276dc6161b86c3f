"""MULDAR synchronisation (section 5.1-5.2) on SPEC section 1 bistatic test data."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, os.path.dirname(__file__))
from muldar_synth import F0, FS, N_SAMPLE, SLOPE, T_ADC, Scatterer, make_scene  # noqa: E402

from radarflow.ops.muldar import MuldarParams, averaged_signals  # noqa: E402
from radarflow.ops.sync import (  # noqa: E402
    coarse_offsets_hz,
    direct_path_nu_offset,
    direct_path_steering,
    reference_filter,
    reference_sync,
    remove_coarse,
    suppress_low_paths,
    sync_chirps,
)
from radarflow.schemas.conventions import C  # noqa: E402

T_N = T_ADC + np.arange(N_SAMPLE) / FS
FC = F0 + SLOPE * (T_ADC + N_SAMPLE / (2 * FS))
TARGET = (-0.1, 1.2)


@pytest.fixture(scope="module")
def scene():
    return make_scene([Scatterer(TARGET, 1.0)], n_frame=5, noise=0.05, seed=1)


def test_coarse_offsets_from_start_freq_and_override():
    tcr = np.array([0, 0, 1, 1])
    f = np.array([[77e9, 77e9, 77e9 + 2e5, 77e9 + 2e5], [77e9 + 1e6, 77e9 + 1e6, 77e9, 77e9]])
    np.testing.assert_allclose(coarse_offsets_hz(f, tcr), [[0, 0, 2e5, 2e5], [1e6, 1e6, 0, 0]])
    over = np.array([[0.0, 3e5], [4e5, 0.0]])
    np.testing.assert_allclose(coarse_offsets_hz(f, tcr, over), [[0, 0, 3e5, 3e5], [4e5, 4e5, 0, 0]])
    with pytest.raises(ValueError, match=r"rx_start_offsets_hz has shape \(3, 3\); expected \(2, 2\)"):
        coarse_offsets_hz(f, tcr, np.zeros((3, 3)))


@pytest.mark.parametrize("method", ["fast", "exact"])
def test_sync_recovers_per_chirp_offsets(scene, method):
    """nu and phase of RX0's direct path after coarse alignment match the injected delta/df/phi."""
    ds, truth = scene
    tcr = ds.tx_config_radar.values
    coarse = coarse_offsets_hz(ds.start_freq_hz.values, tcr)
    tx, rx = truth.elements["tx"], truth.elements["rx"]
    checked = 0
    for r, c in [(0, 2), (1, 5), (2, 0)]:
        e = tx[tcr[c], c % 2]
        x = remove_coarse(ds.iq.values[r, c], coarse[r, c], T_N)
        _, nu, ph = sync_chirps(
            x, direct_path_steering(e, rx[r], FC), nu_offset=direct_path_nu_offset(e, rx[r], SLOPE, FS), method=method
        )
        tau0 = np.hypot(*(rx[r, 0] - e)) / C
        d = truth.delta_s[r, c]
        nu_true = ((SLOPE * tau0 - SLOPE * d) / FS + 0.5) % 1 - 0.5
        ph_true = (
            2 * np.pi * (F0 * tau0 + SLOPE * tau0 * (T_ADC + d) - SLOPE * tau0**2 / 2)
            - 2 * np.pi * SLOPE * d * T_ADC
            + truth.phi_rad[r, c]
        )
        assert np.abs(nu - nu_true).max() * FS < 20.0  # Hz, of an 8.4 kHz bin
        assert np.abs(np.angle(np.exp(1j * (ph - ph_true)))).max() < 0.01
        checked += nu.size
    assert checked == 15


def test_fast_and_exact_sync_agree(scene):
    ds, truth = scene
    e = truth.elements["tx"][1, 0]
    x = ds.iq.values[0, 2]
    st = direct_path_steering(e, truth.elements["rx"][0], FC)
    a1, nu1, ph1 = sync_chirps(x, st, method="fast")
    a2, nu2, ph2 = sync_chirps(x, st, method="exact")
    np.testing.assert_allclose(nu1, nu2, atol=1e-7)
    np.testing.assert_allclose(np.abs(a1 - a2).max(), 0, atol=1e-3 * np.abs(a2).max())


def test_averaged_bistatic_signal_is_the_synchronised_model(scene):
    """After sync, coherent averaging and suppression a bistatic slot equals the clock-synchronised model."""
    ds, truth = scene
    p = MuldarParams()
    avg = averaged_signals(ds, p).values
    tx, rx = truth.elements["tx"], truth.elements["rx"]
    for r, c in [(0, 3), (2, 1)]:
        e = tx[ds.tx_config_radar.values[c], c % 2]
        tau = (np.hypot(*(np.asarray(TARGET) - e)) + np.hypot(*(rx[r] - np.asarray(TARGET)).T)) / C
        tau0 = np.hypot(*(rx[r, 0] - e)) / C
        f_n = F0 + SLOPE * T_N
        ideal = np.exp(2j * np.pi * (f_n * (tau[:, None] - tau0) - SLOPE * (tau[:, None] ** 2 - tau0**2) / 2))
        ideal = suppress_low_paths(ideal, rho_min_m=0.2, rho_guard_m=0.1, slope_hz_per_s=SLOPE, fs_hz=FS)
        got = avg[r, c]
        corr = np.abs(np.vdot(ideal, got)) / (np.linalg.norm(ideal) * np.linalg.norm(got))
        assert corr > 0.995
        gain = np.vdot(ideal, got) / np.vdot(ideal, ideal)
        assert abs(gain - 1) < 0.03  # amplitude 1, phase 0: coherent across chirps and radars


def test_suppress_low_paths_removes_direct_path_keeps_targets():
    n = np.arange(N_SAMPLE)
    per_m = SLOPE / (C * FS)
    direct = 5 * np.exp(2j * np.pi * 0.03 * per_m * n)  # rho = 3 cm
    target = np.exp(2j * np.pi * 1.5 * per_m * n)  # rho = 1.5 m
    out = suppress_low_paths(direct + target, rho_min_m=0.2, rho_guard_m=0.1, slope_hz_per_s=SLOPE, fs_hz=FS)
    assert abs(np.vdot(direct, out)) / np.vdot(direct, direct).real < 0.01
    assert abs(np.vdot(target, out) / np.vdot(target, target) - 1) < 0.05


def test_reference_sync_moves_first_peak_to_fs_over_4():
    n = np.arange(N_SAMPLE)
    rng = np.random.default_rng(0)
    data = np.zeros((4, 3, N_SAMPLE), complex)
    for f in range(3):
        nu, ph = rng.uniform(-0.4, 0.4), rng.uniform(0, 6)
        data[:, f] = np.exp(1j * (2 * np.pi * round(nu * 4096) / 4096 * n + ph))
    out = reference_sync(data, 0.0)
    spec = np.fft.fft(out[:, :, :192].sum(0), 4096, axis=-1)
    assert (np.abs(spec).argmax(-1) == 1024).all()
    np.testing.assert_allclose(np.angle(spec[:, 1024]), 0, atol=1e-6)
    filt = reference_filter(out.mean(1))
    assert np.abs(np.fft.fft(filt, 1024)[:, 256]).max() < 0.05 * np.abs(np.fft.fft(out.mean(1), 1024)[:, 256]).max()


def test_numpy_and_dask_chunks_agree(scene):
    ds, _ = scene
    p = MuldarParams()
    eager = averaged_signals(ds, p).values
    lazy_ds = ds.copy()
    lazy_ds["iq"] = ds["iq"].chunk({"frame": 2, "radar": 2})
    lazy = averaged_signals(lazy_ds, p).values
    np.testing.assert_allclose(lazy, eager, rtol=0, atol=1e-5 * np.abs(eager).max())


@settings(max_examples=25, deadline=None)
@given(nu=st.floats(-0.49, 0.49), phase=st.floats(-3.1, 3.1), amp=st.floats(0.1, 100.0))
def test_sync_removes_any_tone(nu, phase, amp):
    """Property: a pure direct-path tone of any frequency, phase and amplitude becomes a phase-0 DC tone."""
    n = np.arange(N_SAMPLE)
    x = amp * np.exp(1j * (2 * np.pi * nu * n + phase))[None, None] * np.ones((1, 4, 1))
    aligned, nu_hat, ph_hat = sync_chirps(x, np.ones(4) / 4)
    assert abs(nu_hat[0] - nu) < 1e-9
    np.testing.assert_allclose(aligned[0], amp, rtol=1e-4)
