"""Cascade findings of the outside review: IQ swap, interleave, slave profiles, short captures, modes, TX beamforming."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

from radarflow.catalog.formats.base import ChirpParams, FormatError
from radarflow.catalog.formats.cascade import CascadeReader, write_cascade
from radarflow.catalog.store import Store
from radarflow.schemas.manifest import Capture, ManifestError, Pose, Radar

CHIRP = ChirpParams(77e9, 40e12, 10e6, 5e-6, 5e-6, 40e-6, frame_period_s=0.05)
RADARS = [Radar(name="cascade", model="ti-awr2243-cascade", poses=[Pose(x=0, y=0, yaw_deg=90)])]
TX_ORDER = [11, 4, 7]  # slots fire TX12, TX5, TX8
DEVS = ("master", "slave1", "slave2", "slave3")


def _iq(n_frame: int = 4, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shape = (len(TX_ORDER), n_frame, 2, 16, 8)
    return np.rint(rng.normal(0, 2000, shape)) + 1j * np.rint(rng.normal(0, 2000, shape))


def _capture(d: Path, iq: np.ndarray | None = None) -> np.ndarray:
    iq = _iq() if iq is None else iq
    write_cascade(d / "cap", iq, chirp=CHIRP, tx_order=TX_ORDER)
    return iq


def _edit(d: Path, fn: Callable[[list[dict]], None]) -> None:
    path = d / "cap" / "cap.mmwave.json"
    data = json.loads(path.read_text())
    fn(data["mmWaveDevices"])
    path.write_text(json.dumps(data))


def _read(d: Path, **options):
    rd = CascadeReader(Capture(radar="cascade", pose=0, trial="t", format="ti-cascade", path="cap", options=options), d, RADARS)
    (part,) = rd.probe()
    return part, rd.read(part, 0, part.n_frame)


def _manifest(d: Path, **options) -> Path:
    p = d / "experiment.yaml"
    radars = [{"name": "cascade", "model": "ti-awr2243-cascade", "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 90.0}]}]
    cap = {"radar": "cascade", "pose": 0, "trial": "t000", "format": "ti-cascade", "path": "cap", "options": options}
    p.write_text(yaml.safe_dump({"experiment": "rev", "kind": "fmcw", "radars": radars, "captures": [cap]}))
    return p


def _refused_without_writing(d: Path, match: str, **options) -> None:
    root = d / "store"
    with pytest.raises(ManifestError, match=match):
        Store(root).ingest(_manifest(d, **options))
    assert not (root / "experiments" / "rev").exists()


def _fmt(devs: list[dict], d: int) -> dict:
    return devs[d]["rawDataCaptureConfig"]["rlDevDataFmtCfg_t"]


# --------------------------------------------------------------------------- 1: iqSwapSel per device


def _swap_iq(path: Path) -> None:
    """Rewrite a device's data file Q first (what iqSwapSel = 1 records)."""
    raw = np.frombuffer(path.read_bytes(), np.int16).reshape(-1, 2)
    path.write_bytes(np.ascontiguousarray(raw[:, ::-1]).tobytes())


@pytest.mark.parametrize("swapped", [(2,), (0, 1, 2, 3)])
def test_iq_swap_is_honoured_per_device(tmp_path, swapped):
    iq = _capture(tmp_path)
    for d in swapped:
        _swap_iq(tmp_path / "cap" / f"{DEVS[d]}_0000_data.bin")
    _edit(tmp_path, lambda devs: [_fmt(devs, d).update(iqSwapSel=1) for d in swapped])
    part, out = _read(tmp_path)
    np.testing.assert_array_equal(out, iq)
    assert part.extra_attrs["iq_swap"] == [d in swapped for d in range(4)]


def test_iq_swap_value_other_than_0_or_1_is_refused(tmp_path):
    _capture(tmp_path)
    _edit(tmp_path, lambda devs: _fmt(devs, 3).update(iqSwapSel=2))
    msg = r"'cap.mmwave.json': device 3 \(slave3\) rawDataCaptureConfig.rlDevDataFmtCfg_t.iqSwapSel is 2; valid: 0 \(I first\), 1 \(Q first\)"
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)


# --------------------------------------------------------------------------- 2: chInterleave


