from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import signal

from radarflow.catalog.formats import reader_for
from radarflow.catalog.formats.base import FormatError
from radarflow.catalog.formats.xethru import write_xethru_baseband_iq, write_xethru_datafloat
from radarflow.schemas.conventions import C


def _reader(fmt: str, base: Path, rel: str, **options):
    from radarflow.schemas.manifest import Capture

    cap = Capture(radar="x4", pose=0, trial="t000", format=fmt, path=rel, options=options)
    return reader_for(fmt)(cap, base, None)


def _frames(rng, n, bins):
    return (rng.standard_normal((n, bins)) + 1j * rng.standard_normal((n, bins))) * 0.01


COUNTERS = np.array([5, 6, 8, 11, 12])  # 7, 9, 10 dropped


def _check_grid(reader, frames, counters):
    [part] = reader.probe()
    c0 = counters[0]
    assert part.n_slow_time == counters[-1] - c0 + 1
    expected_counter = np.full(part.n_slow_time, -1)
    expected_counter[counters - c0] = counters
    np.testing.assert_array_equal(part.frame_counter, expected_counter)
    np.testing.assert_array_equal(part.frame_valid, expected_counter >= 0)
    assert part.stats["dropped_frames"] == part.n_slow_time - len(counters)
    block = reader.read(part, 0, part.n_slow_time)
    assert block.dtype == np.complex64 and block.shape == (part.n_slow_time, frames.shape[1])
    np.testing.assert_array_equal(block[counters - c0], frames.astype(np.complex64))
    assert np.isnan(block[~part.frame_valid]).all()
    for lo, hi in [(1, 4), (2, 3), (3, 6), (0, 0)]:  # windows that start/end inside gaps
        np.testing.assert_array_equal(reader.read(part, lo, hi), block[lo:hi])
    return part


def test_datafloat_round_trip_on_counter_grid(tmp_path):
    frames = _frames(np.random.default_rng(0), len(COUNTERS), 12)
    write_xethru_datafloat(tmp_path / "xethru_datafloat_20260101_000000.dat", frames, frame_counter=COUNTERS)
    part = _check_grid(
        _reader("xethru-datafloat", tmp_path, "xethru_datafloat_20260101_000000.dat", fps=17), frames, COUNTERS
    )
    assert (part.fps_hz, part.range_offset_m, part.bin_length_m, part.carrier_hz) == (17.0, 0.18, 0.0514, 7.29e9)
    assert part.extra_attrs["baseband"] is True
    part = _reader(
        "xethru-datafloat",
        tmp_path,
        "xethru_datafloat_20260101_000000.dat",
        fps=20,
        range_offset_m=0.5,
        bin_length_m=0.05,
        carrier_hz=8.748e9,
    ).probe()[0]
    assert (part.fps_hz, part.range_offset_m, part.bin_length_m, part.carrier_hz) == (20.0, 0.5, 0.05, 8.748e9)


def test_datafloat_byte_layout_i_then_q(tmp_path):
    """Hand-built records: u32 content_id, u32 counter, u32 N = 2 bins, f32 I[bins], f32 Q[bins]."""
    path = tmp_path / "x.dat"
    with open(path, "wb") as f:
        for counter, base in [(100, 1.0), (102, 5.0)]:
            f.write(struct.pack("<3I", 0, counter, 4) + struct.pack("<4f", base, base + 1, base + 2, base + 3))
    reader = _reader("xethru-datafloat", tmp_path, "x.dat", fps=17)
    [part] = reader.probe()
    got = reader.read(part, 0, 3)
    np.testing.assert_array_equal(got[0], [1 + 3j, 2 + 4j])
    np.testing.assert_array_equal(got[2], [5 + 7j, 6 + 8j])
    assert np.isnan(got[1]).all() and part.frame_counter.tolist() == [100, -1, 102]


def test_datafloat_rf_frames(tmp_path):
    frames = np.random.default_rng(1).standard_normal((3, 9))
    write_xethru_datafloat(tmp_path / "rf.dat", frames, frame_counter=np.arange(3), baseband=False)
    reader = _reader("xethru-datafloat", tmp_path, "rf.dat", fps=40, baseband=False)
    [part] = reader.probe()
    assert part.n_range_bin == 9
    np.testing.assert_array_equal(reader.read(part, 0, 3), frames.astype(np.float32).astype(np.complex64))


