"""SPEC section 2: the experiment manifest (``experiment.yaml``) as a pydantic model.

:func:`load_manifest` parses YAML with ``yaml.safe_load``, checks types with
pydantic and then the cross-field rules (known radars, poses in range, unique
capture cells, names, paths inside the manifest folder) and raises one
:class:`ManifestError` listing every problem with its field path, e.g.
``captures[3].pose: 7 is out of range, radar 'uwb' has 5 poses``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from radarflow.schemas.conventions import FMCW_MODELS, RADAR_MODELS, UWB_MODELS

EXPERIMENT_RE = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
RADAR_RE = re.compile(r"^[a-z0-9_-]+$")
TRIAL_RE = re.compile(r"^[a-z0-9][a-z0-9_-]*$")
ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")

Format = Literal["ti-dca1000", "ti-cascade", "muldar", "xethru-datafloat", "xethru-baseband-iq", "native"]
FMCW_FORMATS = ("ti-dca1000", "ti-cascade", "muldar")
UWB_FORMATS = ("xethru-datafloat", "xethru-baseband-iq")
MULTI_RADAR_FORMATS = ("muldar", "native")
MAX_POSES = 10_000
MAX_CAPTURES = 100_000


MAX_SHOWN = 3  # problems spelled out in a ManifestError's message; ``errors`` keeps every one


class ManifestError(ValueError):
    """Every problem of one manifest, each as ``field.path: message``."""

    def __init__(self, errors: list[str], path: str | os.PathLike | None = None):
        self.errors = list(errors)
        self.path = str(path) if path is not None else None
        where = f"{self.path}: " if self.path else ""
        shown = self.errors[:MAX_SHOWN]
        more = len(self.errors) - len(shown)  # fifteen captures missing one option read as one line, not 4 kB
        tail = f"; and {more} more problem(s) (--json lists them all)" if more else ""
        super().__init__(where + "; ".join(shown) + tail)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)  # a NaN pose or truth point is an error


class Pose(_Strict):
    x: float
    y: float
    yaw_deg: float = Field(ge=-360.0, le=360.0)


class Radar(_Strict):
    name: str = Field(pattern=RADAR_RE.pattern)
    model: str
    # empty: only for a radar that MulDar recordings alone capture, whose configs.yml gives the poses (SPEC 2)
    poses: list[Pose] = Field(default_factory=list, max_length=MAX_POSES)


class Capture(_Strict):
    radar: str | None = None
    pose: int | None = Field(default=None, ge=0)
    orientation_deg: float | None = Field(default=None, ge=-360.0, le=360.0)
    trial: str | None = Field(default=None, pattern=TRIAL_RE.pattern)
    background: bool = False
    format: Format
    path: str
    options: dict[str, Any] = Field(default_factory=dict)


class TruthObject(_Strict):
    id: str
    kind: str
    x: float | None = None
    y: float | None = None
    radius: float | None = Field(default=None, gt=0)
    points: list[tuple[float, float]] | None = None
    material: str | None = None
    role: Literal["target", "reflector", "clutter"] = "target"
    beyond_fov: bool = False


class Truth(_Strict):
    trial: str
    objects: list[TruthObject] = Field(default_factory=list)


class Manifest(_Strict):
    experiment: str = Field(pattern=EXPERIMENT_RE.pattern)
    kind: Literal["fmcw", "uwb"]
    description: str = ""
    radars: list[Radar] = Field(default_factory=list)
    captures: list[Capture] = Field(min_length=1, max_length=MAX_CAPTURES)
    truth: list[Truth] = Field(default_factory=list)

    def radar(self, name: str) -> Radar:
        return next(r for r in self.radars if r.name == name)

    @property
    def trials(self) -> list[str]:
        """Trial names in first-seen order (background trials included)."""
        seen: dict[str, None] = {}
        for c in self.captures:
            if c.trial is not None:
                seen.setdefault(c.trial, None)
        return list(seen)


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "manifest"


def validation_messages(err: ValidationError) -> list[str]:
    """One ``field.path: message (got value)`` line per pydantic error."""
    msgs = []
    for e in err.errors():
        loc = _loc(tuple(p for p in e["loc"] if not (isinstance(p, str) and p.startswith("function-"))))
        val = e.get("input")
        shown = "" if isinstance(val, (dict, list)) or e["type"] == "missing" else f" (got {val!r})"
        msgs.append(f"{loc}: {e['msg']}{shown}")
    return msgs


def _inside(base: Path, rel: str) -> bool:
    if os.path.isabs(rel):
        return False
    target = os.path.realpath(base / rel)
    root = os.path.realpath(base)
    return target == root or target.startswith(root + os.sep)


def check_semantics(m: Manifest, base: Path | None = None) -> list[str]:
    """Cross-field rules of SPEC section 2; returns every violation."""
    errs: list[str] = []
    names: dict[str, int] = {}
    models = FMCW_MODELS if m.kind == "fmcw" else UWB_MODELS
    for i, r in enumerate(m.radars):
        if r.name in names:
            errs.append(f"radars[{i}].name: {r.name!r} repeats radars[{names[r.name]}]")
        names.setdefault(r.name, i)
        if r.model not in RADAR_MODELS:
            errs.append(f"radars[{i}].model: unknown model {r.model!r}; valid: {', '.join(RADAR_MODELS)}")
        elif r.model not in models:
            errs.append(f"radars[{i}].model: {r.model!r} is not a {m.kind} radar; valid: {', '.join(models)}")
    cells: dict[tuple, int] = {}
    for i, c in enumerate(m.captures):
        errs += _check_capture(m, i, c, names, cells, base)
    for i, r in enumerate(m.radars):
        other = sorted({c.format for c in m.captures if c.format != "muldar" and c.radar in (r.name, None)})
        muldar = any(c.format == "muldar" and c.radar in (r.name, None) for c in m.captures)
        if not r.poses and (other or not muldar):
            how = f" (captured as {', '.join(other)})" if other else ""
            errs.append(f"radars[{i}].poses: required for radar {r.name!r}{how}; "
                        f"only a MulDar recording's configs.yml can supply the poses")
    known = set(m.trials)
    native = any(c.format == "native" for c in m.captures)  # its trials are in the file: ingest checks them
    for i, t in enumerate(m.truth):
        if t.trial not in known and not native:
            errs.append(f"truth[{i}].trial: {t.trial!r} has no capture")
        ids = [o.id for o in t.objects]
        for j, o in enumerate(t.objects):
            errs += _check_object(f"truth[{i}].objects[{j}]", o)
            if ids.count(o.id) > 1 and ids.index(o.id) != j:
                errs.append(f"truth[{i}].objects[{j}].id: {o.id!r} repeats")
    return errs


def _check_capture(m, i, c: Capture, names, cells, base) -> list[str]:
    errs: list[str] = []
    where = f"captures[{i}]"
    kind_formats = FMCW_FORMATS if m.kind == "fmcw" else UWB_FORMATS
    if c.format != "native" and c.format not in kind_formats:
        errs.append(f"{where}.format: {c.format!r} is not a {m.kind} format; valid: {', '.join(kind_formats)}, native")
    if base is not None and not _inside(base, c.path):
        errs.append(f"{where}.path: {c.path!r} escapes the manifest folder; give a path inside it")
    if c.format == "native":
        for f in ("radar", "pose", "orientation_deg", "trial"):
            if getattr(c, f) is not None:
                errs.append(f"{where}.{f}: a native capture imports every cell it holds; remove {f!r}")
        return errs
    if c.trial is None:
        errs.append(f"{where}.trial: required")
    if c.pose is None:
        errs.append(f"{where}.pose: required")
    radars = [r.name for r in m.radars] if c.format == "muldar" and c.radar is None else [c.radar]
    if c.radar is None and c.format != "muldar":
        errs.append(f"{where}.radar: required for format {c.format!r}")
        return errs
    for rname in radars:
        if rname not in names:
            errs.append(f"{where}.radar: unknown radar {rname!r}; manifest radars: {', '.join(names) or 'none'}")
            continue
        n_pose = len(m.radars[names[rname]].poses)
        if c.pose is not None and c.pose >= n_pose and (n_pose or c.format != "muldar"):
            errs.append(f"{where}.pose: {c.pose} is out of range, radar {rname!r} has {n_pose} poses")
        key = (rname, c.pose, float(c.orientation_deg or 0.0), c.trial)
        if key in cells:
            errs.append(
                f"{where}: duplicate capture cell (radar={rname!r}, pose={c.pose}, "
                f"orientation_deg={key[2]}, trial={c.trial!r}) also in captures[{cells[key]}]"
            )
        cells.setdefault(key, i)
    return errs


def _check_object(where: str, o: TruthObject) -> list[str]:
    if o.kind in ("plane", "polyline", "wall"):
        if not o.points or len(o.points) < 2:
            return [f"{where}.points: an extended {o.kind!r} needs at least 2 vertices"]
        return []
    if o.x is None or o.y is None:
        return [f"{where}: a point-like {o.kind!r} needs x and y"]
    if o.kind == "circle" and o.radius is None:
        return [f"{where}.radius: a circle needs a radius"]
    return []


def parse_manifest(data: Any, *, base: Path | None = None, path: str | None = None) -> Manifest:
    """Validate a manifest mapping; raise :class:`ManifestError` with every problem."""
    if not isinstance(data, dict):
        raise ManifestError([f"manifest: expected a mapping, got {type(data).__name__}"], path)
    try:
        m = Manifest.model_validate(data)
    except ValidationError as e:
        raise ManifestError(validation_messages(e), path) from None
    errs = check_semantics(m, base)
    if errs:
        raise ManifestError(errs, path)
    return m


def load_manifest(path: str | os.PathLike) -> Manifest:
    """Read and validate ``experiment.yaml`` (``yaml.safe_load``; no tags, no code)."""
    p = Path(path)
    if p.is_dir():
        p = p / "experiment.yaml"
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as e:
        raise ManifestError([f"cannot read manifest: {e.strerror}"], p) from None
    except UnicodeDecodeError as e:
        raise ManifestError([f"not UTF-8 text (byte {e.object[e.start]:#04x} at offset {e.start}); save it as UTF-8 YAML"], p) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark else ""
        raise ManifestError([f"not valid YAML{line}: {getattr(e, 'problem', e)}"], p) from None
    return parse_manifest(data, base=p.parent, path=str(p))


def dump_manifest(m: Manifest | dict) -> str:
    data = m.model_dump(exclude_defaults=False, mode="json") if isinstance(m, Manifest) else m
    return yaml.safe_dump(data, sort_keys=False)
