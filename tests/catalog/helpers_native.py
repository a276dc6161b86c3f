"""Hand-built SPEC section 3 datasets (not the schema builders), for store tests."""

from __future__ import annotations

import json

import numpy as np
import xarray as xr
import yaml


def spec_uwb(n_pose=2, n_slow=40, n_bins=30, trials=("t000", "t001"), seed=3, experiment="hand-uwb"):
    rng = np.random.default_rng(seed)
    cell = (1, n_pose, 1, len(trials))
    iq = (rng.standard_normal((*cell, n_slow, n_bins)) + 1j * rng.standard_normal((*cell, n_slow, n_bins))).astype("complex64")
    valid = np.ones((*cell, n_slow), bool)
    valid[..., 5] = False
    iq[..., 5, :] = np.nan
    counter = np.broadcast_to(np.arange(n_slow, dtype=np.int64) + 100, (*cell, n_slow)).copy()
    counter[..., 5] = -1
    u = {"units": "1", "long_name": "x"}

    def v(dims, data, units="1"):
        return (dims, data, {"units": units, "long_name": "hand-built"})

    cd = ("radar", "pose", "orientation", "trial")
    ds = xr.Dataset(
        {
            "iq": v((*cd, "slow_time", "range_bin"), iq),
            "captured": v(cd, np.ones(cell, bool)),
            "frame_valid": v((*cd, "slow_time"), valid),
            "frame_counter": v((*cd, "slow_time"), counter),
            "range_offset_m": v(cd, np.full(cell, 0.18), "m"),
            "bin_length_m": v(("radar",), np.array([0.0514]), "m"),
            "carrier_hz": v(("radar",), np.array([7.29e9]), "Hz"),
            "fps_hz": v(("radar",), np.array([17.0]), "Hz"),
            "pose_xy": v(("radar", "pose", "xy"), np.array([[[i * 1.0, 0.0] for i in range(n_pose)]]), "m"),
            "pose_yaw_deg": v(("radar", "pose"), np.full((1, n_pose), 90.0), "degree"),
            "radar_model": v(("radar",), np.array(["xethru-x4m03"], dtype=object)),
        },
        coords={
            "radar": ("radar", np.array(["uwb"], dtype=object), u),
            "pose": ("pose", np.arange(n_pose), u),
            "orientation": ("orientation", np.array([0.0]), {"units": "degree", "long_name": "o"}),
            "trial": ("trial", np.array(trials, dtype=object), u),
            "xy": ("xy", np.array(["x", "y"], dtype=object), u),
            "slow_time": ("slow_time", np.arange(n_slow) / 17.0, {"units": "s", "long_name": "t"}),
            "range_bin": ("range_bin", np.arange(n_bins), u),
        },
        attrs={
            "schema": "radarflow.uwb",
            "schema_version": 1,
            "experiment": experiment,
            "kind": "uwb",
            "truth": json.dumps([{"trial": "t000", "objects": [{"id": "h1", "kind": "human", "x": 0.5, "y": 2.0}]}]),
            "source": "{}",
        },
    )
    return ds


def write_native_experiment(folder, ds, name, fmt_path="data.zarr"):
    folder.mkdir(parents=True, exist_ok=True)
    ds.to_zarr(folder / fmt_path, mode="w", consolidated=False, zarr_format=3)
    (folder / "experiment.yaml").write_text(
        yaml.safe_dump({"experiment": name, "kind": ds.attrs["kind"], "captures": [{"format": "native", "path": fmt_path}]})
    )
    return folder / "experiment.yaml"


C_M_S = 299_792_458.0


def dist(a, b):
    """Euclidean distances between (..., 2) point arrays."""
    return np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1])


def spec_if(tx_legs, rx_legs, w, f0, slope, t):
    """SPEC section 1's IF model written out (no radarflow code): ``sum_t w_t model_n(L_tr)`` as (R, N), with
    ``L_tr = tx_legs[t] + rx_legs[r]`` and ``model_n(L) = exp(+j 2 pi (f_n tau - S tau^2 / 2))``."""
    tau = (tx_legs[:, None] + rx_legs[None, :])[..., None] / C_M_S
    model = np.exp(2j * np.pi * ((f0 + slope * t) * tau - slope * tau**2 / 2))
    return np.einsum("t,trn->rn", w, model)


