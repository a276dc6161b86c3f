import numpy as np
import pytest

from radarflow.schemas.conventions import (
    C,
    element_table,
    fmcw_model,
    global_to_local,
    local_to_global,
    steering_weights,
)


def test_cascade_virtual_array_is_centred_and_contiguous():
    t = element_table("ti-awr2243-cascade")
    half = C / 76.8e9 / 2
    az_tx = ~t.tx_elevated
    virt = (t.tx_pos[az_tx, 1][:, None] + t.rx_pos[None, :, 1]).ravel() / half
    uniq = np.unique(np.round(virt, 6))
    assert len(uniq) == 86
    assert np.allclose(np.diff(uniq), 1.0)
    assert np.isclose(uniq.mean(), 0.0)  # centred on the reference point
    # increasing TI index runs to the right (negative local y)
    assert t.rx_pos[12, 1] > t.rx_pos[13, 1]


def test_boost_tables_follow_spec():
    b = element_table("ti-awr2243boost")
    assert np.allclose(b.rx_pos[:, 1], np.arange(4) * 1.9e-3)
    assert np.allclose(b.tx_pos[:, 1], [6 * 1.9e-3, 10 * 1.9e-3])
    a = element_table("ti-awr1843boost")
    assert a.tx_elevated.tolist() == [False, True, False]


def test_mirror_flips_y():
    t = element_table("ti-awr2243-cascade")
    m = element_table("ti-awr2243-cascade", mirror_azimuth=True)
    assert np.allclose(m.rx_pos[:, 1], -t.rx_pos[:, 1])


def test_unknown_model_lists_valid():
    with pytest.raises(ValueError, match="unknown radar model 'foo'.*ti-awr2243-cascade"):
        element_table("foo")


def test_frames_round_trip_and_boresight():
    p = np.array([[1.0, 0.0], [2.0, 0.5]])
    g = local_to_global(p, [0.0, 0.0], 90.0)
    assert np.allclose(g[0], [0.0, 1.0])  # boresight of a radar at yaw 90 is global +y
    assert np.allclose(global_to_local(g, [0.0, 0.0], 90.0), p)


def test_if_model_positive_delay_positive_beat():
    fs, n, S = 10e6, 256, 60e12
    t = np.arange(n) / fs
    y = fmcw_model(np.array([2 * 3.0]), t, 77e9, S)[0]
    spec = np.fft.fft(y)
    k = int(np.argmax(np.abs(spec)))
    assert 0 < k < n // 2  # positive frequency
    assert abs(k - S * 6.0 / C / fs * n) <= 1


def test_steering_quantised():
    w = steering_weights(np.array([0.0, 0.001]), 20.0, 0.0039, phase_step_deg=5.625)
    ph = np.rad2deg(np.angle(w))
    assert np.allclose(np.round(ph / 5.625) * 5.625, ph, atol=1e-9)
