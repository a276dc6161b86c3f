"""TI 4-chip cascade reader against hand-built folders, writer round trips, calibration and errors."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from radarflow.catalog.formats import reader_for
from radarflow.catalog.formats.base import ChirpParams, FormatError
from radarflow.catalog.formats.cascade import CascadeReader, cascade_tx_weights, write_cascade
from radarflow.schemas.manifest import Capture, Pose, Radar

DEVS = ("master", "slave1", "slave2", "slave3")
NS, NLOOP, NF = 8, 2, 3  # NF recorded frames, the first is TDA2's junk frame
TDM_TX = (12, 1, 5)  # TX IDs of the three chirp slots
F0, SLOPE, FS, TADC = 77e9, 30e12, 8e6, 5e-6
RADARS = [Radar(name="cascade", model="ti-awr2243-cascade", poses=[Pose(x=0, y=0, yaw_deg=90)])]


def capture(path="cap", **options) -> Capture:
    return Capture(radar="cascade", pose=0, trial="t", format="ti-cascade", path=path, options=options)


def _profile() -> dict:
    return {"profileId": 0, "startFreqConst_GHz": F0 / 1e9, "idleTimeConst_usec": 5.0, "adcStartTimeConst_usec": TADC * 1e6,
            "rampEndTime_usec": 40.0, "freqSlopeConst_MHz_usec": SLOPE / 1e12, "txStartTime_usec": 0.0,
            "numAdcSamples": NS, "digOutSampleRate": FS / 1e3, "rxGain_dB": 48}


def _chirp(i: int, mask: int) -> dict:
    return {"rlChirpCfg_t": {"chirpStartIdx": i, "chirpEndIdx": i, "profileId": 0, "startFreqVar_MHz": 0.0,
                             "freqSlopeVar_KHz_usec": 0.0, "idleTimeVar_usec": 0.0, "adcStartTimeVar_usec": 0.0, "txEnable": hex(mask)}}


def hand_json(folder: Path, *, beamforming: bool = False, n_burst: int = 3) -> Path:
    """A 4-device mmWave Studio cascade JSON by hand (raw-formats.md 1.4 / 2.5 keys)."""
    devs = []
    for d in range(4):
        if beamforming:  # chirp 0 fires TX4..TX12 (devices 1..3, all three TX each)
            chirps = [_chirp(0, 0x7 if d else 0x0)]
            frame = {"waveformType": "advancedFrameChirp", "rlAdvFrameCfg_t": {"frameSeq": {
                "numOfSubFrames": 1, "numFrames": NF, "subFrameCfg": [{
                    "chirpStartIdx": 0, "numOfChirps": 1, "numLoops": NLOOP, "numOfBurst": n_burst,
                    "chirpStartIdxOffset": 0, "numOfBurstLoops": 1, "subFramePeriodicity_msec": 100.0}]}}}
        else:  # TX ID t is bit (t - 1) % 3 of device (t - 1) // 3
            chirps = [_chirp(i, (1 << (t - 1) % 3) if (t - 1) // 3 == d else 0) for i, t in enumerate(TDM_TX)]
            frame = {"rlFrameCfg_t": {"chirpStartIdx": 0, "chirpEndIdx": len(TDM_TX) - 1, "numLoops": NLOOP,
                                      "numFrames": NF, "framePeriodicity_msec": 100.0}}
        devs.append({"mmWaveDeviceId": d, "rfConfig": {
            "rlChanCfg_t": {"rxChannelEn": "0xF", "txChannelEn": "0x7", "cascading": 1 if d == 0 else 2},
            "rlAdcOutCfg_t": {"fmt": {"b2AdcBits": 2, "b2AdcOutFmt": 1}},
            "rlProfiles": [{"rlProfileCfg_t": _profile()}], "rlChirps": chirps, **frame}})
    p = folder / "cap.mmwave.json"
    p.write_text(json.dumps({"mmWaveDevices": devs}))
    return p


def value(frame, slot, loop, rx, n) -> complex:
    """Known content: I encodes frame/slot/loop/rx, Q the sample."""
    return complex(1000 * frame + 100 * rx + 10 * slot + loop, 7 * n - 20 - rx)


def hand_capture(folder: Path, *, n_slot: int = len(TDM_TX), ts_ns=(5_000_000, 105_000_000, 205_000_000),
                 chunk: str = "0000") -> None:
    """Data + idx files by hand from the published layouts (raw-formats.md 2.2, 2.3)."""
    folder.mkdir(parents=True, exist_ok=True)
    fbytes = NS * n_slot * NLOOP * 4 * 4
    for d, dev in enumerate(DEVS):
        words = []
        for f in range(NF):
            for loop in range(NLOOP):  # fastest to slowest: IQ, RX, sample, chirp-in-loop, loop
                for slot in range(n_slot):
                    for n in range(NS):
                        for r in range(4):
                            v = value(f, slot, loop, 4 * d + r, n)
                            words += [int(v.real), int(v.imag)]
        data = struct.pack(f"<{len(words)}h", *words)
        (folder / f"{dev}_{chunk}_data.bin").write_bytes(data)
        idx = struct.pack("<IIIIQ", 0, 1, 0, NF, len(data))
        for f in range(NF):
            idx += struct.pack("<HHIHH4IIQQ", 0, 1, 0, 0, 0, 0, 0, 0, 0, fbytes, ts_ns[f], f * fbytes)
        (folder / f"{dev}_{chunk}_idx.bin").write_bytes(idx)


def expected(n_slot: int = len(TDM_TX), frames=range(1, NF)) -> np.ndarray:
    return np.array([[[[[value(f, s, lp, r, n) for n in range(NS)] for r in range(16)] for lp in range(NLOOP)]
                      for f in frames] for s in range(n_slot)])


def read_all(base: Path, path="cap", **opts):
    rd = CascadeReader(capture(path, **opts), base, RADARS)
    (part,) = rd.probe()
    return rd, part, rd.read(part, 0, part.n_frame)


def test_hand_built_tdm(tmp_path):
    hand_capture(tmp_path / "cap")
    hand_json(tmp_path / "cap")
    rd, part, out = read_all(tmp_path)
    assert out.dtype == np.complex64 and out.shape == (3, NF - 1, NLOOP, 16, NS)
    np.testing.assert_array_equal(out, expected())  # RX merged master | slave1 | slave2 | slave3
    np.testing.assert_allclose(part.frame_time_s, [0.105, 0.205])  # frame 0 skipped
    want = np.zeros((3, 12))
    want[[0, 1, 2], [11, 0, 4]] = 1  # slots fire TX12, TX1, TX5
    np.testing.assert_array_equal(part.tx_weights, want)
    np.testing.assert_array_equal(part.tx_config_radar, [0, 0, 0])
    assert part.slope_hz_per_s == pytest.approx(SLOPE) and part.sample_rate_hz == pytest.approx(FS)
    assert part.adc_start_s == pytest.approx(TADC) and part.ramp_end_s == pytest.approx(40e-6)
    np.testing.assert_allclose(part.start_freq_hz, [F0] * 3)
    assert part.extra_attrs["mode"] == "tdm" and part.extra_attrs["tx_order"] == [12, 1, 5]
    np.testing.assert_array_equal(rd.read(part, 1, 2), expected(frames=[2]))
    _, part, out = read_all(tmp_path, skip_first_frame=False)
    assert part.n_frame == NF
    np.testing.assert_array_equal(out, expected(frames=range(NF)))
    assert reader_for("ti-cascade") is CascadeReader
    assert len(rd.sources()) == 9


def test_frames_continue_across_chunks(tmp_path):
    hand_capture(tmp_path / "cap")
    hand_capture(tmp_path / "cap", chunk="0001", ts_ns=(305_000_000, 405_000_000, 505_000_000))
    j = hand_json(tmp_path / "cap")
    j.write_text(j.read_text().replace('"numFrames": 3', '"numFrames": 6'))
    rd, part, out = read_all(tmp_path)
    assert part.n_frame == 2 * NF - 1
    np.testing.assert_allclose(part.frame_time_s, [0.105, 0.205, 0.305, 0.405, 0.505])
    np.testing.assert_array_equal(out, np.concatenate([expected(), expected(frames=range(NF))], axis=1))
    np.testing.assert_array_equal(rd.read(part, 1, 3), expected(frames=[2, 0]))  # spans the chunk boundary
    assert len(rd.sources()) == 17


def test_hand_built_beamforming(tmp_path):
    hand_capture(tmp_path / "cap", n_slot=3)  # 3 x NLOOP chirps per frame; the JSON reads them as 3 bursts
    hand_json(tmp_path / "cap", beamforming=True)
    az = [-30.0, 0.0, 12.5]
    _, part, out = read_all(tmp_path, beam_azimuth_deg=az)
    # frame = (burst, loop, sample, rx, IQ): the hand data wrote (loop, slot, ...), so map slot<->burst accordingly
    raw = expected(3).reshape(3, NF - 1, NLOOP, 16, NS)
    flat = raw.transpose(1, 2, 0, 3, 4).reshape(NF - 1, 3 * NLOOP, 16, NS)  # file order of chirps in a frame
    want = flat.reshape(NF - 1, 3, NLOOP, 16, NS).transpose(1, 0, 2, 3, 4)  # burst-major
    np.testing.assert_array_equal(out, want)
    np.testing.assert_array_equal(part.beam_azimuth_deg, az)
    w = part.tx_weights
    assert np.all(w[:, :3] == 0) and np.allclose(np.abs(w[:, 3:]), 1)
    steps = np.angle(w[:, 3:], deg=True) / 5.625
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-4)  # 6-bit phase shifter
    for c, a in enumerate(az):
        np.testing.assert_allclose(w[c], cascade_tx_weights(range(3, 12), a, F0, slope_hz_per_s=SLOPE, adc_start_s=TADC,
                                                            n_sample=NS, sample_rate_hz=FS), atol=1e-6)
    assert np.allclose(w[1, 3:], 1)  # boresight: all in phase
    _, part, _ = read_all(tmp_path, beam_azimuth_deg=az, mirror_azimuth=True)
    np.testing.assert_array_equal(part.beam_azimuth_deg, [30.0, -0.0, -12.5])
    with pytest.raises(FormatError, match="TX-beamforming capture with 3 bursts; give option beam_azimuth_deg with 3 angles"):
        read_all(tmp_path)
    for bad in ([-30.0, "0", 12.5], [-30.0, 95.0, 12.5], [-30.0, True, 12.5]):
        with pytest.raises(FormatError, match=r"option beam_azimuth_deg holds .*; give angles in degrees within \[-90, 90\]"):
            read_all(tmp_path, beam_azimuth_deg=bad)
    assert "beam_azimuth_warning" not in part.extra_attrs
    _, part, _ = read_all(tmp_path, beam_azimuth_deg=[-0.5, 0.0, 0.2])  # radians by mistake: read, with a warning
    assert "the angles are degrees, not radians" in part.extra_attrs["beam_azimuth_warning"]


CHIRP = ChirpParams((77e9, 77.0005e9, 77.001e9), 40e12, 10e6, 5e-6, 5e-6, 40e-6, frame_period_s=0.05)


@pytest.mark.parametrize("mode", ["tdm", "beamforming"])
@pytest.mark.parametrize("add_first", [True, False])
def test_write_read_round_trip(tmp_path, mode, add_first):
    rng = np.random.default_rng(3)
    n_txc = 12 if mode == "tdm" else 3
    chirp = CHIRP if mode == "beamforming" else ChirpParams(77e9, 40e12, 10e6, 5e-6, 5e-6, 40e-6, frame_period_s=0.05)
    iq = (rng.normal(size=(n_txc, 4, 2, 16, 8)) + 1j * rng.normal(size=(n_txc, 4, 2, 16, 8))) * 2000
    az = [-20.0, 5.0, 40.0] if mode == "beamforming" else None
    times = 100.0 + np.arange(4) * 0.05
    files = write_cascade(tmp_path / "cap", iq, chirp=chirp, mode=mode, beam_azimuth_deg=az, frame_times_s=times,
                          add_first_frame=add_first)
    assert len(files) == 9
    opts = {"skip_first_frame": add_first, **({"beam_azimuth_deg": az} if az else {})}
    _, part, out = read_all(tmp_path, **opts)
    np.testing.assert_array_equal(out, (np.rint(iq.real) + 1j * np.rint(iq.imag)).astype(np.complex64))
    np.testing.assert_allclose(part.frame_time_s, times, atol=1e-9)
    np.testing.assert_allclose(part.start_freq_hz, np.broadcast_to(chirp.start_freq_hz, (n_txc,)))
    if mode == "tdm":  # TI's default order TX12, TX11, ..., TX1
        np.testing.assert_array_equal(np.argmax(np.abs(part.tx_weights), 1), np.arange(11, -1, -1))
    else:
        np.testing.assert_array_equal(part.beam_azimuth_deg, az)
        for c in range(3):
            np.testing.assert_allclose(part.tx_weights[c], cascade_tx_weights(range(3, 12), az[c], chirp.start_freq_hz[c],
                                                                              chirp, n_sample=8), atol=1e-6)


def test_tx_order_and_junk_frame(tmp_path):
    iq = np.ones((2, 2, 1, 16, 8)) * 5
    write_cascade(tmp_path / "cap", iq, chirp=CHIRP.__class__(77e9, 40e12, 10e6, 5e-6, 5e-6, 40e-6), tx_order=[3, 7])
    _, part, out = read_all(tmp_path, skip_first_frame=False)
    assert part.n_frame == 3 and not np.all(out[:, 0] == 5) and np.all(out[:, 1:] == 5)
    np.testing.assert_array_equal(np.nonzero(part.tx_weights)[1], [3, 7])


def _calib_data(tmp_path, p_bins, v, n_sample, slope_ratio=1.0):
    """TDM capture whose channel (TX t, RX r) is v[t, r] exp(+j 2 pi p[t, r] (S / S_cal) n / (N I)) (calibration target)."""
    order = list(range(11, -1, -1))
    n = np.arange(n_sample)
    iq = np.zeros((12, 2, 1, 16, n_sample), complex)
    for c, t in enumerate(order):
        iq[c, :, 0] = v[t][:, None] * np.exp(2j * np.pi * p_bins[t][:, None] * slope_ratio * n / n_sample)
    write_cascade(tmp_path / "cap", iq, chirp=ChirpParams(77e9, 40e12 * slope_ratio, 10e6, 5e-6, 5e-6, 40e-6), tx_order=order)
    return order


def test_coloradar_calibration_aligns_channels(tmp_path):
    rng = np.random.default_rng(4)
    p_bins = 10 + rng.uniform(-0.5, 0.5, (12, 16))
    v = 8000 * rng.uniform(0.7, 1.0, (12, 16)) * np.exp(1j * rng.uniform(-np.pi, np.pi, (12, 16)))
    order = _calib_data(tmp_path, p_bins, v, 64, slope_ratio=2.0)
    calib = {"antennaCalib": {"numTx": 12, "numRx": 16, "frequencySlope": 40e12, "samplingRate": 10e6,
                              "frequencyCalibrationMatrix": p_bins.ravel().tolist(),
                              "phaseCalibrationMatrix": np.stack([v.real, v.imag], -1).ravel().tolist()}}
    (tmp_path / "phase_frequency_calib.txt").write_text(json.dumps(calib))
    _, _, raw = read_all(tmp_path)
    _, part, out = read_all(tmp_path, calibration="phase_frequency_calib.txt")
    ref = v[0, 0] * np.exp(2j * np.pi * p_bins[0, 0] * 2.0 * np.arange(64) / 64)
    assert np.abs(raw - ref).max() > 1000  # channels differ before calibration
    np.testing.assert_allclose(out, np.broadcast_to(ref, out.shape), atol=8)  # int16 rounding x gain <= ~1.5
    assert part.extra_attrs["calibration"] == "phase_frequency_calib.txt" and order[0] == 11


def test_ti_calibration_phase_only(tmp_path):
    rng = np.random.default_rng(5)
    interp = 5
    p_int = 50 + rng.uniform(-2, 2, (12, 16))  # peaks in bins of a 5x interpolated FFT
    v = 8000 * rng.uniform(0.7, 1.0, (12, 16)) * np.exp(1j * rng.uniform(-np.pi, np.pi, (12, 16)))
    _calib_data(tmp_path, p_int / interp, v, 64)
    calib = {"RangeMat": p_int.tolist(), "PeakValMat": {"re": v.real.tolist(), "im": v.imag.tolist()},
             "Slope_calib": 40e12, "Sampling_Rate_sps": 10e6, "calibrationInterp": interp, "TX_ref": 12}
    (tmp_path / "calib.json").write_text(json.dumps(calib))
    _, _, out = read_all(tmp_path, calibration="calib.json")
    # phase only: |v| kept, phase and tone of TX12 / RX1 everywhere
    tone = np.exp(2j * np.pi * p_int[11, 0] / interp * np.arange(64) / 64) * v[11, 0] / abs(v[11, 0])
    want = np.abs(v)[[11 - c for c in range(12)]][:, None, None, :, None] * tone
    np.testing.assert_allclose(out, np.broadcast_to(want, out.shape), atol=4)
    (tmp_path / "calib.json").write_text(json.dumps({"RangeMat": p_int.tolist()}))
    with pytest.raises(FormatError, match=r"calibration 'calib.json': missing or malformed key 'PeakValMat'"):
        read_all(tmp_path, calibration="calib.json")


def _written(tmp_path) -> Path:
    write_cascade(tmp_path / "cap", np.ones((12, 3, 1, 16, 8)), chirp=ChirpParams(77e9, 40e12, 10e6, 5e-6, 5e-6, 40e-6))
    return tmp_path / "cap"


def test_missing_slave_file(tmp_path):
    (_written(tmp_path) / "slave2_0000_idx.bin").unlink()
    with pytest.raises(FormatError, match=r"capture folder 'cap': 'slave2_0000_idx.bin' is missing"):
        read_all(tmp_path)


def test_idx_and_data_disagree(tmp_path):
    f = _written(tmp_path)
    data = (f / "slave1_0000_data.bin").read_bytes()
    (f / "slave1_0000_data.bin").write_bytes(data[:-100])
    with pytest.raises(FormatError, match=r"'slave1_0000_idx.bin' says dataFileSize \d+ but 'slave1_0000_data.bin' is \d+ bytes"):
        read_all(tmp_path)
    (f / "slave1_0000_data.bin").write_bytes(data)
    idx = bytearray((f / "master_0000_idx.bin").read_bytes())
    (f / "master_0000_idx.bin").write_bytes(bytes(idx[:-48]))
    with pytest.raises(FormatError, match=r"index 'master_0000_idx.bin' is \d+ bytes; numIdx 4 needs"):
        read_all(tmp_path)
    idx[12:16] = struct.pack("<I", 3)  # numIdx 3 of the 4 recorded frames are valid: the master lists 3
    (f / "master_0000_idx.bin").write_bytes(bytes(idx[:-48]))
    with pytest.raises(FormatError, match=r"devices hold \{'master': 3, 'slave1': 4, 'slave2': 4, 'slave3': 4\} frames"):
        read_all(tmp_path)
    for dev in ("slave1", "slave2", "slave3"):
        p = f / f"{dev}_0000_idx.bin"
        b = bytearray(p.read_bytes())
        b[12:16] = struct.pack("<I", 3)
        p.write_bytes(bytes(b[:-48]))
    _, part, _ = read_all(tmp_path)
    assert part.n_frame == 2  # 3 valid frames, the first skipped
    data = (f / "slave3_0000_data.bin").read_bytes()[: 2 * 1536 + 100]  # 2.07 frames left
    (f / "slave3_0000_data.bin").write_bytes(data)
    b = bytearray((f / "slave3_0000_idx.bin").read_bytes())
    b[16:24] = struct.pack("<Q", len(data))
    (f / "slave3_0000_idx.bin").write_bytes(bytes(b))
    with pytest.raises(FormatError, match=r"'slave3_0000_idx.bin' lists 3 frames of 1536 bytes but 'slave3_0000_data.bin' is 3172 bytes \(2.07 frames\)"):
        read_all(tmp_path)


def test_devices_disagree_and_config_errors(tmp_path):
    f = _written(tmp_path)
    j = f / "cap.mmwave.json"
    data = json.loads(j.read_text())
    data["mmWaveDevices"][2]["rfConfig"]["rlFrameCfg_t"]["numLoops"] = 2
    j.write_text(json.dumps(data))
    with pytest.raises(FormatError, match="'cap.mmwave.json': device 2 frame config differs from the master's"):
        read_all(tmp_path)
    data["mmWaveDevices"][2]["rfConfig"]["rlFrameCfg_t"]["numLoops"] = 1
    data["mmWaveDevices"][3]["rfConfig"]["rlChanCfg_t"]["rxChannelEn"] = "0x3"
    j.write_text(json.dumps(data))
    with pytest.raises(FormatError, match="device 3 rxChannelEn is 0x3; the cascade records all 4 RX"):
        read_all(tmp_path)
    j.unlink()
    with pytest.raises(FormatError, match=r"capture folder 'cap' holds 0 '\*.mmwave.json' files"):
        read_all(tmp_path)


def test_option_and_model_errors(tmp_path):
    _written(tmp_path)
    with pytest.raises(FormatError, match=r"unknown ti-cascade option\(s\) \['skip_first'\]"):
        read_all(tmp_path, skip_first=True)
    with pytest.raises(FormatError, match="option skip_first_frame is 'yes'"):
        read_all(tmp_path, skip_first_frame="yes")
    radars = [Radar(name="cascade", model="ti-awr1843boost", poses=[Pose(x=0, y=0, yaw_deg=90)])]
    with pytest.raises(FormatError, match="is a 'ti-awr1843boost'; ti-cascade captures come from 'ti-awr2243-cascade'"):
        CascadeReader(capture(), tmp_path, radars)
    with pytest.raises(FormatError, match="calibration file .* does not exist"):
        read_all(tmp_path, calibration="nope.txt")
