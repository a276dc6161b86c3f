"""A corpus of malformed inputs, each run through the real ``radarflow ingest`` (issue 9, item 1).

Every case is a small function that writes one bad input (raw files and an
``experiment.yaml``) into a fresh folder and returns the manifest path.  For
each case the CLI must exit with code 2, print exactly one non-empty line on
stderr that names the file or field and the problem (case-specific
substrings), print no traceback, and leave a store that already holds one
good experiment unchanged byte for byte.  Most cases run in-process through
``typer.testing.CliRunner``; a handful run as real ``radarflow`` subprocesses.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from radarflow.catalog.formats.base import ChirpParams
from radarflow.catalog.formats.cascade import write_cascade
from radarflow.catalog.formats.dca1000 import write_dca1000
from radarflow.catalog.formats.muldar import write_muldar
from radarflow.catalog.formats.xethru import write_xethru_baseband_iq, write_xethru_datafloat

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "catalog"))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402

CHIRP = ChirpParams(77e9, 30e12, 10e6, 6e-6, 100e-6, 60e-6, 0.04)
MULDAR_CHIRP = ChirpParams(77.01e9, 38.816929e12, 2.15e6, 7e-6, 50e-6, 128.5e-6, 0.01)
POSE = {"x": 0.0, "y": 0.0, "yaw_deg": 90.0}
X4 = {"name": "x4", "model": "xethru-x4m03", "poses": [POSE]}


# ----------------------------------------------------------------------------- builders


def _manifest(d: Path, kind: str, radars: list[dict], captures: list[dict], *, name: str = "bad-exp", **extra) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    p = d / "experiment.yaml"
    p.write_text(yaml.safe_dump({"experiment": name, "kind": kind, "radars": radars, "captures": captures, **extra}))
    return p


def _rng_iq(shape, seed=0, scale=2000.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.round(rng.normal(0, scale, shape)) + 1j * np.round(rng.normal(0, scale, shape))


def _edit_json(path: Path, fn: Callable[[dict], None]) -> None:
    data = json.loads(path.read_text())
    fn(data)
    path.write_text(json.dumps(data))


def _rf(data: dict) -> dict:
    return data["mmWaveDevices"]["rfConfig"]


def _profile(data: dict) -> dict:
    return _rf(data)["rlProfiles"][0]["rlProfileCfg_t"]


def dca(d: Path, *, n_rx=4, lanes=4, options=None, model="ti-awr1843boost", path="cap_Raw_0.bin", **kw) -> Path:
    """A good single-chip DCA1000 capture: 2 tx_configs x 3 frames x 2 loops x n_rx x 8 samples (512 B frames)."""
    write_dca1000(d / "cap", _rng_iq((2, 3, 2, n_rx, 8)), chirp=CHIRP, model=model, lanes=lanes, **kw)
    radars = [{"name": "r", "model": model, "poses": [POSE]}]
    cap = {"radar": "r", "pose": 0, "trial": "t000", "format": "ti-dca1000", "path": path, "options": options or {}}
    return _manifest(d, "fmcw", radars, [cap])


def cascade(d: Path, **options) -> Path:
    """A good 4-chip cascade folder ``cap/`` (3 TDM slots, 2 frames + the junk frame, 16 rx, 8 samples)."""
    write_cascade(d / "cap", _rng_iq((3, 2, 1, 16, 8)), chirp=CHIRP)
    radars = [{"name": "casc", "model": "ti-awr2243-cascade", "poses": [POSE]}]
    cap = {"radar": "casc", "pose": 0, "trial": "t000", "format": "ti-cascade", "path": "cap", "options": options}
    return _manifest(d, "fmcw", radars, [cap])


def muldar(d: Path, *, manifest_names=("a", "b")) -> Path:
    """A good two-radar MulDar recording ``rec/`` (4 slots x 2 frames x 4 rx x 16 samples per radar)."""
    iq = {0: _rng_iq((4, 2, 1, 4, 16), 1), 1: _rng_iq((4, 2, 1, 4, 16), 2)}
    write_muldar(d / "rec", iq, chirp=MULDAR_CHIRP, poses=[(0.0, 0.0, 90.0), (0.5, 0.0, 90.0)], names=["a", "b"])
    radars = [{"name": n, "model": "ti-awr2243boost", "poses": [POSE]} for n in manifest_names]
    return _manifest(d, "fmcw", radars, [{"pose": 0, "trial": "t000", "format": "muldar", "path": "rec"}])


def datafloat(d: Path, *, n=6, bins=4, counters=None, baseband=True, options=None, path="x4.dat") -> Path:
    """A good XeThru datafloat file (``n`` frames of ``bins`` complex bins) and its manifest."""
    rng = np.random.default_rng(4)
    frames = rng.normal(size=(n, bins)) + (1j * rng.normal(size=(n, bins)) if baseband else 0)
    counters = np.arange(100, 100 + n) if counters is None else np.asarray(counters)
    write_xethru_datafloat(d / path, frames, frame_counter=counters, baseband=baseband)
    opts = {"fps": 17} if options is None else options
    cap = {"radar": "x4", "pose": 0, "trial": "t000", "format": "xethru-datafloat", "path": path, "options": opts}
    return _manifest(d, "uwb", [X4], [cap])


def baseband(d: Path, *, n=6, bins=4) -> Path:
    """A good XeThru baseband-IQ file (with its fps sidecar) and its manifest."""
    rng = np.random.default_rng(5)
    frames = rng.normal(size=(n, bins)) + 1j * rng.normal(size=(n, bins))
    write_xethru_baseband_iq(d / "bb.dat", frames, frame_counter=np.arange(n), fps_hz=17.0, range_offset_m=0.18,
                             bin_length_m=0.0514, carrier_hz=7.29e9)
    cap = {"radar": "x4", "pose": 0, "trial": "t000", "format": "xethru-baseband-iq", "path": "bb.dat"}
    return _manifest(d, "uwb", [X4], [cap])


def native(d: Path, ds=None, *, name="bad-exp", kind=None, fmt_path="data.zarr") -> Path:
    ds = spec_uwb(experiment=name) if ds is None else ds
    m = write_native_experiment(d, ds, name, fmt_path)
    if kind is not None:
        data = yaml.safe_load(m.read_text())
        data["kind"] = kind
        m.write_text(yaml.safe_dump(data))
    return m


def _cut(path: Path, n: int) -> None:
    path.write_bytes(path.read_bytes()[:-n])


def _raw(d: Path, text: str | bytes) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    p = d / "experiment.yaml"
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


def _xethru_manifest(d: Path, captures: list[dict], radars=(X4,), kind="uwb", **extra) -> Path:
    for c in captures:
        c.setdefault("format", "xethru-datafloat")
        c.setdefault("options", {"fps": 17})
    return _manifest(d, kind, list(radars), captures, **extra)


# ----------------------------------------------------------------------------- DCA1000 cases


def dca_truncated_mid_frame(d):
    m = dca(d)
    _cut(d / "cap_Raw_0.bin", 1)
    return m


def dca_truncated_whole_frame(d):
    m = dca(d)
    _cut(d / "cap_Raw_0.bin", 512)
    return m


def dca_oversized(d):
    m = dca(d)
    p = d / "cap_Raw_0.bin"
    p.write_bytes(p.read_bytes() + p.read_bytes()[:512])
    return m


def dca_empty_file(d):
    m = dca(d)
    (d / "cap_Raw_0.bin").write_bytes(b"")
    return m


def dca_wrong_lane_count(d):
    return dca(d, n_rx=2, lanes=2, options={"lanes": 4})


def dca_invalid_lanes(d):
    return dca(d, options={"lanes": 3})


def dca_odd_sample_count(d):
    m = dca(d, lanes=2)
    _edit_json(d / "cap.mmwave.json", lambda j: _profile(j).update(numAdcSamples=7))
    return m


def dca_setup_bad_lvds_mode(d):
    m = dca(d)
    _edit_json(d / "cap.setup.json", lambda j: j["DCA1000Config"].update(lvdsMode=7))
    return m


def mmwave_missing_key(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _profile(j).pop("freqSlopeConst_MHz_usec"))
    return m


def mmwave_wrong_type_string(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _profile(j).update(numAdcSamples="eight"))
    return m


def mmwave_wrong_type_list(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _profile(j).update(freqSlopeConst_MHz_usec=[30]))
    return m


def mmwave_not_json(d):
    m = dca(d)
    (d / "cap.mmwave.json").write_text('{"mmWaveDevices": {"rfConfig": ')
    return m


def mmwave_top_level_list(d):
    m = dca(d)
    (d / "cap.mmwave.json").write_text("[1, 2, 3]")
    return m


def mmwave_missing_file(d):
    m = dca(d)
    (d / "cap.mmwave.json").unlink()
    return m


def mmwave_absurd_frame_count(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _rf(j)["rlFrameCfg_t"].update(numFrames=10**9))
    return m


def mmwave_absurd_sample_count(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _profile(j).update(numAdcSamples=10**9))
    return m


def mmwave_absurd_loop_count(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _rf(j)["rlFrameCfg_t"].update(numLoops=10**9))
    return m


def mmwave_zero_loops(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _rf(j)["rlFrameCfg_t"].update(numLoops=0))
    return m


def mmwave_adc_bits(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _rf(j)["rlAdcOutCfg_t"]["fmt"].update(b2AdcBits=1))
    return m


def mmwave_no_rx(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _rf(j)["rlChanCfg_t"].update(rxChannelEn="0x0"))
    return m


def mmwave_bad_tx_mask(d):
    m = dca(d)
    _edit_json(d / "cap.mmwave.json", lambda j: _rf(j)["rlChirps"][0]["rlChirpCfg_t"].update(txEnable="zz"))
    return m


def dca_split_missing_middle(d):
    m = dca(d, split_bytes=512)
    (d / "cap_Raw_1.bin").unlink()
    return m


def dca_unknown_option(d):
    return dca(d, options={"lane": 2})


def dca_headered_truncated_packet(d):
    m = dca(d, headered=True)
    _cut(d / "cap_Raw_0.bin", 100)
    return m


def dca_wrong_board_model(d):
    m = dca(d)
    data = yaml.safe_load(m.read_text())
    data["radars"][0]["model"] = "ti-awr2243-cascade"
    m.write_text(yaml.safe_dump(data))
    return m


def dca_path_missing(d):
    return dca(d, path="nothing_Raw_0.bin")


# ----------------------------------------------------------------------------- cascade cases


def cascade_missing_slave_file(d):
    m = cascade(d)
    (d / "cap" / "slave2_0000_data.bin").unlink()
    return m


def cascade_idx_data_disagree(d):
    m = cascade(d)
    _cut(d / "cap" / "slave1_0000_data.bin", 100)
    return m


def cascade_idx_truncated(d):
    m = cascade(d)
    _cut(d / "cap" / "master_0000_idx.bin", 48)
    return m


def cascade_absurd_index_count(d):
    m = cascade(d)
    p = d / "cap" / "master_0000_idx.bin"
    raw = bytearray(p.read_bytes())
    raw[12:16] = struct.pack("<I", 10**9)  # Info.numIdx claims 10^9 frames
    p.write_bytes(bytes(raw))
    return m


def cascade_idx_empty(d):
    m = cascade(d)
    (d / "cap" / "slave3_0000_idx.bin").write_bytes(b"")
    return m


def cascade_devices_disagree(d):
    m = cascade(d)
    j = d / "cap" / "cap.mmwave.json"
    _edit_json(j, lambda data: data["mmWaveDevices"][2]["rfConfig"]["rlFrameCfg_t"].update(numLoops=2))
    return m


def cascade_no_mmwave_json(d):
    m = cascade(d)
    (d / "cap" / "cap.mmwave.json").unlink()
    return m


def cascade_numframes_below_recorded(d):
    m = cascade(d)

    def edit(data):
        for dev in data["mmWaveDevices"]:
            dev["rfConfig"]["rlFrameCfg_t"]["numFrames"] = 1

    _edit_json(d / "cap" / "cap.mmwave.json", edit)
    return m


def cascade_bad_option(d):
    return cascade(d, skip_first_frame="yes")


def _cascade_bf(d: Path, beams) -> Path:
    """A TX-beamforming cascade capture (3 bursts) with option ``beam_azimuth_deg = beams``."""
    write_cascade(d / "cap", _rng_iq((3, 2, 1, 16, 8)), chirp=CHIRP, mode="beamforming", beam_azimuth_deg=[-20.0, 0.0, 20.0])
    radars = [{"name": "casc", "model": "ti-awr2243-cascade", "poses": [POSE]}]
    cap = {"radar": "casc", "pose": 0, "trial": "t000", "format": "ti-cascade", "path": "cap",
           "options": {"beam_azimuth_deg": beams}}
    return _manifest(d, "fmcw", radars, [cap])


def cascade_beam_angle_out_of_range(d):
    return _cascade_bf(d, [-20.0, 0.0, 120.0])


def cascade_beam_angle_not_a_number(d):
    return _cascade_bf(d, [-20.0, "zero", 20.0])


def cascade_rx_gain_not_a_number(d):
    m = cascade(d)

    def edit(data):
        for dev in data["mmWaveDevices"]:
            dev["rfConfig"]["rlProfiles"][0]["rlProfileCfg_t"]["rxGain_dB"] = "48 dB"

    _edit_json(d / "cap" / "cap.mmwave.json", edit)
    return m


# ----------------------------------------------------------------------------- MulDar cases


def _edit_configs(d: Path, fn: Callable[[dict], None]) -> None:
    p = d / "rec" / "configs.yml"
    data = yaml.safe_load(p.read_text())
    fn(data)
    p.write_text(yaml.dump(data))


def muldar_missing_radar_file(d):
    m = muldar(d)
    (d / "rec" / "radar_1.bin").unlink()
    return m


def muldar_slope_in_mmwave_studio_units(d):
    m = muldar(d)
    _edit_configs(d, lambda c: c["ramp_cfg"].update(slope=38.816929))  # MHz/us, not Hz/s
    return m


def muldar_sample_rate_in_ksps(d):
    m = muldar(d)
    _edit_configs(d, lambda c: c["ramp_cfg"].update(Fs=2150))
    return m


def muldar_num_config_inconsistent(d):
    m = muldar(d)
    _edit_configs(d, lambda c: c["chirp_cfg"].update(num_config=2))
    return m


def muldar_slope_not_a_number(d):
    m = muldar(d)
    _edit_configs(d, lambda c: c["ramp_cfg"].update(slope="fast"))
    return m


def muldar_missing_key(d):
    m = muldar(d)
    _edit_configs(d, lambda c: c["ramp_cfg"].pop("Fs"))
    return m


def muldar_absurd_sample_count(d):
    m = muldar(d)
    _edit_configs(d, lambda c: (c["chirp_cfg"].update(num_adc=10**9), c["ramp_cfg"].update(num_adc=10**9)))
    return m


def muldar_duplicate_idx(d):
    m = muldar(d)
    _edit_configs(d, lambda c: c["activated_radar"][1].update(idx=0))
    return m


def muldar_configs_not_yaml(d):
    m = muldar(d)
    (d / "rec" / "configs.yml").write_text("chirp_cfg: [unclosed\n")
    return m


def muldar_configs_not_mapping(d):
    m = muldar(d)
    (d / "rec" / "configs.yml").write_text("- 1\n- 2\n")
    return m


def muldar_partial_frame(d):
    m = muldar(d)
    _cut(d / "rec" / "radar_0.bin", 1)
    return m


def muldar_manifest_radar_count(d):
    return muldar(d, manifest_names=("a", "b", "c"))


def muldar_manifest_radar_order(d):
    return muldar(d, manifest_names=("b", "a"))


# ----------------------------------------------------------------------------- XeThru cases


def xethru_record_cut_short(d):
    m = datafloat(d)
    _cut(d / "x4.dat", 3)
    return m


def xethru_odd_float_count(d):
    return datafloat(d, bins=5, baseband=False, options={"fps": 17})  # 5 real samples read as baseband I|Q


def xethru_length_field_changes(d):
    m = datafloat(d)
    p = d / "x4.dat"
    raw = bytearray(p.read_bytes())
    raw[44 + 8 : 44 + 12] = struct.pack("<I", 6)  # record 1 claims N = 6 floats, record 0 holds 8
    p.write_bytes(bytes(raw))
    return m


def xethru_absurd_float_count(d):
    m = datafloat(d)
    p = d / "x4.dat"
    raw = bytearray(p.read_bytes())
    raw[8:12] = struct.pack("<I", 10**9)
    p.write_bytes(bytes(raw))
    return m


def xethru_counter_backwards(d):
    m = datafloat(d, n=4)
    p = d / "x4.dat"
    raw = bytearray(p.read_bytes())
    raw[3 * 44 + 4 : 3 * 44 + 8] = struct.pack("<I", 50)  # record 3's counter goes back
    p.write_bytes(bytes(raw))
    return m


def xethru_absurd_counter_gap(d):
    # 3 records whose frame counters span 10^6 frames (16 h at 17 fps): the counter grid must not be believed
    return datafloat(d, n=3, counters=[0, 1, 10**6])


def xethru_shorter_than_header(d):
    m = datafloat(d)
    (d / "x4.dat").write_bytes(b"\x00\x01\x02\x03\x04")
    return m


def xethru_empty_file(d):
    m = datafloat(d)
    (d / "x4.dat").write_bytes(b"")
    return m


def xethru_no_fps(d):
    return datafloat(d, options={})


def xethru_negative_fps(d):
    return datafloat(d, options={"fps": -17})


def xethru_unknown_option(d):
    return datafloat(d, options={"fps": 17, "frame_rate": 17})


def baseband_settings_change(d):
    m = baseband(d)
    p = d / "bb.dat"
    raw = bytearray(p.read_bytes())
    rec = 24 + 8 * 4
    raw[2 * rec + 8 : 2 * rec + 12] = struct.pack("<f", 0.1)  # record 2: another bin length
    p.write_bytes(bytes(raw))
    return m


def baseband_record_cut_short(d):
    m = baseband(d)
    _cut(d / "bb.dat", 10)
    return m


def baseband_absurd_bins(d):
    m = baseband(d)
    p = d / "bb.dat"
    raw = bytearray(p.read_bytes())
    raw[4:8] = struct.pack("<I", 2**31)
    p.write_bytes(bytes(raw))
    return m


# ----------------------------------------------------------------------------- native cases


def native_nan_in_valid_frame(d):
    ds = spec_uwb(experiment="bad-exp")
    iq = ds["iq"].values.copy()
    iq[0, 1, 0, 0, 7, 3] = np.nan
    ds["iq"] = (ds["iq"].dims, iq, ds["iq"].attrs)
    return native(d, ds)


def native_inf_in_iq(d):
    ds = spec_uwb(experiment="bad-exp")
    iq = ds["iq"].values.copy()
    iq[0, 0, 0, 1, 0, 0] = np.inf
    ds["iq"] = (ds["iq"].dims, iq, ds["iq"].attrs)
    return native(d, ds)


def native_inf_in_constant(d):
    ds = spec_uwb(experiment="bad-exp")
    ds["bin_length_m"] = (("radar",), np.array([np.inf]), ds["bin_length_m"].attrs)
    return native(d, ds)


def native_not_zarr(d):
    m = native(d)
    shutil.rmtree(d / "data.zarr")
    (d / "data.zarr").mkdir()
    (d / "data.zarr" / "README").write_text("not an experiment")
    return m


def native_garbage_zip(d):
    m = native(d, fmt_path="data.zarr")
    (d / "data.zip").write_bytes(os.urandom(300))
    m.write_text(m.read_text().replace("data.zarr", "data.zip"))
    return m


def native_empty_zip(d):
    m = native(d)
    (d / "data.zip").write_bytes(b"")
    m.write_text(m.read_text().replace("data.zarr", "data.zip"))
    return m


def native_kind_mismatch(d):
    return native(d, kind="fmcw")


def native_nothing_captured(d):
    ds = spec_uwb(experiment="bad-exp")
    ds["captured"] = (ds["captured"].dims, np.zeros(ds["captured"].shape, bool), ds["captured"].attrs)
    return native(d, ds)


def _native_slow_time_claim(d, n: int):
    """A good native file whose every slow_time-shaped array's zarr.json then claims ``n`` entries."""
    m = native(d)
    for zj in (d / "data.zarr").rglob("zarr.json"):
        meta = json.loads(zj.read_text())
        dims = meta.get("dimension_names") or []
        if meta.get("node_type") == "array" and "slow_time" in dims:
            meta["shape"][dims.index("slow_time")] = n
            zj.write_text(json.dumps(meta))
    return m


