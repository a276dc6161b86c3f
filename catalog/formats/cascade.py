"""TI 4-chip AWR2243 cascade (MMWCAS-RF-EVM + TDA2) captures (manifest format ``ti-cascade``): reader and writer.

Byte layouts (``reference/raw-formats.md`` section 2):

* One ``<dev>_<chunk>_data.bin`` and ``<dev>_<chunk>_idx.bin`` per device
  ``master``, ``slave1``, ``slave2``, ``slave3`` and chunk (``0000``, ``0001``,
  ...; frames continue across chunks), plus one ``<name>.mmwave.json`` with
  the 4 ``mmWaveDevices`` (``mmWaveDeviceId`` 0..3 = master..slave3).
* ``_data.bin``: frames back to back, int16 IQ (I first; Q first on a device
  whose ``rlDevDataFmtCfg_t.iqSwapSel`` is 1, as section 1.3 defines the flag,
  read per device); fastest to slowest
  ``IQ -> RX(4) -> sample -> chirp-in-loop -> loop`` (TI ``readBinFile``,
  mmwave-repack ``(nc, 12, ns, 4, 2)``), with advanced frames bursts slowest.
  Every device records its 4 RX for every chirp.
* ``_idx.bin``: a 24-byte ``Info {u32 tag, version, flags, numIdx; u64 dataFileSize}``
  then ``numIdx`` 48-byte ``BuffIdx {u16 tag, version; u32 flags; u16 width, height;
  u32 pitchOrMetaSize[4]; u32 size; u64 timestamp (ns); u64 offset}`` (TI
  ``getValidNumFrames.m``).  ``frame_time_s`` is the master's timestamp in s.
  ``numIdx`` counts the *valid* frames: frames the data file holds beyond
  them are ignored; ``dataFileSize`` must equal the data file's size and
  every listed frame must lie inside it.  Frame ``k`` is read at byte
  ``k * frame_bytes`` as TI's ``readBinFile`` does (the ``offset`` field is
  written but not trusted; a ``size`` field of 0 is accepted).
* The reader implements that layout only: every device must be 16-bit
  (``b2AdcBits`` 2) complex1x (``b2AdcOutFmt`` 1), ``chInterleave`` 0 (or
  absent), ``transferFmtPkt0`` 0x1, ``waveformType`` ``singleFrameChirp`` (or
  ``legacyFrameChirp``, mmWave Studio's default) or ``advancedFrameChirp``, with 4 RX; every slave's frame config, profile
  (start frequency, slope, samples, sample rate, ADC start, idle, ramp end)
  and per-chirp ``startFreqVar_MHz`` must equal the master's.  Anything else is
  refused at probe time naming the device and the field.
* ``numFrames``: index files listing more frames are refused (oversized);
  fewer (the recording stopped early; the idx files agree with their data
  files) are read, with ``extra_attrs["frame_count_warning"]``.
* RX are merged master | slave1 | slave2 | slave3 (RX1..RX16, the element
  table's file order).  TX ``3 * dev + b + 1`` is bit ``b`` of device
  ``dev``'s ``txEnable`` (TI ``JsonParser``), element-table index ``3 * dev + b``.
* TDM-MIMO: each chirp slot is a ``tx_config`` with a one-hot weight row on
  the TX the JSON enables (so 12 slots give 12 tx_configs in the JSON's TX order).
  Frame-based TX beamforming (advanced frame config, ``numOfBurst`` = angles,
  ``numOfChirps`` = 1): each burst is a ``tx_config`` whose weights are the
  SPEC section 1 steering weights of ``beam_azimuth_deg[burst]`` over the enabled
  TX, quantised to 5.625 deg (:func:`cascade_tx_weights`).  A chirp slot of
  a legacy frame that enables several TX is beamforming too (one angle per
  slot); ``beam_azimuth_deg`` on a TDM capture is refused.
* ``mirror_azimuth``: the store flips the element table's local y; the
  weights stay those the hardware applied (computed on the unmirrored y), so
  the beam of burst ``b`` points at ``-beam_azimuth_deg[b]`` in the flipped
  frame and ``part.beam_azimuth_deg`` reports it so.
* ``skip_first_frame`` (default true) drops frame 0, as TI's examples do
  ("intentionally skip the first frame due to TDA2").

Calibration (option ``calibration``)
------------------------------------
A JSON file, either ColoRadar's ``phase_frequency_calib.txt``
(``antennaCalib{numTx, numRx, frequencySlope [Hz/s], samplingRate [Hz],
frequencyCalibrationMatrix (numTx*numRx), phaseCalibrationMatrix (2*numTx*numRx, re/im
interleaved)}``) or the same numbers under TI's ``calibrationCascade`` names
(``RangeMat`` (12, 16), ``PeakValMat`` as ``{"re": (12, 16), "im": (12, 16)}``,
``Slope_calib`` [Hz/s], ``Sampling_Rate_sps`` [Hz], optional
``calibrationInterp`` (default 5), ``TX_ref`` (1-based, default 1),
``phaseCalibOnly`` (default 1)).  Rows are TX1..TX12 (TX ID order), columns
RX1..RX16 (file order).  For tx_config ``c`` firing TX ``t`` and RX ``r``, sample ``n``:

``y[n] *= exp(-j 2 pi n (P[t, r] - P[ref]) (S / S_cal) (fs_cal / fs) / (N I)) * V[ref] / V[t, r]``

with ``P`` the range-peak matrix, ``V`` the complex peak values, ``N`` the
capture's samples per chirp, ``I`` the interpolation factor, ``ref`` the first
entry (ColoRadar) or ``(TX_ref, RX1)`` (TI), and ``V[ref] / V[t, r]`` divided
by its magnitude when ``phaseCalibOnly`` (ColoRadar keeps the amplitude, as its
``get_phase_calibration`` does).  This is TI ``calibrationCascade``'s TDM branch
(frequency correction ``exp(-j ...)``: its ``correction_vec`` is the conjugate
transpose of ``exp(+j ...)``) and ColoRadar ``CCRadarCalibration`` (which uses
``I = 1``).  Interpretation: the ratio is written as the physics asks (a peak
at calibration bin ``P`` is the delay ``P fs_cal / (N I S_cal)``, whose phase
ramp at the capture's slope and rate is ``2 pi P (S / S_cal)(fs_cal / fs) / (N I)``
per sample), which is what ColoRadar implements.  Calibration of
TX-beamforming captures is not supported (refused).
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar, Literal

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
from radarflow.catalog.formats.dca1000 import _profile, start_freqs
from radarflow.catalog.formats.ti_json import (
    Chirp,
    DeviceConfig,
    FrameConfig,
    MmwaveConfig,
    TxConfigTable,
    read_mmwave_json,
    tx_config_table,
    write_mmwave_json,
)
from radarflow.schemas.conventions import (
    CASCADE_PHASE_STEP_DEG,
    C,
    centre_frequency_hz,
    element_table,
    steering_weights,
)

DEVICES = ("master", "slave1", "slave2", "slave3")
MODEL = "ti-awr2243-cascade"
OPTIONS = ("beam_azimuth_deg", "skip_first_frame", "mirror_azimuth", "calibration", "mmwave_json")
INFO = np.dtype([("tag", "<u4"), ("version", "<u4"), ("flags", "<u4"), ("numIdx", "<u4"), ("dataFileSize", "<u8")])
BUFF_IDX = np.dtype(
    [
        ("tag", "<u2"), ("version", "<u2"), ("flags", "<u4"), ("width", "<u2"), ("height", "<u2"),
        ("pitchOrMetaSize", "<u4", (4,)), ("size", "<u4"), ("timestamp", "<u8"), ("offset", "<u8"),
    ]
)  # fmt: skip
assert INFO.itemsize == 24 and BUFF_IDX.itemsize == 48
DEFAULT_TDM_ORDER = tuple(range(11, -1, -1))
"""TI's ``TxToEnable = [12 11 ... 1]`` as element-table indices."""
BF_TX = tuple(range(3, 12))
"""TX4..TX12, the 9 azimuth TX that beamform (TI ``Tx_Ant_Arr_BF = 12:-1:4``)."""


