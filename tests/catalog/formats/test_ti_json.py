"""mmWave Studio JSON parsing and writing (catalog/formats/ti_json.py)."""

from __future__ import annotations

import copy
import json

import pytest

from radarflow.catalog.formats.base import FormatError
from radarflow.catalog.formats.ti_json import (
    read_mmwave_json,
    read_setup_json,
    tx_config_table,
    write_mmwave_json,
    write_setup_json,
)

# A hand-written single-chip config with mmWave Studio's key names (raw-formats.md 1.4).
PROFILE = {
    "profileId": 0, "startFreqConst_GHz": 77.0, "idleTimeConst_usec": 100.0, "adcStartTimeConst_usec": 6.0,
    "rampEndTime_usec": 60.0, "freqSlopeConst_MHz_usec": 29.982, "txStartTime_usec": 0.0,
    "numAdcSamples": 256, "digOutSampleRate": 10000, "rxGain_dB": 30,
}
LEGACY = {
    "mmWaveDevices": {
        "rfConfig": {
            "waveformType": "singleFrameChirp",
            "rlChanCfg_t": {"rxChannelEn": "0xF", "txChannelEn": "0x5", "cascading": 0},
            "rlAdcOutCfg_t": {"fmt": {"b2AdcBits": 2, "b2AdcOutFmt": 1}},
            "rlProfiles": [{"rlProfileCfg_t": PROFILE}],
            "rlChirps": [
                {"rlChirpCfg_t": {"chirpStartIdx": 0, "chirpEndIdx": 0, "profileId": 0, "startFreqVar_MHz": 0.0,
                                  "freqSlopeVar_KHz_usec": 0.0, "idleTimeVar_usec": 0.0, "adcStartTimeVar_usec": 0.0, "txEnable": "0x1"}},
                {"rlChirpCfg_t": {"chirpStartIdx": 1, "chirpEndIdx": 1, "profileId": 0, "startFreqVar_MHz": 2.5,
                                  "freqSlopeVar_KHz_usec": 0.0, "idleTimeVar_usec": 0.0, "adcStartTimeVar_usec": 0.0, "txEnable": "0x4"}},
            ],
            "rlFrameCfg_t": {"chirpStartIdx": 0, "chirpEndIdx": 1, "numLoops": 32, "numFrames": 8,
                             "framePeriodicity_msec": 40.0, "triggerSelect": 1, "frameTriggerDelay": 0},
        },
        "rawDataCaptureConfig": {
            "rlDevDataFmtCfg_t": {"iqSwapSel": 1, "chInterleave": 1},
            "rlDevLaneEnable_t": {"laneEn": "0x3"},
        },
    }
}


def _adv(n_burst: int = 7) -> dict:
    d = copy.deepcopy(LEGACY)
    rf = d["mmWaveDevices"]["rfConfig"]
    rf["waveformType"] = "advancedFrameChirp"
    del rf["rlFrameCfg_t"]
    rf["rlAdvFrameCfg_t"] = {"frameSeq": {"numOfSubFrames": 1, "numFrames": 5, "subFrameCfg": [
        {"chirpStartIdx": 0, "numOfChirps": 1, "numLoops": 16, "numOfBurst": n_burst, "chirpStartIdxOffset": 0,
         "numOfBurstLoops": 1, "subFramePeriodicity_msec": 50.0, "burstPeriodicity_msec": 1.0}]}}
    return d


def _dump(tmp_path, data, name="cap.mmwave.json"):
    p = tmp_path / name
    p.write_text(json.dumps(data))
    return p


def test_legacy_frame_in_si_units(tmp_path):
    cfg = read_mmwave_json(_dump(tmp_path, LEGACY))
    (dev,) = cfg.devices
    p = dev.profiles[0]
    assert p.start_freq_hz == pytest.approx(77e9)
    assert p.slope_hz_per_s == pytest.approx(29.982e12)
    assert p.sample_rate_hz == pytest.approx(10e6)
    assert (p.idle_s, p.adc_start_s, p.ramp_end_s) == pytest.approx((100e-6, 6e-6, 60e-6))
    assert p.n_samples == 256
    assert (dev.n_rx, dev.n_lanes, dev.iq_swap, dev.adc_fmt, dev.tx_mask) == (4, 2, 1, 1, 5)
    f = dev.frame
    assert (f.n_frames, f.n_chirps, f.n_loops, f.n_bursts, f.n_tx_config) == (8, 2, 32, 1, 2)
    assert f.period_s == pytest.approx(0.04)
    tab = tx_config_table(dev, cfg.path)
    assert [c.tx_enable for c in tab.chirps] == [1, 4]
    assert tab.start_freq_hz == pytest.approx((77e9, 77e9 + 2.5e6))


def test_advanced_frame(tmp_path):
    (dev,) = read_mmwave_json(_dump(tmp_path, _adv())).devices
    f = dev.frame
    assert f.advanced and (f.n_frames, f.n_bursts, f.n_chirps, f.n_loops) == (5, 7, 1, 16)
    assert f.n_tx_config == 7 and f.chirps_per_frame == 7 * 16
    assert [f.chirp_index(c) for c in range(7)] == [0] * 7
    assert f.period_s == pytest.approx(0.05)


def test_write_read_round_trip(tmp_path):
    for data in (LEGACY, _adv(3)):
        cfg = read_mmwave_json(_dump(tmp_path, data))
        out = write_mmwave_json(tmp_path / "again.mmwave.json", cfg.devices)
        again = read_mmwave_json(out)
        assert again.devices[0].frame == cfg.devices[0].frame
        assert again.devices[0].chirps == cfg.devices[0].chirps
        for k, p in cfg.devices[0].profiles.items():
            q = again.devices[0].profiles[k]
            assert q.start_freq_hz == pytest.approx(p.start_freq_hz) and q.slope_hz_per_s == pytest.approx(p.slope_hz_per_s)
        assert (again.devices[0].lane_mask, again.devices[0].iq_swap) == (3, 1)