def native_absurd_frame_claim(d):
    """10**12 slow_time entries claimed (xarray would load the coordinate on open)."""
    return _native_slow_time_claim(d, 10**12)


def native_inflated_frame_claim(d):
    """5,000,000 slow_time entries claimed (under MAX_FRAMES) that no stored chunk holds (a 40-frame file)."""
    return _native_slow_time_claim(d, 5_000_000)


def native_truth_not_json(d):
    ds = spec_uwb(experiment="bad-exp")
    ds.attrs["truth"] = "{not json"
    return native(d, ds)


def native_missing_variable(d):
    return native(d, spec_uwb(experiment="bad-exp").drop_vars("frame_counter"))


def native_plus_other_capture(d):
    m = native(d)
    data = yaml.safe_load(m.read_text())
    data["captures"].append({"radar": "x4", "pose": 0, "trial": "t", "format": "xethru-datafloat", "path": "x.dat"})
    data["radars"] = [X4]
    (d / "x.dat").write_bytes(b"")
    m.write_text(yaml.safe_dump(data))
    return m


# ----------------------------------------------------------------------------- manifest cases


def manifest_duplicate_cell(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"},
                                {"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}])


def manifest_unknown_radar(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "ghost", "pose": 0, "trial": "t000", "path": "x4.dat"}])


