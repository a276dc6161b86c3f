"""DCA1000 findings of the outside review: conflicting sidecars, infinite captures, packets, devices, manifest init."""

from __future__ import annotations

import json
import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

from radarflow.catalog.formats.base import ChirpParams, FormatError
from radarflow.catalog.formats.dca1000 import Dca1000Reader, write_dca1000
from radarflow.catalog.scan import draft_manifest
from radarflow.catalog.store import Store
from radarflow.schemas.manifest import Capture, ManifestError, Pose, Radar, load_manifest

CHIRP = ChirpParams(77e9, 30e12, 10e6, 6e-6, 100e-6, 60e-6, frame_period_s=0.04)
RADARS = [Radar(name="r", model="ti-awr1843boost", poses=[Pose(x=0, y=0, yaw_deg=90)])]
FRAME_BYTES = 2 * 3 * 4 * 16 * 4  # tx_config x loops x rx x samples x 4 B


def _iq(n_frame: int = 4, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shape = (2, n_frame, 3, 4, 16)
    return np.rint(rng.normal(0, 2000, shape)) + 1j * np.rint(rng.normal(0, 2000, shape))


def _capture(d: Path, iq: np.ndarray | None = None, **kw) -> np.ndarray:
    iq = _iq() if iq is None else iq
    write_dca1000(d / "cap", iq, chirp=CHIRP, lanes=kw.pop("lanes", 2), **kw)
    return iq


def _edit(path: Path, fn: Callable[[dict], None]) -> None:
    data = json.loads(path.read_text())
    fn(data)
    path.write_text(json.dumps(data))


def _dev(data: dict) -> dict:
    return data["mmWaveDevices"]


def _read(d: Path, path: str = "cap_Raw_0.bin", **options):
    rd = Dca1000Reader(Capture(radar="r", pose=0, trial="t", format="ti-dca1000", path=path, options=options), d, RADARS)
    (part,) = rd.probe()
    return part, rd.read(part, 0, part.n_frame)


def _manifest(d: Path, path: str = "cap_Raw_0.bin") -> Path:
    p = d / "experiment.yaml"
    radars = [{"name": "r", "model": "ti-awr1843boost", "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 90.0}]}]
    caps = [{"radar": "r", "pose": 0, "trial": "t000", "format": "ti-dca1000", "path": path}]
    p.write_text(yaml.safe_dump({"experiment": "rev", "kind": "fmcw", "radars": radars, "captures": caps}))
    return p


def _refused_without_writing(tmp_path: Path, match: str) -> None:
    root = tmp_path / "store"
    with pytest.raises(ManifestError, match=match):
        Store(root).ingest(_manifest(tmp_path))
    assert not (root / "experiments" / "rev").exists()


# --------------------------------------------------------------------------- 2: setup.json vs mmwave.json


def test_lvds_mode_that_disagrees_with_lane_enable_is_refused(tmp_path):
    iq = _capture(tmp_path)  # 2 lanes: laneEn 0x3
    _edit(tmp_path / "cap.setup.json", lambda s: s["DCA1000Config"].update(lvdsMode=1))  # 4 lanes
    msg = (
        r"'cap.setup.json' DCA1000Config.lvdsMode 1 \(4 lanes\) disagrees with 'cap.mmwave.json' "
        r"rlDevLaneEnable_t.laneEn 0x3 \(2 lanes\); fix the file that is wrong, or give option lanes"
    )
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)
    _refused_without_writing(tmp_path, "lvdsMode 1")
    _, out = _read(tmp_path, lanes=2)  # the option settles it
    np.testing.assert_array_equal(out, iq)
    _edit(tmp_path / "cap.setup.json", lambda s: s["DCA1000Config"].update(lvdsMode=2))
    np.testing.assert_array_equal(_read(tmp_path)[1], iq)


def test_data_format_mode_that_disagrees_with_adc_bits_is_refused(tmp_path):
    iq = _capture(tmp_path)
    _edit(tmp_path / "cap.setup.json", lambda s: s["DCA1000Config"].update(dataFormatMode=1))
    msg = r"'cap.setup.json' DCA1000Config.dataFormatMode 1 \(12 bit\) disagrees with 'cap.mmwave.json' rlAdcOutCfg_t.fmt.b2AdcBits 2"
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)
    _edit(tmp_path / "cap.setup.json", lambda s: s["DCA1000Config"].update(dataFormatMode=3))
    np.testing.assert_array_equal(_read(tmp_path)[1], iq)
    _edit(tmp_path / "cap.setup.json", lambda s: s["DCA1000Config"].update(dataFormatMode=9))
    with pytest.raises(FormatError, match=r"DCA1000Config.dataFormatMode is 9; valid: 1 \(12 bit\)"):
        _read(tmp_path)


def test_a_real_data_port_with_complex_samples_is_refused(tmp_path):
    iq = _capture(tmp_path)  # complex1x

    def port(kind):
        return lambda s: s["DCA1000Config"].update(dataFormatConfig={"dataPortConfig": [{"portIdx": 0, "dataType": kind}]})

    _edit(tmp_path / "cap.setup.json", port("real"))
    with pytest.raises(FormatError, match=r"dataPortConfig dataType 'real' disagrees with 'cap.mmwave.json' "
                                          r"rlAdcOutCfg_t.fmt.b2AdcOutFmt 1 \(complex\)"):
        _read(tmp_path)
    _refused_without_writing(tmp_path, "dataType 'real'")
    _edit(tmp_path / "cap.setup.json", port("complex"))
    np.testing.assert_array_equal(_read(tmp_path)[1], iq)


# --------------------------------------------------------------------------- 3: infinite capture, stopped mid-frame


def test_infinite_capture_cut_mid_frame_keeps_the_whole_frames_with_a_warning(tmp_path):
    iq = _capture(tmp_path)
    _edit(tmp_path / "cap.mmwave.json", lambda m: _dev(m)["rfConfig"]["rlFrameCfg_t"].update(numFrames=0))
    raw = tmp_path / "cap_Raw_0.bin"
    raw.write_bytes(raw.read_bytes()[: 3 * FRAME_BYTES + 100])
    part, out = _read(tmp_path)
    assert part.n_frame == 3 and part.frame_valid.all()
    np.testing.assert_array_equal(out, iq[:, :3])
    note = part.extra_attrs["truncated_frame_warning"]
    assert "numFrames is 0" in note and "100 bytes into frame 3" in note
    report = Store(tmp_path / "store").ingest(_manifest(tmp_path))
    assert any("100 bytes into frame 3" in w for w in report.warnings)


def test_finite_capture_cut_mid_frame_is_still_refused(tmp_path):
    _capture(tmp_path)
    raw = tmp_path / "cap_Raw_0.bin"
    raw.write_bytes(raw.read_bytes()[: 3 * FRAME_BYTES + 100])
    _refused_without_writing(tmp_path, "not a whole number of frames")


# --------------------------------------------------------------------------- 4, 5: data path and interleave


def test_transfer_format_other_than_adc_only_is_refused(tmp_path):
    _capture(tmp_path)
    _edit(tmp_path / "cap.mmwave.json", lambda m: _dev(m)["rawDataCaptureConfig"]["rlDevDataPathCfg_t"].update(transferFmtPkt0="0x6"))
    msg = r"'cap.mmwave.json': rawDataCaptureConfig.rlDevDataPathCfg_t.transferFmtPkt0 is 0x6; only ADC-only data \(0x1\)"
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)
    _refused_without_writing(tmp_path, "transferFmtPkt0 is 0x6")


