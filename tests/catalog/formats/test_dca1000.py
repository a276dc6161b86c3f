"""DCA1000 reader against hand-built files, writer round trips, and one-line errors."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from radarflow.catalog.formats import reader_for
from radarflow.catalog.formats.base import ChirpParams, FormatError
from radarflow.catalog.formats.dca1000 import Dca1000Reader, detect_header, write_dca1000
from radarflow.schemas.conventions import C, fmcw_model
from radarflow.schemas.manifest import Capture, Pose, Radar

NS, NRX, NLOOP, NTX, NF = 16, 4, 3, 2, 4
FS, SLOPE, F0, TADC = 10e6, 30e12, 77e9, 6e-6


def radars(model: str = "ti-awr1843boost") -> list[Radar]:
    return [Radar(name="other", model="xethru-x4m03", poses=[Pose(x=0, y=0, yaw_deg=90)]),
            Radar(name="r", model=model, poses=[Pose(x=0, y=0, yaw_deg=90)])]


def capture(path: str, **options) -> Capture:
    return Capture(radar="r", pose=0, trial="t", format="ti-dca1000", path=path, options=options)


def mmwave_json(folder: Path, name: str = "cap", *, lanes=2, complex_=True, iq_swap=0, n_rx=NRX, n_frames=NF,
                tx=("0x1", "0x4")) -> Path:
    """mmWave Studio JSON written by hand (raw-formats.md 1.4 key names), not by the writer."""
    chirps = [{"rlChirpCfg_t": {"chirpStartIdx": i, "chirpEndIdx": i, "profileId": 0, "startFreqVar_MHz": 0.0,
                                "freqSlopeVar_KHz_usec": 0.0, "idleTimeVar_usec": 0.0, "adcStartTimeVar_usec": 0.0,
                                "txEnable": m}} for i, m in enumerate(tx)]
    data = {"mmWaveDevices": {
        "rfConfig": {
            "rlChanCfg_t": {"rxChannelEn": hex((1 << n_rx) - 1), "txChannelEn": "0x5"},
            "rlAdcOutCfg_t": {"fmt": {"b2AdcBits": 2, "b2AdcOutFmt": 1 if complex_ else 0}},
            "rlProfiles": [{"rlProfileCfg_t": {
                "profileId": 0, "startFreqConst_GHz": F0 / 1e9, "idleTimeConst_usec": 100.0,
                "adcStartTimeConst_usec": TADC * 1e6, "rampEndTime_usec": 60.0, "freqSlopeConst_MHz_usec": SLOPE / 1e12,
                "txStartTime_usec": 0.0, "numAdcSamples": NS, "digOutSampleRate": FS / 1e3, "rxGain_dB": 30}}],
            "rlChirps": chirps,
            "rlFrameCfg_t": {"chirpStartIdx": 0, "chirpEndIdx": len(tx) - 1, "numLoops": NLOOP, "numFrames": n_frames,
                             "framePeriodicity_msec": 40.0},
        },
        "rawDataCaptureConfig": {"rlDevDataFmtCfg_t": {"iqSwapSel": iq_swap, "chInterleave": 1 if lanes == 2 else 0},
                                 "rlDevLaneEnable_t": {"laneEn": "0x3" if lanes == 2 else "0xF"}},
    }}
    p = folder / f"{name}.mmwave.json"
    p.write_text(json.dumps(data))
    return p


def known_signal(n_rx=NRX) -> np.ndarray:
    """(frame, loop, tx, rx, sample) integer IQ: tone k = rx + 1 + tx, amplitude and phase per frame/loop."""
    f, l_, t, r, n = np.meshgrid(np.arange(NF), np.arange(NLOOP), np.arange(NTX), np.arange(n_rx), np.arange(NS), indexing="ij")
    x = (1000 + 100 * f + 10 * l_) * np.exp(2j * np.pi * (r + 1 + t) * n / NS)
    return np.rint(x.real) + 1j * np.rint(x.imag)


def ti_bytes(x: np.ndarray, *, lanes: int, complex_: bool = True, iq_swap: bool = False) -> bytes:
    """The published DCA1000 byte layout, built value by value (raw-formats.md 1.3)."""
    words: list[int] = []
    for fr in x:
        for loop in fr:
            for ch in loop:  # ch: (rx, sample)
                i, q = ch.real.astype(int), ch.imag.astype(int)
                if iq_swap and complex_:  # real data has no Q to swap
                    i, q = q, i
                if complex_ and lanes == 2:  # RX-major, groups [I(2n), I(2n+1), Q(2n), Q(2n+1)]
                    for r in range(ch.shape[0]):
                        for n in range(0, NS, 2):
                            words += [i[r, n], i[r, n + 1], q[r, n], q[r, n + 1]]
                elif complex_:  # sample-major, groups [I_rx0..3, Q_rx0..3]
                    for n in range(NS):
                        words += [*i[:, n], *q[:, n]]
                elif lanes == 2:  # RX-major plain int16
                    for r in range(ch.shape[0]):
                        words += list(i[r])
                else:  # one sample of each of the 4 RX
                    for n in range(NS):
                        words += list(i[:, n])
    return struct.pack(f"<{len(words)}h", *words)


def expected(x: np.ndarray, complex_: bool = True) -> np.ndarray:
    """(tx_config, frame, chirp=loop, rx, sample) as the reader returns it."""
    y = x.transpose(2, 0, 1, 3, 4)
    return y if complex_ else y.real + 0j


def read_all(folder: Path, path: str, model="ti-awr1843boost", **opts):
    rd = Dca1000Reader(capture(path, **opts), folder, radars(model))
    (part,) = rd.probe()
    return rd, part, rd.read(part, 0, part.n_frame)


@pytest.mark.parametrize("lanes", [2, 4])
@pytest.mark.parametrize("complex_", [True, False])
@pytest.mark.parametrize("iq_swap", [False, True])
def test_hand_built_layouts(tmp_path, lanes, complex_, iq_swap):
    x = known_signal()
    (tmp_path / "adc_data.bin").write_bytes(ti_bytes(x, lanes=lanes, complex_=complex_, iq_swap=iq_swap))
    mmwave_json(tmp_path, "adc_data", lanes=lanes, complex_=complex_, iq_swap=int(iq_swap))
    _, part, out = read_all(tmp_path, "adc_data.bin")
    assert out.dtype == np.complex64 and out.shape == (NTX, NF, NLOOP, NRX, NS)
    np.testing.assert_array_equal(out, expected(x, complex_))
    assert part.extra_attrs["lanes"] == lanes and part.extra_attrs["iq_swap"] == iq_swap
    if complex_:  # the tone of rx r, tx t sits at +(r + 1 + t) bins: I + jQ, positive frequency
        k = np.argmax(np.abs(np.fft.fft(out[1, 0, 0], axis=-1)), axis=-1)
        np.testing.assert_array_equal(k, np.arange(NRX) + 2)


def test_iq_swap_option_overrides_json(tmp_path):
    x = known_signal()
    (tmp_path / "adc_data.bin").write_bytes(ti_bytes(x, lanes=2, iq_swap=True))
    mmwave_json(tmp_path, "adc_data", iq_swap=0)
    _, _, wrong = read_all(tmp_path, "adc_data.bin")
    _, _, right = read_all(tmp_path, "adc_data.bin", iq_swap=True)
    np.testing.assert_array_equal(right, expected(x))
    np.testing.assert_array_equal(wrong, 1j * np.conj(expected(x)))  # swapped I/Q is j * conj


def test_positive_delay_gives_positive_beat(tmp_path):
    """SPEC section 1: a path of length L = 2 * 6 m read back through the TI layout beats at +S tau."""
    length = 12.0
    t_n = TADC + np.arange(NS) / FS
    s = 8000 * fmcw_model(np.array(length), t_n, F0, SLOPE)
    x = np.broadcast_to(s, (NF, NLOOP, NTX, NRX, NS))
    x = np.rint(x.real) + 1j * np.rint(x.imag)
    (tmp_path / "adc_data.bin").write_bytes(ti_bytes(x, lanes=2))
    mmwave_json(tmp_path, "adc_data")
    _, part, out = read_all(tmp_path, "adc_data.bin")
    nfft = 1024
    spec = np.abs(np.fft.fft(out[0, 0, 0, 0], nfft))
    f_peak = np.fft.fftfreq(nfft, 1 / part.sample_rate_hz)[np.argmax(spec)]
    f_beat = part.slope_hz_per_s * length / C
    assert f_peak > 0 and f_peak == pytest.approx(f_beat, abs=part.sample_rate_hz / nfft)


def test_probe_metadata(tmp_path):
    (tmp_path / "adc_data.bin").write_bytes(ti_bytes(known_signal(), lanes=2))
    mmwave_json(tmp_path, "adc_data", tx=("0x4", "0x1"))
    _, part, _ = read_all(tmp_path, "adc_data.bin")
    assert (part.n_frame, part.n_tx_config, part.n_chirp, part.n_rx, part.n_sample) == (NF, NTX, NLOOP, NRX, NS)
    assert part.slope_hz_per_s == pytest.approx(SLOPE) and part.sample_rate_hz == pytest.approx(FS)
    assert part.adc_start_s == pytest.approx(TADC) and part.idle_s == pytest.approx(100e-6)
    assert part.ramp_end_s == pytest.approx(60e-6)
    np.testing.assert_allclose(part.start_freq_hz, [F0, F0])
    # awr1843 element table is TX0, TX1, TX2: txEnable 0x4 -> TX2 (index 2), 0x1 -> TX0
    np.testing.assert_array_equal(part.tx_weights, [[0, 0, 1], [1, 0, 0]])
    np.testing.assert_array_equal(part.tx_config_radar, [1, 1])  # index of radar 'r' in the manifest
    assert part.frame_valid.all() and part.stats["dropped_packets"] == 0


def _packets(stream: bytes, hdr: int, drop=()) -> bytes:
    """The packet-headered layout by hand: seq from 1, byte count of the payload's start."""
    out = b""
    for k in range(0, (len(stream) + 1455) // 1456):
        payload = stream[k * 1456 : (k + 1) * 1456]
        if k in drop:
            continue
        bc = (k * 1456).to_bytes(6, "little")
        out += struct.pack("<I", k + 1) + (struct.pack("<I", len(payload)) if hdr == 14 else b"") + bc + payload
    return out


@pytest.mark.parametrize("hdr", [14, 10])
def test_headered_with_dropped_packets(tmp_path, hdr):
    x = known_signal()
    stream = ti_bytes(x, lanes=2)
    frame_bytes = len(stream) // NF  # 1536
    (tmp_path / "cap_Raw_0.bin").write_bytes(_packets(stream, hdr, drop={1}))
    mmwave_json(tmp_path)
    _, part, out = read_all(tmp_path, "cap_Raw_0.bin")
    assert part.extra_attrs["header_bytes"] == hdr and part.stats["dropped_packets"] == 1
    lost = set(range(1456 // frame_bytes, (2 * 1456 - 1) // frame_bytes + 1))  # frames touching bytes 1456..2911
    np.testing.assert_array_equal(part.frame_valid, [f not in lost for f in range(NF)])
    ref = np.frombuffer(stream, np.uint8).copy()
    ref[1456:2912] = 0
    (tmp_path / "ref.bin").write_bytes(ref.tobytes())
    mmwave_json(tmp_path, "ref")
    _, _, want = read_all(tmp_path, "ref.bin")
    np.testing.assert_array_equal(out, want)
    good = part.frame_valid
    np.testing.assert_array_equal(out[:, good], expected(x)[:, good])


def test_headered_detection():
    head = struct.pack("<II", 1, 1456) + bytes(6)
    assert detect_header(head) == 14
    assert detect_header(bytes(14)) == 0
    assert detect_header(struct.pack("<I", 1) + bytes(6) + b"....", struct.pack("<I", 2) + (1456).to_bytes(6, "little")) == 10


def test_split_mid_frame(tmp_path):
    x = known_signal()
    stream = ti_bytes(x, lanes=4)
    cut = 1456 * 3  # a packet multiple, not a frame multiple (frame = 3072 B)
    (tmp_path / "cap_Raw_0.bin").write_bytes(stream[:cut])
    (tmp_path / "cap_Raw_1.bin").write_bytes(stream[cut:])
    mmwave_json(tmp_path, lanes=4)
    rd, part, out = read_all(tmp_path, "cap_Raw_0.bin")
    np.testing.assert_array_equal(out, expected(x))
    np.testing.assert_array_equal(rd.read(part, 1, 3), expected(x)[:, 1:3])  # frame 1 spans both files
    assert [p.name for p in rd.sources()][:2] == ["cap_Raw_0.bin", "cap_Raw_1.bin"]


def test_folder_path_uses_setup_json(tmp_path):
    x = known_signal()
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "adc_data_Raw_0.bin").write_bytes(ti_bytes(x, lanes=2))
    mmwave_json(tmp_path / "rec", "profile_a")
    (tmp_path / "rec" / "adc_data.setup.json").write_text(json.dumps({
        "configUsed": "C:\\ti\\mmwave_studio\\profile_a.mmwave.json", "mmWaveDevice": "awr1843",
        "captureHardware": "DCA1000", "DCA1000Config": {"dataLoggingMode": "raw"},
        "capturedFiles": {"fileBasePath": "C:\\data", "files": [{"processedFileName": "C:\\data\\adc_data_Raw_0.bin"}]}}))
    rd, _, out = read_all(tmp_path, "rec")
    np.testing.assert_array_equal(out, expected(x))
    assert {p.name for p in rd.sources()} == {"adc_data_Raw_0.bin", "profile_a.mmwave.json", "adc_data.setup.json"}
    assert reader_for("ti-dca1000") is Dca1000Reader


CHIRP = ChirpParams((77e9, 77.001e9, 77.002e9), 29.98e12, 10e6, 6e-6, 100e-6, 60e-6, frame_period_s=0.04)


@pytest.mark.parametrize(
    "kw",
    [
        dict(lanes=2), dict(lanes=4), dict(lanes=2, complex_output=False), dict(lanes=4, complex_output=False),
        dict(lanes=2, iq_swap=True), dict(lanes=4, iq_swap=True), dict(headered=True), dict(headered=True, header_bytes=10),
        dict(split_bytes=5000), dict(headered=True, split_bytes=5000), dict(n_frames_per_file=2),
        dict(headered=True, n_frames_per_file=2), dict(tx_order=[2, 0, 1]), dict(model="ti-awr2243boost", tx_order=[1, 0, 1]),
    ],
)
def test_write_read_round_trip(tmp_path, kw):
    rng = np.random.default_rng(1)
    iq = (rng.normal(size=(3, 5, 2, 4, 16)) + 1j * rng.normal(size=(3, 5, 2, 4, 16))) * 3000
    iq[0, 0, 0, 0, 0] = 40000 - 40000j  # clipped to int16
    model = kw.pop("model", "ti-awr1843boost")
    files = write_dca1000(tmp_path / "cap", iq, chirp=CHIRP, model=model, **kw)
    assert (tmp_path / "cap.setup.json") in files and (tmp_path / "cap.mmwave.json") in files
    rd, part, out = read_all(tmp_path, "cap_Raw_0.bin", model=model)
    want = np.clip(np.rint(iq.real), -32768, 32767) + 1j * np.clip(np.rint(iq.imag), -32768, 32767)
    if kw.get("complex_output") is False:
        want = want.real + 0j
    np.testing.assert_array_equal(out, want.astype(np.complex64))
    np.testing.assert_allclose(part.start_freq_hz, CHIRP.start_freq_hz)
    assert part.slope_hz_per_s == pytest.approx(CHIRP.slope_hz_per_s)
    assert part.extra_attrs["frame_period_s"] == pytest.approx(0.04)
    order = kw.get("tx_order", [0, 1, 2])
    np.testing.assert_array_equal(np.argmax(np.abs(part.tx_weights), 1), order)
    np.testing.assert_array_equal(rd.read(part, 2, 4), want[:, 2:4])


def test_round_trip_dropped_packets(tmp_path):
    rng = np.random.default_rng(2)
    iq = (rng.normal(size=(3, 12, 2, 4, 16)) + 1j * rng.normal(size=(3, 12, 2, 4, 16))) * 3000
    want = np.rint(iq.real) + 1j * np.rint(iq.imag)
    drops = [2, 3, 12]  # 12 is the last, short packet
    write_dca1000(tmp_path / "h", iq, chirp=CHIRP, headered=True, drop_packets=drops, split_bytes=4 * 1470)
    _, part, out = read_all(tmp_path, "h_Raw_0.bin")
    assert part.stats["dropped_packets"] == 3
    fb = 3 * 2 * 4 * 16 * 4
    bad = {f for k in drops for f in range(k * 1456 // fb, (min((k + 1) * 1456, 12 * fb) - 1) // fb + 1)}
    np.testing.assert_array_equal(~part.frame_valid, [f in bad for f in range(12)])
    np.testing.assert_array_equal(out[:, part.frame_valid], want[:, part.frame_valid])
    # headerless: TI's inline writer zero-fills, which the reader cannot tell from data
    write_dca1000(tmp_path / "z", iq, chirp=CHIRP, lanes=2, drop_packets=[2])
    _, part, out = read_all(tmp_path, "z_Raw_0.bin")
    flat = out.transpose(1, 2, 0, 3, 4)  # 2-lane stream order: frame, loop, chirp, rx, sample (364 per packet)
    assert part.frame_valid.all() and np.count_nonzero(flat.reshape(-1)[2 * 364 : 3 * 364]) == 0


def _good(tmp_path: Path, **kw) -> None:
    (tmp_path / "adc_data.bin").write_bytes(ti_bytes(known_signal(), lanes=2))
    mmwave_json(tmp_path, "adc_data", **kw)


def test_truncated_and_oversized(tmp_path):
    _good(tmp_path)
    p = tmp_path / "adc_data.bin"
    full = p.read_bytes()
    p.write_bytes(full[:-1])
    with pytest.raises(FormatError, match=r"capture 'adc_data.bin' is 6 143 bytes; a frame is 1 536 bytes \(4 rx x 6 chirps x 16 samples x 4 B\)"):
        read_all(tmp_path, "adc_data.bin")
    p.write_bytes(full + full[:1536])
    with pytest.raises(FormatError, match=r"'adc_data.bin' holds 5 frames .* numFrames is 4; the capture is oversized"):
        read_all(tmp_path, "adc_data.bin")
    p.write_bytes(full[:-1536])
    with pytest.raises(FormatError, match="truncated"):
        read_all(tmp_path, "adc_data.bin")


def test_wrong_lanes(tmp_path):
    _good(tmp_path, n_rx=2)
    (tmp_path / "adc_data.bin").write_bytes(ti_bytes(known_signal(2), lanes=2))
    with pytest.raises(FormatError, match=r"4-lane \(option lanes\) but 'adc_data.mmwave.json' enables 2 RX"):
        read_all(tmp_path, "adc_data.bin", lanes=4)
    with pytest.raises(FormatError, match="lanes from option lanes is 3; valid: 2"):
        read_all(tmp_path, "adc_data.bin", lanes=3)


def test_json_errors(tmp_path):
    _good(tmp_path)
    j = tmp_path / "adc_data.mmwave.json"
    data = json.loads(j.read_text())
    del data["mmWaveDevices"]["rfConfig"]["rlProfiles"][0]["rlProfileCfg_t"]["freqSlopeConst_MHz_usec"]
    j.write_text(json.dumps(data))
    with pytest.raises(FormatError, match=r"'adc_data.mmwave.json': missing key .*freqSlopeConst_MHz_usec"):
        read_all(tmp_path, "adc_data.bin")
    data["mmWaveDevices"]["rfConfig"]["rlProfiles"][0]["rlProfileCfg_t"]["freqSlopeConst_MHz_usec"] = [30]
    j.write_text(json.dumps(data))
    with pytest.raises(FormatError, match=r"freqSlopeConst_MHz_usec is \[30\] \(list\)"):
        read_all(tmp_path, "adc_data.bin")
    j.unlink()
    with pytest.raises(FormatError, match=r"capture 'adc_data.bin': no adc_data.mmwave.json next to it; give option mmwave_json"):
        read_all(tmp_path, "adc_data.bin")


def test_option_and_model_errors(tmp_path):
    _good(tmp_path)
    with pytest.raises(FormatError, match=r"unknown ti-dca1000 option\(s\) \['lane'\]"):
        read_all(tmp_path, "adc_data.bin", lane=2)
    with pytest.raises(FormatError, match="option headered is true but the file does not start with a packet header"):
        read_all(tmp_path, "adc_data.bin", headered=True)
    with pytest.raises(FormatError, match=r"enables TX1 \(txEnable 0x2\), which model 'ti-awr2243boost'"):
        mmwave_json(tmp_path, "adc_data", tx=("0x1", "0x2"))
        read_all(tmp_path, "adc_data.bin", model="ti-awr2243boost")
    with pytest.raises(FormatError, match="'ti-awr2243-cascade' is not a DCA1000 single-chip board"):
        read_all(tmp_path, "adc_data.bin", model="ti-awr2243-cascade")
    with pytest.raises(FormatError, match="does not exist"):
        read_all(tmp_path, "nothing.bin")


def test_split_capture_with_missing_middle_file(tmp_path):
    write_dca1000(tmp_path / "cap", np.ones((3, 4, 2, 4, 16)), chirp=CHIRP, split_bytes=2000)
    (tmp_path / "cap_Raw_1.bin").unlink()
    with pytest.raises(FormatError, match=r"cap_Raw_1.bin is missing but cap_Raw_\d+.bin exists"):
        read_all(tmp_path, "cap_Raw_0.bin")


def test_headered_truncated_packet(tmp_path):
    stream = ti_bytes(known_signal(), lanes=2)
    (tmp_path / "cap_Raw_0.bin").write_bytes(_packets(stream, 14)[:-100])
    mmwave_json(tmp_path)
    with pytest.raises(FormatError, match=r"capture 'cap_Raw_0.bin': packet at offset \d+ says payload_len"):
        read_all(tmp_path, "cap_Raw_0.bin")


def test_advanced_frame_bursts(tmp_path):
    """rlAdvFrameCfg_t: 2 bursts x NLOOP loops x 2 chirps (offset 2) -> 4 tx_configs, burst-major in the file."""
    mmwave_json(tmp_path, "adc_data", tx=("0x1", "0x4", "0x2", "0x1"))
    j = tmp_path / "adc_data.mmwave.json"
    data = json.loads(j.read_text())
    rf = data["mmWaveDevices"]["rfConfig"]
    del rf["rlFrameCfg_t"]
    rf["waveformType"] = "advancedFrameChirp"
    rf["rlAdvFrameCfg_t"] = {"frameSeq": {"numOfSubFrames": 1, "numFrames": NF, "subFrameCfg": [
        {"chirpStartIdx": 0, "numOfChirps": 2, "numLoops": NLOOP, "numOfBurst": 2, "chirpStartIdxOffset": 2,
         "numOfBurstLoops": 1, "subFramePeriodicity_msec": 40.0}]}}
    j.write_text(json.dumps(data))
    rng = np.random.default_rng(7)
    # file order per frame: burst, loop, chirp, then the 2-lane RX-major chirp
    x = np.rint(rng.normal(size=(NF, 2, NLOOP, 2, NRX, NS)) * 500) + 1j * np.rint(rng.normal(size=(NF, 2, NLOOP, 2, NRX, NS)) * 500)
    (tmp_path / "adc_data.bin").write_bytes(ti_bytes(x.reshape(NF, 2 * NLOOP, 2, NRX, NS), lanes=2))
    _, part, out = read_all(tmp_path, "adc_data.bin")
    assert part.n_tx_config == 4 and part.n_chirp == NLOOP
    want = x.transpose(1, 3, 0, 2, 4, 5).reshape(4, NF, NLOOP, NRX, NS)
    np.testing.assert_array_equal(out, want)
    np.testing.assert_array_equal(np.argmax(np.abs(part.tx_weights), 1), [0, 2, 1, 0])


def test_headered_first_and_last_packet_lost_infinite_frames(tmp_path):
    """numFrames 0 (infinite): the frame count comes from the byte counts; a lost first packet still detects."""
    x = known_signal()
    stream = ti_bytes(x, lanes=2)  # 6144 B = 5 packets, the last one short
    (tmp_path / "cap_Raw_0.bin").write_bytes(_packets(stream, 14, drop={0, 4}))
    mmwave_json(tmp_path, n_frames=0)
    _, part, out = read_all(tmp_path, "cap_Raw_0.bin")
    assert part.stats["dropped_packets"] == 2 and part.n_frame == NF  # 4 * 1456 B rounded up to whole frames
    np.testing.assert_array_equal(part.frame_valid, [False, True, True, False])
    np.testing.assert_array_equal(out[:, 1:3], expected(x)[:, 1:3])
    tail = out[:, 3].transpose(1, 0, 2, 3).reshape(-1)  # stream order: loop, chirp, rx, sample
    lost = (6144 - 4 * 1456) // 4  # complex samples of the lost short packet
    assert np.all(tail[-lost:] == 0) and np.all(tail[:-lost] != 0)


@pytest.mark.parametrize("mask", [0x1, 0x3, 0x7, 0xB])
def test_fewer_rx_channels_read_exactly_with_their_elements(tmp_path, mask):
    """rxChannelEn with 1-3 RX: the stream holds only the enabled RX, ascending; rx_channels names their elements."""
    bits = [b for b in range(4) if mask >> b & 1]
    x = known_signal(len(bits))
    (tmp_path / "adc_data.bin").write_bytes(ti_bytes(x, lanes=2))
    j = mmwave_json(tmp_path, "adc_data", n_rx=len(bits))
    data = json.loads(j.read_text())
    data["mmWaveDevices"]["rfConfig"]["rlChanCfg_t"]["rxChannelEn"] = hex(mask)
    j.write_text(json.dumps(data))
    _, part, out = read_all(tmp_path, "adc_data.bin")
    assert part.n_rx == len(bits) and part.extra_attrs["rx_channels"] == bits
    np.testing.assert_array_equal(out, expected(x))


def test_rx_channel_the_model_lacks_is_refused(tmp_path):
    _good(tmp_path)
    j = tmp_path / "adc_data.mmwave.json"
    data = json.loads(j.read_text())
    data["mmWaveDevices"]["rfConfig"]["rlChanCfg_t"]["rxChannelEn"] = "0x17"  # RX0-2 and RX4
    j.write_text(json.dumps(data))
    with pytest.raises(FormatError, match=r"rxChannelEn 0x17 enables RX4, which model 'ti-awr1843boost' does not have"):
        read_all(tmp_path, "adc_data.bin")
