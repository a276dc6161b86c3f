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