@pytest.mark.parametrize(("lanes", "wrong"), [(2, 0), (4, 1)])
def test_channel_interleave_the_reader_does_not_implement_is_refused(tmp_path, lanes, wrong):
    iq = _capture(tmp_path, lanes=lanes)
    mm = tmp_path / "cap.mmwave.json"
    _edit(mm, lambda m: _dev(m)["rawDataCaptureConfig"]["rlDevDataFmtCfg_t"].update(chInterleave=wrong))
    with pytest.raises(FormatError, match=rf"rlDevDataFmtCfg_t.chInterleave is {wrong} but the capture is {lanes}-lane"):
        _read(tmp_path)
    _edit(mm, lambda m: _dev(m)["rawDataCaptureConfig"]["rlDevDataFmtCfg_t"].pop("chInterleave"))
    np.testing.assert_array_equal(_read(tmp_path)[1], iq)  # not stated: the lane count decides


# --------------------------------------------------------------------------- 6, 7: dropped and duplicated packets


def test_dropped_packets_give_a_warning_in_the_ingest_report(tmp_path):
    iq = _capture(tmp_path, headered=True, drop_packets=[2])
    part, out = _read(tmp_path)
    assert part.stats["dropped_packets"] == 1 and not part.frame_valid.all()
    note = part.extra_attrs["dropped_packets_warning"]
    assert f"1 packet(s) of 1456 B were lost and zero-filled; {(~part.frame_valid).sum()} of 4 frames" in note
    np.testing.assert_array_equal(out[:, part.frame_valid], iq[:, part.frame_valid])
    report = Store(tmp_path / "store").ingest(_manifest(tmp_path))
    assert report.warnings == [note]
    _capture(tmp_path / "clean", headered=True)
    assert not any(k.endswith("_warning") for k in _read(tmp_path / "clean")[0].extra_attrs)


def _packets(path: Path) -> list[bytes]:
    data = path.read_bytes()
    out, pos = [], 0
    while pos < len(data):
        n = struct.unpack_from("<I", data, pos + 4)[0]
        out.append(data[pos : pos + 14 + n])
        pos += 14 + n
    return out


def test_identical_duplicate_packet_is_skipped(tmp_path):
    iq = _capture(tmp_path, headered=True)
    raw = tmp_path / "cap_Raw_0.bin"
    pk = _packets(raw)
    raw.write_bytes(b"".join(pk[:3] + [pk[1]] + pk[3:]))  # packet 2 arrives twice
    part, out = _read(tmp_path)
    assert part.stats == {"dropped_packets": 0, "duplicate_packets": 1} and part.frame_valid.all()
    np.testing.assert_array_equal(out, iq)