@pytest.mark.parametrize("gain, db", [(30, 30.0), (48.5, 48.5), ("0x30", 48.0), ("0x5E", 30.0), ("0X1e", 30.0)])
def test_numbers_written_as_hex_strings_are_read_as_mmwave_studio_writes_them(tmp_path, gain, db):
    # mmWave Studio writes rxGain_dB as a hex string of rlProfileCfg_t.rxGain (b5:0 gain, b7:6 RF target).
    data = copy.deepcopy(LEGACY)
    prof = data["mmWaveDevices"]["rfConfig"]["rlProfiles"][0]["rlProfileCfg_t"]
    prof.update(rxGain_dB=gain, numAdcSamples="0x100")
    p = read_mmwave_json(_dump(tmp_path, data)).devices[0].profiles[0]
    assert (p.rx_gain_db, p.n_samples) == (db, 256)
    written = json.loads(write_mmwave_json(tmp_path / "w.mmwave.json", [read_mmwave_json(_dump(tmp_path, data)).devices[0]]).read_text())
    devs = written["mmWaveDevices"]
    dev = devs[0] if isinstance(devs, list) else devs
    assert dev["rfConfig"]["rlProfiles"][0]["rlProfileCfg_t"]["rxGain_dB"] == f"0x{int(round(db)):X}"
    prof.update(rxGain_dB="48 dB")
    with pytest.raises(FormatError, match=r"rxGain_dB is '48 dB'; expected a number or a hex string"):
        read_mmwave_json(_dump(tmp_path, data))


def test_device_list_sorted_by_id(tmp_path):
    d0 = copy.deepcopy(LEGACY["mmWaveDevices"])
    devs = []
    for i in (2, 0, 3, 1):
        d = copy.deepcopy(d0)
        d["mmWaveDeviceId"] = i
        devs.append(d)
    cfg = read_mmwave_json(_dump(tmp_path, {"mmWaveDevices": devs}))
    assert [d.device_id for d in cfg.devices] == [0, 1, 2, 3]


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d["mmWaveDevices"]["rfConfig"]["rlProfiles"][0]["rlProfileCfg_t"].pop("numAdcSamples"),
         r"'cap.mmwave.json': missing key .*rlProfiles\[0\]\.rlProfileCfg_t\.numAdcSamples"),
        (lambda d: d["mmWaveDevices"]["rfConfig"]["rlProfiles"][0]["rlProfileCfg_t"].update(numAdcSamples="256"),
         r"'cap.mmwave.json': .*numAdcSamples is '256' \(str\); expected int"),
        (lambda d: d["mmWaveDevices"]["rfConfig"]["rlChanCfg_t"].update(rxChannelEn="0xZ"),
         r"rxChannelEn is '0xZ'"),
        (lambda d: d["mmWaveDevices"]["rfConfig"].pop("rlFrameCfg_t"), r"missing key .*rfConfig\.rlFrameCfg_t"),
        (lambda d: d["mmWaveDevices"]["rfConfig"]["rlFrameCfg_t"].update(numLoops=True), r"numLoops is True"),
        (lambda d: d["mmWaveDevices"]["rfConfig"]["rlFrameCfg_t"].update(chirpEndIdx=2), r"no rlChirps entry covering chirp index 2"),
        (lambda d: d["mmWaveDevices"]["rfConfig"]["rlChirps"][1]["rlChirpCfg_t"].update(freqSlopeVar_KHz_usec=3.0), r"varies slope"),
    ],
)
def test_bad_json_names_file_and_key(tmp_path, edit, match):
    data = copy.deepcopy(LEGACY)
    edit(data)
    with pytest.raises(FormatError, match=match):
        cfg = read_mmwave_json(_dump(tmp_path, data))
        tx_config_table(cfg.devices[0], cfg.path)


def test_not_json_and_multi_subframe(tmp_path):
    p = tmp_path / "x.mmwave.json"
    p.write_text("{not json")
    with pytest.raises(FormatError, match="'x.mmwave.json' is not valid JSON"):
        read_mmwave_json(p)
    d = _adv()
    d["mmWaveDevices"]["rfConfig"]["rlAdvFrameCfg_t"]["frameSeq"]["numOfSubFrames"] = 2
    with pytest.raises(FormatError, match="numOfSubFrames is 2; only one sub-frame"):
        read_mmwave_json(_dump(tmp_path, d))


def test_setup_json(tmp_path):
    p = write_setup_json(tmp_path / "cap.setup.json", config_used="cap.mmwave.json", device="awr1843",
                         files=["cap_Raw_0.bin", "cap_Raw_1.bin"])
    s = read_setup_json(p)
    assert (s.config_used, s.device, s.capture_hardware, s.logging_mode) == ("cap.mmwave.json", "awr1843", "DCA1000", "raw")
    assert s.files == ["cap_Raw_0.bin", "cap_Raw_1.bin"]
    bad = tmp_path / "cf.json"
    bad.write_text(json.dumps({"DCA1000Config": {"dataLoggingMode": "multi"}}))
    with pytest.raises(FormatError, match="'cf.json': DCA1000Config.dataLoggingMode is 'multi'"):
        read_setup_json(bad)
    bad.write_text(json.dumps({"DCA1000Config": {"dataLoggingMode": "raw", "lvdsMode": 3}}))
    with pytest.raises(FormatError, match="lvdsMode is 3"):
        read_setup_json(bad)
