"""Outside review of the XeThru X4 readers: NaN frames, RF read as baseband, folders, misleading messages."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
import yaml

from radarflow.catalog.formats import reader_for
from radarflow.catalog.formats.base import FormatError
from radarflow.catalog.formats.xethru import write_xethru_baseband_iq, write_xethru_datafloat
from radarflow.catalog.store import Store

DF = "xethru_datafloat_20240101_120000.dat"
IQ = "xethru_baseband_iq_20240101_120000.dat"
RP = "xethru_recording_20240101_120000"


def _reader(fmt: str, base: Path, rel: str, **options):
    from radarflow.schemas.manifest import Capture

    cap = Capture(radar="x4", pose=0, trial="t000", format=fmt, path=rel, options=options)
    return reader_for(fmt)(cap, base, None)


def _frames(n, bins, seed=0):
    rng = np.random.default_rng(seed)
    return ((rng.standard_normal((n, bins)) + 1j * rng.standard_normal((n, bins))) * 0.05).astype(np.complex64)


def _baseband_iq(path: Path, frames, counters=None, **header) -> Path:
    kw = {"fps_hz": 17.0, "range_offset_m": 0.18, "bin_length_m": 0.0514, "carrier_hz": 7.29e9} | header
    counters = np.arange(100, 100 + len(frames)) if counters is None else counters
    return write_xethru_baseband_iq(path, frames, frame_counter=counters, **kw)


def _manifest(folder: Path, name: str, captures: list[dict]) -> Path:
    m = {
        "experiment": name,
        "kind": "uwb",
        "radars": [{"name": "x4", "model": "xethru-x4m03", "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 90.0}]}],
        "captures": captures,
    }
    (folder / "experiment.yaml").write_text(yaml.safe_dump(m, sort_keys=False))
    return folder / "experiment.yaml"


# ----------------------------------------------------------------------------- 1. NaN/inf samples are dropped frames


@pytest.mark.parametrize("fmt", ["xethru-datafloat", "xethru-baseband-iq"])
def test_nonfinite_samples_make_a_dropped_frame_with_a_warning(tmp_path, fmt):
    frames = _frames(8, 6)
    frames[2, 3] = np.nan  # one NaN sample
    frames[5, 0] = complex(0, np.inf)  # one inf Q sample
    counters = np.array([10, 11, 12, 14, 15, 16, 17, 18])  # 13 dropped by the radar
    if fmt == "xethru-datafloat":
        write_xethru_datafloat(tmp_path / "f.dat", frames, frame_counter=counters)
        reader = _reader(fmt, tmp_path, "f.dat", fps=17)
    else:
        _baseband_iq(tmp_path / "f.dat", frames, counters)
        reader = _reader(fmt, tmp_path, "f.dat")
    [part] = reader.probe()
    # rows 2 (counter 12) and 6 (counter 16) hold the bad records; row 3 (counter 13) was dropped by the radar
    expected = np.array([10, 11, -1, -1, 14, 15, -1, 17, 18])
    np.testing.assert_array_equal(part.frame_counter, expected)
    np.testing.assert_array_equal(part.frame_valid, expected >= 0)
    assert part.stats == {"dropped_frames": 1, "records": 8, "nonfinite_frames": 2}
    assert part.extra_attrs["nonfinite_frames_warning"] == (
        "capture 'f.dat': 2 of 8 frames hold NaN/inf samples (first: record 2, frame counter 12); they are stored "
        "as dropped frames (NaN, frame_valid false, frame_counter -1)"
    )
    iq = reader.read(part, 0, part.n_slow_time)
    assert np.isnan(iq[~part.frame_valid]).all() and np.isfinite(iq[part.frame_valid]).all()
    np.testing.assert_array_equal(iq[part.frame_valid], frames[[0, 1, 3, 4, 6, 7]])
    for lo, hi in [(1, 3), (2, 3), (5, 9), (6, 7)]:  # windows that start or end on a bad record
        np.testing.assert_array_equal(reader.read(part, lo, hi), iq[lo:hi])


def test_finite_files_keep_their_stats_and_notes(tmp_path):
    write_xethru_datafloat(tmp_path / "f.dat", _frames(4, 3), frame_counter=np.arange(4))
    [part] = _reader("xethru-datafloat", tmp_path, "f.dat", fps=17).probe()
    assert part.stats == {"dropped_frames": 0, "records": 4}
    assert not [k for k in part.extra_attrs if k.endswith("_warning")]


def test_nan_frames_survive_ingest_export_and_native_reingest(tmp_path):
    raw = tmp_path / "raw"
    frames = _frames(20, 12, seed=4)
    frames[5, 7] = np.nan
    frames[6] = np.inf
    write_xethru_datafloat(raw / RP / DF, frames, frame_counter=np.arange(100, 120))
    cap = {"radar": "x4", "pose": 0, "orientation_deg": 0.0, "trial": "t000", "format": "xethru-datafloat",
           "path": f"{RP}/{DF}", "options": {"fps": 17}}
    store = Store(tmp_path / "store")
    report = store.ingest(_manifest(raw, "x4-nan", [cap]))
    assert len(report.warnings) == 1 and "2 of 20 frames hold NaN/inf samples" in report.warnings[0]
    cell = store.open("x4-nan").sel(radar="x4", pose=0, orientation=0.0, trial="t000")
    valid = cell.frame_valid.values
    assert valid.sum() == 18 and not valid[5] and not valid[6]
    assert np.isnan(cell.iq.values[~valid]).all() and np.isfinite(cell.iq.values[valid]).all()
    assert cell.frame_counter.values[5] == -1 and cell.frame_counter.values[7] == 107

    out = store.export("x4-nan", tmp_path / "exported.zip")  # what `radarflow export` calls
    again = tmp_path / "again"
    again.mkdir()
    out.rename(again / out.name)
    (again / "experiment.yaml").write_text(
        yaml.safe_dump({"experiment": "x4-nan-rt", "kind": "uwb", "captures": [{"format": "native", "path": out.name}]})
    )
    store.ingest(again / "experiment.yaml")
    back = store.open("x4-nan-rt").sel(radar="x4", pose=0, orientation=0.0, trial="t000")
    np.testing.assert_array_equal(back.frame_valid.values, valid)
    np.testing.assert_array_equal(back.frame_counter.values, cell.frame_counter.values)
    np.testing.assert_array_equal(back.iq.values, cell.iq.values)


# ----------------------------------------------------------------------------- 2. RF frames read as baseband


@pytest.mark.parametrize(("options", "how"), [({}, "defaults to true"), ({"baseband": True}, "is true")])
def test_rf_frames_read_as_baseband_are_refused(tmp_path, options, how):
    rf = np.random.default_rng(1).standard_normal((3, 1536)) * 0.01
    write_xethru_datafloat(tmp_path / DF, rf, frame_counter=np.arange(3), baseband=False)
    with pytest.raises(FormatError) as e:
        _reader("xethru-datafloat", tmp_path, DF, fps=17, **options).probe()
    assert str(e.value) == (
        f"{DF}: record 0 holds N = 1536 floats, 768 complex bins if read as baseband I|Q (options.baseband {how}), "
        "but X4 baseband frames hold at most 192 bins (1536 RF bins decimated by 8): these are RF frames; "
        "add options: {baseband: false} to the capture"
    )
    [part] = _reader("xethru-datafloat", tmp_path, DF, fps=17, baseband=False).probe()
    assert part.n_range_bin == 1536


def test_baseband_at_the_bin_limit_still_reads(tmp_path):
    write_xethru_datafloat(tmp_path / DF, _frames(2, 192), frame_counter=np.arange(2))
    [part] = _reader("xethru-datafloat", tmp_path, DF, fps=17).probe()
    assert part.n_range_bin == 192
    write_xethru_datafloat(tmp_path / DF, _frames(2, 193), frame_counter=np.arange(2))
    with pytest.raises(FormatError, match="193 complex bins"):
        _reader("xethru-datafloat", tmp_path, DF, fps=17).probe()


# ----------------------------------------------------------------------------- 3. path names a folder


def test_folder_path_says_folder_and_lists_its_dat_files(tmp_path):
    rec = tmp_path / RP
    for ts in ("20240101_120000", "20240101_120500"):
        write_xethru_datafloat(rec / f"xethru_datafloat_{ts}.dat", _frames(2, 4), frame_counter=np.arange(2))
    _baseband_iq(rec / IQ, _frames(2, 4))
    (rec / "xethru_recording_meta.dat").write_bytes(b"\xd3\xc2\xb1\xa0")
    with pytest.raises(FormatError) as e:
        _reader("xethru-datafloat", tmp_path, RP, fps=17).probe()
    assert str(e.value) == (
        f"xethru datafloat path {RP!r} is a folder; path must name one .dat file per capture "
        f"(e.g. path: {RP}/xethru_datafloat_20240101_120000.dat; give each file its own capture entry); it holds "
        "xethru_datafloat_20240101_120000.dat, xethru_datafloat_20240101_120500.dat, " + IQ
    )
    with pytest.raises(FormatError, match=rf"baseband-iq path '{RP}' is a folder.*e\.g\. path: {RP}/{IQ};"):
        _reader("xethru-baseband-iq", tmp_path, RP).probe()
    (tmp_path / "empty").mkdir()
    with pytest.raises(FormatError, match="'empty' is a folder; .* holds no xethru_datafloat_\\*\\.dat file"):
        _reader("xethru-datafloat", tmp_path, "empty", fps=17).probe()


def test_folder_listing_is_capped(tmp_path):
    for k in range(7):
        write_xethru_datafloat(tmp_path / "rec" / f"xethru_datafloat_{k}.dat", _frames(1, 2), frame_counter=[0])
    with pytest.raises(FormatError, match=r"holds xethru_datafloat_0\.dat, .*_3\.dat and 3 more$"):
        _reader("xethru-datafloat", tmp_path, "rec", fps=17).probe()


# ----------------------------------------------------------------------------- 4a. wrong format / mid-file change


def test_datafloat_read_as_baseband_iq_names_the_other_format(tmp_path):
    # record 0's frame counter 180 is where a baseband-iq header keeps n_bins: record 0 "fits" on its own
    write_xethru_datafloat(tmp_path / DF, _frames(20, 180), frame_counter=180 + np.arange(20))
    with pytest.raises(FormatError) as e:
        _reader("xethru-baseband-iq", tmp_path, DF, fps=17).probe()
    msg = str(e.value)
    assert msg.startswith(f"{DF} is 29,040 bytes, not a whole number of 1,464-byte records")
    assert msg.endswith(
        "the file does not look like a xethru-baseband-iq file; its layout fits xethru-datafloat "
        "(12-byte header + 360 float32 per record): use format: xethru-datafloat"
    )
    assert "truncate" not in msg


def test_baseband_iq_read_as_datafloat_names_the_other_format(tmp_path):
    _baseband_iq(tmp_path / IQ, _frames(20, 180))
    with pytest.raises(FormatError, match=r"N = \d+ floats; .*its layout fits xethru-baseband-iq \(24-byte header"
                       r" \+ 180 I \+ 180 Q float32 per record\): use format: xethru-baseband-iq$"):
        _reader("xethru-datafloat", tmp_path, IQ, fps=17).probe()


def test_bins_changing_mid_file_says_split_not_truncate(tmp_path):
    path = _baseband_iq(tmp_path / IQ, _frames(10, 180))
    tail = _baseband_iq(tmp_path / "tail.dat", _frames(8, 150), np.arange(110, 118))
    path.write_bytes(path.read_bytes() + tail.read_bytes())
    with pytest.raises(FormatError) as e:
        _reader("xethru-baseband-iq", tmp_path, IQ).probe()
    assert str(e.value) == (
        f"{IQ}: record 10 (byte 14,640) has n_bins = 150 but record 0 has 180; "
        "the X4 settings changed mid-recording; split the file there"
    )


def test_garbage_after_good_records_is_not_truncation(tmp_path):
    path = write_xethru_datafloat(tmp_path / DF, _frames(5, 4), frame_counter=np.arange(5))
    path.write_bytes(path.read_bytes()[: 2 * 44] + np.random.default_rng(0).bytes(3 * 44 + 5))
    with pytest.raises(FormatError, match=r"where record 2 should start \(byte 88\) the header reads n = .*not 8: the "
                       r"file does not look like a xethru-datafloat file \(do not truncate it\)$"):
        _reader("xethru-datafloat", tmp_path, DF, fps=17).probe()


def test_short_last_record_keeps_the_truncation_advice(tmp_path):
    path = write_xethru_datafloat(tmp_path / DF, _frames(5, 4), frame_counter=np.arange(5))
    path.write_bytes(path.read_bytes()[:-30])
    with pytest.raises(FormatError, match=r"the last record is cut short by 30 bytes: truncate the file to 176 bytes$"):
        _reader("xethru-datafloat", tmp_path, DF, fps=17).probe()


# ----------------------------------------------------------------------------- 4b. big-endian


def test_big_endian_files_are_named(tmp_path):
    path = write_xethru_datafloat(tmp_path / DF, _frames(5, 180), frame_counter=np.arange(5))
    path.write_bytes(np.frombuffer(path.read_bytes(), "<u4").byteswap().tobytes())
    with pytest.raises(FormatError) as e:
        _reader("xethru-datafloat", tmp_path, DF, fps=17).probe()
    assert str(e.value) == (
        f"{DF}: record 0 holds N = 1744896000 floats; a datafloat record holds 1..65536 floats; read big-endian it "
        "is 360 and the file is a whole number of 1,452-byte records (12-byte header + 360 float32): the file looks "
        "big-endian (XeThru recordings are little-endian); byte-swap every 4-byte word"
    )
    iq = _baseband_iq(tmp_path / IQ, _frames(5, 180))
    iq.write_bytes(np.frombuffer(iq.read_bytes(), "<u4").byteswap().tobytes())
    with pytest.raises(FormatError, match="n_bins = 3019898880; .*read big-endian it is 180 .*looks big-endian"):
        _reader("xethru-baseband-iq", tmp_path, IQ).probe()
    path.write_bytes(path.read_bytes()[:-8])  # swapped count plausible, size no longer fits
    with pytest.raises(FormatError, match="read big-endian it would be 360: the file may be big-endian, or not a"):
        _reader("xethru-datafloat", tmp_path, DF, fps=17).probe()


def test_absurd_count_without_an_explanation_says_not_x4(tmp_path):
    (tmp_path / DF).write_bytes(struct.pack("<3I", 0, 0, 0x7FFF7FFF) + bytes(40))
    with pytest.raises(FormatError, match=r"N = 2147450879 floats; .*does not look like a xethru datafloat file"):
        _reader("xethru-datafloat", tmp_path, DF, fps=17).probe()


# ----------------------------------------------------------------------------- 4c/4d. NaN header values, plain numbers


def test_nan_header_value_is_refused_by_name(tmp_path):
    path = _baseband_iq(tmp_path / IQ, _frames(4, 10))
    raw = bytearray(path.read_bytes())
    for k in range(4):
        struct.pack_into("<f", raw, k * (24 + 80) + 8, np.nan)  # every record's bin_length_m
    path.write_bytes(bytes(raw))
    with pytest.raises(FormatError) as e:
        _reader("xethru-baseband-iq", tmp_path, IQ).probe()
    assert str(e.value) == (
        f"{IQ}: record 0 has bin_length_m = nan in its header; a baseband-iq header value must be a finite number "
        "(the record is damaged or this is not an X4 baseband-iq file; options.bin_length_m overrides it)"
    )
    [part] = _reader("xethru-baseband-iq", tmp_path, IQ, bin_length_m=0.0514).probe()  # the override wins
    assert part.bin_length_m == 0.0514


def test_messages_show_plain_numbers(tmp_path):
    path = write_xethru_datafloat(tmp_path / DF, _frames(6, 4), frame_counter=np.arange(6))
    raw = bytearray(path.read_bytes())
    struct.pack_into("<I", raw, 5 * 44 + 8, 10)  # record 5 claims N = 10 (the file stays 6 x 44 bytes)
    path.write_bytes(bytes(raw))
    with pytest.raises(FormatError) as e:
        _reader("xethru-datafloat", tmp_path, DF, fps=17).probe()
    assert "np." not in str(e.value)
    assert str(e.value) == (
        f"{DF}: record 5 has n 10 but record 0 has 8; a datafloat file holds frames of one length; split it"
    )
    iq = _baseband_iq(tmp_path / IQ, _frames(4, 10))
    raw = bytearray(iq.read_bytes())
    struct.pack_into("<f", raw, 3 * 104 + 20, 0.797)
    iq.write_bytes(bytes(raw))
    with pytest.raises(FormatError, match=r"record 3 has range_offset_m 0\.797 but record 0 has 0\.18; the X4"):
        _reader("xethru-baseband-iq", tmp_path, IQ).probe()
