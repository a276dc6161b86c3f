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
* TI DCA1000: ``<prefix>_Raw_0.bin`` (``_Raw_1``... are its continuation),
  ``adc_data.bin``, or any other ``.bin`` that has a ``*.mmwave.json`` or
  ``*.setup.json`` next to it or starts with a DCA1000 packet header (a
  headerless capture without them cannot be told from any other binary file,
  so it is listed as skipped); the sidecars are found by the reader's own
  discovery (:func:`radarflow.catalog.formats.dca1000.discover`), so the draft
  needs ``mmwave_json`` exactly when ingest would; the model from
  ``setup.json``'s ``mmWaveDevice`` when present.
* TI cascade: a folder holding ``master_*_data.bin``.

One manifest, one group of recordings.  A manifest holds one kind, and a
MulDar capture covers every manifest radar, so the recordings fall into three
groups: MulDar (fmcw), TI DCA1000/cascade (fmcw) and XeThru X4 (uwb).  The
group with the most detected recordings is drafted; a tie goes to the first in
that order.  Every other recording is listed in a ``# NOTE: skipped ...``
comment with the reason and the ``radarflow manifest init`` to run for it.
Within the drafted group, recordings that ingest would refuse next to the
others are skipped the same way: MulDar recordings whose ``activated_radar``
idx differ from the layout most of them share (a tie: the alphabetically first
recording's), and X4 captures whose range axis (bins, bin length, carrier)
differs from the one most of them share.  X4 files that look like parts or
formats of one session (one ``xethru_recording_*`` folder, or one time stamp)
get a note.
"""

from __future__ import annotations

import json
import os
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from radarflow.catalog.formats.base import FormatError
from radarflow.catalog.formats.dca1000 import PAYLOAD_BYTES, detect_header
from radarflow.catalog.formats.muldar import CONFIG_NAME, MuldarConfig, _sweep_warning, load_config, radar_file
from radarflow.schemas.conventions import FMCW_MODELS

FILL_ME = "FILL_ME"
_RAW_N = re.compile(r".*_Raw_\d+\.bin")
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_./-]*")
_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n"}
_DEVICE_MODELS = {"awr2243": "ti-awr2243boost", "awr1843": "ti-awr1843boost", "iwr1843": "ti-awr1843boost"}
_DCA1000_NAMES = {"adc_data.bin"}  # the DCA1000 / mmWave Studio default capture name
# the groups one manifest can hold, in their order of preference on a tie (module docstring)
_GROUPS = {"muldar": "MulDar (fmcw)", "ti": "TI DCA1000/cascade (fmcw)", "x4": "XeThru X4 (uwb)"}
_GROUP_OF = {
    "muldar": "muldar",
    "ti-dca1000": "ti",
    "ti-cascade": "ti",
    "xethru-datafloat": "x4",
    "xethru-baseband-iq": "x4",
}
_LABEL = {
    "muldar": "MulDar",
    "ti-dca1000": "TI DCA1000",
    "ti-cascade": "TI cascade",
    "xethru-datafloat": "XeThru X4 datafloat",
    "xethru-baseband-iq": "XeThru X4 baseband-IQ",
}
_FOLDER_FORMATS = {"muldar", "ti-cascade"}  # their capture path is a folder, not a file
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


@dataclass
class _Skip:
    """A recording left out of the draft, with the ``manifest init`` to run for it (settled once the draft is)."""

    found: _Found
    reason: str

    def text(self, root: Path, drafted: list[Path]) -> str:
        """The note: the reason, then the topmost folder holding this recording and none of ``drafted``."""
        f = self.found
        base = f.path if f.format in _FOLDER_FORMATS else f.path.parent
        own = None
        for i in range(1, len(base.parts) + 1):
            cand = Path(*base.parts[:i])
            if not any(cand == d or cand in d.parents for d in drafted):
                own = cand
                break
        where = (
            f"run `radarflow manifest init {shlex.quote(str(root / own))}` for it"
            if own is not None
            else "move it into a folder of its own and run `radarflow manifest init` on that folder"
        )
        return f"skipped {f.path.as_posix()} ({f.format}): {self.reason}; {where}"


def _walk(root: Path) -> tuple[list[_Found], list[str]]:
    """The recordings under ``root``, and notes on the ``.bin`` files that cannot be told from noise."""
    found: list[_Found] = []
    stray: list[str] = []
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
            if not _looks_like_dca1000(here, n, names):
                stray.append(
                    f"skipped {(rel / n).as_posix()}: no mmWave Studio .mmwave.json/.setup.json next to it and no "
                    f"DCA1000 packet header, so it cannot be told from any other binary file; if it is a DCA1000 "
                    f"capture, give the capture by hand (format: ti-dca1000, options.mmwave_json)"
                )
                continue
            twin = n.replace("_Raw_0.bin", ".bin")
            twins = [twin] if twin != n and twin in names else []
            found.append(_Found("fmcw", "ti-dca1000", rel / n, {"twins": twins}))
        for n in sorted(filenames):
            if re.fullmatch(r"xethru_datafloat_.*\.dat", n):
                found.append(_Found("uwb", "xethru-datafloat", rel / n))
            elif re.fullmatch(r"xethru_baseband_iq_.*\.dat", n):
                found.append(_Found("uwb", "xethru-baseband-iq", rel / n))
    return found, stray


def _looks_like_dca1000(folder: Path, name: str, names: set[str]) -> bool:
    """A ``.bin`` is claimed by its mmWave Studio name, its sidecars or its packet header, never by size alone."""
    if name.endswith("_Raw_0.bin") or name in _DCA1000_NAMES:
        return True
    if any(n.endswith((".mmwave.json", ".setup.json")) for n in names):
        return True
    try:
        with open(folder / name, "rb") as fh:
            first = fh.read(PAYLOAD_BYTES + 20)
    except OSError:
        return False
    return detect_header(first[:14], first[PAYLOAD_BYTES + 10 :]) != 0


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
        self.notes: list[str | _Skip] = []
        self.trials: set[str] = set()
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

    def muldar_all(self, fs: list[_Found]) -> None:
        """Draft the MulDar recordings that share the radar layout (``activated_radar`` idx) most of them have."""
        cfgs = []
        for f in fs:
            try:
                cfg = MuldarConfig(self.root / f.path, load_config(self.root / f.path))
            except FormatError as e:
                self.notes.append(f"skipped {f.path.as_posix()}: {e}")
                continue
            files = [radar_file(cfg.folder, r["idx"]) for r in cfg.radars]
            missing = [p.name for p in files if not p.is_file()]
            if missing:
                self.notes.append(f"skipped {f.path.as_posix()}: configs.yml activates {', '.join(missing)}, which the "
                                  f"folder does not hold; copy the file(s) in, or draft this recording by hand")
                continue
            cfgs.append((f, cfg))
        keys = [[r["idx"] for r in cfg.radars] for _, cfg in cfgs]
        ref = max(keys, key=keys.count, default=None)  # max keeps the first of a tie: alphabetical order
        for (f, cfg), key in zip(cfgs, keys):
            if key == ref:
                self.muldar(f, cfg)
            else:
                self.notes.append(_Skip(f, (
                    f"it activates radar idx {key}, unlike the idx {ref} of the {keys.count(ref)} drafted MulDar "
                    f"recording(s); a MulDar capture covers every manifest radar, so draft it as its own experiment"
                )))

    def muldar(self, f: _Found, cfg: MuldarConfig) -> None:
        if not self._muldar_radars:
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

    def xethru_all(self, fs: list[_Found]) -> None:
        """Draft the X4 captures that share the range axis most of them have; note parts of one session."""
        self.radar("x4", "xethru-x4m03")
        probed = [p for p in map(self._x4_probe, fs) if p is not None]
        axes = [_x4_axis(part) for _, _, part in probed]
        ref = max(axes, key=axes.count, default=None)  # max keeps the first of a tie
        drafted = []
        for (f, fps, part), axis in zip(probed, axes):
            if axis == ref:
                self.xethru(f, fps, part)
                drafted.append((f, part, self.captures[-1]))
            else:
                self.notes.append(_Skip(f, (
                    f"{_x4_axis_text(axis)}, unlike the {_x4_axis_text(ref)} of the {axes.count(ref)} drafted X4 "
                    f"capture(s); ingest needs one range axis per experiment, so draft it as its own experiment"
                )))
        sessions: dict[tuple[Path, str], list] = {}
        for d in drafted:
            sessions.setdefault(_x4_session(d[0].path), []).append(d)
        for (folder, session), members in sessions.items():
            if len(members) > 1:
                self.notes.append(_x4_session_note(folder, session, members))
                for _, _, cap in members:
                    cap.comments.append(
                        f"one of {len(members)} files of X4 session {session} (see the NOTE at the top)"
                    )

    def _x4_probe(self, f: _Found) -> tuple[_Found, float | None, Any] | None:
        from radarflow.catalog.formats import reader_for
        from radarflow.catalog.formats.xethru import read_sidecar_fps
        from radarflow.schemas.manifest import Capture

        try:
            fps = read_sidecar_fps(self.root / f.path)
            cap = Capture(
                radar="x4", pose=0, trial="scan", format=f.format, path=f.path.as_posix(), options={"fps": fps or 1.0}
            )
            [part] = reader_for(f.format)(cap, self.root, None).probe()
        except FormatError as e:
            self.notes.append(f"skipped {f.path.as_posix()}: {e}")
            return None
        return f, fps, part

    def xethru(self, f: _Found, fps: float | None, part: Any) -> None:
        first, last = _x4_counter_span(part)
        comments = [
            f"{part.stats['records']} frames x {part.n_range_bin} bins, frame counter {first}..{last}, "
            f"{part.stats['dropped_frames']} dropped (NaN rows on the counter grid)"
        ]
        options: dict[str, Any] = {
            "fps": fps if fps else Fill("frame rate in Hz (X4 files do not hold it; the X4 respiration examples use 17)")
        }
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


def _x4_axis(part: Any) -> tuple[int, float, float]:
    """What ingest needs equal across X4 captures: bins, and bin length and carrier to 4 digits (float32 headers)."""
    return part.n_range_bin, float(f"{part.bin_length_m:.4g}"), float(f"{part.carrier_hz:.4g}")


def _x4_axis_text(axis: tuple[int, float, float]) -> str:
    return f"{axis[0]} range bins of {axis[1]:g} m at {axis[2]:g} Hz"


def _x4_session(rel: Path) -> tuple[Path, str]:
    """An X4 file's session: its ``xethru_recording_<stamp>`` folder, else the time stamp in its name."""
    m = re.fullmatch(r"xethru_recording_(.+)", rel.parent.name)
    return rel.parent, m.group(1) if m else re.sub(r"^xethru_(datafloat|baseband_iq)_", "", rel.stem)


def _x4_counter_span(part: Any) -> tuple[int, int]:
    counters = part.frame_counter[part.frame_valid]
    return int(counters[0]), int(counters[-1])


def _x4_session_note(folder: Path, session: str, members: list) -> str:
    where = f"in {folder.as_posix()}" if folder.parts else "at the top"
    spans = [_x4_counter_span(p) for _, p, _ in members]
    files = ", ".join(f"{f.path.name} ({f.format}, frame counter {a}..{b})" for (f, _, _), (a, b) in zip(members, spans))
    head = f"{files} {where} look like"
    trials = ", ".join(cap.fields["trial"] for _, _, cap in members)
    formats = [f.format for f, _, _ in members]
    if len(set(formats)) == len(formats):
        return (
            f"{head} {len(formats)} formats of one X4 session ({session}), drafted as trials {trials}: "
            f"they likely hold the same frames, so keep one of these captures unless you want both"
        )
    if len(set(formats)) > 1:
        return f"{head} parts and formats of one X4 session ({session}), drafted as trials {trials}; keep the captures you want"
    text = (
        f"{head} consecutive parts of one X4 session ({session}), drafted as trials {trials} because a capture "
        f"reads one file"
    )
    if all(nxt[0] > cur[1] for cur, nxt in zip(spans, spans[1:])):
        text += (
            "; for one trial, concatenate the files in this order into one (each record keeps its frame counter, "
            "so the gap between the parts becomes dropped frames) and make that file the capture's path"
        )
    return text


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


def _other_group_reason(f: _Found, kind: str) -> str:
    this = f"this is a {_LABEL[f.format]} ({f.kind}) recording"
    if f.kind != kind:
        return f"a manifest holds one kind: {this}"
    return f"a MulDar capture covers every manifest radar, so MulDar and other FMCW recordings need manifests of their own: {this}"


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
    found, stray = _walk(root)
    if not found:
        raise FormatError(
            f"no recordings found in {str(root)!r}; looked for MulDar folders (configs.yml + radar_<idx>.bin), "
            f"xethru_datafloat_*.dat / xethru_baseband_iq_*.dat, DCA1000 *.bin (*_Raw_0.bin, adc_data.bin) and master_*_data.bin folders"
            + "".join(f"; {n}" for n in stray)
        )
    counts = {g: sum(_GROUP_OF[f.format] == g for f in found) for g in _GROUPS}
    group = max(_GROUPS, key=counts.__getitem__)  # max keeps the first of a tie: _GROUPS order
    kind = "uwb" if group == "x4" else "fmcw"
    draft = _Draft(root)
    if counts[group] < len(found):
        draft.notes.append(
            f"drafted the {counts[group]} {_GROUPS[group]} recording(s), the most of any group here (a tie goes to "
            f"{', then '.join(_GROUPS.values())}); the {len(found) - counts[group]} other recording(s) are skipped below"
        )
    draft.notes += stray
    draft.notes += [_Skip(f, _other_group_reason(f, kind)) for f in found if _GROUP_OF[f.format] != group]
    mine = [f for f in found if _GROUP_OF[f.format] == group]
    if group == "muldar":
        draft.muldar_all(mine)
    elif group == "x4":
        draft.xethru_all(mine)
    else:
        for f in mine:
            (draft.cascade if f.format == "ti-cascade" else draft.dca1000)(f)
    drafted = [Path(c.fields["path"]) for c in draft.captures]
    draft.notes = [n.text(root, drafted) if isinstance(n, _Skip) else n for n in draft.notes]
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