def cascade_tx_weights(tx: Sequence[int], azimuth_deg: float, f0_hz: float, chirp: ChirpParams | None = None, *,
                       slope_hz_per_s: float = 0.0, adc_start_s: float = 0.0, n_sample: int = 0,
                       sample_rate_hz: float = 1.0) -> np.ndarray:
    """Weights (12,) of one beamforming tx_config: steering to ``azimuth_deg`` over TX indices ``tx``.

    ``exp(+j 2 pi y_t sin(theta) / lambda_c)`` (SPEC section 1) with ``y_t`` the
    unmirrored element table's local y, ``lambda_c = c / f_c`` at the centre of
    the sampled band, phases quantised to 5.625 deg; zero on the other TX.
    """
    if chirp is not None:
        slope_hz_per_s, adc_start_s, sample_rate_hz = chirp.slope_hz_per_s, chirp.adc_start_s, chirp.sample_rate_hz
    fc = centre_frequency_hz(f0_hz, slope_hz_per_s, adc_start_s, n_sample, sample_rate_hz)
    y = element_table(MODEL).tx_pos[:, 1]
    w = np.zeros(12, np.complex64)
    idx = np.asarray(list(tx), int)
    w[idx] = steering_weights(y[idx], azimuth_deg, C / fc, phase_step_deg=CASCADE_PHASE_STEP_DEG)
    return w


# --------------------------------------------------------------------------- idx files


@dataclass
class _Chunk:
    chunk: str
    data: list[Path]  # per device
    idx: list[Path]
    n_frame: int
    offsets: np.ndarray  # (device, frame) byte offsets
    timestamps: np.ndarray  # (frame,) master, ns