def test_different_packet_with_the_same_byte_count_is_refused_with_a_fix(tmp_path):
    _capture(tmp_path, headered=True)
    raw = tmp_path / "cap_Raw_0.bin"
    pk = _packets(raw)
    other = pk[1][:14] + bytes(len(pk[1]) - 14)
    raw.write_bytes(b"".join(pk[:3] + [other] + pk[3:]))
    msg = r"packet seq 2 \(byte_count 1456, 1456 B\) overlaps packet seq 2 .* with different bytes.*: re-copy the capture"
    with pytest.raises(FormatError, match=msg):
        _read(tmp_path)
    _refused_without_writing(tmp_path, "overlaps packet seq 2")


# --------------------------------------------------------------------------- 8: device vs manifest model


@pytest.mark.parametrize("device", ["iwr6843", "awr1642"])
def test_device_unlike_the_manifest_model_gives_a_warning(tmp_path, device):
    _capture(tmp_path)
    _edit(tmp_path / "cap.setup.json", lambda s: s.update(mmWaveDevice=device))
    note = _read(tmp_path)[0].extra_attrs["device_warning"]
    assert f"mmWaveDevice is {device!r} but the manifest radar model is 'ti-awr1843boost'" in note
    assert "fix the radar's model" in note


def test_matching_device_gives_no_warning(tmp_path):
    _capture(tmp_path)
    assert "device_warning" not in _read(tmp_path)[0].extra_attrs


# --------------------------------------------------------------------------- 9: manifest init finds what ingest finds


def test_manifest_init_finds_a_lone_adc_data_bin(tmp_path):
    _capture(tmp_path / "src")
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "adc_data.bin").write_bytes((tmp_path / "src" / "cap_Raw_0.bin").read_bytes())
    text, gaps = draft_manifest(tmp_path / "rec")
    data = yaml.safe_load(text)
    assert [(c["format"], c["path"]) for c in data["captures"]] == [("ti-dca1000", "adc_data.bin")]
    assert "captures[0].options.mmwave_json" in [g.split(":")[0] for g in gaps]


def test_manifest_init_finds_sidecars_with_another_prefix(tmp_path):
    iq = _capture(tmp_path)
    (tmp_path / "cap_Raw_0.bin").rename(tmp_path / "adc_data_Raw_0.bin")
    _edit(tmp_path / "cap.setup.json", lambda s: s.update(mmWaveDevice="awr1843", capturedFiles={"files": []}))
    text, gaps = draft_manifest(tmp_path)
    data = yaml.safe_load(text)
    assert data["radars"][0]["model"] == "ti-awr1843boost"
    assert [c["path"] for c in data["captures"]] == ["adc_data_Raw_0.bin"] and "options" not in data["captures"][0]
    assert [g.split(":")[0] for g in gaps] == ["radars[0].poses[0]"]
    (tmp_path / "experiment.yaml").write_text(text.replace("- FILL_ME", "- {x: 0, y: 0, yaw_deg: 90}", 1))
    m = load_manifest(tmp_path / "experiment.yaml")
    (part,) = Dca1000Reader(m.captures[0], tmp_path, m.radars).probe()
    assert part.n_frame == iq.shape[1]


def test_manifest_init_drafts_one_capture_for_a_raw_file_and_its_processed_copy(tmp_path):
    _capture(tmp_path)
    (tmp_path / "cap.bin").write_bytes((tmp_path / "cap_Raw_0.bin").read_bytes())
    text, _ = draft_manifest(tmp_path)
    assert [c["path"] for c in yaml.safe_load(text)["captures"]] == ["cap_Raw_0.bin"]
    assert "cap.bin next to it looks like a post-processed copy" in text


# --------------------------------------------------------------------------- 1: fewer RX, in the store


def test_a_three_rx_capture_stores_the_enabled_elements(tmp_path):
    """rxChannelEn 0xB (RX0, RX1, RX3): ingest failed with an xarray size clash; rx_pos now holds those rows."""
    from radarflow.schemas.conventions import element_table

    iq = _iq()[:, :, :, :3]
    _capture(tmp_path, iq)
    _edit(tmp_path / "cap.mmwave.json",
          lambda d: _dev(d)["rfConfig"]["rlChanCfg_t"].__setitem__("rxChannelEn", "0xB"))
    store = Store(tmp_path / "store")
    store.ingest(_manifest(tmp_path))
    ds = store.open("rev")
    np.testing.assert_array_equal(ds["rx_pos"].values[0], element_table("ti-awr1843boost").rx_pos[[0, 1, 3]])
    assert ds.sizes["rx"] == 3


def test_a_big_endian_capture_gets_a_warning(tmp_path):
    _capture(tmp_path)
    assert "byte_order_warning" not in _read(tmp_path)[0].extra_attrs
    f = tmp_path / "cap_Raw_0.bin"
    f.write_bytes(np.fromfile(f, "<i2").byteswap().tobytes())
    assert "look big-endian" in _read(tmp_path)[0].extra_attrs["byte_order_warning"]
