"""mmWave Studio metadata: ``<name>.setup.json`` and ``<name>.mmwave.json`` (parse and write).

The keys are the ones TI's ``rawDataReader.m`` and the cascade ``JsonParser.m``
read (see ``reference/raw-formats.md`` sections 1.4 and 2.5).  Everything is
converted to SI units on parsing:

* ``startFreqConst_GHz`` -> Hz, ``freqSlopeConst_MHz_usec`` -> Hz/s,
  ``*_usec`` -> s, ``digOutSampleRate`` (ksps) -> Hz,
  ``startFreqVar_MHz`` -> Hz, ``freqSlopeVar_KHz_usec`` -> Hz/s,
  ``framePeriodicity_msec`` -> s.
* Hex masks (``"0xF"``) and plain integers are both accepted.

Frames
------
Both the legacy ``rlFrameCfg_t`` and the advanced ``rlAdvFrameCfg_t.frameSeq``
are parsed into one :class:`FrameConfig`: a frame is ``n_bursts`` bursts, each
``n_loops`` loops of ``n_chirps`` chirps (chirp indices
``chirp_start_idx + b * chirp_start_idx_offset + c``).  A legacy frame is one
burst.  The samples of one frame are stored burst-major, then loop, then chirp
(``(burst, loop, chirp)`` in numpy C order), which is what TI's
``fcn_read_AdvFrmConfig_BF_Json.m`` reshapes (frame-based steering:
``reshape(4RX, N_s, loops, angles)``).  A TX configuration of the SPEC dataset
is one ``(burst, chirp)`` pair, ``tx_config = burst * n_chirps + chirp``; the
loop index is the dataset's ``chirp`` axis.

Only one sub-frame with ``numOfBurstLoops == 1`` is supported; anything else is
refused with a :class:`FormatError`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from radarflow.catalog.formats.base import FormatError

_MISSING = object()


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Profile:
    """``rlProfileCfg_t`` in SI units."""

    profile_id: int
    start_freq_hz: float
    idle_s: float
    adc_start_s: float
    ramp_end_s: float
    slope_hz_per_s: float
    tx_start_s: float
    n_samples: int
    sample_rate_hz: float
    rx_gain_db: float = 30.0


@dataclass(frozen=True)
class Chirp:
    """``rlChirpCfg_t`` in SI units; ``tx_enable`` bit b = TX b of the device."""

    start_idx: int
    end_idx: int
    profile_id: int
    start_freq_var_hz: float
    slope_var_hz_per_s: float
    idle_var_s: float
    adc_start_var_s: float
    tx_enable: int


@dataclass(frozen=True)
class FrameConfig:
    """A frame as ``n_bursts`` bursts of ``n_loops`` x ``n_chirps`` chirps (see module notes)."""

    n_frames: int
    period_s: float
    chirp_start_idx: int
    n_chirps: int
    n_loops: int
    n_bursts: int = 1
    chirp_start_idx_offset: int = 0
    advanced: bool = False
    burst_period_s: float = 0.0

    @property
    def n_tx_config(self) -> int:
        return self.n_bursts * self.n_chirps

    @property
    def chirps_per_frame(self) -> int:
        return self.n_bursts * self.n_loops * self.n_chirps

    def chirp_index(self, tx_config: int) -> int:
        """The chirp config index used by ``tx_config`` (burst-major, see module notes)."""
        b, c = divmod(tx_config, self.n_chirps)
        return self.chirp_start_idx + b * self.chirp_start_idx_offset + c


@dataclass
class DeviceConfig:
    """One ``mmWaveDevices`` entry."""

    device_id: int
    rx_mask: int
    tx_mask: int
    adc_bits: int
    adc_fmt: int  # 0 real, 1 complex1x, 2 complex2x
    iq_swap: int
    ch_interleave: int | None  # rlDevDataFmtCfg_t.chInterleave (0 interleaved, 1 not); None: not in the file
    lane_mask: int
    profiles: dict[int, Profile]
    chirps: list[Chirp]
    frame: FrameConfig
    waveform: str = "singleFrameChirp"
    transfer_fmt_pkt0: int = 1  # rlDevDataPathCfg_t.transferFmtPkt0: 0x1 = ADC data only

    @property
    def n_rx(self) -> int:
        return bin(self.rx_mask).count("1")

    @property
    def n_lanes(self) -> int:
        return bin(self.lane_mask).count("1")

    def chirp(self, idx: int, where: str = "") -> Chirp:
        for ch in self.chirps:
            if ch.start_idx <= idx <= ch.end_idx:
                return ch
        raise FormatError(
            f"{where}: device {self.device_id} has no rlChirps entry covering chirp index {idx!r}; "
            f"the frame uses chirps {self.frame.chirp_start_idx}..; add an rlChirpCfg_t for it"
        )


@dataclass
class MmwaveConfig:
    """A parsed ``<name>.mmwave.json``; ``devices`` in ``mmWaveDeviceId`` order."""

    path: Path
    devices: list[DeviceConfig]

    @property
    def name(self) -> str:
        return self.path.name


@dataclass
class SetupConfig:
    """A parsed ``<name>.setup.json``."""

    path: Path
    config_used: str | None
    device: str | None
    capture_hardware: str | None
    logging_mode: str | None
    file_base_path: str | None
    files: list[str] = field(default_factory=list)
    lvds_mode: int | None = None  # DCA1000 CLI: 1 = 4 lanes, 2 = 2 lanes
    data_format_mode: int | None = None  # DCA1000 CLI: 1 = 12 bit, 2 = 14 bit, 3 = 16 bit
    data_type: str | None = None  # DCA1000 CLI dataFormatConfig.dataPortConfig, the ADC port (portIdx 0): complex | real


# --------------------------------------------------------------------------- helpers


def _get(d: Any, key: str, file: Path, where: str, types: tuple = (int, float), default: Any = _MISSING) -> Any:
    """``d[key]`` with a one-line FormatError naming the file, the key path and the fix."""
    if not isinstance(d, dict):
        raise FormatError(f"{file.name!r}: {where} is {type(d).__name__}, expected a JSON object")
    if key not in d:
        if default is not _MISSING:
            return default
        raise FormatError(f"{file.name!r}: missing key {where}.{key}; add it (mmWave Studio writes it)")
    v = d[key]
    if isinstance(v, str) and int in types and v.lower().startswith("0x"):
        # mmWave Studio writes some numbers as hex strings ("rxGain_dB": "0x30"), as its
        # own JsonParser.m reads them back (hex2dec); a malformed one falls through to the error.
        try:
            v = int(v, 16)
        except ValueError:
            pass
    if types and (not isinstance(v, types) or isinstance(v, bool) and bool not in types):
        names = "/".join(t.__name__ for t in types)
        raise FormatError(f"{file.name!r}: {where}.{key} is {v!r} ({type(v).__name__}); expected {names}")
    return v


def _mask(v: Any, file: Path, where: str) -> int:
    """A hex-string (``"0xF"``) or integer mask."""
    if isinstance(v, bool):
        raise FormatError(f"{file.name!r}: {where} is {v!r}; expected a hex mask such as '0xF'")
    if isinstance(v, int):
        return v
    if isinstance(v, str):
        try:
            return int(v, 16) if v.lower().startswith("0x") else int(v)
        except ValueError:
            pass
    raise FormatError(f"{file.name!r}: {where} is {v!r}; expected a hex mask such as '0xF'")


def _rx_gain_db(v: Any, file: Path, where: str) -> float:
    """``rxGain_dB``: a number, or mmWave Studio's hex string of ``rlProfileCfg_t.rxGain``.

    In the hex form bits 5:0 are the gain in dB and bits 7:6 the RF gain target (TI's
    mmwave DFP interface guide), so ``"0x30"`` is 48 dB and ``"0x5E"`` 30 dB.
    """
    if isinstance(v, str):
        raise FormatError(f"{file.name!r}: {where}.rxGain_dB is {v!r}; expected a number or a hex string such as '0x30'")
    if isinstance(v, int) and not isinstance(v, bool) and v > 0x3F:
        return float(v & 0x3F)
    return float(v)


def _load_json(path: Path) -> dict:
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise FormatError(f"{str(path)!r} does not exist; give the mmWave Studio JSON next to the capture") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path.name!r} is not valid JSON ({exc}); re-export it from mmWave Studio") from None
    if not isinstance(data, dict):
        raise FormatError(f"{path.name!r}: top level is {type(data).__name__}, expected a JSON object")
    return data


# --------------------------------------------------------------------------- parse


def _parse_profile(p: dict, file: Path, where: str) -> Profile:
    num = (int, float)
    return Profile(
        profile_id=_get(p, "profileId", file, where, (int,)),
        start_freq_hz=float(_get(p, "startFreqConst_GHz", file, where, num)) * 1e9,
        idle_s=float(_get(p, "idleTimeConst_usec", file, where, num)) * 1e-6,
        adc_start_s=float(_get(p, "adcStartTimeConst_usec", file, where, num)) * 1e-6,
        ramp_end_s=float(_get(p, "rampEndTime_usec", file, where, num)) * 1e-6,
        slope_hz_per_s=float(_get(p, "freqSlopeConst_MHz_usec", file, where, num)) * 1e12,
        tx_start_s=float(_get(p, "txStartTime_usec", file, where, num, default=0.0)) * 1e-6,
        n_samples=_get(p, "numAdcSamples", file, where, (int,)),
        sample_rate_hz=float(_get(p, "digOutSampleRate", file, where, num)) * 1e3,
        rx_gain_db=_rx_gain_db(_get(p, "rxGain_dB", file, where, num + (str,), default=30.0), file, where),
    )


def _parse_chirp(c: dict, file: Path, where: str) -> Chirp:
    num = (int, float)
    return Chirp(
        start_idx=_get(c, "chirpStartIdx", file, where, (int,)),
        end_idx=_get(c, "chirpEndIdx", file, where, (int,)),
        profile_id=_get(c, "profileId", file, where, (int,)),
        start_freq_var_hz=float(_get(c, "startFreqVar_MHz", file, where, num, default=0.0)) * 1e6,
        slope_var_hz_per_s=float(_get(c, "freqSlopeVar_KHz_usec", file, where, num, default=0.0)) * 1e9,
        idle_var_s=float(_get(c, "idleTimeVar_usec", file, where, num, default=0.0)) * 1e-6,
        adc_start_var_s=float(_get(c, "adcStartTimeVar_usec", file, where, num, default=0.0)) * 1e-6,
        tx_enable=_mask(_get(c, "txEnable", file, where, (str, int)), file, f"{where}.txEnable"),
    )


def _parse_frame(rf: dict, file: Path, where: str) -> FrameConfig:
    waveform = rf.get("waveformType", "singleFrameChirp")
    if waveform == "advancedFrameChirp" or ("rlAdvFrameCfg_t" in rf and "rlFrameCfg_t" not in rf):
        w = f"{where}.rlAdvFrameCfg_t.frameSeq"
        adv = _get(rf, "rlAdvFrameCfg_t", file, where, (dict,))
        seq = _get(adv, "frameSeq", file, f"{where}.rlAdvFrameCfg_t", (dict,))
        subs = _get(seq, "subFrameCfg", file, w, (list,))
        n_sub = _get(seq, "numOfSubFrames", file, w, (int,), default=len(subs))
        if n_sub != 1 or len(subs) < 1:
            raise FormatError(
                f"{file.name!r}: {w}.numOfSubFrames is {n_sub!r}; only one sub-frame is supported, "
                "record one sub-frame per capture"
            )
        s = subs[0]
        ws = f"{w}.subFrameCfg[0]"
        burst_loops = _get(s, "numOfBurstLoops", file, ws, (int,), default=1)
        if burst_loops != 1:
            raise FormatError(f"{file.name!r}: {ws}.numOfBurstLoops is {burst_loops!r}; only 1 is supported")
        fr = FrameConfig(
            n_frames=_get(seq, "numFrames", file, w, (int,)),
            period_s=float(_get(s, "subFramePeriodicity_msec", file, ws, (int, float), default=0.0)) * 1e-3,
            chirp_start_idx=_get(s, "chirpStartIdx", file, ws, (int,)),
            n_chirps=_get(s, "numOfChirps", file, ws, (int,)),
            n_loops=_get(s, "numLoops", file, ws, (int,)),
            n_bursts=_get(s, "numOfBurst", file, ws, (int,)),
            chirp_start_idx_offset=_get(s, "chirpStartIdxOffset", file, ws, (int,), default=0),
            advanced=True,
            burst_period_s=float(_get(s, "burstPeriodicity_msec", file, ws, (int, float), default=0.0)) * 1e-3,
        )
        bad = {k: v for k, v in (("numOfChirps", fr.n_chirps), ("numLoops", fr.n_loops), ("numOfBurst", fr.n_bursts)) if v < 1}
        if bad:
            k, v = next(iter(bad.items()))
            raise FormatError(f"{file.name!r}: {ws}.{k} is {v!r}; it must be >= 1")
        return fr
    w = f"{where}.rlFrameCfg_t"
    f = _get(rf, "rlFrameCfg_t", file, where, (dict,))
    start = _get(f, "chirpStartIdx", file, w, (int,))
    end = _get(f, "chirpEndIdx", file, w, (int,))
    loops = _get(f, "numLoops", file, w, (int,))
    if end < start:
        raise FormatError(f"{file.name!r}: {w}.chirpEndIdx is {end!r} < chirpStartIdx {start!r}")
    if loops < 1:
        raise FormatError(f"{file.name!r}: {w}.numLoops is {loops!r}; it must be >= 1")
    return FrameConfig(
        n_frames=_get(f, "numFrames", file, w, (int,)),
        period_s=float(_get(f, "framePeriodicity_msec", file, w, (int, float), default=0.0)) * 1e-3,
        chirp_start_idx=start,
        n_chirps=end - start + 1,
        n_loops=loops,
    )


def _parse_device(dev: dict, file: Path, where: str, default_id: int) -> DeviceConfig:
    rf = _get(dev, "rfConfig", file, where, (dict,))
    wr = f"{where}.rfConfig"
    chan = _get(rf, "rlChanCfg_t", file, wr, (dict,))
    adc = _get(_get(rf, "rlAdcOutCfg_t", file, wr, (dict,)), "fmt", file, f"{wr}.rlAdcOutCfg_t", (dict,))
    profs = _get(rf, "rlProfiles", file, wr, (list,))
    chirps = _get(rf, "rlChirps", file, wr, (list,))
    if not profs:
        raise FormatError(f"{file.name!r}: {wr}.rlProfiles is empty; add a profile")
    if not chirps:
        raise FormatError(f"{file.name!r}: {wr}.rlChirps is empty; add the chirp configs")
    profiles = {}
    for i, p in enumerate(profs):
        wp = f"{wr}.rlProfiles[{i}]"
        prof = _parse_profile(_get(p, "rlProfileCfg_t", file, wp, (dict,)), file, f"{wp}.rlProfileCfg_t")
        profiles[prof.profile_id] = prof
    chirp_list = [
        _parse_chirp(_get(c, "rlChirpCfg_t", file, f"{wr}.rlChirps[{i}]", (dict,)), file, f"{wr}.rlChirps[{i}].rlChirpCfg_t")
        for i, c in enumerate(chirps)
    ]
    raw = dev.get("rawDataCaptureConfig", {})
    wraw = f"{where}.rawDataCaptureConfig"
    fmt_cfg = _get(raw, "rlDevDataFmtCfg_t", file, wraw, (dict,), default={})
    lane_cfg = _get(raw, "rlDevLaneEnable_t", file, wraw, (dict,), default={})
    path_cfg = _get(raw, "rlDevDataPathCfg_t", file, wraw, (dict,), default={})
    wpath = f"{wraw}.rlDevDataPathCfg_t"
    return DeviceConfig(
        device_id=_get(dev, "mmWaveDeviceId", file, where, (int,), default=default_id),
        rx_mask=_mask(_get(chan, "rxChannelEn", file, f"{wr}.rlChanCfg_t", (str, int)), file, f"{wr}.rlChanCfg_t.rxChannelEn"),
        tx_mask=_mask(_get(chan, "txChannelEn", file, f"{wr}.rlChanCfg_t", (str, int), default=0), file, f"{wr}.rlChanCfg_t.txChannelEn"),
        adc_bits=_get(adc, "b2AdcBits", file, f"{wr}.rlAdcOutCfg_t.fmt", (int,)),
        adc_fmt=_get(adc, "b2AdcOutFmt", file, f"{wr}.rlAdcOutCfg_t.fmt", (int,)),
        iq_swap=_get(fmt_cfg, "iqSwapSel", file, f"{wraw}.rlDevDataFmtCfg_t", (int,), default=0),
        ch_interleave=_get(fmt_cfg, "chInterleave", file, f"{wraw}.rlDevDataFmtCfg_t", (int,), default=None),
        lane_mask=_mask(_get(lane_cfg, "laneEn", file, f"{wraw}.rlDevLaneEnable_t", (str, int), default=0), file, f"{wraw}.rlDevLaneEnable_t.laneEn"),
        profiles=profiles,
        chirps=chirp_list,
        frame=_parse_frame(rf, file, wr),
        waveform=str(rf.get("waveformType", "singleFrameChirp")),
        transfer_fmt_pkt0=_mask(_get(path_cfg, "transferFmtPkt0", file, wpath, (str, int), default=1), file, f"{wpath}.transferFmtPkt0"),
    )


def read_mmwave_json(path: str | Path) -> MmwaveConfig:
    """Parse ``<name>.mmwave.json``.

    ``mmWaveDevices`` may be one object (single chip, as TI ``rawDataReader.m``
    reads it) or a list with ``mmWaveDeviceId`` (the cascade).  Raises
    :class:`FormatError` naming the file and the key path on any missing or
    mistyped key.
    """
    path = Path(path)
    data = _load_json(path)
    devs = _get(data, "mmWaveDevices", path, "<top>", (dict, list))
    devs = [devs] if isinstance(devs, dict) else devs
    if not devs:
        raise FormatError(f"{path.name!r}: mmWaveDevices is empty; the file describes no device")
    devices = [_parse_device(d, path, f"mmWaveDevices[{i}]", i) for i, d in enumerate(devs)]
    devices.sort(key=lambda d: d.device_id)
    return MmwaveConfig(path, devices)


def read_setup_json(path: str | Path) -> SetupConfig:
    """Parse ``<name>.setup.json`` (mmWave Studio) or a DCA1000 CLI ``cf.json``."""
    path = Path(path)
    data = _load_json(path)
    dca = data.get("DCA1000Config", {})
    if not isinstance(dca, dict):
        raise FormatError(f"{path.name!r}: DCA1000Config is {dca!r}; expected a JSON object")
    cap = data.get("capturedFiles", {})
    files: list[str] = []
    if isinstance(cap, dict):
        for i, f in enumerate(cap.get("files", []) or []):
            if not isinstance(f, dict):
                raise FormatError(f"{path.name!r}: capturedFiles.files[{i}] is {f!r}; expected an object")
            name = f.get("processedFileName") or f.get("rawFileName")
            if name:
                files.append(str(name))
    lvds = dca.get("lvdsMode")
    if lvds is not None and lvds not in (1, 2):
        raise FormatError(f"{path.name!r}: DCA1000Config.lvdsMode is {lvds!r}; valid: 1 (4 lanes), 2 (2 lanes)")
    fmt_mode = dca.get("dataFormatMode")
    if fmt_mode is not None and (fmt_mode not in (1, 2, 3) or isinstance(fmt_mode, bool)):
        raise FormatError(f"{path.name!r}: DCA1000Config.dataFormatMode is {fmt_mode!r}; valid: 1 (12 bit), 2 (14 bit), 3 (16 bit)")
    ports = (dca.get("dataFormatConfig") or {}).get("dataPortConfig") if isinstance(dca.get("dataFormatConfig"), dict) else None
    adc_port = None
    if isinstance(ports, list):
        port_dicts = [q for q in ports if isinstance(q, dict)]
        adc_port = next((q for q in port_dicts if q.get("portIdx") == 0), port_dicts[0] if port_dicts else None)
    data_type = adc_port.get("dataType") if adc_port else None
    if data_type is not None and data_type not in ("complex", "real"):
        raise FormatError(f"{path.name!r}: DCA1000Config.dataFormatConfig.dataPortConfig dataType is {data_type!r}; "
                          "valid: 'complex', 'real'")
    mode = dca.get("dataLoggingMode")
    if mode is not None and mode != "raw":
        raise FormatError(f"{path.name!r}: DCA1000Config.dataLoggingMode is {mode!r}; only 'raw' captures are supported")
    return SetupConfig(
        path=path,
        config_used=data.get("configUsed"),
        device=data.get("mmWaveDevice"),
        capture_hardware=data.get("captureHardware"),
        logging_mode=mode,
        file_base_path=cap.get("fileBasePath") if isinstance(cap, dict) else None,
        files=files,
        lvds_mode=lvds,
        data_format_mode=fmt_mode,
        data_type=data_type,
    )


# --------------------------------------------------------------------------- write


def profile_dict(p: Profile) -> dict:
    """``rlProfileCfg_t`` in mmWave Studio units."""
    return {
        "profileId": p.profile_id,
        "pfVcoSelect": "0x0",
        "startFreqConst_GHz": p.start_freq_hz / 1e9,
        "idleTimeConst_usec": p.idle_s * 1e6,
        "adcStartTimeConst_usec": p.adc_start_s * 1e6,
        "rampEndTime_usec": p.ramp_end_s * 1e6,
        "txOutPowerBackoffCode": "0x0",
        "txPhaseShifter": "0x0",
        "freqSlopeConst_MHz_usec": p.slope_hz_per_s / 1e12,
        "txStartTime_usec": p.tx_start_s * 1e6,
        "numAdcSamples": p.n_samples,
        "digOutSampleRate": p.sample_rate_hz / 1e3,
        "hpfCornerFreq1": 0,
        "hpfCornerFreq2": 0,
        "rxGain_dB": f"0x{int(round(p.rx_gain_db)):X}",  # hex, as mmWave Studio writes it
    }


def chirp_dict(c: Chirp) -> dict:
    """``rlChirpCfg_t`` in mmWave Studio units."""
    return {
        "chirpStartIdx": c.start_idx,
        "chirpEndIdx": c.end_idx,
        "profileId": c.profile_id,
        "startFreqVar_MHz": c.start_freq_var_hz / 1e6,
        "freqSlopeVar_KHz_usec": c.slope_var_hz_per_s / 1e9,
        "idleTimeVar_usec": c.idle_var_s * 1e6,
        "adcStartTimeVar_usec": c.adc_start_var_s * 1e6,
        "txEnable": hex(c.tx_enable),
    }


def _frame_dict(f: FrameConfig, n_samples: int) -> dict:
    if not f.advanced:
        return {
            "waveformType": "singleFrameChirp",
            "rlFrameCfg_t": {
                "chirpStartIdx": f.chirp_start_idx,
                "chirpEndIdx": f.chirp_start_idx + f.n_chirps - 1,
                "numLoops": f.n_loops,
                "numFrames": f.n_frames,
                "numAdcSamples": 2 * n_samples,
                "framePeriodicity_msec": f.period_s * 1e3,
                "triggerSelect": 1,
                "frameTriggerDelay": 0.0,
            },
        }
    sub = {
        "forceProfileIdx": 0,
        "chirpStartIdx": f.chirp_start_idx,
        "numOfChirps": f.n_chirps,
        "numLoops": f.n_loops,
        "burstPeriodicity_msec": f.burst_period_s * 1e3,
        "chirpStartIdxOffset": f.chirp_start_idx_offset,
        "numOfBurst": f.n_bursts,
        "numOfBurstLoops": 1,
        "subFramePeriodicity_msec": f.period_s * 1e3,
    }
    return {
        "waveformType": "advancedFrameChirp",
        "rlAdvFrameCfg_t": {
            "frameSeq": {
                "forceProfile": 0,
                "numOfSubFrames": 1,
                "loopBackCfg": 0,
                "subFrameTrigger": 0,
                "subFrameCfg": [sub],
                "numFrames": f.n_frames,
                "triggerSelect": 1,
                "frameTrigDelay_usec": 0.0,
            },
            "frameData": {
                "numSubFrames": 1,
                "subframeDataCfg": [
                    {"totalChirps": f.chirps_per_frame, "numAdcSamples": 2 * n_samples, "numChirpsInDataPacket": 1}
                ],
            },
        },
    }


def device_dict(d: DeviceConfig) -> dict:
    """One ``mmWaveDevices`` entry as mmWave Studio writes it (the keys this module reads, and a few more)."""
    n_samples = next(iter(d.profiles.values())).n_samples
    rf = {
        "MIMOScheme": "TDM",
        "rlChanCfg_t": {"rxChannelEn": hex(d.rx_mask), "txChannelEn": hex(d.tx_mask), "cascading": 0 if d.device_id == 0 else 2},
        "rlAdcOutCfg_t": {"fmt": {"b2AdcBits": d.adc_bits, "b2AdcOutFmt": d.adc_fmt, "b8FullScaleReducFctr": 0}},
        "rlProfiles": [{"rlProfileCfg_t": profile_dict(p)} for p in d.profiles.values()],
        "rlChirps": [{"rlChirpCfg_t": chirp_dict(c)} for c in d.chirps],
    }
    rf.update(_frame_dict(d.frame, n_samples))
    return {
        "mmWaveDeviceId": d.device_id,
        "rfConfig": rf,
        "rawDataCaptureConfig": {
            "rlDevDataFmtCfg_t": {"iqSwapSel": d.iq_swap}
            | ({} if d.ch_interleave is None else {"chInterleave": d.ch_interleave}),
            "rlDevDataPathCfg_t": {"intfSel": 1, "transferFmtPkt0": hex(d.transfer_fmt_pkt0), "transferFmtPkt1": "0x0"},
            "rlDevLaneEnable_t": {"laneEn": hex(d.lane_mask)},
        },
        "monitoringConfig": {},
    }


def write_mmwave_json(path: str | Path, devices: list[DeviceConfig], *, as_list: bool | None = None) -> Path:
    """Write ``<name>.mmwave.json``; one device is written as an object unless ``as_list``."""
    path = Path(path)
    as_list = len(devices) > 1 if as_list is None else as_list
    body = [device_dict(d) for d in devices]
    data = {
        "configGenerator": {"createdBy": "radarflow", "createdOn": "", "isConfigIntermediate": 0},
        "currentVersion": {"jsonCfgVersion": {"major": 0, "minor": 4, "patch": 0}},
        "mmWaveDevices": body if as_list else body[0],
    }
    path.write_text(json.dumps(data, indent=2), encoding="utf-8")
    return path


def write_setup_json(
    path: str | Path,
    *,
    config_used: str,
    device: str,
    files: list[str],
    file_base_path: str = ".",
) -> Path:
    """Write ``<name>.setup.json`` as mmWave Studio does for a DCA1000 raw capture."""
    path = Path(path)
    data = {
        "configUsed": config_used,
        "mmWaveDevice": device,
        "captureHardware": "DCA1000",
        "DCA1000Config": {"dataLoggingMode": "raw", "dataTransferMode": "LVDSCapture", "dataCaptureMode": "ethernetStream"},
        "capturedFiles": {
            "fileBasePath": file_base_path,
            "files": [{"processedFileName": f, "rawFileName": f} for f in files],
        },
    }
    path.write_text(json.dumps(data, indent=2), encoding="utf-8")
    return path


# --------------------------------------------------------------------------- per tx_config view


@dataclass(frozen=True)
class TxConfigTable:
    """What each SPEC ``tx_config`` of one device uses: its profile, chirp configs and start frequencies."""

    profile: Profile
    chirps: tuple[Chirp, ...]  # (tx_config,)
    start_freq_hz: tuple[float, ...]  # (tx_config,)


def tx_config_table(dev: DeviceConfig, file: Path) -> TxConfigTable:
    """Resolve the chirp config of every tx_config of ``dev`` and check they share one profile.

    The SPEC dataset holds one slope, sample rate and timing per radar, so all
    chirps of a frame must use profiles with the same slope, ADC samples,
    sample rate and timings, and no slope/idle/ADC-start variation.
    """
    where = f"{file.name!r}: device {dev.device_id}"
    chirps = tuple(dev.chirp(dev.frame.chirp_index(c), where) for c in range(dev.frame.n_tx_config))
    prof0 = None
    freqs = []
    for ch in chirps:
        if ch.profile_id not in dev.profiles:
            raise FormatError(
                f"{where}: chirp {ch.start_idx}..{ch.end_idx} uses profileId {ch.profile_id!r}; "
                f"defined profiles: {sorted(dev.profiles)}"
            )
        p = dev.profiles[ch.profile_id]
        if prof0 is None:
            prof0 = p
        key = ("slope_hz_per_s", "n_samples", "sample_rate_hz", "adc_start_s", "idle_s", "ramp_end_s")
        if any(getattr(p, k) != getattr(prof0, k) for k in key):
            raise FormatError(
                f"{where}: the frame mixes profiles {prof0.profile_id} and {p.profile_id} with different "
                "slope/samples/timing; radarflow stores one chirp profile per radar, record one profile per capture"
            )
        if ch.slope_var_hz_per_s or ch.idle_var_s or ch.adc_start_var_s:
            raise FormatError(
                f"{where}: chirp {ch.start_idx}..{ch.end_idx} varies slope/idle/adcStart "
                f"({ch.slope_var_hz_per_s!r} Hz/s, {ch.idle_var_s!r} s, {ch.adc_start_var_s!r} s); "
                "only startFreqVar_MHz may vary between tx configurations"
            )
        freqs.append(p.start_freq_hz + ch.start_freq_var_hz)
    assert prof0 is not None
    return TxConfigTable(prof0, chirps, tuple(freqs))
