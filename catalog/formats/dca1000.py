"""TI single-chip sensors + DCA1000EVM raw captures (manifest format ``ti-dca1000``): reader and writer.

Byte layouts (``reference/raw-formats.md`` section 1, every fact there cites
TI's ``rawDataReader.m`` / ``readDCA1000*.m`` / ``recorddatarecv.cpp``):

* The ADC stream is little-endian int16 (two's complement), frames back to
  back, ``bytes_per_frame = N_s * N_rx * chirps_per_frame * (4 complex | 2 real)``.
  Chirps are loop-major (``[loop0: chirp start..end][loop1: ...]``); with the
  advanced frame config bursts are slowest (see :mod:`.ti_json`).
* 2 LVDS lanes (xWR16xx/18xx/68xx, ``chInterleave = 1``): a chirp is RX-major;
  complex samples come in int16 groups ``[I(2n), I(2n+1), Q(2n), Q(2n+1)]``
  (TI ``dp_reshape2LaneLVDS``); real samples are plain int16 per RX.
* 4 LVDS lanes (xWR12xx/14xx/22xx, ``chInterleave = 0``): a chirp is
  sample-major with RX fastest; complex groups ``[I_rx0..I_rx3, Q_rx0..Q_rx3]``
  (TI ``dp_reshape4LaneLVDS``); real groups are one sample per RX.  The lanes
  carry the 4 RX, so 4-lane captures need 4 enabled RX.
* ``iq_swap`` (``rlDevDataFmtCfg_t.iqSwapSel = 1``): the first pair/half of
  each group is Q and the second I.
* Files: ``<name>_Raw_0.bin``, ``_Raw_1.bin``, ... concatenated in order (the
  writer splits at multiples of 1456 bytes, not at frames) or one ``adc_data.bin``.
* Packet-headered variant (TI POST_PROCESSING build with
  ``sequenceNumberEnable = 1``): each packet is a 14-byte header
  ``u32 seq | u32 payload_len | u48 byte_count`` then the payload, where
  ``byte_count`` is where the payload starts in the ADC stream.  A 10-byte
  header (the UDP header ``u32 seq | u48 byte_count``, fixed 1456-byte
  payloads but the last) is read too.  Gaps in the byte count are dropped
  packets: they are zero-filled, counted in ``part.stats["dropped_packets"]``
  (and a ``dropped_packets_warning`` note) and every frame they touch gets
  ``frame_valid = False``.  A packet repeated byte for byte is skipped
  (``stats["duplicate_packets"]``); two different packets for the same bytes
  are refused.
* RX: the stream holds the enabled RX only (``rxChannelEn`` bits, ascending);
  ``extra_attrs["rx_channels"]`` gives their element-table RX indices.
* The reader implements the two layouts above only: ``chInterleave``, when the
  mmwave.json states it, must match the lane count; ``transferFmtPkt0`` must be
  ``0x1`` (ADC only); setup.json ``lvdsMode`` / ``dataFormatMode`` must agree
  with mmwave.json ``laneEn`` / ``b2AdcBits`` (option ``lanes`` settles lanes).
* ``numFrames = 0`` (infinite capture, stopped by hand): a headerless file
  that ends mid-frame is read to its last whole frame, with a
  ``truncated_frame_warning`` note.  Notes whose key ends in ``_warning`` are
  printed by ``radarflow ingest``.

Readers return ``I + jQ`` as complex64 in ADC counts, which is the SPEC
section 1 sign (a positive delay gives a positive beat frequency).  Real
captures come back with a zero imaginary part.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from radarflow.catalog.formats import register
from radarflow.catalog.formats.base import (
    ChirpParams,
    FmcwPart,
    FormatError,
    byte_order_note,
    capture_options,
    capture_radar,
)
from radarflow.catalog.formats.ti_json import (
    Chirp,
    DeviceConfig,
    FrameConfig,
    MmwaveConfig,
    Profile,
    SetupConfig,
    read_mmwave_json,
    read_setup_json,
    tx_config_table,
    write_mmwave_json,
    write_setup_json,
)
from radarflow.schemas.conventions import element_table

PAYLOAD_BYTES = 1456
"""DCA1000 ``PAYLOAD_BYTES_PER_PACKET``."""
HEADER_BYTES = (14, 10)
OPTIONS = ("mmwave_json", "setup_json", "iq_swap", "lanes", "headered")
_RAW_RE = re.compile(r"^(?P<prefix>.*)_Raw_(?P<n>\d+)\.bin$")
_DEVICE_NAMES = {"ti-awr1843boost": "awr1843", "ti-awr2243boost": "awr2243"}
_DEFAULT_LANES = {"ti-awr1843boost": 2, "ti-awr2243boost": 4}


# --------------------------------------------------------------------------- sample layout


@dataclass(frozen=True)
class Layout:
    """Sample layout of one frame: ``(burst, loop, chirp)`` chirps of ``n_rx`` x ``n_sample``."""

    n_burst: int
    n_loop: int
    n_chirp: int
    n_rx: int
    n_sample: int
    lanes: int
    complex_output: bool
    iq_swap: bool

    @property
    def frame_int16(self) -> int:
        return self.n_burst * self.n_loop * self.n_chirp * self.n_rx * self.n_sample * (2 if self.complex_output else 1)

    @property
    def frame_bytes(self) -> int:
        return 2 * self.frame_int16

    def describe(self) -> str:
        chirps = self.n_burst * self.n_loop * self.n_chirp
        return (
            f"{self.n_rx} rx x {chirps} chirps x {self.n_sample} samples x "
            f"{4 if self.complex_output else 2} B"
        )


def decode(raw: np.ndarray, lay: Layout) -> np.ndarray:
    """int16 frames ``(frames * frame_int16,)`` -> complex64 ``(tx_config, frames, loop, rx, sample)``.

    Parameters
    ----------
    raw : ndarray of int16
        Whole frames of the ADC stream.
    lay : Layout
        The frame's layout (lanes, complex/real, IQ swap).

    Returns
    -------
    ndarray, complex64, (n_burst * n_chirp, frames, n_loop, n_rx, n_sample)
        ``I + jQ`` in ADC counts (SPEC section 1 sign).
    """
    nb, nl, nc, nr, ns = lay.n_burst, lay.n_loop, lay.n_chirp, lay.n_rx, lay.n_sample
    nf = raw.size // lay.frame_int16
    head = (nf, nb, nl, nc)
    out = np.empty((nb, nc, nf, nl, nr, ns), np.complex64)
    order6 = (1, 3, 0, 2, 4, 5)  # (frame, burst, loop, chirp, rx, s) -> (burst, chirp, frame, loop, rx, s)
    first, second = (1, 0) if lay.iq_swap else (0, 1)
    if lay.complex_output and lay.lanes == 2:
        g = raw.reshape(*head, nr, ns // 2, 2, 2)  # (..., rx, pair-group, I|Q, even|odd)
        order = (*order6, 6)
        out.real.reshape(nb, nc, nf, nl, nr, ns // 2, 2)[...] = g[..., first, :].transpose(order)
        out.imag.reshape(nb, nc, nf, nl, nr, ns // 2, 2)[...] = g[..., second, :].transpose(order)
    elif lay.complex_output:
        g = raw.reshape(*head, ns, 2, nr)  # (..., sample, I|Q, rx)
        order = (1, 3, 0, 2, 5, 4)
        out.real[...] = g[..., first, :].transpose(order)
        out.imag[...] = g[..., second, :].transpose(order)
    elif lay.lanes == 2:
        out.real[...] = raw.reshape(*head, nr, ns).transpose(order6)
        out.imag[...] = 0
    else:
        out.real[...] = raw.reshape(*head, ns, nr).transpose(1, 3, 0, 2, 5, 4)
        out.imag[...] = 0
    return out.reshape(nb * nc, nf, nl, nr, ns)


def encode(iq: np.ndarray, lay: Layout) -> np.ndarray:
    """Inverse of :func:`decode`: ``(tx_config, frames, loop, rx, sample)`` -> int16 stream (rounded, clipped)."""
    nb, nl, nc, nr, ns = lay.n_burst, lay.n_loop, lay.n_chirp, lay.n_rx, lay.n_sample
    nf = iq.shape[1]
    x = np.asarray(iq).reshape(nb, nc, nf, nl, nr, ns).transpose(2, 0, 3, 1, 4, 5)  # (frame, burst, loop, chirp, rx, s)
    re_ = _to_int16(x.real)
    im_ = _to_int16(x.imag)
    first, second = (im_, re_) if lay.iq_swap else (re_, im_)
    if lay.complex_output and lay.lanes == 2:
        g = np.empty((nf, nb, nl, nc, nr, ns // 2, 2, 2), np.int16)
        g[..., 0, :] = first.reshape(nf, nb, nl, nc, nr, ns // 2, 2)
        g[..., 1, :] = second.reshape(nf, nb, nl, nc, nr, ns // 2, 2)
    elif lay.complex_output:
        g = np.empty((nf, nb, nl, nc, ns, 2, nr), np.int16)
        g[..., 0, :] = np.swapaxes(first, -1, -2)
        g[..., 1, :] = np.swapaxes(second, -1, -2)
    elif lay.lanes == 2:
        g = re_
    else:
        g = np.swapaxes(re_, -1, -2)
    return np.ascontiguousarray(g).reshape(-1)


def _to_int16(x: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(x), -32768, 32767).astype(np.int16)


# --------------------------------------------------------------------------- byte streams


class _Stream:
    """The logical ADC byte stream of a capture: headerless split files or headered packets.

    ``segments`` rows are ``(stream_offset, length, file_index, file_offset)``
    sorted by stream offset; bytes no segment covers are zero (dropped
    packets).  Consecutive segments that are back to back in the stream, equal
    in length and evenly spaced in one file (a run of packets) are merged into
    one *run* ``(stream_offset, n, length, file_index, file_offset, file_stride)``
    so that a read is one ``readinto`` and one strided copy per run.
    """

    def __init__(self, files: list[Path], segments: np.ndarray, size: int):
        self.files = files
        self.segments = segments
        self.size = size
        seg = segments
        if len(seg) > 1:
            off, ln, fi, fo = seg.T
            stride = fo[1:] - fo[:-1]
            join = (fi[1:] == fi[:-1]) & (off[1:] == off[:-1] + ln[:-1]) & (ln[1:] == ln[:-1]) & (stride > 0)
            join[1:] &= ~(join[:-1] & (stride[1:] != stride[:-1]))  # one stride per run
            starts = np.concatenate([[0], np.nonzero(~join)[0] + 1])
        else:
            starts = np.arange(len(seg))
        counts = np.diff(np.concatenate([starts, [len(seg)]]))
        strides = np.where(counts > 1, seg[np.minimum(starts + 1, len(seg) - 1), 3] - seg[starts, 3], seg[starts, 1])
        self.runs = np.stack([seg[starts, 0], counts, seg[starts, 1], seg[starts, 2], seg[starts, 3], strides], 1).astype(np.int64)

    def gaps(self) -> list[tuple[int, int]]:
        """Stream intervals ``[lo, hi)`` that no segment covers (dropped packets)."""
        off, ln = self.segments[:, 0], self.segments[:, 1]
        if not len(off):
            return [(0, self.size)] if self.size else []
        reach = np.maximum.accumulate(off + ln)
        lo = np.concatenate([[0], reach[:-1]])
        idx = np.nonzero(off > lo)[0]
        out = [(int(lo[i]), int(off[i])) for i in idx]
        if reach[-1] < self.size:
            out.append((int(reach[-1]), self.size))
        return out

    def read(self, lo: int, hi: int) -> np.ndarray:
        """Stream bytes ``[lo, hi)`` as int16 (zeros in gaps); reads only those bytes."""
        buf = np.zeros((hi - lo) // 2, np.int16)
        view = buf.view(np.uint8)
        runs = self.runs
        run_end = runs[:, 0] + runs[:, 1] * runs[:, 2]
        i0 = int(np.searchsorted(run_end, lo, side="right"))
        i1 = int(np.searchsorted(runs[:, 0], hi, side="left"))
        handles: dict[int, Any] = {}
        try:
            for off, n, ln, fi, fo, stride in runs[i0:i1].tolist():
                p0 = max(0, (lo - off) // ln)
                p1 = min(n, -(-(hi - off) // ln))
                if p0 >= p1:
                    continue
                fh = handles.get(fi) or handles.setdefault(fi, open(self.files[fi], "rb"))
                fh.seek(fo + p0 * stride)
                k = p1 - p0
                if stride == ln or k == 1:
                    a, b = max(lo, off + p0 * ln), min(hi, off + p1 * ln)
                    fh.seek(fo + p0 * stride + (a - off - p0 * ln))
                    fh.readinto(memoryview(view)[a - lo : b - lo])
                    continue
                raw = np.empty(k * stride, np.uint8)
                fh.readinto(memoryview(raw)[: (k - 1) * stride + ln])
                payload = raw.reshape(k, stride)[:, :ln].reshape(-1)
                s0 = off + p0 * ln
                a, b = max(lo, s0), min(hi, s0 + k * ln)
                view[a - lo : b - lo] = payload[a - s0 : b - s0]
        finally:
            for fh in handles.values():
                fh.close()
        return buf


def _headerless_stream(files: list[Path]) -> _Stream:
    sizes = [f.stat().st_size for f in files]
    offs = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    seg = np.array([[offs[i], sizes[i], i, 0] for i in range(len(files))], np.int64).reshape(-1, 4)
    return _Stream(files, seg, int(sum(sizes)))


def detect_header(first: bytes, second: bytes | None = None) -> int:
    """Header size of a packet-headered capture from its first bytes: 14, 10, or 0 (headerless).

    The FPGA numbers packets from 1 and counts payload bytes, so a full packet
    ``seq`` starts at ``byte_count == (seq - 1) * 1456`` even when earlier
    packets were lost.  14: ``u32 seq | u32 len (1..1456) | u48 byte_count``
    (raw-formats.md 1.2: a clean file starts ``01 00 00 00 b0 05 00 00 00 ...``).
    10: ``u32 seq | u48 byte_count`` and the next packet, at byte 1466, obeys
    the same rule with a larger ``seq``.

    Examples
    --------
    >>> import struct
    >>> detect_header(struct.pack("<II", 1, 1456) + bytes(6))
    14
    >>> detect_header(bytes(14))
    0
    """
    def ok(seq: int, bc: int) -> bool:
        return seq >= 1 and bc == (seq - 1) * PAYLOAD_BYTES

    if len(first) >= 14:
        seq, ln = (int(v) for v in np.frombuffer(first[:8], "<u4"))
        if 0 < ln <= PAYLOAD_BYTES and ok(seq, int.from_bytes(first[8:14], "little")):
            return 14
    if len(first) >= 10 and second is not None and len(second) >= 10:
        seq, bc = int.from_bytes(first[:4], "little"), int.from_bytes(first[4:10], "little")
        seq2, bc2 = int.from_bytes(second[:4], "little"), int.from_bytes(second[4:10], "little")
        if ok(seq, bc) and seq2 > seq and ok(seq2, bc2):
            return 10
    return 0


def _packet_table(path: Path, fi: int, hdr: int) -> np.ndarray:
    """Rows ``(byte_count, payload_len, file_index, payload_file_offset, seq)`` of every packet of ``path``."""
    size = path.stat().st_size
    rows = []
    with open(path, "rb") as fh:
        if hdr == 14:
            pos = 0
            block = 1 << 16  # packets per header scan block
            stride = hdr + PAYLOAD_BYTES
            while pos < size:
                fh.seek(pos)
                n_full = min(block, (size - pos) // stride)
                if n_full:
                    b = np.frombuffer(fh.read(n_full * stride), np.uint8).reshape(n_full, stride)
                    seq = b[:, 0:4].copy().view("<u4")[:, 0]
                    ln = b[:, 4:8].copy().view("<u4")[:, 0]
                    bc = np.zeros((n_full, 8), np.uint8)
                    bc[:, :6] = b[:, 8:14]
                    bc = bc.view("<u8")[:, 0]
                    full = ln == PAYLOAD_BYTES
                    n_ok = n_full if full.all() else int(np.argmin(full))
                    if n_ok:
                        offs = pos + np.arange(n_ok, dtype=np.int64) * stride + hdr
                        rows.append(np.stack([bc[:n_ok].astype(np.int64), ln[:n_ok].astype(np.int64),
                                              np.full(n_ok, fi), offs, seq[:n_ok].astype(np.int64)], 1))
                        pos += n_ok * stride
                        if n_ok == n_full:
                            continue
                # one packet with a short payload (normally the last one)
                fh.seek(pos)
                h = fh.read(14)
                if len(h) < 14:
                    raise FormatError(f"capture {path.name!r}: {size - pos} trailing bytes at offset {pos} are not a whole packet header (14 B); the file is truncated")
                seq1, ln1 = (int(v) for v in np.frombuffer(h[:8], "<u4"))
                bc1 = int.from_bytes(h[8:14], "little")
                if ln1 == 0 or ln1 > PAYLOAD_BYTES or pos + 14 + ln1 > size:
                    raise FormatError(
                        f"capture {path.name!r}: packet at offset {pos} says payload_len {ln1!r}; "
                        f"valid 1..{PAYLOAD_BYTES} within the file ({size} B); the file is truncated or not headered"
                    )
                rows.append(np.array([[bc1, ln1, fi, pos + 14, seq1]], np.int64))
                pos += 14 + ln1
        else:
            stride = hdr + PAYLOAD_BYTES
            n = math.ceil(size / stride)
            b = np.frombuffer(fh.read(), np.uint8)
            starts = np.arange(n, dtype=np.int64) * stride
            last = size - starts[-1] - hdr
            if last <= 0:
                raise FormatError(f"capture {path.name!r}: the last packet at offset {starts[-1]} has no payload; the file is truncated")
            h = np.zeros((n, 8), np.uint8)
            idx = starts[:, None] + np.arange(10)
            hb = b[idx]
            seq = hb[:, :4].copy().view("<u4")[:, 0].astype(np.int64)
            h[:, :6] = hb[:, 4:10]
            bc = h.view("<u8")[:, 0].astype(np.int64)
            ln = np.full(n, PAYLOAD_BYTES, np.int64)
            ln[-1] = last
            rows.append(np.stack([bc, ln, np.full(n, fi), starts + hdr, seq], 1))
    return np.concatenate(rows) if rows else np.zeros((0, 5), np.int64)


def _headered_stream(files: list[Path], hdr: int, expected: int | None) -> tuple[_Stream, int, int]:
    """Stream of a packet-headered capture, its dropped and its (skipped) duplicated packet counts."""
    tab = np.concatenate([_packet_table(f, i, hdr) for i, f in enumerate(files)])
    if not len(tab):
        raise FormatError(f"capture {files[0].name!r} holds no packets")
    tab = tab[np.argsort(tab[:, 0], kind="stable")]
    tab, duplicates = _skip_duplicates(tab, files)
    ends = tab[:, 0] + tab[:, 1]
    overlap = np.nonzero(tab[1:, 0] < np.maximum.accumulate(ends)[:-1])[0]
    if len(overlap):
        r, q = tab[overlap[0] + 1], tab[overlap[0]]
        raise FormatError(
            f"capture {files[int(r[2])].name!r}: packet seq {int(r[4])} (byte_count {int(r[0])}, {int(r[1])} B) overlaps "
            f"packet seq {int(q[4])} (byte_count {int(q[0])}) with different bytes, so the header byte counts are corrupt "
            "or two recordings were mixed: re-copy the capture from the recording PC, or cut the conflicting packets out"
        )
    size = int(ends.max()) if expected is None else int(expected)
    if size < ends.max():
        raise FormatError(
            f"capture {files[-1].name!r}: packets reach stream byte {int(ends.max())} but the mmwave.json frames "
            f"hold {size} bytes; the capture is oversized, check numFrames"
        )
    stream = _Stream(files, tab[:, :4].copy(), size)
    dropped = sum(math.ceil((hi - lo) / PAYLOAD_BYTES) for lo, hi in stream.gaps())
    return stream, dropped, duplicates


def _skip_duplicates(tab: np.ndarray, files: list[Path]) -> tuple[np.ndarray, int]:
    """Drop packets identical to the one before them (same seq, byte count, length and payload)."""
    same = np.nonzero((tab[1:, 0] == tab[:-1, 0]) & (tab[1:, 1] == tab[:-1, 1]) & (tab[1:, 4] == tab[:-1, 4]))[0] + 1
    drop = [i for i in same if _payload(tab[i], files) == _payload(tab[i - 1], files)]
    return (np.delete(tab, drop, axis=0), len(drop)) if drop else (tab, 0)


def _payload(row: np.ndarray, files: list[Path]) -> bytes:
    with open(files[int(row[2])], "rb") as fh:
        fh.seek(int(row[3]))
        return fh.read(int(row[1]))


# --------------------------------------------------------------------------- tx weights


def tx_weights_from_masks(masks: Sequence[int], model: str, file: Path) -> np.ndarray:
    """One row per tx_config: ones on the element-table TX of each enabled ``txEnable`` bit.

    Bit ``b`` is the device's ``TX<b>``; a bit whose TX is not in the model's
    2-D element table (the AWR2243BOOST's elevated TX1) is an error.
    """
    table = element_table(model)
    w = np.zeros((len(masks), table.n_tx), np.complex64)
    for c, m in enumerate(masks):
        if m == 0:
            raise FormatError(f"{file.name!r}: tx_config {c} enables no TX (txEnable 0x0); give each chirp a TX")
        for b in range(m.bit_length()):
            if m >> b & 1:
                name = f"TX{b}"
                if name not in table.tx_names:
                    raise FormatError(
                        f"{file.name!r}: tx_config {c} enables {name} (txEnable {hex(m)}), which model {model!r} "
                        f"does not have in its 2-D element table {table.tx_names}; disable it or pick the right model"
                    )
                w[c, table.tx_names.index(name)] = 1
    return w


# --------------------------------------------------------------------------- reader


def _only(folder: Path, pattern: str) -> Path | None:
    hits = sorted(folder.glob(pattern))
    return hits[0] if len(hits) == 1 else None


@dataclass(frozen=True)
class Discovery:
    """The files of one DCA1000 capture: ``.bin`` files in stream order, and its JSON sidecars (``None``: not found)."""

    files: list[Path]
    mmwave: Path | None
    setup: Path | None
    prefix: str


def discover(path: Path, *, setup: Path | None = None, mmwave: Path | None = None) -> Discovery:
    """Find a capture's ``.bin`` files and sidecars as ``ingest`` does (``manifest init`` uses it too).

    ``path`` is a ``.bin`` file or a folder.  A folder's capture is the first
    file its ``setup.json`` lists, else its single ``*_Raw_0.bin``, else its
    single ``*.bin``.  ``<prefix>_Raw_0.bin`` pulls in ``_Raw_1.bin``, ...
    The setup.json is ``setup``, ``<prefix>.setup.json`` or the folder's
    single ``*.setup.json``; the mmwave.json is ``mmwave``,
    ``<prefix>.mmwave.json``, the setup.json's ``configUsed`` (by file name)
    or the folder's single ``*.mmwave.json``.
    """
    if path.is_dir():
        folder = path
        setup = setup or _only(folder, "*.setup.json")
        first = None
        if setup is not None:
            cfg = read_setup_json(setup)
            if cfg.files:
                first = folder / Path(cfg.files[0].replace("\\", "/")).name
        first = first or _only(folder, "*_Raw_0.bin") or _only(folder, "*.bin")
        if first is None:
            raise FormatError(
                f"capture folder {str(path)!r} holds no single '*_Raw_0.bin' or '*.bin'; point path at the .bin file"
            )
    elif path.is_file():
        folder, first = path.parent, path
    else:
        raise FormatError(f"capture {str(path)!r} does not exist; give the DCA1000 .bin file or its folder")
    m = _RAW_RE.match(first.name)
    if m:
        prefix = m.group("prefix")
        if m.group("n") != "0":
            raise FormatError(f"capture {first.name!r} is not the first file; point path at {prefix}_Raw_0.bin")
        files, k = [], 0
        while (folder / f"{prefix}_Raw_{k}.bin").is_file():
            files.append(folder / f"{prefix}_Raw_{k}.bin")
            k += 1
        later = sorted(int(_RAW_RE.match(p.name).group("n")) for p in folder.glob(f"{prefix}_Raw_*.bin") if _RAW_RE.match(p.name))
        if later and later[-1] >= k:
            raise FormatError(f"capture {prefix}_Raw_{k}.bin is missing but {prefix}_Raw_{later[-1]}.bin exists; the split capture is incomplete")
    else:
        prefix, files = first.stem, [first]
        if not first.is_file():
            raise FormatError(f"capture {str(first)!r} does not exist; check setup.json capturedFiles")
    setup = setup or (folder / f"{prefix}.setup.json" if (folder / f"{prefix}.setup.json").is_file() else None)
    setup = setup or _only(folder, "*.setup.json")
    if mmwave is None and (folder / f"{prefix}.mmwave.json").is_file():
        mmwave = folder / f"{prefix}.mmwave.json"
    if mmwave is None and setup is not None:
        used = read_setup_json(setup).config_used
        if used and (folder / Path(used.replace("\\", "/")).name).is_file():
            mmwave = folder / Path(used.replace("\\", "/")).name
    return Discovery(files, mmwave or _only(folder, "*.mmwave.json"), setup, prefix)


_FORMAT_MODE_BITS = {1: 0, 2: 1, 3: 2}  # DCA1000Config.dataFormatMode -> rlAdcOutCfg_t b2AdcBits
_BITS = {0: 12, 1: 14, 2: 16}
_DEVICES_OF_MODEL = {"ti-awr1843boost": {"awr1843", "iwr1843", "xwr1843"}, "ti-awr2243boost": {"awr2243"}}


def _name(files: list[Path]) -> str:
    return files[0].name if len(files) == 1 else f"{files[0].name} + {len(files) - 1} more"


def _check_sample_format(dev: DeviceConfig, setup: SetupConfig | None, mmwave: Path) -> None:
    """16-bit ADC-only data, with setup.json's ``dataFormatMode`` agreeing with the mmwave.json bits."""
    if setup is not None and setup.data_format_mode is not None and _FORMAT_MODE_BITS[setup.data_format_mode] != dev.adc_bits:
        mode = setup.data_format_mode
        raise FormatError(
            f"{setup.path.name!r} DCA1000Config.dataFormatMode {mode!r} ({_BITS[_FORMAT_MODE_BITS[mode]]} bit) disagrees with "
            f"{mmwave.name!r} rlAdcOutCfg_t.fmt.b2AdcBits {dev.adc_bits!r} ({_BITS.get(dev.adc_bits, '?')} bit); "
            "fix the file that does not match the recording"
        )
    if setup is not None and setup.data_type is not None and (setup.data_type == "real") != (dev.adc_fmt == 0):
        raise FormatError(
            f"{setup.path.name!r} DCA1000Config.dataFormatConfig.dataPortConfig dataType {setup.data_type!r} disagrees with "
            f"{mmwave.name!r} rlAdcOutCfg_t.fmt.b2AdcOutFmt {dev.adc_fmt!r} ({'real' if dev.adc_fmt == 0 else 'complex'}); "
            "fix the file that does not match the recording"
        )
    if dev.adc_bits != 2:
        raise FormatError(f"{mmwave.name!r}: rlAdcOutCfg_t.fmt.b2AdcBits is {dev.adc_bits!r}; only 16-bit captures (2) are supported")
    if dev.adc_fmt not in (0, 1, 2):
        raise FormatError(f"{mmwave.name!r}: rlAdcOutCfg_t.fmt.b2AdcOutFmt is {dev.adc_fmt!r}; valid: 0 real, 1 complex1x, 2 complex2x")
    if dev.transfer_fmt_pkt0 != 1:
        raise FormatError(
            f"{mmwave.name!r}: rawDataCaptureConfig.rlDevDataPathCfg_t.transferFmtPkt0 is {hex(dev.transfer_fmt_pkt0)}; "
            "only ADC-only data (0x1) is supported (CP/CQ words would be read as samples): re-record with transferFmtPkt0 0x1"
        )


def _rx_channels(dev: DeviceConfig, mmwave: Path, model: str) -> list[int]:
    """Element-table RX index of each enabled RX, in ADC stream order (``rxChannelEn`` bit b = ``RX<b>``, ascending)."""
    names = element_table(model).rx_names
    bits = [b for b in range(dev.rx_mask.bit_length()) if dev.rx_mask >> b & 1]
    bad = [b for b in bits if f"RX{b}" not in names]
    if bad:
        raise FormatError(
            f"{mmwave.name!r}: rlChanCfg_t.rxChannelEn {hex(dev.rx_mask)} enables RX{bad[0]}, which model {model!r} "
            f"does not have ({', '.join(names)}); fix rxChannelEn"
        )
    return [names.index(f"RX{b}") for b in bits]


def _device_warning(setup: SetupConfig | None, model: str) -> str | None:
    """A note when setup.json's ``mmWaveDevice`` is not the manifest model's chip."""
    device = str(setup.device).strip().lower() if setup is not None and setup.device else ""
    if not device or device in _DEVICES_OF_MODEL[model]:
        return None
    return (
        f"{setup.path.name!r}: mmWaveDevice is {setup.device!r} but the manifest radar model is {model!r}; "
        f"the {model} antenna table was assumed, so element positions and angles are wrong unless the board "
        "has that layout: fix the radar's model in the manifest"
    )


@register
class Dca1000Reader:
    """Reader of one DCA1000 capture (``format: ti-dca1000``); see the module notes for the layouts."""

    format: ClassVar[str] = "ti-dca1000"

    def __init__(self, capture: Any, base_dir: str | Path, radars: Sequence[Any]):
        self.capture = capture
        self.base_dir = Path(base_dir)
        self.options = capture_options(capture, OPTIONS, "ti-dca1000")
        self.radar_index, self.model = capture_radar(capture, radars)
        if self.model not in _DEVICE_NAMES:
            raise FormatError(
                f"capture {capture.path!r}: radar model {self.model!r} is not a DCA1000 single-chip board; "
                f"valid: {', '.join(_DEVICE_NAMES)}"
            )
        self._files: tuple[list[Path], Path, Path | None] | None = None
        self._state: dict[str, Any] = {}

    # ---- discovery
    def _discover(self) -> tuple[list[Path], Path, Path | None]:
        if self._files is not None:
            return self._files
        setup_opt, mm_opt = self.options.get("setup_json"), self.options.get("mmwave_json")
        found = discover(
            self.base_dir / self.capture.path,
            setup=self.base_dir / setup_opt if setup_opt else None,
            mmwave=self.base_dir / mm_opt if mm_opt else None,
        )
        if found.mmwave is None:
            raise FormatError(
                f"capture {found.files[0].name!r}: no {found.prefix}.mmwave.json next to it; give option mmwave_json "
                "(the mmWave Studio config the capture used)"
            )
        self._files = (found.files, found.mmwave, found.setup)
        return self._files

    def sources(self) -> list[Path]:
        files, mmwave, setup = self._discover()
        return [*files, mmwave, *([setup] if setup else [])]

    # ---- probe
    def _config(self) -> tuple[MmwaveConfig, SetupConfig | None]:
        _, mmwave, setup = self._discover()
        cfg = read_mmwave_json(mmwave)
        return cfg, (read_setup_json(setup) if setup else None)

    def _lanes(self, dev: DeviceConfig, setup: SetupConfig | None, mmwave: Path) -> tuple[Any, str]:
        """The LVDS lane count and where it came from (option, setup.json, mmwave.json, model default)."""
        if self.options.get("lanes") is not None:
            return self.options["lanes"], "option lanes"
        json_lanes = dev.n_lanes if dev.lane_mask else None
        setup_lanes = {1: 4, 2: 2}[setup.lvds_mode] if setup is not None and setup.lvds_mode is not None else None
        if json_lanes is not None and setup_lanes is not None and json_lanes != setup_lanes:
            raise FormatError(
                f"{setup.path.name!r} DCA1000Config.lvdsMode {setup.lvds_mode!r} ({setup_lanes} lanes) disagrees with "
                f"{mmwave.name!r} rlDevLaneEnable_t.laneEn {hex(dev.lane_mask)} ({json_lanes} lanes); "
                "fix the file that is wrong, or give option lanes: 2 or 4"
            )
        if setup_lanes is not None:
            return setup_lanes, f"{setup.path.name!r} DCA1000Config.lvdsMode"
        if json_lanes is not None:
            return json_lanes, f"{mmwave.name!r} rlDevLaneEnable_t.laneEn {hex(dev.lane_mask)}"
        return _DEFAULT_LANES[self.model], f"the {self.model} default"

    def _layout(self, dev: DeviceConfig, setup: SetupConfig | None, mmwave: Path, n_sample: int) -> Layout:
        _check_sample_format(dev, setup, mmwave)
        lanes, src = self._lanes(dev, setup, mmwave)
        if lanes not in (2, 4):
            raise FormatError(f"capture lanes from {src} is {lanes!r}; valid: 2 (xWR16/18/68xx) or 4 (xWR12/14/22xx)")
        iq_swap = self.options.get("iq_swap", dev.iq_swap)
        if iq_swap not in (0, 1, True, False):
            raise FormatError(f"option iq_swap is {iq_swap!r}; valid: true or false")
        fr = dev.frame
        lay = Layout(fr.n_bursts, fr.n_loops, fr.n_chirps, dev.n_rx, n_sample, lanes, dev.adc_fmt != 0, bool(iq_swap))
        if lay.n_rx < 1:
            raise FormatError(f"{mmwave.name!r}: rlChanCfg_t.rxChannelEn {hex(dev.rx_mask)} enables no RX")
        if lanes == 4 and lay.n_rx != 4:
            raise FormatError(
                f"capture is 4-lane ({src}) but {mmwave.name!r} enables {lay.n_rx} RX (rxChannelEn {hex(dev.rx_mask)}); "
                "the 4 lanes carry 4 RX: enable 4 RX or set lanes: 2"
            )
        want = 1 if lanes == 2 else 0  # the two layouts TI's rawDataReader.m documents (module notes)
        if src != "option lanes" and dev.ch_interleave is not None and dev.ch_interleave != want:
            raise FormatError(
                f"{mmwave.name!r}: rlDevDataFmtCfg_t.chInterleave is {dev.ch_interleave!r} but the capture is {lanes}-lane "
                f"({src}); radarflow reads 2-lane captures non-interleaved (chInterleave 1) and 4-lane captures "
                f"interleaved (chInterleave 0) only: fix the JSON if it is wrong, else re-record with chInterleave {want}"
            )
        if lanes == 2 and lay.complex_output and n_sample % 2:
            raise FormatError(f"{mmwave.name!r}: numAdcSamples is {n_sample!r}; 2-lane complex captures need an even count")
        return lay

    def probe(self) -> list[FmcwPart]:
        files, mmwave, _ = self._discover()
        cfg, setup = self._config()
        if len(cfg.devices) != 1:
            raise FormatError(f"{mmwave.name!r} describes {len(cfg.devices)} devices; a DCA1000 capture has one (use ti-cascade)")
        dev = cfg.devices[0]
        tab = tx_config_table(dev, mmwave)
        lay = self._layout(dev, setup, mmwave, tab.profile.n_samples)
        rx_channels = _rx_channels(dev, mmwave, self.model)
        notes: dict[str, str] = {}
        hdr = self._header(files[0])
        stream, dropped, duplicates = self._stream(files, hdr, lay, dev.frame.n_frames, mmwave, notes)
        fbytes = lay.frame_bytes
        n_frame = stream.size // fbytes
        valid = np.ones(n_frame, bool)
        for lo, hi in stream.gaps():
            valid[lo // fbytes : (hi - 1) // fbytes + 1] = False
        if dropped:
            notes["dropped_packets_warning"] = (
                f"capture {_name(files)!r}: {dropped} packet(s) of {PAYLOAD_BYTES} B were lost and zero-filled; "
                f"{int((~valid).sum())} of {n_frame} frames touch them and are marked frame_valid false"
            )
        byte_order = byte_order_note(stream.read(0, min(stream.size, 1 << 16) // 2 * 2), _name(files))
        if byte_order:
            notes["byte_order_warning"] = byte_order
        device_note = _device_warning(setup, self.model)
        if device_note:
            notes["device_warning"] = device_note
        self._state = {"stream": stream, "layout": lay}
        masks = [ch.tx_enable for ch in tab.chirps]
        prof = tab.profile
        part = FmcwPart(
            radar=self.capture.radar,
            n_frame=n_frame,
            n_tx_config=dev.frame.n_tx_config,
            n_chirp=lay.n_loop,
            n_rx=lay.n_rx,
            n_sample=lay.n_sample,
            start_freq_hz=np.asarray(tab.start_freq_hz, float),
            slope_hz_per_s=prof.slope_hz_per_s,
            sample_rate_hz=prof.sample_rate_hz,
            adc_start_s=prof.adc_start_s,
            idle_s=prof.idle_s,
            ramp_end_s=prof.ramp_end_s,
            tx_weights=tx_weights_from_masks(masks, self.model, mmwave),
            tx_config_radar=np.full(dev.frame.n_tx_config, self.radar_index, np.int64),
            frame_valid=valid,
            extra_attrs={
                "source_format": self.format,
                "lanes": lay.lanes,
                "iq_swap": lay.iq_swap,
                "complex_output": lay.complex_output,
                "headered": bool(hdr),
                "header_bytes": hdr,
                "frame_period_s": dev.frame.period_s,
                "tx_enable": [hex(m) for m in masks],
                "rx_channels": rx_channels,
                "mmwave_json": mmwave.name,
                **notes,
            },
            stats={"dropped_packets": int(dropped)} | ({"duplicate_packets": duplicates} if duplicates else {}),
        )
        return [part]

    @staticmethod
    def _stream(
        files: list[Path], hdr: int, lay: Layout, n_prog: int, mmwave: Path, notes: dict[str, str]
    ) -> tuple[_Stream, int, int]:
        """The capture's stream (whole frames), dropped and duplicated packet counts; checks the size."""
        fbytes = lay.frame_bytes
        if hdr:
            expected = n_prog * fbytes if n_prog > 0 else None
            stream, dropped, duplicates = _headered_stream(files, hdr, expected)
            if expected is None and stream.size % fbytes:
                stream.size = math.ceil(stream.size / fbytes) * fbytes
                dropped = sum(math.ceil((hi - lo) / PAYLOAD_BYTES) for lo, hi in stream.gaps())
            return stream, dropped, duplicates
        stream = _headerless_stream(files)
        total, name = stream.size, _name(files)
        if total and total % fbytes and n_prog == 0 and total >= fbytes:
            stream.size = total // fbytes * fbytes
            notes["truncated_frame_warning"] = (
                f"capture {name!r}: numFrames is 0 (an infinite capture, stopped by hand) and the file ends "
                f"{total % fbytes} bytes into frame {total // fbytes}; that partial frame is left out "
                f"({total // fbytes} whole frames of {fbytes} bytes are read)"
            )
            return stream, 0, 0
        if total == 0 or total % fbytes:
            raise FormatError(
                f"capture {name!r} is {total:,} bytes".replace(",", " ")
                + f"; a frame is {fbytes:,} bytes".replace(",", " ")
                + f" ({lay.describe()}), so it is not a whole number of frames; the file is truncated or the "
                f"mmwave.json does not match (lanes, rx, samples, chirps)"
            )
        if n_prog > 0 and total // fbytes != n_prog:
            what = "truncated" if total // fbytes < n_prog else "oversized"
            raise FormatError(
                f"capture {name!r} holds {total // fbytes} frames of {fbytes} bytes but {mmwave.name!r} "
                f"numFrames is {n_prog}; the capture is {what}: re-copy it or fix numFrames"
            )
        return stream, 0, 0

    def _header(self, first: Path) -> int:
        opt = self.options.get("headered")
        if opt not in (None, True, False):
            raise FormatError(f"option headered is {opt!r}; valid: true, false (or leave it out to detect)")
        if opt is False:
            return 0
        with open(first, "rb") as fh:
            head = fh.read(14)
            fh.seek(10 + PAYLOAD_BYTES)
            second = fh.read(10)
        hdr = detect_header(head, second)
        if opt is True and hdr == 0:
            raise FormatError(
                f"capture {first.name!r}: option headered is true but the file does not start with a packet header "
                f"(seq=1, byte_count=0; got {head[:14].hex(' ')}); remove the option"
            )
        return hdr

    # ---- read
    def read(self, part: FmcwPart, start: int, stop: int) -> np.ndarray:
        """Frames ``[start, stop)`` as complex64 ``(tx_config, frames, chirp, rx, sample)``."""
        if not self._state:
            self.probe()
        if not 0 <= start <= stop <= part.n_frame:
            raise FormatError(f"frames [{start}, {stop}) out of range; capture has {part.n_frame} frames")
        lay: Layout = self._state["layout"]
        raw = self._state["stream"].read(start * lay.frame_bytes, stop * lay.frame_bytes)
        return decode(raw, lay)


# --------------------------------------------------------------------------- writer


def _profile(chirp: ChirpParams, n_sample: int) -> Profile:
    f0 = chirp.start_freq_hz if isinstance(chirp.start_freq_hz, (int, float)) else chirp.start_freq_hz[0]
    return Profile(0, float(f0), chirp.idle_s, chirp.adc_start_s, chirp.ramp_end_s, chirp.slope_hz_per_s, 0.0, n_sample, chirp.sample_rate_hz)


def start_freqs(chirp: ChirpParams, n_tx_config: int) -> list[float]:
    """``chirp.start_freq_hz`` as one value per tx_config."""
    f = chirp.start_freq_hz
    if isinstance(f, (int, float)):
        return [float(f)] * n_tx_config
    if len(f) != n_tx_config:
        raise ValueError(f"start_freq_hz has {len(f)} values; iq has {n_tx_config} tx_configs")
    return [float(v) for v in f]


def write_dca1000(
    path: Path,
    iq: np.ndarray,
    *,
    chirp: ChirpParams,
    model: str = "ti-awr1843boost",
    tx_order: list[int] | None = None,
    lanes: int = 4,
    complex_output: bool = True,
    iq_swap: bool = False,
    headered: bool = False,
    drop_packets: list[int] = (),
    split_bytes: int | None = None,
    n_frames_per_file=None,
    header_bytes: int = 14,
) -> list[Path]:
    """Write a DCA1000 capture as mmWave Studio + DCA1000 would.

    Parameters
    ----------
    path : Path
        ``<folder>/<name>`` (a trailing ``.bin`` or ``_Raw_0.bin`` is stripped).
        Writes ``<name>_Raw_0.bin`` (``_Raw_1.bin``, ... when split),
        ``<name>.setup.json`` and ``<name>.mmwave.json``.
    iq : ndarray, complex, (tx_config, frame, chirp, rx, sample)
        IF samples in ADC counts (SPEC section 1 sign), rounded and clipped to int16.
        ``chirp`` is the loop index; tx_config ``c`` is the frame's chirp config ``c``.
    chirp : ChirpParams
        Profile; ``start_freq_hz`` may give one value per tx_config (written as ``startFreqVar_MHz``).
    model : str
        ``ti-awr1843boost`` or ``ti-awr2243boost``.
    tx_order : list of int, optional
        Element-table TX index fired in each tx_config (default ``0, 1, ...``).
    lanes : {2, 4}
        LVDS lane layout (2: RX-major, ``IIQQ``; 4: RX-interleaved).
    complex_output, iq_swap : bool
        ``b2AdcOutFmt`` 1/0 and ``iqSwapSel``.  Real output writes ``iq.real``.
    headered : bool
        Write the packet-headered layout (``header_bytes`` 14: TI POST_PROCESSING
        ``seq | len | byte_count``; 10: ``seq | byte_count``).
    drop_packets : list of int
        0-based packet indices (1456-byte payloads) lost on the wire: omitted
        from a headered file, zero-filled in a headerless one (TI's inline writer).
    split_bytes, n_frames_per_file : int, optional
        Start a new ``_Raw_<N>.bin`` every ``split_bytes`` file bytes (rounded
        down to whole packets when headered) or every ``n_frames_per_file`` frames.

    Returns
    -------
    list of Path
        The ``.bin`` files, then ``setup.json`` and ``mmwave.json``.
    """
    path = Path(path)
    name = path.name
    for suffix in ("_Raw_0.bin", ".bin"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    iq = np.asarray(iq)
    if iq.ndim != 5:
        raise ValueError(f"iq must be (tx_config, frame, chirp, rx, sample); got shape {iq.shape}")
    n_txc, n_frame, n_loop, n_rx, n_sample = iq.shape
    if model not in _DEVICE_NAMES:
        raise ValueError(f"model {model!r} is not a DCA1000 board; valid: {', '.join(_DEVICE_NAMES)}")
    if lanes not in (2, 4):
        raise ValueError(f"lanes is {lanes!r}; valid: 2, 4")
    if lanes == 4 and n_rx != 4:
        raise ValueError(f"4-lane captures carry 4 RX; iq has {n_rx}")
    if header_bytes not in HEADER_BYTES:
        raise ValueError(f"header_bytes is {header_bytes!r}; valid: 14, 10")
    if split_bytes is not None and n_frames_per_file is not None:
        raise ValueError("give split_bytes or n_frames_per_file, not both")
    table = element_table(model)
    tx_order = list(range(n_txc)) if tx_order is None else list(tx_order)
    if len(tx_order) != n_txc or any(not 0 <= t < table.n_tx for t in tx_order):
        raise ValueError(f"tx_order {tx_order!r} must give one TX index in 0..{table.n_tx - 1} per tx_config ({n_txc})")
    bits = [int(table.tx_names[t][2:]) for t in tx_order]
    prof = _profile(chirp, n_sample)
    freqs = start_freqs(chirp, n_txc)
    chirps = [Chirp(c, c, 0, freqs[c] - prof.start_freq_hz, 0.0, 0.0, 0.0, 1 << bits[c]) for c in range(n_txc)]
    dev = DeviceConfig(
        device_id=0,
        rx_mask=(1 << n_rx) - 1,
        tx_mask=sum({1 << b for b in bits}),
        adc_bits=2,
        adc_fmt=1 if complex_output else 0,
        iq_swap=int(iq_swap),
        ch_interleave=1 if lanes == 2 else 0,
        lane_mask=(1 << lanes) - 1,
        profiles={0: prof},
        chirps=chirps,
        frame=FrameConfig(n_frame, chirp.frame_period_s, 0, n_txc, n_loop),
    )
    lay = Layout(1, n_loop, n_txc, n_rx, n_sample, lanes, complex_output, iq_swap)
    stream = encode(iq, lay).view(np.uint8)
    if n_frames_per_file is not None:
        split_bytes = int(n_frames_per_file) * lay.frame_bytes
        if headered:
            split_bytes = split_bytes * (header_bytes + PAYLOAD_BYTES) // PAYLOAD_BYTES
    bins = _write_stream(folder, name, stream, headered, header_bytes, list(drop_packets), split_bytes)
    mm = write_mmwave_json(folder / f"{name}.mmwave.json", [dev])
    setup = write_setup_json(
        folder / f"{name}.setup.json", config_used=mm.name, device=_DEVICE_NAMES[model], files=[b.name for b in bins]
    )
    return [*bins, setup, mm]


def _write_stream(
    folder: Path, name: str, stream: np.ndarray, headered: bool, hdr: int, drops: list[int], split: int | None
) -> list[Path]:
    n_pkt = math.ceil(stream.size / PAYLOAD_BYTES)
    bad = [d for d in drops if not 0 <= d < n_pkt]
    if bad:
        raise ValueError(f"drop_packets {bad!r} out of range; the stream has {n_pkt} packets")
    if split is not None and split <= 0:
        raise ValueError(f"split_bytes is {split!r}; it must be positive")
    if not headered:
        data = stream.copy()
        for d in drops:
            data[d * PAYLOAD_BYTES : (d + 1) * PAYLOAD_BYTES] = 0
        step = split or max(data.size, 1)
        chunks = [data[i : i + step] for i in range(0, data.size, step)]
    else:
        dropped = set(drops)
        pkts = []
        for k in range(n_pkt):
            if k in dropped:
                continue
            payload = stream[k * PAYLOAD_BYTES : (k + 1) * PAYLOAD_BYTES]
            head = np.uint32(k + 1).tobytes()
            if hdr == 14:
                head += np.uint32(payload.size).tobytes()
            head += int(k * PAYLOAD_BYTES).to_bytes(6, "little")
            pkts.append(head + payload.tobytes())
        per_file = len(pkts) if split is None else max(1, split // (hdr + PAYLOAD_BYTES))
        chunks = [b"".join(pkts[i : i + per_file]) for i in range(0, len(pkts), per_file)] or [b""]
    out = []
    for k, chunk in enumerate(chunks):
        p = folder / f"{name}_Raw_{k}.bin"
        with open(p, "wb") as fh:
            fh.write(chunk if isinstance(chunk, bytes) else chunk.tobytes())
        out.append(p)
    return out