def manifest_pose_out_of_range(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 3, "trial": "t000", "path": "x4.dat"}])


def manifest_negative_pose(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": -1, "trial": "t000", "path": "x4.dat"}])


def manifest_yaw_out_of_range(d):
    datafloat(d)
    radar = {**X4, "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 1000.0}]}
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], radars=[radar])


def manifest_pose_not_finite(d):
    datafloat(d)
    radar = {**X4, "poses": [{"x": float("nan"), "y": 0.0, "yaw_deg": 90.0}]}
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], radars=[radar])


def manifest_truth_not_finite(d):
    datafloat(d)
    truth = [{"trial": "t000", "objects": [{"id": "h1", "kind": "human", "x": float("inf"), "y": 1.0}]}]
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], truth=truth)


def manifest_path_dotdot(d):
    datafloat(d.parent / "outside")
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "../outside/x4.dat"}])


def manifest_path_absolute(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": str((d / "x4.dat").resolve())}])


def manifest_symlink_file_escapes(d):
    datafloat(d.parent / "outside")
    d.mkdir(parents=True, exist_ok=True)
    (d / "link.dat").symlink_to(d.parent / "outside" / "x4.dat")
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "link.dat"}])


def manifest_symlink_folder_escapes(d):
    datafloat(d.parent / "outside")
    d.mkdir(parents=True, exist_ok=True)
    (d / "sub").symlink_to(d.parent / "outside", target_is_directory=True)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "sub/x4.dat"}])


