"""``format: muldar``: multi-radar AWR2243BOOST recordings as the public MulDar code writes them.

One capture is one recording folder holding every radar
(``github.com/xsun2445/MulDar``, ``MultiRadarManager``)::

    <recording>/configs.yml        yaml.dump of the run-time params dict
    <recording>/radar_<idx>.bin    one per activated radar, DCA1000 LVDS payload, UDP headers removed
    <recording>/radar_<idx>_log.csv  (optional, per-packet log; not read)

The public dataset tree ``adcData/<subset>/<YYYYMMDD_HHMMSS>[suffix]/`` is made
of such folders; a capture path may point at a recording folder, or at a
folder holding exactly one recording (``adcData/car/0_left_side_0/``).

Binary layout of ``radar_<idx>.bin`` (``utils.readDCA1000`` +
``readDCA1000Robust``): little-endian int16; every 8 values are one complex
sample of the 4 RX, ``[I_rx0..I_rx3, Q_rx0..Q_rx3]``; a frame is
``num_config (6) x num_adc (256)`` such samples, slot-major.  The flat int16
index of (frame f, slot c, sample n, rx r) is ``8 ((f C + c) N + n) + r`` for
I and that ``+ 4`` for Q.  Slot ``c`` is transmitted by the radar with
``idx == c // 2`` using TX0 (``c`` even) or TX2 (``c`` odd); in the other slots
a radar only receives (bistatic channels).

Sign convention
---------------
The public code forms ``x = I + jQ`` and needs no conjugation to reach SPEC
section 1 (positive delay -> positive beat frequency): its backprojection
(``sar.bistatic_sar_bp_gpu``) reads a numpy FFT at bin ``ref_idx + r / dr`` for
an excess path ``r > 0`` (positive IF bins; ``ref_idx`` 0 monostatic, 256 of
1024 after the direct-path sync) and matched-filters with
``exp(-j 2 pi r / lambda)``, the conjugate of SPEC's ``exp(+j 2 pi f0 tau)``.
So this reader returns ``I + jQ`` unchanged, and the writer stores it the
same way.

Interpretations (written down because the files do not say)
-------------------------------------------------------------
* ``ramp_cfg`` units as in the public ``configs.yml``: ``Fs`` Hz, ``f0`` Hz,
  ``slope`` Hz/s, ``adc_start_time`` / ``ramp_time`` / ``tx_start_time`` s, but
  ``idel_time`` in microseconds (``50.0``); an ``idel_time`` below 1e-3 is taken
  as seconds.
* The start frequency defaults to ``ramp_cfg.f0`` (what the file says).  The
  public file says 77.01e9, whose 4.99 GHz sweep would end at 82 GHz outside
  the AWR2243's 76-81 GHz band; the part's ``extra_attrs["start_freq_warning"]``
  says so and names the ``start_freq_hz`` option (probably 76.01e9).
* Poses ``activated_radar[i].pose = [x, y, yaw_deg]`` are SPEC poses as they
  stand: the public ``radar_to_global`` puts the array element at offset
  ``k d`` at ``pose_xy + k d (-sin yaw, cos yaw)``, i.e. local +y to the left of
  boresight, reference point RX0, as SPEC's ``ti-awr2243boost`` table.
* Slots whose transmitter ``idx`` is not an activated radar (radar 1 absent in
  the car scenes) get ``tx_config_radar = -1`` and zero weights everywhere.
* ``num_trigger`` (frames per radar) is compared with the whole frames a
  ``radar_<idx>.bin`` holds; a difference is a warning
  (``extra_attrs["frame_count_warning"]``, printed by ``radarflow ingest``), not
  an error: the public code uses every frame it finds, and recordings in its
  dataset may be shorter than their ``num_trigger``.
* A trailing partial frame (the recorder stopped mid-frame) is an error unless
  ``options.truncate: true``; then it is dropped, as ``readDCA1000Robust``
  does, and counted in ``stats["trailing_bytes"]``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import yaml

from radarflow.catalog.formats import register
from radarflow.catalog.formats.base import ChirpParams, FmcwPart, FormatError

CONFIG_NAME = "configs.yml"
MODEL = "ti-awr2243boost"
N_TX = 2
BAND_HZ = (76e9, 81e9)
"""AWR2243 RF band."""
OPTIONS = ("start_freq_hz", "rx_start_offsets_hz", "truncate")


class _ConfigLoader(yaml.SafeLoader):
    """SafeLoader that reads ``!!python/tuple`` and other python tags as plain data (no code runs)."""


def _construct_python(loader: yaml.SafeLoader, suffix: str, node: yaml.Node) -> Any:
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    return loader.construct_scalar(node)


_ConfigLoader.add_multi_constructor("tag:yaml.org,2002:python/", _construct_python)


def radar_file(folder: Path, idx: int) -> Path:
    """``radar_<idx>.bin`` in a recording folder."""
    return Path(folder) / f"radar_{idx}.bin"


def find_recording(path: Path) -> Path:
    """The recording folder (holding ``configs.yml``) that ``path`` names.

    ``path`` is a recording folder, or a folder holding exactly one recording
    somewhere below it (the public tree's ``adcData/car/<view>/<timestamp>``).
    """
    path = Path(path)
    if (path / CONFIG_NAME).is_file():
        return path
    if not path.is_dir():
        raise FormatError(
            f"MulDar capture path {str(path)!r} is not a folder; give the recording folder holding configs.yml"
        )
    found = sorted(p.parent for p in path.rglob(CONFIG_NAME))
    if len(found) == 1:
        return found[0]
    if not found:
        raise FormatError(
            f"{str(path)!r} holds no {CONFIG_NAME}; a MulDar recording folder holds configs.yml and radar_<idx>.bin"
        )
    names = ", ".join(str(p.relative_to(path)) for p in found[:5])
    raise FormatError(
        f"{str(path)!r} holds {len(found)} MulDar recordings ({names}...); point the capture path at one of them"
    )


def load_config(folder: Path) -> dict:
    """Parse ``configs.yml`` (``yaml.dump`` output; python tags are read as plain data)."""
    path = Path(folder) / CONFIG_NAME
    try:
        data = yaml.load(path.read_text(), Loader=_ConfigLoader)  # noqa: S506 - SafeLoader subclass
    except OSError as e:
        raise FormatError(f"cannot read {path}: {e.strerror}; a MulDar recording folder holds configs.yml") from None
    except yaml.YAMLError as e:
        raise FormatError(
            f"{path.name} in {str(folder)!r} is not valid YAML ({str(e).splitlines()[0]}); re-export it"
        ) from None
    if not isinstance(data, dict):
        raise FormatError(f"{path.name} in {str(folder)!r} holds a {type(data).__name__}, not a mapping of params")
    return data


def _num(cfg: dict, key: str, where: str, *, integer: bool = False) -> float | int:
    if key not in cfg:
        raise FormatError(f"{where}.{key} is missing from configs.yml; add it (the public recorder writes it)")
    try:
        val = float(cfg[key])
    except (TypeError, ValueError):
        raise FormatError(f"configs.yml {where}.{key} = {cfg[key]!r} is not a number") from None
    if not math.isfinite(val) or (integer and val != int(val)):
        raise FormatError(
            f"configs.yml {where}.{key} = {cfg[key]!r} is not a finite {'integer' if integer else 'number'}"
        )
    return int(val) if integer else val


# ramp_cfg is in SI units (the public configs.yml: f0 7.701e10, slope 3.8817e13, Fs 2.15e6 ...); a file
# written in mmWave Studio units (slope 38.8 MHz/us, Fs 2150 ksps, times in us) would otherwise image nonsense.
_SI_RANGES = {  # key: (low, high, unit, the value in mmWave Studio units -> SI)
    "f0": (1e9, 1e12, "Hz", "77.0 GHz is 7.7e10"),
    "slope": (1e11, 1e15, "Hz/s", "38.8 MHz/us is 3.88e13"),
    "Fs": (1e4, 1e9, "Hz", "2150 ksps is 2.15e6"),
    "adc_start_time": (0.0, 1e-3, "s", "7 us is 7e-6"),
    "ramp_time": (1e-7, 1e-2, "s", "60 us is 6e-5"),
}


def _si(ramp: dict, key: str) -> float:
    """``ramp_cfg[key]`` checked to be a plausible value in SI units (one line naming the unit otherwise)."""
    val = _num(ramp, key, "ramp_cfg")
    lo, hi, unit, example = _SI_RANGES[key]
    if not lo <= val <= hi:
        raise FormatError(
            f"configs.yml ramp_cfg.{key} = {ramp[key]!r} is not a plausible value in {unit}; ramp_cfg is in SI units "
            f"({unit}: {lo:g} to {hi:g}; e.g. {example})"
        )
    return val


class MuldarConfig:
    """What ``configs.yml`` says, checked: radars, frame shape and chirp parameters (SI units)."""

    def __init__(self, folder: Path, data: dict):
        self.folder = Path(folder)
        chirp = data.get("chirp_cfg")
        ramp = data.get("ramp_cfg")
        act = data.get("activated_radar")
        for key, val, kind in (("chirp_cfg", chirp, dict), ("ramp_cfg", ramp, dict), ("activated_radar", act, list)):
            if not isinstance(val, kind) or not val:
                raise FormatError(
                    f"configs.yml in {str(folder)!r}: {key} is missing or empty; the public recorder writes it"
                )
        self.n_rx = _num(chirp, "num_ch", "chirp_cfg", integer=True)
        self.n_config = _num(chirp, "num_config", "chirp_cfg", integer=True)
        self.n_sample = _num(chirp, "num_adc", "chirp_cfg", integer=True)
        n_chirp = int(_num(chirp, "num_chirp", "chirp_cfg", integer=True)) if "num_chirp" in chirp else 1
        if n_chirp != 1:
            raise FormatError(
                f"configs.yml chirp_cfg.num_chirp = {n_chirp!r}; the MulDar layout has 1 chirp per slot and frame"
            )
        if "num_adc" in ramp and _num(ramp, "num_adc", "ramp_cfg", integer=True) != self.n_sample:
            raise FormatError(
                f"configs.yml ramp_cfg.num_adc = {ramp['num_adc']!r} but chirp_cfg.num_adc = {self.n_sample}; make them agree"
            )
        self.f0_hz = _si(ramp, "f0")
        self.slope_hz_per_s = _si(ramp, "slope")
        self.sample_rate_hz = _si(ramp, "Fs")
        self.adc_start_s = _si(ramp, "adc_start_time")
        self.ramp_end_s = _si(ramp, "ramp_time")
        idle = _num(ramp, "idel_time", "ramp_cfg") if "idel_time" in ramp else 0.0
        self.idle_s = idle * 1e-6 if idle >= 1e-3 else idle
        self.period_s = (
            float(data["period_frame"]) * 1e-3 if isinstance(data.get("period_frame"), (int, float)) else None
        )
        trig = data.get("num_trigger")
        self.num_trigger = int(trig) if isinstance(trig, int) and not isinstance(trig, bool) and trig > 0 else None
        self.radars = [self._radar(i, r) for i, r in enumerate(act)]
        idxs = [r["idx"] for r in self.radars]
        if len(set(idxs)) != len(idxs):
            raise FormatError(f"configs.yml activated_radar idx values {idxs!r} repeat; each radar needs its own idx")
        if self.n_config < 2 * (max(idxs) + 1):
            raise FormatError(
                f"configs.yml chirp_cfg.num_config = {self.n_config} but radar idx {max(idxs)} transmits in slots "
                f"{2 * max(idxs)}, {2 * max(idxs) + 1}; num_config must be at least {2 * (max(idxs) + 1)}"
            )

    @staticmethod
    def _radar(i: int, r: Any) -> dict:
        where = f"activated_radar[{i}]"
        if not isinstance(r, dict):
            raise FormatError(f"configs.yml {where} is a {type(r).__name__}; expected a mapping with idx, name, pose")
        idx = _num(r, "idx", where, integer=True)
        if idx < 0:
            raise FormatError(f"configs.yml {where}.idx = {idx!r} is negative")
        pose = r.get("pose")
        if pose is not None:
            try:
                pose = [float(v) for v in pose]
            except (TypeError, ValueError):
                pose = None
            if pose is None or len(pose) != 3 or not all(math.isfinite(v) for v in pose):
                raise FormatError(f"configs.yml {where}.pose = {r.get('pose')!r}; expected [x, y, yaw_deg]")
        return {
            "idx": int(idx),
            "name": str(r.get("name", f"radar{idx}")),
            "pose": pose,
            "mono": r.get("mono_chirp_idx"),
        }

    @property
    def frame_bytes(self) -> int:
        """Bytes per frame and radar: rx x slots x samples x (I, Q) x 2 B."""
        return self.n_rx * self.n_config * self.n_sample * 2 * 2

    def frame_text(self) -> str:
        return f"{self.n_rx} rx x {self.n_config} slots x {self.n_sample} samples x 4 B"

    def slot_radar_idx(self, c: int) -> int:
        return c // 2


def _sweep_warning(f0: float, slope: float, ramp_end: float, source: str) -> str | None:
    top = f0 + slope * ramp_end
    if f0 < BAND_HZ[0] or top > BAND_HZ[1]:
        return (
            f"{source} = {f0 / 1e9:.5g} GHz sweeps to {top / 1e9:.5g} GHz, outside the AWR2243 band "
            f"{BAND_HZ[0] / 1e9:.0f}-{BAND_HZ[1] / 1e9:.0f} GHz; the public recordings were probably programmed "
            f"at 76.01e9: set options.start_freq_hz if so"
        )
    return None


@register
class MuldarReader:
    """Reader of one MulDar recording folder (all radars); see the module docstring.

    Parameters
    ----------
    capture : radarflow.schemas.manifest.Capture
        ``path`` is the recording folder; ``options`` may hold ``start_freq_hz``
        (scalar or one per slot, Hz), ``rx_start_offsets_hz`` (n_radar x n_radar,
        receiving x transmitting radar, Hz) and ``truncate`` (bool).
    base_dir : Path
        The manifest folder.
    radars : list of radarflow.schemas.manifest.Radar
        The manifest's radars, in ``configs.yml``'s ``activated_radar`` order.
    """

    format: ClassVar[str] = "muldar"

    def __init__(self, capture, base_dir: Path, radars):
        self.capture = capture
        self.path = Path(base_dir) / capture.path
        self.options = dict(capture.options or {})
        self.radars = list(radars or [])
        self._config: MuldarConfig | None = None
        self._parts: dict[str, tuple[Path, MuldarConfig]] = {}

    @property
    def folder(self) -> Path:
        return find_recording(self.path)

    def config(self) -> MuldarConfig:
        if self._config is None:
            folder = self.folder
            self._config = MuldarConfig(folder, load_config(folder))
        return self._config

    def sources(self) -> list[Path]:
        cfg = self.config()
        return [cfg.folder / CONFIG_NAME] + [radar_file(cfg.folder, r["idx"]) for r in cfg.radars]

    def _pose_note(self, radar, entry: dict) -> str | None:
        """A note when configs.yml puts the radar elsewhere than the manifest, whose pose wins (SPEC 2)."""
        k = self.capture.pose
        if entry["pose"] is None or k is None or k >= len(radar.poses):
            return None
        mine = radar.poses[k]
        x, y, yaw = entry["pose"]
        if math.hypot(x - mine.x, y - mine.y) <= 1e-3 and abs((yaw - mine.yaw_deg + 180.0) % 360.0 - 180.0) <= 0.1:
            return None
        return (f"configs.yml puts radar {radar.name!r} at [{x:g}, {y:g}, {yaw:g}] but the manifest's pose {k} is "
                f"[{mine.x:g}, {mine.y:g}, {mine.yaw_deg:g}]; the manifest's pose is used (leave out the radar's "
                f"poses to use configs.yml's)")

    def probe(self) -> list[FmcwPart]:
        cfg = self.config()
        self._check_options(cfg)
        self._check_radars(cfg)
        f0, source = self._start_freq(cfg)
        warning = _sweep_warning(float(np.max(f0)), cfg.slope_hz_per_s, cfg.ramp_end_s, source)
        offsets = self._rx_offsets(cfg)
        slot_radar = self._slot_radar(cfg)
        parts = []
        for k, (radar, entry) in enumerate(zip(self.radars, cfg.radars)):
            path = radar_file(cfg.folder, entry["idx"])
            n_frame, trailing = self._n_frames(cfg, path)
            weights = np.zeros((cfg.n_config, N_TX), np.complex64)
            weights[2 * entry["idx"], 0] = 1.0
            weights[2 * entry["idx"] + 1, 1] = 1.0
            extra = _extra_attrs(cfg, k, entry, source, warning, offsets, slot_radar)
            note = self._pose_note(radar, entry)
            if note:
                extra["pose_warning"] = note
            if cfg.num_trigger is not None and n_frame != cfg.num_trigger:
                extra["frame_count_warning"] = (
                    f"{path.name} holds {n_frame} frames but configs.yml num_trigger is {cfg.num_trigger} ("
                    + ("the recording stopped early" if n_frame < cfg.num_trigger
                       else "more frames than triggered: check that configs.yml belongs to this recording")
                    + "); every frame in the file is used, as the public code does"
                )
            part = FmcwPart(
                radar=radar.name,
                n_frame=n_frame,
                n_tx_config=cfg.n_config,
                n_chirp=1,
                n_rx=cfg.n_rx,
                n_sample=cfg.n_sample,
                start_freq_hz=np.asarray(f0, float).copy(),
                slope_hz_per_s=cfg.slope_hz_per_s,
                sample_rate_hz=cfg.sample_rate_hz,
                adc_start_s=cfg.adc_start_s,
                idle_s=cfg.idle_s,
                ramp_end_s=cfg.ramp_end_s,
                tx_weights=weights,
                tx_config_radar=slot_radar.copy(),
                frame_valid=np.ones(n_frame, bool),
                pose=None if entry["pose"] is None else dict(zip(("x", "y", "yaw_deg"), entry["pose"])),
                extra_attrs=extra,
                stats={"trailing_bytes": trailing} if trailing else {},
            )
            self._parts[radar.name] = (path, cfg)
            parts.append(part)
        if self.capture.radar is not None:  # a capture entry may name one radar of the recording
            parts = [p for p in parts if p.radar == self.capture.radar]
        return parts

    def read(self, part: FmcwPart, start: int, stop: int) -> np.ndarray:
        """Frames ``[start, stop)`` as complex64 (tx_config, frame, chirp=1, rx, sample), ADC counts."""
        if part.radar not in self._parts:
            self.probe()
        try:
            path, cfg = self._parts[part.radar]
        except KeyError:
            raise FormatError(
                f"radar {part.radar!r} is not in this MulDar capture; its radars: {', '.join(self._parts)}"
            ) from None
        if not 0 <= start <= stop <= part.n_frame:
            raise ValueError(f"frames [{start}, {stop}) are outside [0, {part.n_frame}) of {path.name}")
        n = stop - start
        with open(path, "rb") as f:
            f.seek(start * cfg.frame_bytes)
            raw = np.fromfile(f, dtype="<i2", count=n * cfg.frame_bytes // 2)
        if raw.size != n * cfg.frame_bytes // 2:
            raise FormatError(
                f"{path.name} ended early: frames [{start}, {stop}) need {n * cfg.frame_bytes} bytes; the file changed after probe"
            )
        return decode_frames(raw, cfg.n_config, cfg.n_sample, cfg.n_rx)

    # -- checks -----------------------------------------------------------------
    def _check_options(self, cfg: MuldarConfig) -> None:
        unknown = sorted(set(self.options) - set(OPTIONS))
        if unknown:
            raise FormatError(
                f"muldar capture {self.capture.path!r}: unknown option(s) {unknown!r}; valid: {', '.join(OPTIONS)}"
            )

    def _check_radars(self, cfg: MuldarConfig) -> None:
        names = [r.name for r in self.radars]
        if len(self.radars) != len(cfg.radars):
            listed = [f"{r['name']} (idx {r['idx']})" for r in cfg.radars]
            raise FormatError(
                f"{cfg.folder / CONFIG_NAME} activates {len(cfg.radars)} radar(s) {listed!r} but the manifest lists "
                f"{len(names)} {names!r}; list one manifest radar per activated_radar entry, in that order"
            )
        own = [r["name"].lower() for r in cfg.radars]
        if sorted(own) == sorted(n.lower() for n in names) and own != [n.lower() for n in names]:
            raise FormatError(
                f"{cfg.folder / CONFIG_NAME} activates radars in the order {[r['name'] for r in cfg.radars]!r} but the "
                f"manifest lists {names!r}; list the manifest radars in activated_radar order"
            )
        for r in self.radars:
            if r.model != MODEL:
                raise FormatError(
                    f"manifest radar {r.name!r} has model {r.model!r}; MulDar recordings come from {MODEL!r}"
                )
        if cfg.n_rx != 4:
            raise FormatError(f"{cfg.folder / CONFIG_NAME} chirp_cfg.num_ch = {cfg.n_rx}; the {MODEL} has 4 RX")
        for entry in cfg.radars:
            path = radar_file(cfg.folder, entry["idx"])
            if not path.is_file():
                raise FormatError(
                    f"{path.name} is missing from {str(cfg.folder)!r}; configs.yml activates radar idx {entry['idx']} ({entry['name']!r})"
                )

    def _n_frames(self, cfg: MuldarConfig, path: Path) -> tuple[int, int]:
        size = path.stat().st_size
        n, rest = divmod(size, cfg.frame_bytes)
        if rest and not self.options.get("truncate", False):
            raise FormatError(
                f"{path.name} is {size:,} bytes, not a whole number of frames; a frame is {cfg.frame_bytes:,} bytes "
                f"({cfg.frame_text()}); set options.truncate: true to drop the trailing {rest:,} bytes"
            )
        if n == 0:
            raise FormatError(
                f"{path.name} is {size:,} bytes, less than one frame of {cfg.frame_bytes:,} bytes ({cfg.frame_text()})"
            )
        return n, rest

    def _start_freq(self, cfg: MuldarConfig) -> tuple[np.ndarray, str]:
        if "start_freq_hz" not in self.options:
            return np.full(cfg.n_config, cfg.f0_hz), "configs.yml ramp_cfg.f0"
        val = self.options["start_freq_hz"]
        try:
            arr = np.broadcast_to(np.asarray(val, float), (cfg.n_config,)).copy()
        except (TypeError, ValueError):
            raise FormatError(
                f"options.start_freq_hz = {val!r}; give one frequency in Hz or {cfg.n_config} (one per slot)"
            ) from None
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise FormatError(f"options.start_freq_hz = {val!r} must be positive and finite (Hz)")
        return arr, "options.start_freq_hz"

    def _rx_offsets(self, cfg: MuldarConfig) -> np.ndarray | None:
        val = self.options.get("rx_start_offsets_hz")
        if val is None:
            return None
        n = len(cfg.radars)
        try:
            arr = np.asarray(val, float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != (n, n) or not np.all(np.isfinite(arr)):
            raise FormatError(
                f"options.rx_start_offsets_hz = {val!r}; give a {n} x {n} list (receiving x transmitting radar, Hz)"
            )
        return arr

    def _slot_radar(self, cfg: MuldarConfig) -> np.ndarray:
        by_idx = {r["idx"]: k for k, r in enumerate(cfg.radars)}
        return np.array([by_idx.get(cfg.slot_radar_idx(c), -1) for c in range(cfg.n_config)], np.int64)


def _extra_attrs(
    cfg: MuldarConfig,
    k: int,
    entry: dict,
    source: str,
    warning: str | None,
    offsets: np.ndarray | None,
    slot_radar: np.ndarray,
) -> dict[str, Any]:
    """What the part carries beyond SPEC's variables: provenance, warnings and receive offsets."""
    extra: dict[str, Any] = {
        "muldar_idx": entry["idx"],
        "muldar_name": entry["name"],
        "start_freq_source": source,
    }
    if cfg.period_s is not None:
        extra["frame_period_s"] = cfg.period_s  # nominal (configs.yml period_frame), not a timestamp
    if warning:
        extra["start_freq_warning"] = warning
    if entry["mono"] is not None and list(entry["mono"]) != [2 * entry["idx"], 2 * entry["idx"] + 1]:
        extra["mono_chirp_idx_warning"] = (
            f"configs.yml mono_chirp_idx = {entry['mono']!r}; slots are assigned as the public "
            f"processing code does, [{2 * entry['idx']}, {2 * entry['idx'] + 1}]"
        )
    if offsets is not None:
        extra["rx_start_offsets_hz"] = offsets.tolist()
        extra["rx_start_offset_hz_per_tx_config"] = [
            float(offsets[k, j]) if j >= 0 else 0.0 for j in slot_radar.tolist()
        ]
    return extra


def decode_frames(raw: np.ndarray, n_config: int, n_sample: int, n_rx: int) -> np.ndarray:
    """int16 stream -> complex64 (slot, frame, chirp=1, rx, sample), ``I + jQ`` (SPEC sign; see module doc).

    ``raw`` holds whole frames: ``(frame, slot, sample, [I_rx..., Q_rx...])``.
    """
    block = raw.reshape(-1, n_config, n_sample, 2 * n_rx).astype(np.float32)
    iq = np.empty(block.shape[:3] + (n_rx,), np.complex64)
    iq.real = block[..., :n_rx]
    iq.imag = block[..., n_rx:]
    return np.ascontiguousarray(iq.transpose(1, 0, 3, 2)[:, :, None])


def encode_frames(iq: np.ndarray) -> np.ndarray:
    """Inverse of :func:`decode_frames`: (slot, frame, 1, rx, sample) complex -> int16 stream (rounded, clipped)."""
    iq = np.asarray(iq)
    if iq.ndim != 5 or iq.shape[2] != 1:
        raise ValueError(f"MulDar iq must be (slot, frame, 1 chirp, rx, sample); got shape {iq.shape!r}")
    x = iq[:, :, 0].transpose(1, 0, 3, 2)  # (frame, slot, sample, rx)
    both = np.concatenate([np.real(x), np.imag(x)], axis=-1)
    return np.clip(np.rint(both), -32768, 32767).astype("<i2").ravel()


def _scalar_start_freq(chirp: ChirpParams, n_config: int) -> float:
    f0 = np.atleast_1d(np.asarray(chirp.start_freq_hz, float))
    if f0.size not in (1, n_config) or not np.all(f0 == f0[0]):
        raise ValueError(
            f"MulDar configs.yml holds one ramp_cfg.f0; got start_freq_hz {chirp.start_freq_hz!r}. "
            f"Receive offsets go in the manifest option rx_start_offsets_hz"
        )
    return float(f0[0])


def write_muldar(
    folder: Path,
    iq_by_radar: dict[int, np.ndarray],
    *,
    chirp: ChirpParams,
    poses: list[tuple[float, float, float]],
    names: list[str] | None = None,
    extra_config: dict | None = None,
) -> list[Path]:
    """Write one MulDar recording folder as the public recorder does.

    Parameters
    ----------
    folder : Path
        The recording folder (created; e.g. ``adcData/metal/20251118_165138``).
    iq_by_radar : dict of int -> ndarray (slot, frame, 1, rx=4, sample) complex
        Per radar ``idx``, the complex ADC counts in SPEC section 1 form;
        rounded and clipped to int16.  Slot ``c`` is transmitted by radar
        ``c // 2`` (TX0 for even ``c``, TX2 for odd).  Dict order is the
        ``activated_radar`` order (and the manifest's radar order).
    chirp : ChirpParams
        One start frequency (``ramp_cfg.f0``), slope, rates and times (SI).
    poses : list of (x, y, yaw_deg)
        One per radar, in dict order; written as ``activated_radar[i].pose``.
    names : list of str, optional
        Radar names (default ``radar<idx>``).
    extra_config : dict, optional
        Extra top-level params merged into ``configs.yml`` (overriding).

    Returns
    -------
    list of Path
        ``configs.yml`` then ``radar_<idx>.bin`` in dict order.

    Notes
    -----
    ``configs.yml`` is ``yaml.dump(params)`` of a params dict shaped like the
    public root ``configs.yml`` (``chirp_cfg``, ``ramp_cfg`` with ``idel_time``
    in microseconds, ``activated_radar`` with idx/name/mono_chirp_idx/pose,
    ``num_trigger`` = frames, ``period_frame`` in ms).
    """
    folder = Path(folder)
    idxs = list(iq_by_radar)
    if len(poses) != len(idxs) or (names is not None and len(names) != len(idxs)):
        raise ValueError(f"write_muldar: {len(idxs)} radars {idxs!r} need as many poses ({len(poses)}) and names")
    shapes = {i: np.shape(a) for i, a in iq_by_radar.items()}
    first = next(iter(shapes.values()))
    if len(set(shapes.values())) != 1 or len(first) != 5 or first[2] != 1:
        raise ValueError(
            f"write_muldar: every radar's iq must be the same (slot, frame, 1, rx, sample) shape; got {shapes!r}"
        )
    n_config, n_frame, _, n_rx, n_sample = first
    if n_config < 2 * (max(idxs) + 1) or min(idxs) < 0:
        raise ValueError(
            f"write_muldar: radar idx {max(idxs)} needs at least {2 * (max(idxs) + 1)} slots; iq has {n_config}"
        )
    names = list(names) if names is not None else [f"radar{i}" for i in idxs]
    params = {
        "description": "radarflow write_muldar",
        "num_trigger": int(n_frame),
        "period_frame": float(chirp.frame_period_s * 1e3),
        "flag_save": True,
        "chirp_cfg": {
            "num_frame": 1,
            "num_chirp": 1,
            "num_config": int(n_config),
            "num_adc": int(n_sample),
            "num_ch": int(n_rx),
        },
        "ramp_cfg": {
            "Fs": float(chirp.sample_rate_hz),
            "adc_start_time": float(chirp.adc_start_s),
            "f0": _scalar_start_freq(chirp, n_config),
            "idel_time": float(chirp.idle_s * 1e6),
            "num_adc": int(n_sample),
            "ramp_time": float(chirp.ramp_end_s),
            "slope": float(chirp.slope_hz_per_s),
            "tx_start_time": 0.0,
        },
        "activated_radar": [
            {
                "idx": int(i),
                "name": str(n),
                "mono_chirp_idx": [2 * int(i), 2 * int(i) + 1],
                "pose": [float(v) for v in p],
            }
            for i, n, p in zip(idxs, names, poses)
        ],
    }
    params.update(extra_config or {})
    folder.mkdir(parents=True, exist_ok=True)
    cfg_path = folder / CONFIG_NAME
    with open(cfg_path, "w") as f:
        yaml.dump(params, f)
    out = [cfg_path]
    for i in idxs:
        path = radar_file(folder, i)
        encode_frames(iq_by_radar[i]).tofile(path)
        out.append(path)
    return out


__all__ = [
    "MuldarConfig",
    "MuldarReader",
    "decode_frames",
    "encode_frames",
    "find_recording",
    "load_config",
    "write_muldar",
]