def test_baseband_iq_round_trip_header_and_sidecar(tmp_path):
    frames = _frames(np.random.default_rng(2), len(COUNTERS), 20)
    write_xethru_baseband_iq(
        tmp_path / "xethru_baseband_iq_20260101_000000.dat",
        frames,
        frame_counter=COUNTERS,
        fps_hz=17.0,
        range_offset_m=0.4,
        bin_length_m=0.0514,
        carrier_hz=7.29e9,
    )
    name = "xethru_baseband_iq_20260101_000000.dat"
    assert (tmp_path / name).stat().st_size == len(COUNTERS) * (24 + 8 * 20)
    reader = _reader("xethru-baseband-iq", tmp_path, name)
    part = _check_grid(reader, frames, COUNTERS)
    assert part.fps_hz == 17.0  # from the sidecar
    assert part.range_offset_m == pytest.approx(0.4, rel=1e-7) and part.bin_length_m == pytest.approx(0.0514, rel=1e-7)
    assert part.carrier_hz == pytest.approx(7.29e9, rel=1e-7)
    assert part.extra_attrs["sampling_hz"] == pytest.approx(C / (2 * 0.0514), rel=1e-6)
    assert [p.name for p in reader.sources()] == [name, "xethru_baseband_iq_20260101_000000.json"]
    part = _reader("xethru-baseband-iq", tmp_path, name, fps=10, range_offset_m=1.0).probe()[0]
    assert part.fps_hz == 10.0 and part.range_offset_m == 1.0
    (tmp_path / "xethru_baseband_iq_20260101_000000.json").unlink()
    with pytest.raises(FormatError, match=r"options\.fps is required.*add e\.g\. 'fps: 17'"):
        _reader("xethru-baseband-iq", tmp_path, name).probe()


def test_bad_files_are_one_line_format_errors(tmp_path):
    frames = _frames(np.random.default_rng(3), 4, 10)
    path = write_xethru_datafloat(tmp_path / "a.dat", frames, frame_counter=np.arange(4))
    with pytest.raises(FormatError, match=r"options\.fps is required"):
        _reader("xethru-datafloat", tmp_path, "a.dat").probe()
    with pytest.raises(FormatError, match=r"unknown option\(s\) \['fsp'\]; valid: fps"):
        _reader("xethru-datafloat", tmp_path, "a.dat", fsp=17).probe()
    with pytest.raises(FormatError, match="options.fps = -1 must be a positive number"):
        _reader("xethru-datafloat", tmp_path, "a.dat", fps=-1).probe()
    data = path.read_bytes()
    path.write_bytes(data[:-3])
    with pytest.raises(
        FormatError, match=r"a\.dat is 365 bytes, not a whole number of 92-byte records.*truncate the file to 276 bytes"
    ) as e:
        _reader("xethru-datafloat", tmp_path, "a.dat", fps=17).probe()
    assert "\n" not in str(e.value)
    rec = bytearray(data)
    struct.pack_into("<I", rec, 2 * 92 + 4, 0)  # record 2's counter goes back to 0
    path.write_bytes(bytes(rec))
    with pytest.raises(FormatError, match="record 2 has frame counter 0 after 1; counters must increase"):
        _reader("xethru-datafloat", tmp_path, "a.dat", fps=17).probe()
    path.write_bytes(struct.pack("<3I", 0, 1, 3) + struct.pack("<3f", 1, 2, 3))
    with pytest.raises(FormatError, match="N = 3 floats.*options.baseband: false"):
        _reader("xethru-datafloat", tmp_path, "a.dat", fps=17).probe()
    with pytest.raises(FormatError, match="does not exist"):
        _reader("xethru-datafloat", tmp_path, "missing.dat", fps=17).probe()
    iq = write_xethru_baseband_iq(
        tmp_path / "b.dat",
        frames,
        frame_counter=np.arange(4),
        fps_hz=17,
        range_offset_m=0.2,
        bin_length_m=0.05,
        carrier_hz=7.29e9,
    )
    rec = bytearray(iq.read_bytes())
    struct.pack_into("<f", rec, 3 * (24 + 80) + 20, 0.9)  # record 3's range offset changes
    iq.write_bytes(bytes(rec))
    with pytest.raises(FormatError, match="record 3 has range_offset_m .* split the file there"):
        _reader("xethru-baseband-iq", tmp_path, "b.dat").probe()


def test_writers_refuse_bad_counters(tmp_path):
    frames = np.zeros((3, 4), complex)
    with pytest.raises(ValueError, match="strictly increasing"):
        write_xethru_datafloat(tmp_path / "a.dat", frames, frame_counter=np.array([1, 1, 2]))
    with pytest.raises(ValueError, match="one counter per frame"):
        write_xethru_datafloat(tmp_path / "a.dat", frames, frame_counter=np.arange(2))