def option_path_escapes(d):
    dca(d.parent / "outside")
    m = dca(d, options={"mmwave_json": "../outside/cap.mmwave.json"})
    (d / "cap.mmwave.json").unlink()
    return m


def symlink_inside_capture_folder_escapes(d):
    m = cascade(d)
    cascade(d.parent / "outside")
    p = d / "cap" / "slave1_0000_data.bin"
    p.unlink()
    p.symlink_to((d.parent / "outside" / "cap" / "slave1_0000_data.bin").resolve())
    return m


def symlink_inside_native_export_escapes(d):
    m = native(d)
    native(d.parent / "outside")
    chunk = next(p for p in sorted((d / "data.zarr" / "iq").rglob("*")) if p.is_file() and p.name != "zarr.json")
    chunk.unlink()
    chunk.symlink_to((d.parent / "outside" / chunk.relative_to(d)).resolve())
    return m


def manifest_bad_experiment_name(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], name="Bad Name!")


def manifest_traversal_experiment_name(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], name="../../evil")


def manifest_bad_radar_name(d):
    datafloat(d)
    radar = {**X4, "name": "x4/../../etc"}
    return _xethru_manifest(d, [{"radar": "x4/../../etc", "pose": 0, "trial": "t000", "path": "x4.dat"}], radars=[radar])