def test_non_interleaved_data_is_refused(tmp_path):
    iq = _capture(tmp_path)
    _edit(tmp_path, lambda devs: _fmt(devs, 1).update(chInterleave=1))
    msg = (r"'cap.mmwave.json': device 1 \(slave1\) rawDataCaptureConfig.rlDevDataFmtCfg_t.chInterleave is 1; the cascade "
           r"reader reads interleaved data only \(chInterleave 0: RX fastest, TI readBinFile\): fix the JSON if it is wrong, "
           r"else re-record with chInterleave 0")
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)
    _refused_without_writing(tmp_path, "chInterleave is 1")
    _edit(tmp_path, lambda devs: _fmt(devs, 1).update(chInterleave=0))
    np.testing.assert_array_equal(_read(tmp_path)[1], iq)


# --------------------------------------------------------------------------- 3: slave profiles


@pytest.mark.parametrize(
    ("key", "value", "master"),
    [
        ("freqSlopeConst_MHz_usec", 35.0, 40.0),
        ("startFreqConst_GHz", 77.5, 77.0),
        ("numAdcSamples", 16, 8),
        ("digOutSampleRate", 5000.0, 10000.0),
        ("adcStartTimeConst_usec", 6.0, 5.0),
        ("idleTimeConst_usec", 7.0, 5.0),
        ("rampEndTime_usec", 50.0, 40.0),
    ],
)
def test_slave_profile_unlike_the_masters_is_refused(tmp_path, key, value, master):
    _capture(tmp_path)
    _edit(tmp_path, lambda devs: devs[2]["rfConfig"]["rlProfiles"][0]["rlProfileCfg_t"].update({key: value}))
    msg = (rf"'cap.mmwave.json': device 2 \(slave2\) rlProfileCfg_t.{key} is {value!r} but the master's is {master!r}; "
           r"the four chips must chirp alike: fix the JSON if it is wrong, else re-record with the master's profile")
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)


def test_slave_chirp_start_frequency_unlike_the_masters_is_refused(tmp_path):
    _capture(tmp_path)
    _edit(tmp_path, lambda devs: devs[3]["rfConfig"]["rlChirps"][1]["rlChirpCfg_t"].update(startFreqVar_MHz=0.5))
    msg = r"device 3 \(slave3\) tx_config 1 rlChirpCfg_t.startFreqVar_MHz is 0.5 but the master's is 0.0"
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)
    _refused_without_writing(tmp_path, "startFreqVar_MHz is 0.5")


def test_slave_frame_unlike_the_masters_names_the_field(tmp_path):
    _capture(tmp_path)
    _edit(tmp_path, lambda devs: devs[2]["rfConfig"]["rlFrameCfg_t"].update(numLoops=3))
    msg = r"'cap.mmwave.json': device 2 frame config differs from the master's \(n_loops is 3, the master's 2\)"
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)


# --------------------------------------------------------------------------- 4: recording stopped early


def test_fewer_frames_than_num_frames_are_read_with_a_warning(tmp_path):
    iq = _capture(tmp_path)  # 4 frames + the junk frame: numFrames 5
    _edit(tmp_path, lambda devs: [d["rfConfig"]["rlFrameCfg_t"].update(numFrames=8) for d in devs])
    part, out = _read(tmp_path)
    assert part.n_frame == 4 and part.frame_valid.all()
    np.testing.assert_array_equal(out, iq)
    note = part.extra_attrs["frame_count_warning"]
    assert note == ("capture folder 'cap': the index files list 5 frames but 'cap.mmwave.json' numFrames is 8, so the "
                    "recording stopped early; the 5 recorded frames are read (the first is skipped, skip_first_frame)")
    report = Store(tmp_path / "store").ingest(_manifest(tmp_path))
    assert report.warnings == [note]


@pytest.mark.parametrize("n_frames", [5, 0])
def test_all_frames_or_an_infinite_capture_gives_no_warning(tmp_path, n_frames):
    _capture(tmp_path)
    _edit(tmp_path, lambda devs: [d["rfConfig"]["rlFrameCfg_t"].update(numFrames=n_frames) for d in devs])
    assert "frame_count_warning" not in _read(tmp_path)[0].extra_attrs


# --------------------------------------------------------------------------- 5: modes the reader does not implement


