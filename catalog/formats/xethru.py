"""``format: xethru-datafloat`` and ``xethru-baseband-iq``: Novelda XeThru X4 recordings.

Both are sequences of little-endian records written by the XeThru
``DataRecorder`` (``xethru_recording_<ts>/xethru_<type>_<ts>.dat``):

* datafloat (``xep.read_message_data_float``):
  ``u32 content_id | u32 frame_counter | u32 N | f32[N]`` (12 + 4 N bytes).
  Baseband frames (``x4driver_set_downconversion(1)``) hold N = 2 bins with
  every I value first, then every Q value; RF frames hold N real samples.
  The file holds no frame rate or range axis: ``fps`` is a required option,
  ``range_offset_m`` (0.18), ``bin_length_m`` (0.0514), ``carrier_hz``
  (7.29e9) and ``baseband`` (true) default as in the X4 examples.
* baseband-IQ (X4M200/X4M300 profile output):
  ``u32 frame_counter | u32 n_bins | f32 bin_length_m | f32 sampling_hz |
  f32 carrier_hz | f32 range_offset_m | f32 i[n] | f32 q[n]`` (24 + 8 n bytes).
  The header fields are read (options with the same names override);
  ``sampling_hz`` is the chip's fast-time sample rate (bin_length = c / fs / 2),
  not the frame rate, so ``fps`` is needed here too.

Frames are placed on the frame-counter grid: ``slow_time`` k holds counter
``counter_min + k``; a dropped frame is a row of NaN with ``frame_valid =
False`` and ``frame_counter = -1``.  ``slow_time = k / fps``.  A record whose
samples hold NaN/inf is stored the same way (SPEC: NaN means dropped), counted
in ``stats["nonfinite_frames"]`` and a ``nonfinite_frames_warning`` note.

Checks beyond the record layout: a datafloat file read as baseband (the
default) must hold at most 192 bins per frame (1536 RF bins decimated by 8,
raw-formats section 3.5), so RF frames are not silently paired into I|Q; a
baseband-iq header value (bin length, sampling/carrier frequency, range offset)
must be finite unless an option overrides it.

Sign convention: the X4 down-conversion gives a reflector at range d the phase
``exp(-j 4 pi f_c d / c)`` (SPEC section 1, UWB); the files' ``I + jQ`` is
returned unchanged.

Frame rate sidecar (a radarflow addition): :func:`write_xethru_baseband_iq`
also writes ``<stem>.json`` ``{"fps_hz": ...}`` next to the file, since no
vendor field holds the frame rate; readers use it when ``options.fps`` is
absent (an option always wins).  Without either, ``fps`` is an error.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, ClassVar

import numpy as np

from radarflow.catalog.formats import register
from radarflow.catalog.formats.base import FormatError, UwbPart
from radarflow.schemas.conventions import X4_BIN_LENGTH_M, X4_CARRIER_HZ, X4_RANGE_OFFSET_M, C

DATAFLOAT_HEADER = np.dtype([("content_id", "<u4"), ("counter", "<u4"), ("n", "<u4")])
BASEBAND_HEADER = np.dtype(
    [
        ("counter", "<u4"),
        ("n_bins", "<u4"),
        ("bin_length_m", "<f4"),
        ("sampling_hz", "<f4"),
        ("carrier_hz", "<f4"),
        ("range_offset_m", "<f4"),
    ]
)
DATAFLOAT_OPTIONS = ("fps", "range_offset_m", "bin_length_m", "carrier_hz", "baseband")
BASEBAND_OPTIONS = ("fps", "range_offset_m", "bin_length_m", "carrier_hz")
MAX_BINS = 1 << 16
X4_MAX_BASEBAND_BINS = 192
"""An X4 frame holds 1536 RF bins at most, decimated by 8 when down-converted (raw-formats 3.5)."""
NONFINITE_SCAN_BYTES = 32 << 20
"""Bytes of records read at a time when probe looks for NaN/inf samples."""
META_FILE = "xethru_recording_meta.dat"


@dataclass(frozen=True)
class _Layout:
    """One X4 record format: its header and the header field that sizes the payload."""

    format: str
    what: str
    prefix: str
    header: np.dtype
    key: str
    key_bytes: int

    def record_bytes(self, k: int) -> int:
        return self.header.itemsize + self.key_bytes * k

    def describe(self, k: int) -> str:
        if self.key == "n":
            return f"12-byte header + {k} float32"
        return f"24-byte header + {k} I + {k} Q float32"


DATAFLOAT = _Layout("xethru-datafloat", "xethru datafloat", "xethru_datafloat_", DATAFLOAT_HEADER, "n", 4)
BASEBAND_IQ = _Layout("xethru-baseband-iq", "xethru baseband-iq", "xethru_baseband_iq_", BASEBAND_HEADER, "n_bins", 8)


def _plain(value: Any) -> str:
    """A header value as plain text (``362``, ``0.797``, ``nan``), never ``np.uint32(362)``."""
    return str(value.item() if isinstance(value, np.integer) else value)


def _stride_headers(path: Path, size: int, layout: _Layout, record: int) -> np.ndarray:
    """The headers found every ``record`` bytes (wherever a whole header fits), as ``layout.header`` records."""
    item = layout.header.itemsize
    offsets = np.arange(0, size - item + 1, record, dtype=np.int64)
    raw = np.memmap(path, dtype=np.uint8, mode="r", shape=(size,))
    return np.ascontiguousarray(raw[offsets[:, None] + np.arange(item)]).view(layout.header).ravel()


def _fitting_length(path: Path, size: int, layout: _Layout) -> int | None:
    """The payload length ``key`` when the whole file parses as ``layout`` (one length, whole records), else None."""
    if size < layout.header.itemsize:
        return None
    k = int(np.fromfile(path, dtype=layout.header, count=1)[0][layout.key])
    if not 0 < k <= MAX_BINS or size % layout.record_bytes(k):
        return None
    return k if bool(np.all(_stride_headers(path, size, layout, layout.record_bytes(k))[layout.key] == k)) else None


def _other_format_hint(path: Path, size: int, layout: _Layout) -> str:
    """``; its layout fits <other format> ...`` when the file parses cleanly as the other X4 format."""
    other = BASEBAND_IQ if layout is DATAFLOAT else DATAFLOAT
    k = _fitting_length(path, size, other)
    if k is None:
        return ""
    return f"; its layout fits {other.format} ({other.describe(k)} per record): use format: {other.format}"


def _absurd_hint(path: Path, size: int, layout: _Layout, value: int) -> str:
    """Why a header's payload length is absurd: the other X4 format, big-endian, or not an X4 file."""
    other = _other_format_hint(path, size, layout)
    if other:
        return other
    swapped = int.from_bytes(struct.pack("<I", value), "big")
    if 0 < swapped <= MAX_BINS:
        record = layout.record_bytes(swapped)
        if size % record == 0:
            return (
                f"; read big-endian it is {swapped} and the file is a whole number of {record:,}-byte records "
                f"({layout.describe(swapped)}): the file looks big-endian (XeThru recordings are little-endian); "
                f"byte-swap every 4-byte word"
            )
        return f"; read big-endian it would be {swapped}: the file may be big-endian, or not a {layout.what} file"
    return f"; the file does not look like a {layout.what} file (a corrupt header, or another format)"