def manifest_bad_trial_name(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "../t", "path": "x4.dat"}])


def manifest_unknown_format(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat", "format": "ti-dca2000"}])


def manifest_wrong_kind(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], kind="lidar")


def manifest_format_of_other_kind(d):
    datafloat(d)
    radar = {"name": "r", "model": "ti-awr1843boost", "poses": [POSE]}
    return _xethru_manifest(d, [{"radar": "r", "pose": 0, "trial": "t000", "path": "x4.dat"}], radars=[radar], kind="fmcw")


def manifest_model_of_other_kind(d):
    datafloat(d)
    radar = {"name": "x4", "model": "ti-awr1843boost", "poses": [POSE]}
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], radars=[radar])


def manifest_unknown_model(d):
    datafloat(d)
    radar = {**X4, "model": "xethru-x9"}
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], radars=[radar])


def manifest_extra_key(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat", "colour": "red"}])


def manifest_no_captures(d):
    return _manifest(d, "uwb", [X4], [])


def manifest_truth_unknown_trial(d):
    datafloat(d)
    truth = [{"trial": "nope", "objects": [{"id": "h1", "kind": "human", "x": 0.0, "y": 1.0}]}]
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "x4.dat"}], truth=truth)


def manifest_capture_file_missing(d):
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "missing.dat"}])


def manifest_range_bins_differ(d):
    datafloat(d, bins=4, path="a.dat")
    datafloat(d, bins=6, path="b.dat")
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "a.dat"},
                                {"radar": "x4", "pose": 0, "trial": "t001", "path": "b.dat"}])


def manifest_frame_rates_differ(d):
    datafloat(d, path="a.dat")
    datafloat(d, path="b.dat")
    radars = [X4, {**X4, "name": "x4b"}]
    return _xethru_manifest(d, [{"radar": "x4", "pose": 0, "trial": "t000", "path": "a.dat"},
                                {"radar": "x4b", "pose": 0, "trial": "t000", "path": "b.dat", "options": {"fps": 20}}],
                            radars=radars)


def manifest_many_problems(d):
    datafloat(d)
    return _xethru_manifest(d, [{"radar": "ghost", "pose": 0, "trial": "t000", "path": "x4.dat"},
                                {"radar": "x4", "pose": 5, "trial": "t001", "path": "../x4.dat"}])


def manifest_empty_file(d):
    return _raw(d, "")


def manifest_not_yaml(d):
    return _raw(d, "experiment: [unclosed\nkind: uwb\n")


def manifest_top_level_list(d):
    return _raw(d, "- experiment: a\n- kind: uwb\n")


def manifest_not_utf8(d):
    return _raw(d, b"\xff\xfe\x00experiment: \xc3\x28\n")