def read_idx(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(Info, BuffIdx[numIdx])`` of a ``*_idx.bin``; FormatError when the size disagrees with ``numIdx``."""
    raw = path.read_bytes()
    if len(raw) < INFO.itemsize:
        raise FormatError(f"index {path.name!r} is {len(raw)} bytes; the Info header alone is 24 bytes; the file is truncated")
    info = np.frombuffer(raw[:24], INFO)[0]
    n = int(info["numIdx"])
    want = 24 + 48 * n
    if len(raw) != want:
        raise FormatError(
            f"index {path.name!r} is {len(raw)} bytes; numIdx {n} needs {want} bytes (24 + {n} x 48); "
            "the file is truncated or corrupt"
        )
    return info, np.frombuffer(raw[24:], BUFF_IDX, count=n)


def _chunk(folder: Path, chunk: str, frame_bytes: int) -> _Chunk:
    data, idx, offs, ts, counts = [], [], [], None, []
    for dev in DEVICES:
        d, i = folder / f"{dev}_{chunk}_data.bin", folder / f"{dev}_{chunk}_idx.bin"
        for p in (d, i):
            if not p.is_file():
                raise FormatError(f"capture folder {folder.name!r}: {p.name!r} is missing; a cascade capture needs data + idx for {', '.join(DEVICES)}")
        info, ent = read_idx(i)
        size = d.stat().st_size
        if int(info["dataFileSize"]) != size:
            raise FormatError(
                f"{i.name!r} says dataFileSize {int(info['dataFileSize'])} but {d.name!r} is {size} bytes; "
                "the data and index files disagree (copy both again)"
            )
        bad = np.nonzero((ent["size"] != 0) & (ent["size"] != frame_bytes))[0]
        if len(bad):
            raise FormatError(
                f"{i.name!r}: frame {int(bad[0])} has size {int(ent['size'][bad[0]])}; the mmwave.json frame is "
                f"{frame_bytes} bytes per device; the index does not match the config"
            )
        if len(ent) * frame_bytes > size:
            raise FormatError(
                f"{i.name!r} lists {len(ent)} frames of {frame_bytes} bytes but {d.name!r} is {size} bytes "
                f"({size / frame_bytes:.2f} frames); the data file is truncated"
            )
        data.append(d)
        idx.append(i)
        offs.append(np.arange(len(ent), dtype=np.int64) * frame_bytes)  # TI readBinFile: frame k at k * size
        counts.append(len(ent))
        if ts is None:
            ts = ent["timestamp"].astype(np.int64)
    if len(set(counts)) != 1:
        raise FormatError(
            f"capture folder {folder.name!r} chunk {chunk}: devices hold {dict(zip(DEVICES, counts))} frames; "
            "all four must record the same frames"
        )
    return _Chunk(chunk, data, idx, counts[0], np.stack(offs), ts)


# --------------------------------------------------------------------------- calibration


@dataclass(frozen=True)
class Calibration:
    """Range-peak ``P`` (12, 16) and complex peak ``V`` (12, 16) matrices with their capture's slope and rate."""

    peak_bin: np.ndarray
    peak_value: np.ndarray
    slope_hz_per_s: float
    sample_rate_hz: float
    interp: float
    ref: tuple[int, int]
    phase_only: bool

    def correction(self, tx: int, n_sample: int, slope: float, fs: float) -> np.ndarray:
        """(16, n_sample) complex64 factor for a tx_config firing element-table TX ``tx``."""
        dp = self.peak_bin[tx] - self.peak_bin[self.ref]
        w = 2 * np.pi * dp * (slope / self.slope_hz_per_s) * (self.sample_rate_hz / fs) / (n_sample * self.interp)
        freq = np.exp(-1j * w[:, None] * np.arange(n_sample))
        ph = self.peak_value[self.ref] / self.peak_value[tx]
        if self.phase_only:
            ph = ph / np.abs(ph)
        return (freq * ph[:, None]).astype(np.complex64)


def read_calibration(path: Path) -> Calibration:
    """Parse a ColoRadar ``phase_frequency_calib.txt`` or a TI-named calibration JSON (module notes)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FormatError(f"calibration file {str(path)!r} does not exist; give option calibration a path inside the manifest folder") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(f"calibration {path.name!r} is not JSON ({exc}); give ColoRadar's phase_frequency_calib.txt") from None
    try:
        if "antennaCalib" in data:
            a = data["antennaCalib"]
            nt, nr = int(a["numTx"]), int(a["numRx"])
            p = np.asarray(a["frequencyCalibrationMatrix"], float)
            v = np.asarray(a["phaseCalibrationMatrix"], float)
            if (nt, nr) != (12, 16) or p.size != nt * nr or v.size != 2 * nt * nr:
                raise FormatError(
                    f"calibration {path.name!r}: numTx x numRx is {nt} x {nr} with {p.size} frequency and {v.size} "
                    "phase values; the cascade needs 12 x 16, 192 and 384"
                )
            return Calibration(p.reshape(12, 16), (v[0::2] + 1j * v[1::2]).reshape(12, 16),
                               float(a["frequencySlope"]), float(a["samplingRate"]), 1.0, (0, 0), False)
        p = np.asarray(data["RangeMat"], float)
        pv = data["PeakValMat"]
        v = np.asarray(pv["re"], float) + 1j * np.asarray(pv["im"], float)
        if p.shape != (12, 16) or v.shape != (12, 16):
            raise FormatError(f"calibration {path.name!r}: RangeMat {p.shape} / PeakValMat {v.shape}; both must be (12, 16)")
        ref = int(data.get("TX_ref", 1))
        if not 1 <= ref <= 12:
            raise FormatError(f"calibration {path.name!r}: TX_ref is {ref!r}; valid 1..12")
        return Calibration(p, v, float(data["Slope_calib"]), float(data["Sampling_Rate_sps"]),
                           float(data.get("calibrationInterp", 5)), (ref - 1, 0), bool(data.get("phaseCalibOnly", 1)))
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, FormatError):
            raise
        raise FormatError(
            f"calibration {path.name!r}: missing or malformed key {exc}; give antennaCalib{{numTx, numRx, frequencySlope, "
            "samplingRate, frequencyCalibrationMatrix, phaseCalibrationMatrix}} or RangeMat/PeakValMat/Slope_calib/Sampling_Rate_sps"
        ) from None


# --------------------------------------------------------------------------- config checks


# mmWave Studio writes "legacyFrameChirp" by default for a plain frame (TI firmware treats it as singleFrameChirp)
_WAVEFORMS = ("singleFrameChirp", "legacyFrameChirp", "advancedFrameChirp")
_PROFILE_FIELDS = (  # (Profile attribute, rlProfileCfg_t key, SI units per JSON unit)
    ("start_freq_hz", "startFreqConst_GHz", 1e9),
    ("slope_hz_per_s", "freqSlopeConst_MHz_usec", 1e12),
    ("n_samples", "numAdcSamples", 1),
    ("sample_rate_hz", "digOutSampleRate", 1e3),
    ("adc_start_s", "adcStartTimeConst_usec", 1e-6),
    ("idle_s", "idleTimeConst_usec", 1e-6),
    ("ramp_end_s", "rampEndTime_usec", 1e-6),
)


def _dev_name(d: int) -> str:
    return f"device {d} ({DEVICES[d]})"


def _json_units(v: float, scale: float) -> float | int:
    """An SI value back in the JSON's units, without float noise (``5.000000000000001`` -> ``5.0``)."""
    return v if scale == 1 else float(f"{v / scale:.12g}")


def _check_device_format(d: DeviceConfig, name: str) -> None:
    """The one sample layout the reader implements (module notes); anything else is refused by field."""
    dev, raw = _dev_name(d.device_id), "rawDataCaptureConfig"
    if d.rx_mask != 0xF:
        raise FormatError(f"{name!r}: device {d.device_id} rxChannelEn is {hex(d.rx_mask)}; the cascade records all 4 RX (0xF)")
    if d.waveform not in _WAVEFORMS:
        raise FormatError(
            f"{name!r}: {dev} waveformType is {d.waveform!r}; the cascade reader reads chirp frames only "
            f"({', '.join(map(repr, _WAVEFORMS))}): re-record with a frame config"
        )
    if d.adc_bits != 2:
        raise FormatError(f"{name!r}: {dev} rlAdcOutCfg_t.fmt.b2AdcBits is {d.adc_bits!r}; only 16-bit captures (2) are supported")
    if d.adc_fmt != 1:
        kind = {0: "real", 2: "complex2x"}.get(d.adc_fmt, "not a TI format")
        raise FormatError(
            f"{name!r}: {dev} rlAdcOutCfg_t.fmt.b2AdcOutFmt is {d.adc_fmt!r} ({kind}); the cascade reader reads "
            "complex1x (1) only, the int16 I,Q layout of TI readBinFile: re-record with b2AdcOutFmt 1"
        )
    if d.iq_swap not in (0, 1):
        raise FormatError(f"{name!r}: {dev} {raw}.rlDevDataFmtCfg_t.iqSwapSel is {d.iq_swap!r}; valid: 0 (I first), 1 (Q first)")
    if d.ch_interleave not in (None, 0):
        raise FormatError(
            f"{name!r}: {dev} {raw}.rlDevDataFmtCfg_t.chInterleave is {d.ch_interleave!r}; the cascade reader reads "
            "interleaved data only (chInterleave 0: RX fastest, TI readBinFile): fix the JSON if it is wrong, "
            "else re-record with chInterleave 0"
        )
    if d.transfer_fmt_pkt0 != 1:
        raise FormatError(
            f"{name!r}: {dev} {raw}.rlDevDataPathCfg_t.transferFmtPkt0 is {hex(d.transfer_fmt_pkt0)}; only ADC-only "
            "data (0x1) is supported (CP/CQ words would be read as samples): re-record with transferFmtPkt0 0x1"
        )


def _check_same_chirps(tabs: Sequence[TxConfigTable], name: str) -> None:
    """Every slave chirps as the master: same profile and per-chirp start frequency (the store keeps one per radar)."""
    fix = "the four chips must chirp alike: fix the JSON if it is wrong, else re-record with the master's profile on every device"
    p0 = tabs[0].profile
    for d, tab in enumerate(tabs[1:], 1):
        for attr, key, scale in _PROFILE_FIELDS:
            v, v0 = getattr(tab.profile, attr), getattr(p0, attr)
            if v != v0:
                raise FormatError(
                    f"{name!r}: {_dev_name(d)} rlProfileCfg_t.{key} is {_json_units(v, scale)!r} but the master's "
                    f"is {_json_units(v0, scale)!r}; {fix}"
                )
        for c, (ch, ch0) in enumerate(zip(tab.chirps, tabs[0].chirps)):
            if ch.start_freq_var_hz != ch0.start_freq_var_hz:
                raise FormatError(
                    f"{name!r}: {_dev_name(d)} tx_config {c} rlChirpCfg_t.startFreqVar_MHz is "
                    f"{_json_units(ch.start_freq_var_hz, 1e6)!r} but the master's is {_json_units(ch0.start_freq_var_hz, 1e6)!r}; {fix}"
                )


# --------------------------------------------------------------------------- reader


_CHUNK_RE = re.compile(r"^master_(?P<chunk>\d+)_data\.bin$")


@register
class CascadeReader:
    """Reader of one MMWCAS cascade capture folder (``format: ti-cascade``); see the module notes."""

    format: ClassVar[str] = "ti-cascade"

    def __init__(self, capture: Any, base_dir: str | Path, radars: Sequence[Any]):
        self.capture = capture
        self.base_dir = Path(base_dir)
        self.options = capture_options(capture, OPTIONS, "ti-cascade")
        self.radar_index, model = capture_radar(capture, radars)
        if model != MODEL:
            raise FormatError(f"capture {capture.path!r}: radar {capture.radar!r} is a {model!r}; ti-cascade captures come from {MODEL!r}")
        self.folder = self.base_dir / capture.path
        self.skip = self.options.get("skip_first_frame", True)
        self.mirror = self.options.get("mirror_azimuth", False)
        for k, v in (("skip_first_frame", self.skip), ("mirror_azimuth", self.mirror)):
            if not isinstance(v, bool):
                raise FormatError(f"capture {capture.path!r}: option {k} is {v!r}; valid: true, false")
        self._state: dict[str, Any] = {}

    def _mmwave(self) -> Path:
        if not self.folder.is_dir():
            raise FormatError(f"capture {str(self.folder)!r} is not a folder; a ti-cascade path is the folder holding master_0000_data.bin")
        opt = self.options.get("mmwave_json")
        if opt:
            return self.base_dir / opt
        hits = sorted(self.folder.glob("*.mmwave.json"))
        if len(hits) != 1:
            raise FormatError(
                f"capture folder {self.folder.name!r} holds {len(hits)} '*.mmwave.json' files; it needs exactly one "
                "(or give option mmwave_json)"
            )
        return hits[0]

    def _chunk_ids(self) -> list[str]:
        ids = sorted(m.group("chunk") for p in self.folder.glob("master_*_data.bin") if (m := _CHUNK_RE.match(p.name)))
        if not ids:
            raise FormatError(f"capture folder {self.folder.name!r} holds no master_<chunk>_data.bin; point path at the TDA2 capture folder")
        return ids

    def sources(self) -> list[Path]:
        out = [self._mmwave()]
        for c in self._chunk_ids():
            for dev in DEVICES:
                out += [self.folder / f"{dev}_{c}_data.bin", self.folder / f"{dev}_{c}_idx.bin"]
        if self.options.get("calibration"):
            out.append(self.base_dir / self.options["calibration"])
        return out

    def _devices(self, cfg: MmwaveConfig) -> list[DeviceConfig]:
        name = cfg.path.name
        ids = [d.device_id for d in cfg.devices]
        if ids != [0, 1, 2, 3]:
            raise FormatError(f"{name!r}: mmWaveDevices ids are {ids}; a cascade config has devices 0, 1, 2, 3 (master, slave1..3)")
        d0 = cfg.devices[0]
        for d in cfg.devices:
            _check_device_format(d, name)
            if d.frame != d0.frame:
                k = next(f.name for f in fields(d.frame) if getattr(d.frame, f.name) != getattr(d0.frame, f.name))
                raise FormatError(
                    f"{name!r}: device {d.device_id} frame config differs from the master's ({k} is "
                    f"{getattr(d.frame, k)!r}, the master's {getattr(d0.frame, k)!r}); all four chips must share it"
                )
        return cfg.devices

    def _beams(self, fr: FrameConfig, tx_sets: list[list[int]], mmwave: Path, beamforming: bool) -> list[float] | None:
        """Option ``beam_azimuth_deg``, checked: one angle per tx_config of a TX-beamforming capture, else absent."""
        beams = self.options.get("beam_azimuth_deg")
        path = self.capture.path
        if not beamforming:
            if beams is not None:
                raise FormatError(
                    f"capture {path!r}: option beam_azimuth_deg is {beams!r} but {mmwave.name!r} fires one TX per chirp "
                    "(TDM-MIMO); the option applies to TX-beamforming captures only: remove it"
                )
            return None
        n_txc = fr.n_tx_config
        if beams is None or not isinstance(beams, (list, tuple)) or len(beams) != n_txc:
            if fr.advanced and fr.n_chirps == 1 and all(len(s) > 1 for s in tx_sets):  # frame-based steering (2.5)
                raise FormatError(
                    f"capture {path!r} is a TX-beamforming capture with {n_txc} bursts; give option "
                    f"beam_azimuth_deg with {n_txc} angles (got {beams!r})"
                )
            c = next(c for c, s in enumerate(tx_sets) if len(s) > 1)
            unit = "chirp slot" if not fr.advanced else "burst" if fr.n_chirps == 1 else "tx_config (burst x chirp slot)"
            raise FormatError(
                f"capture {path!r}: {mmwave.name!r} tx_config {c} (chirp {fr.chirp_index(c)}) enables "
                f"{' and '.join(f'TX{t + 1}' for t in tx_sets[c])} together; several TX per chirp is TX beamforming, so "
                f"give option beam_azimuth_deg with {n_txc} angles, one per {unit} (got {beams!r}), or for TDM-MIMO "
                "enable one TX per chirp (rlChirpCfg_t.txEnable)"
            )
        bad = next((b for b in beams if isinstance(b, bool) or not isinstance(b, (int, float))
                    or not -90.0 <= float(b) <= 90.0), None)
        if bad is not None:
            raise FormatError(
                f"capture {path!r}: option beam_azimuth_deg holds {bad!r}; give angles in degrees "
                "within [-90, 90], one per burst"
            )
        return list(beams)

    def probe(self) -> list[FmcwPart]:
        mmwave = self._mmwave()
        devs = self._devices(read_mmwave_json(mmwave))
        tabs = [tx_config_table(d, mmwave) for d in devs]
        _check_same_chirps(tabs, mmwave.name)
        prof, fr = tabs[0].profile, devs[0].frame
        n_txc = fr.n_tx_config
        tx_sets = [[3 * d + b for d in range(4) for b in range(3) if tabs[d].chirps[c].tx_enable >> b & 1] for c in range(n_txc)]
        for c, s in enumerate(tx_sets):
            if not s:
                raise FormatError(f"{mmwave.name!r}: tx_config {c} (chirp {fr.chirp_index(c)}) enables no TX on any device")
        beamforming = any(len(s) > 1 for s in tx_sets)
        frame_bytes = prof.n_samples * fr.chirps_per_frame * 4 * 4
        chunks = [_chunk(self.folder, c, frame_bytes) for c in self._chunk_ids()]
        n_rec = sum(c.n_frame for c in chunks)
        if fr.n_frames > 0 and n_rec > fr.n_frames:
            raise FormatError(f"capture folder {self.folder.name!r} holds {n_rec} frames but {mmwave.name!r} numFrames is {fr.n_frames}; the index files are oversized")
        skip = int(self.skip)
        if n_rec - skip < 1:
            raise FormatError(f"capture folder {self.folder.name!r} holds {n_rec} frame(s); nothing is left after skip_first_frame")
        notes: dict[str, str] = {}
        if n_rec < fr.n_frames:
            notes["frame_count_warning"] = (
                f"capture folder {self.folder.name!r}: the index files list {n_rec} frames but {mmwave.name!r} numFrames "
                f"is {fr.n_frames}, so the recording stopped early; the {n_rec} recorded frames are read"
                + (" (the first is skipped, skip_first_frame)" if skip else "")
            )
        first = chunks[0].data[0]
        byte_order = byte_order_note(np.fromfile(first, "<i2", count=(1 << 16) // 2), first.name)
        if byte_order:
            notes["byte_order_warning"] = byte_order
        weights = np.zeros((n_txc, 12), np.complex64)
        beams = self._beams(fr, tx_sets, mmwave, beamforming)
        if beams is not None:
            if len(beams) > 1 and 0 < max(abs(float(b)) for b in beams) <= np.pi / 2:
                notes["beam_azimuth_warning"] = (f"capture {self.capture.path!r}: every beam_azimuth_deg is within "
                                                 f"+-{np.pi / 2:.2f}; the angles are degrees, not radians")
            for c in range(n_txc):
                weights[c] = cascade_tx_weights(tx_sets[c], float(beams[c]), tabs[0].start_freq_hz[c],
                                                slope_hz_per_s=prof.slope_hz_per_s, adc_start_s=prof.adc_start_s,
                                                n_sample=prof.n_samples, sample_rate_hz=prof.sample_rate_hz)
            beams = np.asarray(beams, float) * (-1.0 if self.mirror else 1.0)
        else:
            for c, s in enumerate(tx_sets):
                weights[c, s] = 1
        calib = None
        if self.options.get("calibration"):
            if beamforming:
                raise FormatError(f"capture {self.capture.path!r}: option calibration is supported for TDM-MIMO captures only; remove it")
            calib = read_calibration(self.base_dir / self.options["calibration"])
        ts = np.concatenate([c.timestamps for c in chunks])[skip:] * 1e-9
        self._state = {"chunks": chunks, "frame_bytes": frame_bytes, "frame": fr, "n_sample": prof.n_samples,
                       "calib": calib, "tx_sets": tx_sets, "prof": prof, "iq_swap": [bool(d.iq_swap) for d in devs]}
        part = FmcwPart(
            radar=self.capture.radar,
            n_frame=n_rec - skip,
            n_tx_config=n_txc,
            n_chirp=fr.n_loops,
            n_rx=16,
            n_sample=prof.n_samples,
            start_freq_hz=np.asarray(tabs[0].start_freq_hz, float),
            slope_hz_per_s=prof.slope_hz_per_s,
            sample_rate_hz=prof.sample_rate_hz,
            adc_start_s=prof.adc_start_s,
            idle_s=prof.idle_s,
            ramp_end_s=prof.ramp_end_s,
            tx_weights=weights,
            tx_config_radar=np.full(n_txc, self.radar_index, np.int64),
            frame_valid=np.ones(n_rec - skip, bool),
            frame_time_s=ts,
            beam_azimuth_deg=beams,
            extra_attrs={
                "source_format": self.format,
                "mode": "beamforming" if beamforming else "tdm",
                "mirror_azimuth": self.mirror,
                "skip_first_frame": self.skip,
                "tx_order": [s[0] + 1 for s in tx_sets] if not beamforming else [],
                "calibration": str(self.options.get("calibration") or ""),
                "frame_period_s": fr.period_s,
                "mmwave_json": mmwave.name,
                "iq_swap": [bool(d.iq_swap) for d in devs],
                **notes,
            },
        )
        return [part]

    def read(self, part: FmcwPart, start: int, stop: int) -> np.ndarray:
        """Frames ``[start, stop)`` as complex64 ``(tx_config, frames, chirp, 16 rx, sample)``."""
        if not self._state:
            self.probe()
        if not 0 <= start <= stop <= part.n_frame:
            raise FormatError(f"frames [{start}, {stop}) out of range; capture has {part.n_frame} frames")
        st = self._state
        fr: FrameConfig = st["frame"]
        fb, ns = st["frame_bytes"], st["n_sample"]
        nb, nl, nc = fr.n_bursts, fr.n_loops, fr.n_chirps
        nf = stop - start
        out = np.empty((nb, nc, nf, nl, 16, ns), np.complex64)
        g0 = start + int(self.skip)
        k = 0
        for ch in st["chunks"]:
            lo, hi = max(g0, 0), min(g0 + nf, ch.n_frame)
            if lo < hi:
                for d in range(4):
                    raw = _read_frames(ch.data[d], ch.offsets[d, lo:hi], fb)
                    g = raw.reshape(hi - lo, nb, nl, nc, ns, 4, 2).transpose(1, 3, 0, 2, 5, 4, 6)
                    sl = out[:, :, k : k + hi - lo, :, 4 * d : 4 * d + 4]
                    i, q = (1, 0) if st["iq_swap"][d] else (0, 1)  # iqSwapSel 1: Q first (raw-formats 1.3)
                    sl.real[...] = g[..., i]
                    sl.imag[...] = g[..., q]
                k += hi - lo
            g0 -= ch.n_frame
        out = out.reshape(nb * nc, nf, nl, 16, ns)
        cal: Calibration | None = st["calib"]
        if cal is not None:
            prof = st["prof"]
            for c, s in enumerate(st["tx_sets"]):
                out[c] *= cal.correction(s[0], ns, prof.slope_hz_per_s, prof.sample_rate_hz)
        return out


def _read_frames(path: Path, offsets: np.ndarray, frame_bytes: int) -> np.ndarray:
    """int16 of the frames at ``offsets`` (one read when they are back to back)."""
    out = np.empty(len(offsets) * frame_bytes // 2, np.int16)
    view = memoryview(out.view(np.uint8))
    with open(path, "rb") as fh:
        if len(offsets) and np.all(np.diff(offsets) == frame_bytes):
            fh.seek(int(offsets[0]))
            fh.readinto(view)
        else:
            for i, off in enumerate(offsets):
                fh.seek(int(off))
                fh.readinto(view[i * frame_bytes : (i + 1) * frame_bytes])
    return out


# --------------------------------------------------------------------------- writer


def write_cascade(
    folder: Path,
    iq: np.ndarray,
    *,
    chirp: ChirpParams,
    mode: Literal["tdm", "beamforming"] = "tdm",
    tx_order: list[int] | None = None,
    beam_azimuth_deg: list[float] | None = None,
    frame_times_s=None,
    add_first_frame: bool = True,
) -> list[Path]:
    """Write a cascade capture folder as mmWave Studio + TDA2 would.

    Parameters
    ----------
    folder : Path
        Created if needed; receives ``{master,slave1,slave2,slave3}_0000_{data,idx}.bin``
        and ``<folder name>.mmwave.json`` with the 4 devices.
    iq : ndarray, complex, (tx_config, frame, chirp, 16 rx, sample)
        IF samples in ADC counts (SPEC section 1 sign), rounded and clipped to int16;
        RX in file order master | slave1 | slave2 | slave3.
    chirp : ChirpParams
        Profile (``start_freq_hz`` may give one value per tx_config).
    mode : {"tdm", "beamforming"}
        TDM-MIMO (legacy frame, chirp slot ``c`` fires ``tx_order[c]``) or
        frame-based TX beamforming (advanced frame, one burst of one chirp per
        angle, TX4..TX12 all enabled).
    tx_order : list of int, optional
        TDM: element-table TX index (0..11 = TX1..TX12) per slot; default TI's
        ``TX12, TX11, ..., TX1`` (first ``tx_config`` entries).
    beam_azimuth_deg : list of float
        Beamforming: one steering angle per tx_config (required).  The reader
        needs the same list as its ``beam_azimuth_deg`` option.
    frame_times_s : array (frame,), optional
        Timestamps written to the idx files (ns); default ``(k + 1) * frame_period_s``.
    add_first_frame : bool
        Write one junk frame first (what the TDA2 records; ``skip_first_frame`` drops it).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    iq = np.asarray(iq)
    if iq.ndim != 5 or iq.shape[3] != 16:
        raise ValueError(f"iq must be (tx_config, frame, chirp, 16 rx, sample); got shape {iq.shape}")
    n_txc, n_frame, n_loop, _, n_sample = iq.shape
    prof = _profile(chirp, n_sample)
    freqs = start_freqs(chirp, n_txc)
    if mode == "tdm":
        order = list(DEFAULT_TDM_ORDER[:n_txc]) if tx_order is None else list(tx_order)
        if len(order) != n_txc or any(not 0 <= t < 12 for t in order):
            raise ValueError(f"tx_order {order!r} must give one TX index 0..11 per tx_config ({n_txc})")
        tx_sets = [[t] for t in order]
        frame = FrameConfig(n_frame + int(add_first_frame), chirp.frame_period_s, 0, n_txc, n_loop)
    elif mode == "beamforming":
        if tx_order is not None:
            raise ValueError("tx_order is for mode='tdm'; beamforming fires TX4..TX12 together")
        if beam_azimuth_deg is None or len(beam_azimuth_deg) != n_txc:
            raise ValueError(f"beamforming needs beam_azimuth_deg with one angle per tx_config ({n_txc}); got {beam_azimuth_deg!r}")
        tx_sets = [list(BF_TX)] * n_txc
        frame = FrameConfig(n_frame + int(add_first_frame), chirp.frame_period_s, 0, 1, n_loop, n_bursts=n_txc,
                            chirp_start_idx_offset=1, advanced=True, burst_period_s=n_loop * (chirp.idle_s + chirp.ramp_end_s))
    else:
        raise ValueError(f"mode is {mode!r}; valid: 'tdm', 'beamforming'")
    devices = []
    for d in range(4):
        masks = [sum(1 << (t - 3 * d) for t in tx_sets[c] if t // 3 == d) for c in range(n_txc)]
        chirps = [Chirp(c, c, 0, freqs[c] - prof.start_freq_hz, 0.0, 0.0, 0.0, masks[c]) for c in range(n_txc)]
        tx_mask = 0
        for m in masks:
            tx_mask |= m
        devices.append(DeviceConfig(d, 0xF, tx_mask, 2, 1, 0, 0, 0xF, {0: prof}, chirps, frame))
    mm = write_mmwave_json(folder / f"{folder.name}.mmwave.json", devices, as_list=True)
    if frame_times_s is None:
        times = (np.arange(n_frame) + 1.0 + int(add_first_frame)) * chirp.frame_period_s
    else:
        times = np.asarray(frame_times_s, float)
        if times.shape != (n_frame,):
            raise ValueError(f"frame_times_s has shape {times.shape}; expected ({n_frame},)")
    if add_first_frame:
        times = np.concatenate([[max(times[0] - chirp.frame_period_s, 0.0)], times])
    ts = np.rint(times * 1e9).astype(np.uint64)
    nb, nc = frame.n_bursts, frame.n_chirps
    junk = np.random.default_rng(0).integers(-2048, 2048, size=(1, nb, n_loop, nc, n_sample, 4, 2)).astype(np.int16)
    out = [mm]
    for d, dev in enumerate(DEVICES):
        x = iq[:, :, :, 4 * d : 4 * d + 4, :].reshape(nb, nc, n_frame, n_loop, 4, n_sample)
        x = x.transpose(2, 0, 3, 1, 5, 4)  # (frame, burst, loop, chirp, sample, rx)
        g = np.empty((n_frame, nb, n_loop, nc, n_sample, 4, 2), np.int16)
        g[..., 0] = np.clip(np.rint(x.real), -32768, 32767)
        g[..., 1] = np.clip(np.rint(x.imag), -32768, 32767)
        if add_first_frame:
            g = np.concatenate([junk, g])
        data = g.tobytes()
        fb = len(data) // g.shape[0]
        dpath = folder / f"{dev}_0000_data.bin"
        dpath.write_bytes(data)
        ipath = folder / f"{dev}_0000_idx.bin"
        _write_idx(ipath, g.shape[0], fb, len(data), ts, n_sample, frame.chirps_per_frame)
        out += [dpath, ipath]
    return out


def _write_idx(path: Path, n: int, frame_bytes: int, data_size: int, ts: np.ndarray, n_sample: int, n_chirp: int) -> None:
    info = np.zeros(1, INFO)
    info["tag"], info["version"], info["numIdx"], info["dataFileSize"] = 0x5441_4944, 1, n, data_size
    ent = np.zeros(n, BUFF_IDX)
    ent["tag"], ent["version"] = 0x4244, 1
    ent["width"], ent["height"] = n_sample * 4 * 2 * 2 // 2, n_chirp
    ent["pitchOrMetaSize"][:, 0] = n_sample * 4 * 2 * 2
    ent["size"] = frame_bytes
    ent["timestamp"] = ts
    ent["offset"] = np.arange(n, dtype=np.uint64) * frame_bytes
    path.write_bytes(info.tobytes() + ent.tobytes())