def _folder_message(path: Path, shown: str, layout: _Layout) -> str:
    """A capture path that names a folder: list the .dat files it holds, this format's first."""
    dats = sorted(p.name for p in path.iterdir() if p.suffix.lower() == ".dat" and p.name != META_FILE)
    dats.sort(key=lambda n: not n.startswith(layout.prefix))
    head = f"{layout.what} path {shown!r} is a folder; path must name one .dat file per capture"
    if not dats:
        return f"{head}, and this folder holds no {layout.prefix}*.dat file"
    listed = ", ".join(dats[:4]) + (f" and {len(dats) - 4} more" if len(dats) > 4 else "")
    where = shown.rstrip("/")
    return f"{head} (e.g. path: {where}/{dats[0]}; give each file its own capture entry); it holds {listed}"


def sidecar_path(path: Path) -> Path:
    """The frame-rate sidecar ``<stem>.json`` of a recording file."""
    return Path(path).with_suffix(".json")


def read_sidecar_fps(path: Path) -> float | None:
    """``fps_hz`` from the sidecar, or None when there is none."""
    side = sidecar_path(path)
    if not side.is_file():
        return None
    try:
        fps = float(json.loads(side.read_text())["fps_hz"])
    except (OSError, ValueError, KeyError, TypeError):
        raise FormatError(
            f'{side.name} is not a radarflow frame-rate sidecar ({{"fps_hz": ...}}); fix or delete it'
        ) from None
    return fps