def test_continuous_wave_is_refused(tmp_path):
    _capture(tmp_path)
    _edit(tmp_path, lambda devs: [d["rfConfig"].update(waveformType="continuousWave") for d in devs])
    msg = (r"'cap.mmwave.json': device 0 \(master\) waveformType is 'continuousWave'; the cascade reader reads chirp "
           r"frames only \('singleFrameChirp', 'legacyFrameChirp', 'advancedFrameChirp'\): re-record with a frame config")
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)
    _refused_without_writing(tmp_path, "waveformType is 'continuousWave'")


def test_mmwave_studios_legacy_frame_chirp_is_a_plain_frame(tmp_path):
    """mmWave Studio writes waveformType "legacyFrameChirp" by default (a verification round found it refused)."""
    _capture(tmp_path)
    want = _read(tmp_path)
    _edit(tmp_path, lambda devs: [d["rfConfig"].update(waveformType="legacyFrameChirp") for d in devs])
    got = _read(tmp_path)
    assert got[0].n_frame == want[0].n_frame and got[0].n_tx_config == want[0].n_tx_config
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize(("fmt", "kind"), [(2, "complex2x"), (0, "real")])
def test_adc_output_other_than_complex1x_is_refused(tmp_path, fmt, kind):
    _capture(tmp_path)
    _edit(tmp_path, lambda devs: devs[1]["rfConfig"]["rlAdcOutCfg_t"]["fmt"].update(b2AdcOutFmt=fmt))
    msg = (rf"'cap.mmwave.json': device 1 \(slave1\) rlAdcOutCfg_t.fmt.b2AdcOutFmt is {fmt} \({kind}\); the cascade "
           r"reader reads complex1x \(1\) only, the int16 I,Q layout of TI readBinFile: re-record with b2AdcOutFmt 1")
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)


def test_transfer_format_other_than_adc_only_is_refused(tmp_path):
    _capture(tmp_path)
    _edit(tmp_path, lambda devs: devs[0]["rawDataCaptureConfig"]["rlDevDataPathCfg_t"].update(transferFmtPkt0="0x6"))
    msg = r"device 0 \(master\) rawDataCaptureConfig.rlDevDataPathCfg_t.transferFmtPkt0 is 0x6; only ADC-only data \(0x1\)"
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)


# --------------------------------------------------------------------------- 6, 7: several TX per chirp, beams on TDM


def test_legacy_slot_with_two_tx_says_what_was_found(tmp_path):
    iq = _capture(tmp_path)
    _edit(tmp_path, lambda devs: devs[0]["rfConfig"]["rlChirps"][0]["rlChirpCfg_t"].update(txEnable="0x1"))  # + TX1
    msg = (r"capture 'cap': 'cap.mmwave.json' tx_config 0 \(chirp 0\) enables TX1 and TX12 together; several TX per "
           r"chirp is TX beamforming, so give option beam_azimuth_deg with 3 angles, one per chirp slot \(got None\), "
           r"or for TDM-MIMO enable one TX per chirp \(rlChirpCfg_t.txEnable\)")
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)
    part, out = _read(tmp_path, beam_azimuth_deg=[0.0, 0.0, 0.0])
    assert part.extra_attrs["mode"] == "beamforming"
    np.testing.assert_array_equal(np.nonzero(part.tx_weights[0])[0], [0, 11])
    np.testing.assert_array_equal(out, iq)


def test_beam_angles_on_a_tdm_capture_are_refused(tmp_path):
    _capture(tmp_path)
    msg = (r"capture 'cap': option beam_azimuth_deg is \[0.0, 10.0, 20.0\] but 'cap.mmwave.json' fires one TX per chirp "
           r"\(TDM-MIMO\); the option applies to TX-beamforming captures only: remove it")
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path, beam_azimuth_deg=[0.0, 10.0, 20.0])
    _refused_without_writing(tmp_path, "option beam_azimuth_deg is", beam_azimuth_deg=[0.0, 10.0, 20.0])


def test_a_big_endian_data_file_gets_a_warning(tmp_path):
    """Verification round: a byte-swapped data file read as garbage without a word."""
    _capture(tmp_path)
    assert "byte_order_warning" not in _read(tmp_path)[0].extra_attrs
    f = tmp_path / "cap" / "master_0000_data.bin"
    f.write_bytes(np.fromfile(f, "<i2").byteswap().tobytes())
    note = _read(tmp_path)[0].extra_attrs["byte_order_warning"]
    assert note.startswith("master_0000_data.bin: the int16 samples look big-endian") and "byte-swap" in note