def breathing_profile(iq: np.ndarray, valid: np.ndarray, fps: float) -> np.ndarray:
    """Std over slow time of the 0.1-0.6 Hz band of each range bin; NaN gaps bridged by linear interpolation."""
    t = np.arange(len(iq))
    filled = np.empty(iq.shape, complex)
    for k in range(iq.shape[1]):
        filled[:, k] = np.interp(t, t[valid], iq[valid, k].real) + 1j * np.interp(t, t[valid], iq[valid, k].imag)
    sos = signal.butter(4, [0.1, 0.6], btype="band", fs=fps, output="sos")
    band = signal.sosfiltfilt(sos, filled, axis=0)
    return np.sqrt(np.mean(np.abs(band) ** 2, axis=0))


def test_real_x4_recording_on_counter_grid(real_x4_file):
    reader = _reader("xethru-datafloat", real_x4_file.parent, real_x4_file.name, fps=17)
    [part] = reader.probe()
    assert part.stats == {"dropped_frames": 388, "records": 9128}
    assert (part.n_slow_time, part.n_range_bin) == (9805 - 290 + 1, 180)
    assert part.frame_counter[0] == 290 and part.frame_counter[-1] == 9805
    assert (part.frame_counter == -1).sum() == 388 and part.frame_valid.sum() == 9128
    iq = reader.read(part, 0, part.n_slow_time)
    nan_rows = np.isnan(iq).all(axis=1)
    assert nan_rows.sum() == 388 and np.array_equal(nan_rows, ~part.frame_valid)
    assert np.isfinite(iq[part.frame_valid]).all() and 0.01 < np.abs(iq[part.frame_valid]).max() < 0.1
    prof = breathing_profile(iq, part.frame_valid, part.fps_hz)
    ratio = prof / np.median(prof)
    ranges = 0.18 + np.arange(180) * 0.0514
    print("breathing-band std / median, bins 0-30:", np.round(ratio[:31], 1).tolist())
    # The profile stands out near the radar and at ~0.85 m; beyond ~2.5 m it is flat noise.
    assert ratio[12:15].max() > 4 and np.argmax(ratio[8:40]) + 8 == 13 and ranges[13] == pytest.approx(0.8482)
    assert ratio[60:].max() < 1.5


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    counters=st.lists(st.integers(0, 60), min_size=1, max_size=20, unique=True).map(sorted),
    bins=st.integers(1, 9),
    window=st.tuples(st.integers(0, 70), st.integers(0, 70)).map(sorted),
    baseband_iq=st.booleans(),
)
def test_any_dropped_pattern_round_trips_on_the_grid(tmp_path_factory, counters, bins, window, baseband_iq):
    """Property: every frame lands on row counter - min, every other row is NaN, for any read window."""
    folder = tmp_path_factory.mktemp("prop")
    counters = np.asarray(counters) + 2**32 - 100  # near the top of the u32 range
    frames = _frames(np.random.default_rng(len(counters)), len(counters), bins)
    if baseband_iq:
        write_xethru_baseband_iq(
            folder / "f.dat",
            frames,
            frame_counter=counters,
            fps_hz=17,
            range_offset_m=0.2,
            bin_length_m=0.05,
            carrier_hz=7.29e9,
        )
        reader = _reader("xethru-baseband-iq", folder, "f.dat")
    else:
        write_xethru_datafloat(folder / "f.dat", frames, frame_counter=counters)
        reader = _reader("xethru-datafloat", folder, "f.dat", fps=17)
    [part] = reader.probe()
    full = np.full((int(counters[-1] - counters[0] + 1), bins), np.nan, np.complex64)
    full[counters - counters[0]] = frames.astype(np.complex64)
    lo, hi = min(window[0], len(full)), min(window[1], len(full))
    got = reader.read(part, lo, hi)
    np.testing.assert_array_equal(got, full[lo:hi])
    assert part.frame_valid.sum() == len(counters) and part.n_slow_time == len(full)


def test_option_values_are_checked(tmp_path):
    write_xethru_datafloat(tmp_path / "a.dat", np.ones((2, 3)), frame_counter=np.arange(2))
    with pytest.raises(FormatError, match="options.range_offset_m = 'near' must be a finite number"):
        _reader("xethru-datafloat", tmp_path, "a.dat", fps=17, range_offset_m="near").probe()
    with pytest.raises(FormatError, match="options.baseband = 'yes'; give true"):
        _reader("xethru-datafloat", tmp_path, "a.dat", fps=17, baseband="yes").probe()
    with pytest.raises(ValueError, match="fps_hz = 0 must be positive"):
        write_xethru_baseband_iq(
            tmp_path / "b.dat",
            np.ones((2, 3)),
            frame_counter=np.arange(2),
            fps_hz=0,
            range_offset_m=0.2,
            bin_length_m=0.05,
            carrier_hz=7.29e9,
        )