def _positive(name: str, value: Any, path: Path) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or v <= 0 or isinstance(value, bool):
        raise FormatError(f"{path.name}: {name} = {value!r} must be a positive number")
    return v


def _finite(name: str, value: Any, path: Path) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or isinstance(value, bool):
        raise FormatError(f"{path.name}: {name} = {value!r} must be a finite number (m)")
    return v


MAX_GRID_FACTOR = 4
"""A counter grid may be at most this many times the number of records (plus the slack below)."""
MAX_GRID_SLACK = 1000


def counter_grid(counters: np.ndarray, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Frame-counter grid of strictly increasing ``counters``: (frame_counter int64 with -1, frame_valid)."""
    c = np.asarray(counters, np.int64)
    steps = np.diff(c)
    if steps.size and steps.min() <= 0:
        i = int(np.argmax(steps <= 0)) + 1
        raise FormatError(
            f"{path.name}: record {i} has frame counter {int(c[i])} after {int(c[i - 1])}; counters must increase "
            f"(split the file where the radar restarted)"
        )
    n = int(c[-1] - c[0] + 1)
    if n > MAX_GRID_FACTOR * len(c) + MAX_GRID_SLACK:
        # A grid mostly made of dropped frames means a corrupt counter, not a lossy link: refuse
        # before allocating it (a counter near 2**32 would otherwise ask for tens of GB).
        i = int(np.argmax(steps)) + 1
        raise FormatError(
            f"{path.name}: frame counter jumps from {int(c[i - 1])} to {int(c[i])} ({int(steps[i - 1]) - 1:,} missing "
            f"frames) in a file of {len(c):,} records; the counter is corrupt or the radar restarted: split the file there"
        )
    grid = np.full(n, -1, np.int64)
    grid[c - c[0]] = c
    return grid, grid >= 0


class _RecordFile:
    """Fixed-size records of one file: header array (memory-mapped) and record size."""

    def __init__(self, path: Path, layout: _Layout):
        self.path = Path(path)
        header, what = layout.header, layout.what
        if not self.path.is_file():
            raise FormatError(f"{what} file {str(self.path)!r} does not exist; check the capture path")
        self.size = self.path.stat().st_size
        if self.size < header.itemsize:
            raise FormatError(
                f"{self.path.name} is {self.size} bytes, shorter than one {header.itemsize}-byte {what} record header"
            )
        first = np.fromfile(self.path, dtype=header, count=1)[0]
        self.first = first
        self.header = header
        self.layout = layout
        self.what = what

    def absurd_hint(self, value: int) -> str:
        return _absurd_hint(self.path, self.size, self.layout, value)

    def other_format_hint(self) -> str:
        return _other_format_hint(self.path, self.size, self.layout)

    def records(self, k: int, fix: str) -> np.ndarray:
        """Every record header, for ``k`` (``layout.key``) per record; ``fix`` is the advice when ``k`` changes."""
        record = self.layout.record_bytes(k)
        n, rest = divmod(self.size, record)
        if rest:
            raise FormatError(self._misfit(k, record, fix))
        self.record = record
        self.n_records = n
        rec_type = np.dtype([("h", self.header), ("p", "V%d" % (record - self.header.itemsize))])
        mm = np.memmap(self.path, dtype=rec_type, mode="r", shape=(n,))
        return np.array(mm["h"])

    def _misfit(self, k: int, record: int, fix: str) -> str:
        """Why the file is not whole records: a short last record, a length change, or another format."""
        lay, name, size = self.layout, self.path.name, self.size
        n, rest = divmod(size, record)
        heads = _stride_headers(self.path, size, lay, record)
        keys = heads[lay.key]
        bad = np.flatnonzero(keys != k)
        whole = f"{name} is {size:,} bytes, not a whole number of {record:,}-byte records ({lay.describe(k)})"
        if not bad.size:  # every header where one belongs agrees: only the last record is short
            return (
                f"{whole}; the last record is cut short by {record - rest:,} bytes: "
                f"truncate the file to {n * record:,} bytes"
            )
        other = self.other_format_hint()
        i, v = int(bad[0]), int(keys[bad[0]])
        if not other and 0 < v <= MAX_BINS and heads["counter"][i] > heads["counter"][i - 1]:
            return f"{name}: record {i} (byte {i * record:,}) has {lay.key} = {v} but record 0 has {k}; {fix}"
        return (
            f"{whole}, and where record {i} should start (byte {i * record:,}) the header reads {lay.key} = {v:,}, "
            f"not {k}: the file does not look like a {lay.format} file{other or ' (do not truncate it)'}"
        )

    def nonfinite(self) -> np.ndarray:
        """(n_records,) bool: records whose payload holds a NaN or inf sample."""
        per = max(1, NONFINITE_SCAN_BYTES // self.record)
        out = np.zeros(self.n_records, bool)
        for lo in range(0, self.n_records, per):
            count = min(per, self.n_records - lo)
            out[lo : lo + count] = ~np.isfinite(self.payload(lo, count)).all(axis=1)
        return out

    def payload(self, first: int, count: int) -> np.ndarray:
        """float32 payloads of records ``[first, first + count)`` as (count, n_float)."""
        n_float = (self.record - self.header.itemsize) // 4
        with open(self.path, "rb") as f:
            f.seek(first * self.record)
            raw = np.fromfile(f, dtype=np.uint8, count=count * self.record)
        if raw.size != count * self.record:
            raise FormatError(
                f"{self.path.name} ended early at record {first + raw.size // self.record}; the file changed after probe"
            )
        return raw.reshape(count, self.record)[:, self.header.itemsize :].copy().view("<f4").reshape(count, n_float)


def _i_then_q(payload: np.ndarray, n_bins: int) -> np.ndarray:
    """(n, 2 bins) float32 I[bins] | Q[bins] as (n, bins) complex64 (no arithmetic: inf stays inf, no warnings)."""
    out = np.empty((payload.shape[0], n_bins), np.complex64)
    out.real, out.imag = payload[:, :n_bins], payload[:, n_bins:]
    return out


def _check_constant(
    headers: np.ndarray, field: str, path: Path, fix: str, hint: Callable[[], str] | None = None
) -> None:
    """Refuse a header ``field`` that changes; ``hint()`` (costly: it may scan the file) adds to the message."""
    vals = headers[field]
    same = vals == vals[0]
    if vals.dtype.kind == "f":
        same |= np.isnan(vals) & np.isnan(vals[0])  # NaN everywhere is one value (refused by name elsewhere)
    bad = np.flatnonzero(~same)
    if bad.size:
        i = int(bad[0])
        raise FormatError(
            f"{path.name}: record {i} has {field} {_plain(vals[i])} but record 0 has {_plain(vals[0])}; {fix}"
            f"{hint() if hint else ''}"
        )


def _check_finite_header(headers: np.ndarray, fields: tuple[str, ...], path: Path) -> None:
    for field in fields:
        bad = np.flatnonzero(~np.isfinite(headers[field]))
        if bad.size:
            i = int(bad[0])
            raise FormatError(
                f"{path.name}: record {i} has {field} = {_plain(headers[field][i])} in its header; "
                f"a baseband-iq header value must be a finite number (the record is damaged or this is not an X4 baseband-iq file"
                f"{'' if field == 'sampling_hz' else f'; options.{field} overrides it'})"
            )


class _XethruReader:
    format: ClassVar[str]
    options_valid: ClassVar[tuple[str, ...]]
    layout: ClassVar[_Layout]

    def __init__(self, capture, base_dir: Path, radars=None):
        self.capture = capture
        self.path = Path(base_dir) / capture.path
        self.options = dict(capture.options or {})
        self.radar = capture.radar or (radars[0].name if radars else "x4")
        self._file: _RecordFile | None = None
        self._counters: np.ndarray | None = None

    def sources(self) -> list[Path]:
        side = sidecar_path(self.path)
        return [self.path] + ([side] if side.is_file() else [])

    def _check_path_and_options(self) -> None:
        if self.path.is_dir():  # before the options: a folder is the first thing to fix
            raise FormatError(_folder_message(self.path, self.capture.path, self.layout))
        unknown = sorted(set(self.options) - set(self.options_valid))
        if unknown:
            raise FormatError(
                f"{self.format} capture {self.capture.path!r}: unknown option(s) {unknown!r}; valid: {', '.join(self.options_valid)}"
            )

    def _fps(self) -> float:
        if "fps" in self.options:
            return _positive("options.fps", self.options["fps"], self.path)
        fps = read_sidecar_fps(self.path)
        if fps is None:
            raise FormatError(
                f"{self.path.name}: options.fps is required (X4 files do not hold the frame rate); "
                f"add e.g. 'fps: 17' to the capture's options"
            )
        return _positive(f"{sidecar_path(self.path).name} fps_hz", fps, self.path)

    def _part(
        self, counters: np.ndarray, n_bins: int, fps: float, ro: float, bl: float, fc: float, extra: dict
    ) -> UwbPart:
        self._counters = np.asarray(counters, np.int64)
        grid, valid = counter_grid(self._counters, self.path)
        self._bad = self._file.nonfinite()
        stats = {"dropped_frames": int(grid.size - self._counters.size), "records": int(self._counters.size)}
        if self._bad.any():
            rows = self._counters[self._bad] - self._counters[0]
            grid[rows], valid[rows] = -1, False
            stats["nonfinite_frames"] = int(self._bad.sum())
            extra = {**extra, "nonfinite_frames_warning": self._nonfinite_note(stats["nonfinite_frames"])}
        return UwbPart(
            radar=self.radar,
            n_slow_time=grid.size,
            n_range_bin=n_bins,
            fps_hz=fps,
            range_offset_m=ro,
            bin_length_m=bl,
            carrier_hz=fc,
            frame_counter=grid,
            frame_valid=valid,
            extra_attrs=extra,
            stats=stats,
        )

    def _nonfinite_note(self, count: int) -> str:
        i = int(np.argmax(self._bad))
        return (
            f"capture {self.capture.path!r}: {count} of {self._counters.size} frames hold NaN/inf samples (first: "
            f"record {i}, frame counter {int(self._counters[i])}); they are stored as dropped frames "
            f"(NaN, frame_valid false, frame_counter -1)"
        )

    def read(self, part: UwbPart, start: int, stop: int) -> np.ndarray:
        """Rows ``[start, stop)`` of the counter grid as complex64 (slow_time, range_bin), NaN where dropped."""
        if self._counters is None:
            self.probe()
        if not 0 <= start <= stop <= part.n_slow_time:
            raise ValueError(f"slow_time [{start}, {stop}) is outside [0, {part.n_slow_time}) of {self.path.name}")
        c0 = int(self._counters[0])
        lo, hi = np.searchsorted(self._counters, [c0 + start, c0 + stop])
        out = np.full((stop - start, part.n_range_bin), np.nan + 1j * np.nan, np.complex64)
        if hi > lo:
            rows = self._decode(self._file.payload(int(lo), int(hi - lo)), part.n_range_bin)
            rows[self._bad[lo:hi]] = np.nan + 1j * np.nan  # a frame with any NaN/inf sample is a dropped frame
            out[self._counters[lo:hi] - c0 - start] = rows
        return out


@register
class XethruDatafloatReader(_XethruReader):
    """Reader of one ``xethru_datafloat_*.dat`` file (see the module docstring)."""

    format: ClassVar[str] = "xethru-datafloat"
    options_valid = DATAFLOAT_OPTIONS
    layout = DATAFLOAT

    def probe(self) -> list[UwbPart]:
        self._check_path_and_options()
        fps = self._fps()
        baseband = self.options.get("baseband", True)
        if not isinstance(baseband, bool):
            raise FormatError(
                f"{self.path.name}: options.baseband = {baseband!r}; give true (down-converted I|Q frames) or false (RF)"
            )
        self._baseband = baseband
        rf = _RecordFile(self.path, DATAFLOAT)
        n = int(rf.first["n"])
        self._check_length(rf, n, baseband)
        fix = "a datafloat file holds frames of one length; split it"
        headers = rf.records(n, fix)
        _check_constant(headers, "n", self.path, fix, rf.other_format_hint)
        self._file = rf
        n_bins = n // 2 if baseband else n
        opts = self.options
        return [
            self._part(
                headers["counter"],
                n_bins,
                fps,
                _finite("options.range_offset_m", opts.get("range_offset_m", X4_RANGE_OFFSET_M), self.path),
                _positive("options.bin_length_m", opts.get("bin_length_m", X4_BIN_LENGTH_M), self.path),
                _positive("options.carrier_hz", opts.get("carrier_hz", X4_CARRIER_HZ), self.path),
                {"baseband": baseband, "content_id": int(rf.first["content_id"])},
            )
        ]

    def _check_length(self, rf: _RecordFile, n: int, baseband: bool) -> None:
        name = self.path.name
        if n == 0 or n > MAX_BINS:
            raise FormatError(
                f"{name}: record 0 holds N = {n} floats; a datafloat record holds 1..{MAX_BINS} floats"
                f"{rf.absurd_hint(n)}"
            )
        if baseband and n % 2:
            raise FormatError(
                f"{name}: record 0 holds N = {n} floats; a baseband frame holds 2 x bins (I then Q)"
                f" - set options.baseband: false for RF frames"
            )
        if baseband and n // 2 > X4_MAX_BASEBAND_BINS:
            how = "is true" if "baseband" in self.options else "defaults to true"
            raise FormatError(
                f"{name}: record 0 holds N = {n} floats, {n // 2} complex bins if read as baseband I|Q "
                f"(options.baseband {how}), but X4 baseband frames hold at most {X4_MAX_BASEBAND_BINS} bins "
                f"(1536 RF bins decimated by 8): these are RF frames; add options: {{baseband: false}} to the capture"
            )

    def _decode(self, payload: np.ndarray, n_bins: int) -> np.ndarray:
        if self._baseband:
            return _i_then_q(payload, n_bins)
        return payload.astype(np.complex64)


@register
class XethruBasebandIqReader(_XethruReader):
    """Reader of one ``xethru_baseband_iq_*.dat`` file (see the module docstring)."""

    format: ClassVar[str] = "xethru-baseband-iq"
    options_valid = BASEBAND_OPTIONS
    layout = BASEBAND_IQ

    def probe(self) -> list[UwbPart]:
        self._check_path_and_options()
        fps = self._fps()
        rf = _RecordFile(self.path, BASEBAND_IQ)
        n = int(rf.first["n_bins"])
        if n == 0 or n > MAX_BINS:
            raise FormatError(
                f"{self.path.name}: record 0 has n_bins = {n}; a baseband-iq record holds 1..{MAX_BINS} bins"
                f"{rf.absurd_hint(n)}"
            )
        fix = "the X4 settings changed mid-recording; split the file there"
        headers = rf.records(n, fix)
        opts = self.options
        fields = ("bin_length_m", "sampling_hz", "carrier_hz", "range_offset_m")
        _check_constant(headers, "n_bins", self.path, fix, rf.other_format_hint)
        _check_finite_header(headers, tuple(f for f in fields if f not in opts), self.path)
        for field in ("bin_length_m", "carrier_hz", "range_offset_m"):
            _check_constant(headers, field, self.path, fix)
        self._file = rf
        h = headers[0]
        return [
            self._part(
                headers["counter"],
                n,
                fps,
                _finite("range_offset_m", opts.get("range_offset_m", float(h["range_offset_m"])), self.path),
                _positive("bin_length_m", opts.get("bin_length_m", float(h["bin_length_m"])), self.path),
                _positive("carrier_hz", opts.get("carrier_hz", float(h["carrier_hz"])), self.path),
                {"sampling_hz": float(h["sampling_hz"])},
            )
        ]

    def _decode(self, payload: np.ndarray, n_bins: int) -> np.ndarray:
        return _i_then_q(payload, n_bins)


def _frames_counters(frames: np.ndarray, frame_counter: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    frames = np.asarray(frames)
    counters = np.asarray(frame_counter)
    if frames.ndim != 2 or counters.shape != (frames.shape[0],):
        raise ValueError(
            f"frames must be (n, bins) with one counter per frame; got {frames.shape!r} and {counters.shape!r}"
        )
    if counters.size == 0:
        raise ValueError("no frames to write")
    if counters.min() < 0 or counters.max() > 2**32 - 1 or np.any(np.diff(counters.astype(np.int64)) <= 0):
        raise ValueError("frame_counter must be strictly increasing uint32 values (dropped frames are gaps)")
    return frames, counters.astype("<u4")


def write_xethru_datafloat(path: Path, frames: np.ndarray, *, frame_counter: np.ndarray, baseband: bool = True) -> Path:
    """Write ``xethru_datafloat`` records (content_id 0) as the XeThru DataRecorder does.

    Parameters
    ----------
    path : Path
        The ``.dat`` file (parent folders are created).
    frames : ndarray (n, bins)
        Complex baseband frames (``baseband=True``: stored as I[bins] then
        Q[bins]) or real RF frames (``baseband=False``), float32 on disk.
    frame_counter : ndarray (n,) int
        Strictly increasing counters; dropped frames are simply absent.
    """
    frames, counters = _frames_counters(frames, frame_counter)
    if baseband:
        payload = np.concatenate([frames.real, frames.imag], axis=1)
    else:
        if np.iscomplexobj(frames) and np.any(frames.imag != 0):
            raise ValueError("RF frames (baseband=False) are real; got complex values")
        payload = np.real(frames)
    n, width = payload.shape
    rec = np.zeros(n, dtype=[("h", DATAFLOAT_HEADER), ("p", "<f4", (width,))])
    rec["h"]["counter"] = counters
    rec["h"]["n"] = width
    rec["p"] = payload
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec.tofile(path)
    return path


def write_xethru_baseband_iq(
    path: Path,
    frames: np.ndarray,
    *,
    frame_counter: np.ndarray,
    fps_hz: float,
    range_offset_m: float,
    bin_length_m: float,
    carrier_hz: float,
) -> Path:
    """Write ``xethru_baseband_iq`` records (24-byte header, I[bins], Q[bins]) plus the fps sidecar.

    The header's sampling frequency is the chip's fast-time rate implied by
    the bin length, ``c / (2 bin_length_m)``; ``fps_hz`` goes to the
    ``<stem>.json`` sidecar (no vendor field holds it).
    """
    frames, counters = _frames_counters(frames, frame_counter)
    for name, v in (("fps_hz", fps_hz), ("bin_length_m", bin_length_m), ("carrier_hz", carrier_hz)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"write_xethru_baseband_iq: {name} = {v!r} must be positive and finite")
    n, bins = frames.shape
    rec = np.zeros(n, dtype=[("h", BASEBAND_HEADER), ("i", "<f4", (bins,)), ("q", "<f4", (bins,))])
    h = rec["h"]
    h["counter"] = counters
    h["n_bins"] = bins
    h["bin_length_m"] = bin_length_m
    h["sampling_hz"] = C / (2 * bin_length_m)
    h["carrier_hz"] = carrier_hz
    h["range_offset_m"] = range_offset_m
    rec["i"] = frames.real
    rec["q"] = frames.imag
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec.tofile(path)
    sidecar_path(path).write_text(
        json.dumps({"fps_hz": float(fps_hz), "written_by": "radarflow write_xethru_baseband_iq"})
    )
    return path


__all__ = [
    "XethruBasebandIqReader",
    "XethruDatafloatReader",
    "counter_grid",
    "read_sidecar_fps",
    "sidecar_path",
    "write_xethru_baseband_iq",
    "write_xethru_datafloat",
]