def spec_fmcw_cascade(reflector=(2.0, 0.0), target=(2.5, 40.0), beams=(0.0,), n_frame=2, n_chirp=2, seed=0,
                      experiment="hand-fmcw"):
    """A TI cascade capture built from SPEC's text alone (section 1's element table, IF model and beam weights).

    The radar sits at the global origin looking along +y.  ``reflector`` and ``target`` are (range m,
    azimuth deg) in the radar's frame; the IF holds each object's single-bounce echo and the two
    double-bounce paths radar -> reflector -> target -> radar and back (0.3 of the amplitude), with exact
    per-element path lengths, plus complex noise.  Truth marks the target beyond the field of view.
    """
    f0, slope, fs, n, t_adc = 77e9, 79e12, 8e6, 256, 5e-6
    half = C_M_S / 76.8e9 / 2
    tx_idx = np.array([11, 10, 9, 32, 28, 24, 20, 16, 12, 8, 4, 0])
    rx_idx = np.array([11, 12, 13, 14, 50, 51, 52, 53, 46, 47, 48, 49, 0, 1, 2, 3])
    tx = np.stack([np.zeros(12), -(tx_idx - 16) * half], -1)
    rx = np.stack([np.zeros(16), -(rx_idx - 26.5) * half], -1)
    lam_c = C_M_S / (f0 + slope * (t_adc + n / (2 * fs)))
    w = np.zeros((len(beams), 12), complex)
    for k, b in enumerate(beams):  # TX4..TX12 (the azimuth row); TX1..TX3 are elevated and stay silent
        w[k, 3:] = np.exp(2j * np.pi * tx[3:, 1] * np.sin(np.radians(b)) / lam_c)
    t = t_adc + np.arange(n) / fs

    def polar(r, a):
        return r * np.array([np.cos(np.radians(a)), np.sin(np.radians(a))])

    a, p = polar(*reflector), polar(*target)
    paths = [(dist(tx, a), dist(rx, a), 1.0), (dist(tx, p), dist(rx, p), 1.0),
             (dist(tx, a) + dist(a, p), dist(rx, p), 0.3), (dist(tx, p), dist(p, a) + dist(a, rx), 0.3)]
    rng = np.random.default_rng(seed)
    iq = np.zeros((1, 1, 1, 1, len(beams), n_frame, n_chirp, 16, n), complex)
    for k in range(len(beams)):
        for lt, lr, amp in paths:
            iq[0, 0, 0, 0, k] += 100 * amp * spec_if(lt, lr, w[k], f0, slope, t)
    iq += 0.5 * (rng.standard_normal(iq.shape) + 1j * rng.standard_normal(iq.shape))

    def v(dims, data, units="1"):
        return (dims, data, {"units": units, "long_name": "hand-built"})

    cd = ("radar", "pose", "orientation", "trial")
    nb = len(beams)
    truth = [{"trial": "t000", "objects": [
        {"id": "refl", "kind": "cylinder", "x": float(-a[1]), "y": float(a[0]), "role": "reflector"},
        {"id": "h1", "kind": "human", "x": float(-p[1]), "y": float(p[0]), "beyond_fov": True}]}]
    return xr.Dataset(
        {
            "iq": v((*cd, "tx_config", "frame", "chirp", "rx", "sample"), iq.astype("complex64")),
            "captured": v(cd, np.ones((1, 1, 1, 1), bool)),
            "frame_valid": v((*cd, "frame"), np.ones((1, 1, 1, 1, n_frame), bool)),
            "frame_time_s": v((*cd, "frame"), np.arange(n_frame)[None, None, None, None] * 0.1, "s"),
            "pose_xy": v(("radar", "pose", "xy"), np.zeros((1, 1, 2)), "m"),
            "pose_yaw_deg": v(("radar", "pose"), np.full((1, 1), 90.0), "degree"),
            "radar_model": v(("radar",), np.array(["ti-awr2243-cascade"], dtype=object)),
            "rx_pos": v(("radar", "rx", "xy"), rx[None], "m"),
            "tx_pos": v(("radar", "tx", "xy"), tx[None], "m"),
            "tx_elevated": v(("radar", "tx"), (np.arange(12) < 3)[None]),
            "tx_weights": v(("radar", "tx_config", "tx"), w[None].astype("complex64")),
            "tx_config_radar": v(("tx_config",), np.zeros(nb, int)),
            "beam_azimuth_deg": v(("tx_config",), np.array(beams, float), "degree"),
            "start_freq_hz": v(("radar", "tx_config"), np.full((1, nb), f0), "Hz"),
            "slope_hz_per_s": v(("radar",), np.array([slope]), "Hz s-1"),
            "sample_rate_hz": v(("radar",), np.array([fs]), "Hz"),
            "adc_start_s": v(("radar",), np.array([t_adc]), "s"),
            "idle_s": v(("radar",), np.array([5e-6]), "s"),
            "ramp_end_s": v(("radar",), np.array([40e-6]), "s"),
        },
        coords={
            "radar": ("radar", np.array(["cascade"], dtype=object), {"units": "1", "long_name": "r"}),
            "pose": ("pose", np.arange(1), {"units": "1", "long_name": "p"}),
            "orientation": ("orientation", np.array([0.0]), {"units": "degree", "long_name": "o"}),
            "trial": ("trial", np.array(["t000"], dtype=object), {"units": "1", "long_name": "t"}),
            "tx_config": ("tx_config", np.arange(nb), {"units": "1", "long_name": "c"}),
            "frame": ("frame", np.arange(n_frame), {"units": "1", "long_name": "f"}),
            "chirp": ("chirp", np.arange(n_chirp), {"units": "1", "long_name": "l"}),
            "rx": ("rx", np.arange(16), {"units": "1", "long_name": "r"}),
            "sample": ("sample", np.arange(n), {"units": "1", "long_name": "n"}),
            "tx": ("tx", np.arange(12), {"units": "1", "long_name": "t"}),
            "xy": ("xy", np.array(["x", "y"], dtype=object), {"units": "1", "long_name": "xy"}),
        },
        attrs={"schema": "radarflow.fmcw", "schema_version": 1, "experiment": experiment, "kind": "fmcw",
               "truth": json.dumps(truth), "source": "{}"},
    )
