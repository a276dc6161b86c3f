"""``radarflow manifest init``: scan a folder of recordings and draft its ``experiment.yaml``.

:func:`draft_manifest` walks a folder, detects the recordings it knows, reads
what their files say and returns the YAML text of a draft manifest (SPEC
section 2) plus the list of gaps the user must fill.  Every gap is a
``FILL_ME`` value in the YAML with a comment ``# FILL_ME <field path>: <what to
give>``; the gap list holds the same ``<field path>: <what to give>`` lines, in
order.  A manifest with a ``FILL_ME`` left in fails ``load_manifest`` or the
reader's probe, never silently.

Detected (by file name patterns; the TI readers own the deep checks):

* MulDar: a folder holding ``configs.yml`` and ``radar_<idx>.bin`` (also the
  public ``adcData/<subset>/<timestamp>/`` tree): radars, names and poses from
  ``configs.yml``; one capture per recording, the recording's poses become a
  pose index shared by all radars.
* XeThru X4: ``xethru_datafloat_*.dat`` and ``xethru_baseband_iq_*.dat``: frame
  counters, dropped frames and (baseband-IQ) the header's range axis are read;
  ``fps`` comes from a radarflow sidecar or is a gap; the radar pose is a gap.
* TI DCA1000: ``<prefix>_Raw_0.bin`` (``_Raw_1``... are its continuation) or
  any other ``.bin`` (``adc_data.bin``); the sidecars are found by the
  reader's own discovery (:func:`radarflow.catalog.formats.dca1000.discover`),
  so the draft needs ``mmwave_json`` exactly when ingest would; the model from
  ``setup.json``'s ``mmWaveDevice`` when present.
* TI cascade: a folder holding ``master_*_data.bin``.

A manifest holds one kind, so when a folder mixes FMCW and UWB recordings the
kind with more captures is drafted and the others are listed in a comment.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from radarflow.catalog.formats.base import FormatError
from radarflow.catalog.formats.muldar import CONFIG_NAME, MuldarConfig, _sweep_warning, load_config
from radarflow.schemas.conventions import FMCW_MODELS

FILL_ME = "FILL_ME"
_RAW_N = re.compile(r".*_Raw_\d+\.bin")
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_./-]*")
_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n"}
_DEVICE_MODELS = {"awr2243": "ti-awr2243boost", "awr1843": "ti-awr1843boost", "iwr1843": "ti-awr1843boost"}
_POSE_HELP = "pose {x: m, y: m, yaw_deg: deg} in the global frame (SPEC section 1: yaw CCW from +x; the reference radar at the origin has yaw_deg 90)"


@dataclass
class Fill:
    """A value the files do not hold: written as ``FILL_ME`` with a comment."""

    why: str
    path: str = ""


@dataclass
class _Capture:
    fields: dict[str, Any]
    options: dict[str, Any] = field(default_factory=dict)
    comments: list[str] = field(default_factory=list)


@dataclass
class _Radar:
    name: str
    model: str | Fill
    poses: list[dict | Fill] = field(default_factory=list)
    comment: str = ""


def _slug(text: str, fallback: str) -> str:
    s = re.sub(r"[^a-z0-9_-]+", "-", text.lower()).strip("-_")
    return s if s else fallback


def _scalar(v: Any) -> str:
    if isinstance(v, Fill):
        return FILL_ME
    if isinstance(v, str):
        plain = _PLAIN.fullmatch(v) and v.lower() not in _YAML_WORDS and v != FILL_ME
        return v if plain else json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_scalar(x)}" for k, x in v.items()) + "}"
    return json.dumps(v)


def _line(indent: str, key: str | None, value: Any) -> str:
    head = f"{indent}{key}: " if key is not None else indent
    text = head + _scalar(value)
    if isinstance(value, Fill):
        text += f"  # FILL_ME {value.path}: {value.why}"
    return text


# -- detection ---------------------------------------------------------------------------------
@dataclass
class _Found:
    kind: str  # fmcw | uwb
    format: str
    path: Path  # relative to the scanned folder
    info: dict[str, Any] = field(default_factory=dict)


def _walk(root: Path) -> list[_Found]:
    found: list[_Found] = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        here = Path(dirpath)
        rel = here.relative_to(root)
        names = set(filenames)
        if CONFIG_NAME in names and any(re.fullmatch(r"radar_\d+\.bin", n) for n in names):
            found.append(_Found("fmcw", "muldar", rel))
            dirnames[:] = []
            continue
        if any(re.fullmatch(r"master_.*_data\.bin", n) for n in names):
            found.append(
                _Found(
                    "fmcw", "ti-cascade", rel, {"mmwave_json": sorted(n for n in names if n.endswith(".mmwave.json"))}
                )
            )
            dirnames[:] = []
            continue
        for n in _dca1000_bins(names):
            twin = n.replace("_Raw_0.bin", ".bin")
            twins = [twin] if twin != n and twin in names else []
            found.append(_Found("fmcw", "ti-dca1000", rel / n, {"twins": twins}))
        for n in sorted(filenames):
            if re.fullmatch(r"xethru_datafloat_.*\.dat", n):
                found.append(_Found("uwb", "xethru-datafloat", rel / n))
            elif re.fullmatch(r"xethru_baseband_iq_.*\.dat", n):
                found.append(_Found("uwb", "xethru-baseband-iq", rel / n))
    return found


def _dca1000_bins(names: set[str]) -> list[str]:
    """The first ``.bin`` of each DCA1000 capture in a folder: ``*_Raw_0.bin``, and any other ``*.bin``.

    ``_Raw_1.bin``, ... continue their ``_Raw_0.bin``; a ``<prefix>.bin`` next to
    ``<prefix>_Raw_0.bin`` is mmWave Studio's post-processed copy of that
    recording, so only the ``_Raw_0.bin`` is drafted (a comment names the copy).
    """
    raw0 = {n for n in names if n.endswith("_Raw_0.bin")}
    plain = {n for n in names if n.endswith(".bin") and not _RAW_N.fullmatch(n)}
    plain -= {n for n in plain if n.replace(".bin", "_Raw_0.bin") in raw0}
    return sorted(raw0 | plain)


def _trial(rel: Path, used: set[str]) -> str:
    parts = []
    for p in rel.with_suffix("").parts if rel.suffix else rel.parts:
        p = re.sub(r"^(adcdata|xethru_recording_|xethru_datafloat_|xethru_baseband_iq_)", "", p, flags=re.I)
        p = re.sub(r"_raw_0$", "", p, flags=re.I)
        if p and (not parts or parts[-1] != p):
            parts.append(p)
    base = _slug("-".join(parts), "t000")
    name, k = base, 2
    while name in used:
        name, k = f"{base}-{k}", k + 1
    used.add(name)
    return name


# -- per format -------------------------------------------------------------------------------
class _Draft:
    def __init__(self, root: Path):
        self.root = root
        self.radars: list[_Radar] = []
        self.captures: list[_Capture] = []
        self.notes: list[str] = []
        self.trials: set[str] = set()
        self._muldar_key: list | None = None
        self._muldar_poses: list[tuple] = []
        self._muldar_radars: list[_Radar] = []

    def radar(self, name: str, model: str | Fill, comment: str = "") -> int:
        for i, r in enumerate(self.radars):
            if r.name == name:
                return i
        self.radars.append(_Radar(name, model, [Fill(f"the {name!r} radar's {_POSE_HELP}")], comment))
        return len(self.radars) - 1

    def capture(
        self, f: _Found, radar: str | None, pose: int, options: dict | None = None, comments: list[str] | None = None
    ) -> None:
        fields: dict[str, Any] = {} if radar is None else {"radar": radar}
        fields.update(
            pose=pose, orientation_deg=0.0, trial=_trial(f.path, self.trials), format=f.format, path=f.path.as_posix()
        )
        self.captures.append(_Capture(fields, options or {}, comments or []))

    def muldar(self, f: _Found) -> None:
        folder = self.root / f.path
        try:
            cfg = MuldarConfig(folder, load_config(folder))
        except FormatError as e:
            self.notes.append(f"skipped {f.path.as_posix()}: {e}")
            return
        key = [r["idx"] for r in cfg.radars]
        if self._muldar_key is None:
            self._muldar_key = key
            used: set[str] = {r.name for r in self.radars}
            for r in cfg.radars:
                name = _slug(r["name"], f"radar{r['idx']}")
                name = name if name not in used else f"{name}-{r['idx']}"
                used.add(name)
                radar = _Radar(
                    name, "ti-awr2243boost", [], f"configs.yml activated_radar idx {r['idx']} ({r['name']!r})"
                )
                self.radars.append(radar)
                self._muldar_radars.append(radar)
        elif key != self._muldar_key:
            self.notes.append(
                f"skipped {f.path.as_posix()}: it activates radar idx {key} unlike {self._muldar_key}; "
                f"a MulDar capture covers every manifest radar, so draft it as its own experiment"
            )
            return
        poses = tuple(tuple(r["pose"]) if r["pose"] else None for r in cfg.radars)
        if poses not in self._muldar_poses:
            self._muldar_poses.append(poses)
            for r, p in zip(self._muldar_radars, poses):
                r.poses.append(
                    dict(zip(("x", "y", "yaw_deg"), p))
                    if p
                    else Fill(f"configs.yml has no pose for {r.name!r}; {_POSE_HELP}")
                )
        comments = []
        warning = _sweep_warning(cfg.f0_hz, cfg.slope_hz_per_s, cfg.ramp_end_s, "configs.yml ramp_cfg.f0")
        if warning:
            comments.append(warning)
        comments.append(
            "add rx_start_offsets_hz (receiving x transmitting radar, Hz) if you know the receive start-frequency offsets"
        )
        self.capture(f, None, self._muldar_poses.index(poses), comments=comments)

    def xethru(self, f: _Found) -> None:
        from radarflow.catalog.formats import reader_for
        from radarflow.catalog.formats.xethru import read_sidecar_fps
        from radarflow.schemas.manifest import Capture

        self.radar("x4", "xethru-x4m03")
        path = self.root / f.path
        options: dict[str, Any] = {}
        try:
            fps = read_sidecar_fps(path)
            cap = Capture(
                radar="x4", pose=0, trial="scan", format=f.format, path=f.path.as_posix(), options={"fps": fps or 1.0}
            )
            [part] = reader_for(f.format)(cap, self.root, None).probe()
        except FormatError as e:
            self.notes.append(f"skipped {f.path.as_posix()}: {e}")
            return
        counters = part.frame_counter[part.frame_valid]
        comments = [
            f"{part.stats['records']} frames x {part.n_range_bin} bins, frame counter {int(counters[0])}..{int(counters[-1])}, "
            f"{part.stats['dropped_frames']} dropped (NaN rows on the counter grid)"
        ]
        options["fps"] = (
            fps if fps else Fill("frame rate in Hz (X4 files do not hold it; the X4 respiration examples use 17)")
        )
        if f.format == "xethru-baseband-iq":
            comments.append(
                f"record headers: range_offset_m {part.range_offset_m:.4g}, bin_length_m {part.bin_length_m:.4g}, carrier_hz {part.carrier_hz:.4g}"
            )
        else:
            comments.append(
                "defaults: range_offset_m 0.18, bin_length_m 0.0514, carrier_hz 7.29e9, baseband true; add them to options if your X4 was set up otherwise"
            )
        self.capture(f, "x4", 0, options, comments)

    def dca1000(self, f: _Found) -> None:
        from radarflow.catalog.formats.dca1000 import discover
        from radarflow.catalog.formats.ti_json import read_setup_json

        try:
            found = discover(self.root / f.path)  # what ingest finds for this path
            setup = read_setup_json(found.setup) if found.setup else None
        except FormatError as e:
            self.notes.append(f"skipped {f.path.as_posix()}: {e}")
            return
        model: str | Fill = Fill(f"the radar model, one of {', '.join(FMCW_MODELS)}")
        twin = "post-processed copy of this recording; not drafted"
        comments = [f"{t} next to it looks like a {twin}" for t in f.info["twins"]]
        device = str(setup.device or "").lower() if setup else ""
        if device in _DEVICE_MODELS:
            model = _DEVICE_MODELS[device]
            comments.append(f"{found.setup.name}: mmWaveDevice {device!r}")
        elif device:
            comments.append(f"{found.setup.name}: mmWaveDevice {device!r} is not a radarflow model; give the board's")
        radar = self.radars[self.radar("radar", model)]
        if isinstance(radar.model, Fill) and not isinstance(model, Fill):
            radar.model = model
        options: dict[str, Any] = {}
        if found.mmwave is None:
            options["mmwave_json"] = Fill(f"the mmWave Studio .mmwave.json of {f.path.name} (not found next to it)")
        else:
            comments.append(f"config: {found.mmwave.name}" + (f", {found.setup.name}" if found.setup else ""))
        self.capture(f, "radar", 0, options, comments)

    def cascade(self, f: _Found) -> None:
        self.radar("cascade", "ti-awr2243-cascade")
        options: dict[str, Any] = {}
        comments = []
        if not f.info["mmwave_json"]:
            comments.append("no .mmwave.json next to the data files; the ti-cascade reader needs it")
            comments.append("TX-beamforming captures need beam_azimuth_deg (one per steering burst)")
        else:
            n_beams = _cascade_beam_bursts(self.root / f.path / f.info["mmwave_json"][0])
            if n_beams:  # the files hold the bursts but not the phase-shifter angles
                options["beam_azimuth_deg"] = Fill(
                    f"the {n_beams} steering angles in degrees, one per burst in burst order, e.g. "
                    f"[{', '.join(['...'] * min(n_beams, 3))}] (the files do not hold them)")
        self.capture(f, "cascade", 0, options, comments)


def _cascade_beam_bursts(mmwave: Path) -> int:
    """The number of TX configurations of a TX-beamforming cascade capture (several TX per chirp), else 0."""
    from radarflow.catalog.formats.ti_json import read_mmwave_json, tx_config_table

    try:
        cfg = read_mmwave_json(mmwave)
        tabs = [tx_config_table(d, mmwave) for d in cfg.devices]
    except FormatError:
        return 0  # the reader reports it on ingest
    n_txc = cfg.devices[0].frame.n_tx_config
    per_config = [sum(bin(t.chirps[c].tx_enable & 0x7).count("1") for t in tabs) for c in range(n_txc)]
    return n_txc if any(n > 1 for n in per_config) else 0


def _number_fills(d: _Draft) -> list[str]:
    gaps = []
    for i, r in enumerate(d.radars):
        if isinstance(r.model, Fill):
            r.model.path = f"radars[{i}].model"
            gaps.append(r.model)
        for j, p in enumerate(r.poses):
            if isinstance(p, Fill):
                p.path = f"radars[{i}].poses[{j}]"
                gaps.append(p)
    for i, c in enumerate(d.captures):
        for k, v in c.options.items():
            if isinstance(v, Fill):
                v.path = f"captures[{i}].options.{k}"
                gaps.append(v)
    return [f"{g.path}: {g.why}" for g in gaps]


def _emit(d: _Draft, experiment: str, kind: str, n_found: int) -> str:
    out = [
        f"# Draft experiment manifest from 'radarflow manifest init' ({n_found} recording(s) found).",
        "# Replace every FILL_ME (the comment on its line says what to give), check the trials,",
        "# and mark empty-scene captures with 'background: true'.",
    ]
    out += [f"# NOTE: {n}" for n in d.notes]
    out += [
        _line("", "experiment", experiment),
        _line("", "kind", kind),
        _line("", "description", f"recordings in {d.root.name}"),
        "radars:",
    ]
    for r in d.radars:
        out.append(_line("  - ", "name", r.name) + (f"  # {r.comment}" if r.comment else ""))
        out.append(_line("    ", "model", r.model))
        out.append("    poses:")
        out += [_line("      - ", None, p) for p in r.poses]
    out.append("captures:")
    for c in d.captures:
        out += [f"  # {line}" for line in c.comments]
        first = True
        for k, v in c.fields.items():
            out.append(_line("  - " if first else "    ", k, v))
            first = False
        if c.options:
            out.append("    options:")
            out += [_line("      ", k, v) for k, v in c.options.items()]
    out.append("# truth: optional ground truth per trial (SPEC section 2), e.g.")
    out.append("#   - {trial: t000, objects: [{id: h1, kind: human, x: 0.0, y: 2.5}]}")
    return "\n".join(out) + "\n"


def _expected(d: _Draft, experiment: str, kind: str) -> dict:
    def val(v):
        return FILL_ME if isinstance(v, Fill) else v

    return {
        "experiment": experiment,
        "kind": kind,
        "description": f"recordings in {d.root.name}",
        "radars": [{"name": r.name, "model": val(r.model), "poses": [val(p) for p in r.poses]} for r in d.radars],
        "captures": [
            {**c.fields, **({"options": {k: val(v) for k, v in c.options.items()}} if c.options else {})}
            for c in d.captures
        ],
    }


def draft_manifest(folder: Path) -> tuple[str, list[str]]:
    """Scan ``folder`` for recordings and draft its ``experiment.yaml``.

    Parameters
    ----------
    folder : Path
        The folder that will hold ``experiment.yaml``; capture paths are
        relative to it.

    Returns
    -------
    yaml_text : str
        The draft manifest, with ``FILL_ME`` values and comments for the gaps.
    gaps : list of str
        ``"<field path>: <what to give>"`` for every ``FILL_ME``, in order.

    Raises
    ------
    FormatError
        When the folder holds no recording this scanner knows.
    """
    root = Path(folder)
    if not root.is_dir():
        raise FormatError(f"{str(root)!r} is not a folder; give the folder holding the recordings")
    found = _walk(root)
    if not found:
        raise FormatError(
            f"no recordings found in {str(root)!r}; looked for MulDar folders (configs.yml + radar_<idx>.bin), "
            f"xethru_datafloat_*.dat / xethru_baseband_iq_*.dat, DCA1000 *.bin (*_Raw_0.bin, adc_data.bin) and master_*_data.bin folders"
        )
    n_fmcw = sum(f.kind == "fmcw" for f in found)
    kind = "fmcw" if n_fmcw >= len(found) - n_fmcw else "uwb"
    draft = _Draft(root)
    handlers = {
        "muldar": draft.muldar,
        "xethru-datafloat": draft.xethru,
        "xethru-baseband-iq": draft.xethru,
        "ti-dca1000": draft.dca1000,
        "ti-cascade": draft.cascade,
    }
    has_muldar = any(f.format == "muldar" for f in found)
    for f in found:
        if f.kind != kind:
            draft.notes.append(
                f"skipped {f.path.as_posix()} ({f.format}): a manifest holds one kind ({kind}); scan it separately"
            )
        elif has_muldar and f.format != "muldar":
            draft.notes.append(
                f"skipped {f.path.as_posix()} ({f.format}): a MulDar capture covers every manifest radar; scan it separately"
            )
        else:
            handlers[f.format](f)
    if not draft.captures:
        raise FormatError(f"no readable recordings in {str(root)!r}: " + "; ".join(draft.notes))
    if kind == "uwb" and len(draft.captures) > 1:
        draft.notes.append(
            "every X4 capture is drafted at pose 0 in a trial of its own: MPL localises from several radar "
            "positions (and rotations) of one scene, so add a pose per position to radars[0].poses, give each "
            "capture its pose index and orientation_deg, and one trial name to the captures of one scene"
        )
    gaps = _number_fills(draft)
    experiment = _slug(root.resolve().name, "experiment")[:64]
    text = _emit(draft, experiment, kind, len(found))
    if yaml.safe_load(text) != _expected(draft, experiment, kind):
        raise RuntimeError("draft_manifest: the YAML emitter does not round-trip; please report this bug")
    return text, gaps


__all__ = ["FILL_ME", "draft_manifest"]