def manifest_python_tag(d):
    return _raw(d, 'experiment: !!python/object/apply:os.system ["echo pwned > pwned.txt"]\nkind: uwb\n')


def manifest_missing(d):
    d.mkdir(parents=True, exist_ok=True)
    return d / "nope.yaml"


def manifest_folder_without_yaml(d):
    d.mkdir(parents=True, exist_ok=True)
    return d


def store_layout_conflict(d):
    # the good experiment's name with other dimensions: refused, nothing replaced
    return native(d, spec_uwb(experiment="good-uwb", n_bins=12), name="good-uwb")


# ----------------------------------------------------------------------------- the corpus


@dataclass(frozen=True)
class Case:
    build: Callable[[Path], Path]
    expect: tuple[str, ...]  # every substring must appear in the one stderr line
    xfail: str | None = None

    @property
    def id(self) -> str:
        return self.build.__name__.replace("_", "-")


CORPUS: list[Case] = [
    # TI DCA1000 single-chip
    Case(dca_truncated_mid_frame, ("'cap_Raw_0.bin' is 1 535 bytes", "not a whole number of frames")),
    Case(dca_truncated_whole_frame, ("'cap_Raw_0.bin' holds 2 frames", "numFrames is 3", "truncated")),
    Case(dca_oversized, ("'cap_Raw_0.bin' holds 4 frames", "numFrames is 3", "oversized")),
    Case(dca_empty_file, ("'cap_Raw_0.bin' is 0 bytes",)),
    Case(dca_wrong_lane_count, ("4-lane (option lanes)", "'cap.mmwave.json' enables 2 RX")),
    Case(dca_invalid_lanes, ("lanes from option lanes is 3", "valid: 2")),
    Case(dca_odd_sample_count, ("'cap.mmwave.json'", "numAdcSamples is 7", "even count")),
    Case(dca_setup_bad_lvds_mode, ("'cap.setup.json'", "lvdsMode is 7")),
    Case(mmwave_missing_key, ("'cap.mmwave.json'", "missing key", "freqSlopeConst_MHz_usec")),
    Case(mmwave_wrong_type_string, ("'cap.mmwave.json'", "numAdcSamples is 'eight' (str)")),
    Case(mmwave_wrong_type_list, ("'cap.mmwave.json'", "freqSlopeConst_MHz_usec is [30] (list)")),
    Case(mmwave_not_json, ("'cap.mmwave.json' is not valid JSON",)),
    Case(mmwave_top_level_list, ("'cap.mmwave.json'", "top level is list")),
    Case(mmwave_missing_file, ("cap.mmwave.json",)),
    Case(mmwave_absurd_frame_count, ("numFrames is 1000000000", "truncated")),
    Case(mmwave_absurd_sample_count, ("'cap_Raw_0.bin'", "not a whole number of frames")),
    Case(mmwave_absurd_loop_count, ("'cap_Raw_0.bin'", "2000000000 chirps", "not a whole number of frames")),
    Case(mmwave_zero_loops, ("'cap.mmwave.json'", "numLoops is 0")),
    Case(mmwave_adc_bits, ("'cap.mmwave.json'", "b2AdcBits is 1")),
    Case(mmwave_no_rx, ("'cap.mmwave.json'", "enables no RX")),
    Case(mmwave_bad_tx_mask, ("'cap.mmwave.json'", "'zz'", "hex mask")),
    Case(dca_split_missing_middle, ("cap_Raw_1.bin is missing", "incomplete")),
    Case(dca_unknown_option, ("unknown ti-dca1000 option(s) ['lane']",)),
    Case(dca_headered_truncated_packet, ("'cap_Raw_0.bin'", "packet")),
    Case(dca_wrong_board_model, ("'ti-awr2243-cascade' is not a DCA1000 single-chip board",)),
    Case(dca_path_missing, ("nothing_Raw_0.bin", "does not exist")),
    # TI 4-chip cascade
    Case(cascade_missing_slave_file, ("'slave2_0000_data.bin' is missing",)),
    Case(cascade_idx_data_disagree, ("'slave1_0000_idx.bin' says dataFileSize", "'slave1_0000_data.bin' is")),
    Case(cascade_idx_truncated, ("index 'master_0000_idx.bin' is", "numIdx")),
    Case(cascade_absurd_index_count, ("index 'master_0000_idx.bin' is 168 bytes", "numIdx 1000000000")),
    Case(cascade_idx_empty, ("'slave3_0000_idx.bin' is 0 bytes",)),
    Case(cascade_devices_disagree, ("'cap.mmwave.json': device 2 frame config differs",)),
    Case(cascade_no_mmwave_json, ("capture folder 'cap' holds 0 '*.mmwave.json' files",)),
    Case(cascade_numframes_below_recorded, ("'cap.mmwave.json' numFrames is 1", "oversized")),
    Case(cascade_bad_option, ("option skip_first_frame is 'yes'",)),
    Case(cascade_beam_angle_out_of_range, ("option beam_azimuth_deg holds 120.0", "within [-90, 90]")),
    Case(cascade_beam_angle_not_a_number, ("option beam_azimuth_deg holds 'zero'", "in degrees")),
    Case(cascade_rx_gain_not_a_number, ("rxGain_dB is '48 dB'", "a hex string such as '0x30'")),
    Case(muldar_slope_in_mmwave_studio_units, ("ramp_cfg.slope = 38.816929 is not a plausible value in Hz/s",
                                               "38.8 MHz/us is 3.88e13")),
    Case(muldar_sample_rate_in_ksps, ("ramp_cfg.Fs = 2150 is not a plausible value in Hz", "2150 ksps is 2.15e6")),
    # MulDar
    Case(muldar_missing_radar_file, ("radar_1.bin is missing", "idx 1 ('b')")),
    Case(muldar_num_config_inconsistent, ("num_config = 2", "radar idx 1 transmits in slots 2, 3")),
    Case(muldar_slope_not_a_number, ("ramp_cfg.slope = 'fast' is not a number",)),
    Case(muldar_missing_key, ("ramp_cfg.Fs is missing from configs.yml",)),
    Case(muldar_absurd_sample_count, ("radar_0.bin is 2,048 bytes", "1000000000 samples")),
    Case(muldar_duplicate_idx, ("configs.yml activated_radar idx values [0, 0] repeat",)),
    Case(muldar_configs_not_yaml, ("configs.yml", "is not valid YAML")),
    Case(muldar_configs_not_mapping, ("configs.yml", "holds a list")),
    Case(muldar_partial_frame, ("radar_0.bin is", "a frame is")),
    Case(muldar_manifest_radar_count, ("activates 2 radar(s)", "manifest lists 3")),
    Case(muldar_manifest_radar_order, ("order ['a', 'b'] but the manifest lists ['b', 'a']",)),
    # XeThru
    Case(xethru_record_cut_short, ("x4.dat is", "not a whole number of 44-byte records")),
    Case(xethru_odd_float_count, ("x4.dat: record 0 holds N = 5 floats", "options.baseband: false")),
    Case(xethru_length_field_changes, ("x4.dat: record 1 has n", "but record 0 has", "frames of one length")),
    Case(xethru_absurd_float_count, ("x4.dat: record 0 holds N = 1000000000 floats",)),
    Case(xethru_counter_backwards, ("x4.dat: record 3 has frame counter 50 after 102", "must increase")),
    Case(
        xethru_absurd_counter_gap,
        ("x4.dat: frame counter jumps from 1 to 1000000", "split the file there"),
    ),
    Case(xethru_shorter_than_header, ("x4.dat is 5 bytes, shorter than one 12-byte",)),
    Case(xethru_empty_file, ("x4.dat is 0 bytes",)),
    Case(xethru_no_fps, ("x4.dat: options.fps is required",)),
    Case(xethru_negative_fps, ("x4.dat: options.fps = -17 must be a positive number",)),
    Case(xethru_unknown_option, ("unknown option(s) ['frame_rate']",)),
    Case(baseband_settings_change, ("bb.dat: record 2 has bin_length_m", "split the file")),
    Case(baseband_record_cut_short, ("bb.dat is", "not a whole number of 56-byte records")),
    Case(baseband_absurd_bins, ("bb.dat: record 0 has n_bins = 2147483648", "1..65536")),
    # native (exported experiments)
    Case(native_nan_in_valid_frame, ("'data.zarr': iq holds NaN/inf in valid frames", "pose=1")),
    Case(native_inf_in_iq, ("'data.zarr': iq holds NaN/inf in valid frames", "trial='t001'")),
    Case(native_inf_in_constant, ("'data.zarr': variable 'bin_length_m' holds NaN/inf",)),
    Case(native_not_zarr, ("native file 'data.zarr' is not a zarr v3 experiment",)),
    Case(native_garbage_zip, ("native file 'data.zip' is not a zarr v3 experiment",)),
    Case(native_empty_zip, ("native file 'data.zip' is not a zarr v3 experiment",)),
    Case(native_kind_mismatch, ("native file is a 'uwb' experiment but the manifest says kind 'fmcw'",)),
    Case(native_nothing_captured, ("'data.zarr' holds no captured cell",)),
    Case(native_inflated_frame_claim, ("native file 'data.zarr'", "'iq' claims 5,000,000 slow_time entries",
                                       "truncated or its zarr.json was edited")),
    Case(native_absurd_frame_claim, ("native file 'data.zarr'", "claims 1,000,000,000,000 slow_time entries",
                                     "metadata is corrupt")),
    Case(native_truth_not_json, ("'data.zarr'", "attr 'truth' is not a JSON string")),
    Case(native_missing_variable, ("'data.zarr'", "frame_counter")),
    Case(native_plus_other_capture, ("a native capture must be the manifest's only capture",)),
    # manifests
    Case(manifest_duplicate_cell, ("captures[1]: duplicate capture cell", "also in captures[0]")),
    Case(manifest_unknown_radar, ("captures[0].radar: unknown radar 'ghost'",)),
    Case(manifest_pose_out_of_range, ("captures[0].pose: 3 is out of range, radar 'x4' has 1 poses",)),
    Case(manifest_negative_pose, ("captures[0].pose", "greater than or equal to 0", "(got -1)")),
    Case(manifest_yaw_out_of_range, ("radars[0].poses[0].yaw_deg", "(got 1000.0)")),
    Case(manifest_pose_not_finite, ("radars[0].poses[0].x: Input should be a finite number", "(got nan)")),
    Case(manifest_truth_not_finite, ("truth[0].objects[0].x: Input should be a finite number", "(got inf)")),
    Case(manifest_path_dotdot, ("captures[0].path: '../outside/x4.dat' escapes the manifest folder",)),
    Case(manifest_path_absolute, ("captures[0].path", "escapes the manifest folder")),
    Case(manifest_symlink_file_escapes, ("captures[0].path: 'link.dat' escapes the manifest folder",)),
    Case(manifest_symlink_folder_escapes, ("captures[0].path: 'sub/x4.dat' escapes the manifest folder",)),
    Case(option_path_escapes, ("source '../outside/cap.mmwave.json'", "outside the manifest folder")),
    Case(symlink_inside_capture_folder_escapes, ("source 'cap/slave1_0000_data.bin'", "outside the manifest folder")),
    Case(symlink_inside_native_export_escapes, ("source 'data.zarr/iq/c/", "outside the manifest folder")),
    Case(manifest_bad_experiment_name, ("experiment: String should match pattern", "(got 'Bad Name!')")),
    Case(manifest_traversal_experiment_name, ("experiment: String should match pattern", "'../../evil'")),
    Case(manifest_bad_radar_name, ("radars[0].name", "'x4/../../etc'")),
    Case(manifest_bad_trial_name, ("captures[0].trial", "'../t'")),
    Case(manifest_unknown_format, ("captures[0].format", "'ti-dca2000'")),
    Case(manifest_wrong_kind, ("kind: Input should be 'fmcw' or 'uwb'", "'lidar'")),
    Case(manifest_format_of_other_kind, ("captures[0].format: 'xethru-datafloat' is not a fmcw format",)),
    Case(manifest_model_of_other_kind, ("radars[0].model: 'ti-awr1843boost' is not a uwb radar",)),
    Case(manifest_unknown_model, ("radars[0].model: unknown model 'xethru-x9'",)),
    Case(manifest_extra_key, ("captures[0].colour: Extra inputs are not permitted",)),
    Case(manifest_no_captures, ("captures: List should have at least 1 item",)),
    Case(manifest_truth_unknown_trial, ("truth[0].trial: 'nope' has no capture",)),
    Case(manifest_capture_file_missing, ("missing.dat", "does not exist")),
    Case(manifest_range_bins_differ, ("captures[1]: 6 range bins differ from captures[0]'s 4",)),
    Case(manifest_frame_rates_differ, ("different frame rates",)),
    Case(manifest_many_problems, ("captures[0].radar: unknown radar 'ghost'; ", "captures[1].path: '../x4.dat' escapes",
                                  "captures[1].pose: 5 is out of range")),
    Case(manifest_empty_file, ("experiment.yaml", "expected a mapping, got NoneType")),
    Case(manifest_not_yaml, ("experiment.yaml", "not valid YAML at line")),
    Case(manifest_top_level_list, ("experiment.yaml", "expected a mapping, got list")),
    Case(manifest_not_utf8, ("experiment.yaml", "UTF-8")),
    Case(manifest_python_tag, ("experiment.yaml", "not valid YAML", "python/object/apply:os.system")),
    Case(manifest_missing, ("nope.yaml", "cannot read manifest")),
    Case(manifest_folder_without_yaml, ("experiment.yaml", "cannot read manifest")),
    Case(store_layout_conflict, ("experiment 'good-uwb' already exists", "different layout", "--overwrite")),
]

SUBPROCESS_CASES = [  # one raw-format reader error, one cross-file check, one manifest rule (2 cores: keep it short)
    dca_truncated_mid_frame,
    cascade_missing_slave_file,
    manifest_path_dotdot,
]


def _params():
    out = []
    for c in CORPUS:
        marks = [pytest.mark.xfail(strict=True, reason=c.xfail)] if c.xfail else []
        out.append(pytest.param(c, id=c.id, marks=marks))
    return out


def test_corpus_is_large_and_distinct():
    ids = [c.id for c in CORPUS]
    assert len(ids) >= 40 and len(set(ids)) == len(ids)
    assert all(c.expect and all(e.strip() for e in c.expect) for c in CORPUS)


def _check(code: int, stderr: str, output: str, case: Case) -> None:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert code == 2, f"{case.id}: exit code {code}, stderr {stderr!r}"
    assert len(lines) == 1, f"{case.id}: stderr has {len(lines)} lines: {stderr!r}"
    assert "Traceback" not in output, output
    line = lines[0]
    assert line.startswith("radarflow: error: "), line
    for want in case.expect:
        assert want in line, f"{case.id}: {want!r} not in {line!r}"


@pytest.mark.parametrize("case", _params())
def test_bad_input_exit_2_one_line_store_untouched(case, tmp_path, good_store, snapshot, cli):
    manifest = case.build(tmp_path / "in")
    before = snapshot(good_store)
    r = cli("ingest", manifest, "--store", good_store)
    assert isinstance(r.exception, SystemExit), f"{case.id}: {r.exception!r}"
    _check(r.exit_code, r.stderr, r.output, case)
    assert snapshot(good_store) == before, f"{case.id}: the store changed"
    assert not (tmp_path / "in" / "pwned.txt").exists()


def test_bad_inputs_as_real_subprocesses(tmp_path, good_store, snapshot, spawn):
    """A handful of cases through the installed ``radarflow`` script (started together: 2 cores)."""
    cases = {c.build: c for c in CORPUS}
    before = snapshot(good_store)
    procs = []
    for k, build in enumerate(SUBPROCESS_CASES):
        manifest = build(tmp_path / f"in{k}")
        procs.append((cases[build], spawn("ingest", manifest, "--store", good_store)))
    for case, p in procs:
        out, err = p.communicate(timeout=300)
        _check(p.returncode, err, out + err, case)
    assert snapshot(good_store) == before


def test_good_manifest_still_ingests_after_the_corpus(good_store, good_manifest, snapshot, cli):
    """The fixture is sound: the good experiment's own manifest is a no-op on the store (idempotent)."""
    before = snapshot(good_store)
    r = cli("ingest", good_manifest, "--store", good_store)
    assert r.exit_code == 0 and "nothing to do" in r.stdout, r.output
    assert snapshot(good_store) == before
